"""``ckdrive bench --sections messaging``: the bare messaging patterns run to their end, paced and
not, every message delivered, no process left; bad input is refused before anything starts."""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from helpers import CKDRIVE, run_env

from ck_contract import wiring
from ck_drive.messaging import PATTERNS, WARM_UP_STEPS

STEPS = 300


def messaging_processes() -> list[str]:
    """Command lines of every live process of a messaging pattern."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if "ck_drive.messaging" in cmdline:
            found.append(cmdline)
    return found


def test_pattern_counts_follow_the_contract_wiring():
    graph = PATTERNS["graph"]
    # Every output of every model node is written; each is delivered once per model node reading it.
    assert graph.writes_per_step() == sum(len(outputs) for outputs in wiring.OUTPUTS.values())
    assert graph.deliveries_per_step() == sum(len(ins) for ins in wiring.INPUTS.values())
    recorded = PATTERNS["graph_recorded"]
    assert recorded.deliveries_per_step() == graph.deliveries_per_step() + graph.writes_per_step()
    # One message per node and step: read once by each node that reads any of its topics, and by the recorder.
    merged = PATTERNS["merged_recorded"]
    sources = sum(len({wiring.publisher_of(topic) for topic, _ in ins}) for ins in wiring.INPUTS.values())
    assert merged.writes_per_step() == len(wiring.MODEL_NODES)
    assert merged.deliveries_per_step() == sources + len(wiring.MODEL_NODES)
    assert PATTERNS["round_trip"].deliveries_per_step() == 2
    assert PATTERNS["star"].deliveries_per_step() == 6  # plant state to three nodes, one answer each


def test_bench_runs_every_pattern_paced_and_unpaced(tmp_path: Path):
    out = tmp_path / "m.json"
    done = subprocess.run(
        [CKDRIVE, "bench", "--sections", "messaging", "--messaging-steps", str(STEPS), "--realtime-priorities", "0",
         "--repeats", "1", "--no-progress", "--json", str(out)],
        env=run_env(), capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    runs = json.loads(out.read_text(encoding="utf-8"))["messaging"]["runs"]
    assert [(r["pattern"], r["pace"]) for r in runs] == [(p, 0.0) for p in PATTERNS] + [(p, 1.0) for p in PATTERNS]
    for run in runs:
        assert run["timed_steps"] == STEPS - WARM_UP_STEPS and run["us_per_step"] > 0 and run["cpu_us_per_step"] > 0
        if run["pace"] > 0:
            # At pace 1 the timed span (from the inputs of the first timed step to the last step) runs
            # from at most one deadline plus the worst lateness to at least the last deadline.
            assert run["released"] == STEPS and 0 <= run["misses"] <= STEPS
            timed = run["timed_steps"]
            assert run["us_per_step"] * timed >= (timed - 2) * 1000 - run["worst_lateness_ms"] * 1000
            assert run["jitter_median_ms"] <= run["jitter_p99_ms"] <= run["jitter_max_ms"]
    assert "graph_recorded" in done.stdout and "misses %" in done.stdout
    assert messaging_processes() == []
    assert not list(Path(tempfile.gettempdir()).glob("ckdrive-messaging-*"))  # every report folder removed


def test_too_few_steps_is_refused_before_anything_runs(tmp_path: Path):
    out = tmp_path / "m.json"
    done = subprocess.run(
        [CKDRIVE, "bench", "--sections", "executors,messaging", "--messaging-steps", "50", "--json", str(out)],
        env=run_env(), capture_output=True, text=True, timeout=60, check=False)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 1 and len(lines) == 1, done.stderr
    assert "--messaging-steps 50" in lines[0] and str(WARM_UP_STEPS) in lines[0]
    assert not out.exists() and done.stdout == ""


@pytest.mark.parametrize(("priorities", "expect"), [
    ("0,ten", "--realtime-priorities '0,ten'; allowed: comma-separated integers"),
    ("0,120", "--realtime-priorities [0, 120]; allowed: 0 (ordinary scheduling) .. 99"),
    ("0,10", "--realtime-priorities = 10: this user may not use SCHED_FIFO"),
])
def test_a_priority_this_user_may_not_use_is_refused_before_any_section_runs(tmp_path: Path, priorities: str,
                                                                             expect: str):
    """Run as a user without CAP_SYS_NICE and no rtprio limit, as an ordinary account is."""
    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) is not installed")
    out = tmp_path / "m.json"
    done = subprocess.run(
        ["setpriv", "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice", "prlimit", "--rtprio=0", CKDRIVE,
         "bench", "--sections", "executors,messaging", "--realtime-priorities", priorities, "--json", str(out)],
        env=run_env(), capture_output=True, text=True, timeout=60, check=False)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 1 and len(lines) == 1, done.stderr
    assert lines[0].startswith("error: ") and expect in lines[0], lines[0]
    assert not out.exists() and done.stdout == ""
    assert messaging_processes() == []
