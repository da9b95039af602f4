"""A run either completes or stops cleanly, says why, and leaves a bag that tells the truth."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from ck_analysis.bag import read_bag

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")


def children_of(pid: int) -> dict[int, str]:
    """pid -> command name of every live process whose parent is ``pid``."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out[int(entry.name)] = name
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] != "Z"


def start_run(bag: Path, scenario: str = "reversal_disturbance") -> subprocess.Popen[str]:
    return subprocess.Popen(
        [CKDRIVE, "run", scenario, "--executor", "processes", "--bag", str(bag), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def wait_for_nodes(launcher: subprocess.Popen[str], bag: Path, n: int = 5, timeout_s: float = 60.0) -> dict[int, str]:
    """Wait until the launcher has its node processes and the run has recorded some steps."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        kids = children_of(launcher.pid)
        part = bag.with_name(bag.name + ".part")
        if len(kids) >= n and part.exists() and part.stat().st_size > 200_000:
            return kids
        assert launcher.poll() is None, launcher.communicate()
        time.sleep(0.1)
    raise AssertionError("the run did not start recording in time")


def check_incomplete_bag(bag: Path, reason_has: str) -> None:
    with open(bag, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        status = next(m for m in reader.iter_metadata() if m.name == "run_status").metadata
    assert status["complete"] == "false"
    assert reason_has in status["reason"], status["reason"]
    data = read_bag(bag)
    assert not data.truncated
    counts = [len(s.stamp_ns) for s in data.topics.values()]
    assert min(counts) > 100, "the completed steps before the fault are in the bag"


@pytest.mark.parametrize("victim", ["master_node", "plant_node"])
def test_kill_9_of_a_node_stops_the_run_and_names_it(tmp_path: Path, victim: str) -> None:
    bag = tmp_path / "run.mcap"
    launcher = start_run(bag)
    kids = wait_for_nodes(launcher, bag)
    pid = next(p for p, name in kids.items() if name.startswith(victim[:15]))
    os.kill(pid, signal.SIGKILL)
    killed_at = time.monotonic()
    try:
        _out, err = launcher.communicate(timeout=5.0 + 5.0)
    finally:
        launcher.kill()
    assert time.monotonic() - killed_at < 5.0 + 1.0
    assert launcher.returncode != 0
    role = victim.removesuffix("_node")
    assert f"node {role!r}" in err and "SIGKILL" in err, err
    assert "went quiet" in err, err
    assert "Traceback" not in err
    check_incomplete_bag(bag, "SIGKILL")
    assert not any(alive(p) for p in kids), "no process of the run is left"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_to_the_launcher_stops_every_process(tmp_path: Path, sig: signal.Signals) -> None:
    bag = tmp_path / "run.mcap"
    launcher = start_run(bag)
    kids = wait_for_nodes(launcher, bag)
    launcher.send_signal(sig)
    _out, err = launcher.communicate(timeout=15.0)
    assert launcher.returncode != 0
    assert sig.name in err, err
    assert "Traceback" not in err
    check_incomplete_bag(bag, sig.name)
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in kids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in kids), "no process of the run is left"
