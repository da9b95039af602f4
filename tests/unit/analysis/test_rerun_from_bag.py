"""``ckdrive run --from-bag`` plays the recorded run again, or refuses on one line what would make
it another run: a scenario file or force table changed since (nodes of the caller's own:
tests/graph/test_user_nodes.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from ck_contract.scenarios import builtin_scenario

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")


def ckdrive_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CKDRIVE, *args, "--no-progress"] if args[0] == "run" else [CKDRIVE, *args],
                          capture_output=True, text=True, timeout=120)


def messages(path: Path) -> list[tuple[str, bytes]]:
    from mcap.reader import make_reader

    with path.open("rb") as f:
        return [(channel.topic, message.data) for _, channel, message in make_reader(f).iter_messages()]


def short_step(tmp_path: Path, force: dict | None = None) -> Path:
    scenario = {**builtin_scenario("step"), "duration_s": 0.3, **({"force": force} if force else {})}
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps(scenario), encoding="utf-8")
    return path


def assert_refused(done: subprocess.CompletedProcess[str], match: str, tmp_path: Path, files: set[str]) -> None:
    assert done.returncode == 1 and done.stdout == "", done
    assert done.stderr.startswith("error: --from-bag ") and done.stderr.count("\n") == 1, done.stderr
    assert match in done.stderr, done.stderr
    assert {p.name for p in tmp_path.iterdir()} == files, "nothing written"


def test_a_changed_scenario_file_is_refused_and_the_recorded_one_reruns_bit_for_bit(tmp_path):
    scenario_file = short_step(tmp_path)
    first = tmp_path / "first.mcap"
    assert ckdrive_cli("run", "--scenario-file", str(scenario_file), "--bag", str(first)).returncode == 0
    changed = json.loads(scenario_file.read_text(encoding="utf-8"))
    changed["duration_s"] = 0.5
    scenario_file.write_text(json.dumps(changed), encoding="utf-8")
    rerun = tmp_path / "rerun.mcap"
    done = ckdrive_cli("run", "--from-bag", str(first), "--bag", str(rerun))
    assert_refused(done, f"scenario file {str(scenario_file)!r} changed since the run", tmp_path,
                   {"scenario.json", "first.mcap"})
    scenario_file.unlink()
    assert_refused(ckdrive_cli("run", "--from-bag", str(first), "--bag", str(rerun)), "does not exist", tmp_path,
                   {"first.mcap"})

    printed = ckdrive_cli("scenarios", "--from-bag", str(first))
    assert printed.returncode == 0, printed.stderr
    scenario_file.write_text(printed.stdout, encoding="utf-8")
    assert ckdrive_cli("run", "--from-bag", str(first), "--bag", str(rerun)).returncode == 0
    assert messages(rerun) == messages(first)


def test_a_changed_force_table_is_refused(tmp_path):
    table = tmp_path / "force.csv"
    table.write_text("0.0,0.0\n0.3,-1000.0\n", encoding="utf-8")
    scenario_file = short_step(tmp_path, {"kind": "table", "path": str(table)})
    first = tmp_path / "first.mcap"
    assert ckdrive_cli("run", "--scenario-file", str(scenario_file), "--bag", str(first)).returncode == 0
    table.write_text("0.0,0.0\n0.3,-9000.0\n", encoding="utf-8")
    done = ckdrive_cli("run", "--from-bag", str(first), "--bag", str(tmp_path / "rerun.mcap"))
    assert_refused(done, f"force table {str(table)!r} changed since the run", tmp_path,
                   {"force.csv", "scenario.json", "first.mcap"})
