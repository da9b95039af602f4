"""``ckdrive compare``, ``export``, ``--version``, option help and versioned JSON, run as a user runs them."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader

import ckdrive
from ck_analysis.cli import _parser
from ck_contract.scenarios import builtin_scenario

STEP_STEPS = round(builtin_scenario("step")["duration_s"] * 1000)
"""Steps of the step scenario at the default 1 kHz."""

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")


def ckdrive_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CKDRIVE, *map(str, args)], capture_output=True, text=True, timeout=300, check=False)


def one_error_line(done: subprocess.CompletedProcess[str], *words: str) -> None:
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    assert all(w in lines[0] for w in words), lines[0]


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("bags")
    for drive in ("dual", "single"):
        ckdrive.run("step", drive=drive, bag=folder / f"{drive}.mcap", check=True)
    return folder / "dual.mcap", folder / "single.mcap"


def test_version():
    done = ckdrive_cli("--version")
    assert done.returncode == 0 and done.stdout.strip() == f"ckdrive {ckdrive.__version__}"


def test_every_option_of_every_command_has_help_that_shows_its_default():
    parser = _parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert {"run", "analyze", "compare", "export", "design", "paper", "bench", "scenarios"} <= set(commands)
    for name, command in commands.items():
        formatter = command._get_formatter()
        for action in command._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.dest}: no help"
            if action.option_strings:  # the default, or in words what happens when the option is not given
                shown = formatter._get_help_string(action)
                assert "(default: " in shown or "when not given" in shown, f"{name} {action.option_strings}"
                assert "(default: none)" not in shown or "when not given" not in shown, shown
    done = ckdrive_cli("export", "--help")
    assert done.returncode == 0 and "(default: csv)" in done.stdout


def test_compare_writes_the_table_the_json_and_the_figures(bags: tuple[Path, Path], tmp_path: Path):
    done = ckdrive_cli("compare", *bags, "--plots", tmp_path / "plots", "--json", tmp_path / "c.json")
    assert done.returncode == 0, done.stderr
    assert "Δ single" in done.stdout and "tracking.rms_error_um" in done.stdout
    doc = json.loads((tmp_path / "c.json").read_text(encoding="utf-8"))
    assert doc["schema_version"] == 2 and [r["drive"] for r in doc["runs"]] == ["dual", "single"]
    dual = ckdrive.analyze(bags[0]).metrics
    assert doc["metrics"]["tracking.max_abs_error_um"]["values"][0] == dual["tracking"]["max_abs_error_um"]
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == [
        "compare_error.png", "compare_forces.png", "compare_preload.png"]


def test_compare_refuses_one_bag_and_names_a_missing_one(bags: tuple[Path, Path], tmp_path: Path):
    one_error_line(ckdrive_cli("compare", bags[0]), "two or more bags")
    one_error_line(ckdrive_cli("compare", bags[0], tmp_path / "missing.mcap"), "missing.mcap")


def test_export_parquet_and_csv(bags: tuple[Path, Path], tmp_path: Path):
    out = tmp_path / "dual.parquet"
    done = ckdrive_cli("export", bags[0], "--format", "parquet", "--out", out, "--topics", "plant/joint_states")
    assert done.returncode == 0, done.stderr
    table = pq.read_table(out)
    assert table.num_rows == STEP_STEPS and "plant/joint_states/carriage/position_m" in table.column_names
    assert not any(name.startswith("master/") for name in table.column_names)
    copy = tmp_path / "single.mcap"
    copy.write_bytes(bags[1].read_bytes())
    done = ckdrive_cli("export", copy)
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "single.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header.startswith('"step","time_s",') and '"plant/mesh_force/master/force_x_N"' in header


def test_export_of_a_topic_the_bag_lacks_is_one_line_and_writes_nothing(bags: tuple[Path, Path], tmp_path: Path):
    out = tmp_path / "x.csv"
    one_error_line(ckdrive_cli("export", bags[0], "--out", out, "--topics", "spindle/speed"),
                   "'spindle/speed'", "plant/joint_states")
    assert not out.exists()


def test_export_to_a_path_of_another_format_or_folder_is_one_line_and_writes_nothing(bags: tuple[Path, Path],
                                                                                    tmp_path: Path):
    csv_file = tmp_path / "kept.csv"
    csv_file.write_text("mine\n", encoding="utf-8")
    one_error_line(ckdrive_cli("export", bags[0], "--format", "parquet", "--out", csv_file),
                   f"export to {str(csv_file)!r} as parquet; allowed: a path ending in .parquet")
    assert csv_file.read_text(encoding="utf-8") == "mine\n"
    # a format the export does not write is a value it does not take, as a drive or an executor
    # not in the list is: bad input, exit code 1, not a usage error
    one_error_line(ckdrive_cli("export", bags[0], "--format", "xls", "--out", tmp_path / "x.xls"),
                   "export format 'xls'; allowed: csv, parquet")
    missing = tmp_path / "missing" / "x.csv"
    done = ckdrive_cli("export", bags[0], "--out", missing)
    one_error_line(done, f"export to {str(missing)!r}: no such folder")
    assert ".part" not in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.csv"]


def test_run_and_analyze_json_carry_the_schema_version(bags: tuple[Path, Path], tmp_path: Path):
    done = ckdrive_cli("analyze", bags[0], "--json", tmp_path / "a.json")
    assert done.returncode == 0, done.stderr
    doc = json.loads((tmp_path / "a.json").read_text(encoding="utf-8"))
    assert doc["schema_version"] == 2 and doc["tracking"] == ckdrive.analyze(bags[0]).metrics["tracking"]
    assert next(iter(doc)) == "schema_version"  # the first field, as docs/metrics.md says


def test_bench_shows_progress_on_a_terminal_and_versions_its_json(tmp_path: Path, terminal):
    args = ("bench", "--sections", "executors", "--realtime-priorities", "", "--repeats", "1", "--rates", "1000",
            "--duration", "0.05", "--executors", "direct",
            "--json", str(tmp_path / "b.json"))
    bench = subprocess.Popen([CKDRIVE, *args], stdout=subprocess.DEVNULL, stderr=terminal.writer)
    terminal.hand_over()
    shown = terminal.read_all().decode()
    assert bench.wait(timeout=300) == 0, shown
    assert "ckdrive bench" in shown and "2/2" in shown
    doc = json.loads((tmp_path / "b.json").read_text(encoding="utf-8"))
    assert doc["schema_version"] == 2 and next(iter(doc)) == "schema_version"
    piped = ckdrive_cli(*args)  # stderr a pipe: no bar
    assert piped.returncode == 0 and "ckdrive bench" not in piped.stderr


def test_a_printed_scenario_runs_as_a_scenario_file_and_plays_the_built_in(tmp_path: Path):
    printed = ckdrive_cli("scenarios", "step")
    assert printed.returncode == 0, printed.stderr
    (tmp_path / "my.json").write_text(printed.stdout, encoding="utf-8")
    assert json.loads(printed.stdout) == builtin_scenario("step")
    for bag, source in (("file.mcap", ("--scenario-file", tmp_path / "my.json")), ("builtin.mcap", ("step",))):
        done = ckdrive_cli("run", *source, "--bag", tmp_path / bag, "--no-progress")
        assert done.returncode == 0, done.stderr
    with open(tmp_path / "file.mcap", "rb") as a, open(tmp_path / "builtin.mcap", "rb") as b:
        from_file = [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(a).iter_messages()]
        built_in = [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(b).iter_messages()]
    assert from_file == built_in and len(from_file) > 1000


def test_an_unknown_scenario_to_print_is_one_error_line():
    one_error_line(ckdrive_cli("scenarios", "warp"), "'warp'", "reversal_disturbance")


@pytest.mark.parametrize(("args", "words"), [
    (("run", "--foxglove=abc"), ("ckdrive run", "--foxglove", "'abc'", "ckdrive run --help")),
    (("bench", "--repeats", "two"), ("ckdrive bench", "--repeats", "'two'")),
    (("play",), ("ckdrive play", "bag")),
    (("warp",), ("'warp'", "choose from")),
    (("run", "step", "--bogus"), ("error: ckdrive run: unrecognized arguments: --bogus", "ckdrive run --help")),
    (("run", "step", "--set", "carriage.mass_kg"), ("ckdrive run: argument --set: 'carriage.mass_kg'",
                                                    "allowed form is NAME=VALUE")),
    (("run", "step", "--set", "carriage.mass_kg="), ("argument --set: 'carriage.mass_kg='", "NAME=VALUE")),
    (("design", "--set", "=3"), ("ckdrive design: argument --set: '=3'", "NAME=VALUE")),
    (("strategies", "--set", "x"), ("ckdrive strategies: argument --set: 'x'", "NAME=VALUE")),
])
def test_a_usage_error_is_one_line_with_exit_code_2(tmp_path: Path, args: tuple[str, ...], words: tuple[str, ...]):
    done = subprocess.run([CKDRIVE, *args], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert done.stdout == "" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("args", "words"), [
    (("design", "--set", "control.drive=single"), ("design of control.drive 'single'; allowed: 'dual'",)),
    (("design", "--set", "control.drive=single_pid"), ("design of control.drive 'single_pid'",)),
    (("design", "--json", "/nonexistent-folder/x.json"), ("--json", "does not exist")),
    (("analyze", "BAG", "--plots", "/proc/no-such-folder"), ("--plots", "cannot create the folder")),
])
def test_design_and_analyze_outputs_and_drives_are_refused_on_one_line(bags: tuple[Path, Path], tmp_path: Path,
                                                                        args: tuple[str, ...], words: tuple[str, ...]):
    done = ckdrive_cli(*(str(bags[0]) if a == "BAG" else a for a in args))
    one_error_line(done, *words)
    assert "Traceback" not in done.stderr
    assert done.stdout == ""  # the plots folder is made before the summary is printed


@pytest.mark.parametrize(("argv", "positional", "port"), [
    (["run", "--foxglove", "step"], ("scenario", "step"), 8765),
    (["run", "step", "--foxglove"], ("scenario", "step"), 8765),
    (["run", "--foxglove", "9001", "step"], ("scenario", "step"), 9001),
    (["play", "--foxglove", "b.mcap"], ("bag", "b.mcap"), 8765),
])
def test_foxglove_without_a_port_leaves_the_scenario_or_bag_that_follows(argv, positional, port):
    from ck_analysis.cli import _foxglove_port_given

    args = _parser().parse_args(_foxglove_port_given(argv))
    assert getattr(args, positional[0]) == positional[1] and args.foxglove == port


@pytest.mark.parametrize(("args", "words"), [
    (("--sections", "executors", "--rates", "abc"), ("--rates 'abc'", "comma-separated integers")),
    (("--sections", "study", "--study-runs", "0"), ("--study-runs 0", "an integer >= 1")),
    (("--sections", "study", "--study-workers", "0"), ("--study-workers 0", "an integer >= 1")),
])
def test_a_bad_bench_option_is_refused_before_anything_is_measured(tmp_path: Path, args: tuple[str, ...],
                                                                   words: tuple[str, ...]):
    done = subprocess.run([CKDRIVE, "bench", *args, "--json", str(tmp_path / "b.json")], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    one_error_line(done, *words)
    assert done.stdout == "" and list(tmp_path.iterdir()) == []


def test_a_run_whose_output_goes_to_a_file_writes_no_progress_redraws(tmp_path: Path):
    """The progress bar is drawn on a terminal only: a log holds the run's lines, one per line."""
    log = tmp_path / "run.log"
    with open(log, "w", encoding="utf-8") as out:
        done = subprocess.run([CKDRIVE, "run", "step", "--bag", str(tmp_path / "s.mcap")], stdout=out,
                              stderr=subprocess.STDOUT, timeout=120, cwd=tmp_path)
    assert done.returncode == 0
    text = log.read_text(encoding="utf-8")
    assert "\r" not in text and "steady_state_error_um" in text
