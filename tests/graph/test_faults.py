"""A run either completes or stops cleanly, says why, and leaves a bag that tells the truth."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import BY_HAND, CKDRIVE, alive, launched, run_env, run_status, start_run, stop_run, wait_for_nodes

from ck_analysis.bag import read_bag
from ck_contract.params import default_params_path
from ck_drive.domains import DomainLease
from ck_drive.leftovers import MIN_AGE_S
from ck_drive.shm_sweep import FAST_DDS_FILE, SHM_DIR


def fast_dds_files() -> set[str]:
    """The Fast DDS files in /dev/shm now."""
    return {path.name for path in SHM_DIR.iterdir() if FAST_DDS_FILE.match(path.name)}


def check_incomplete_bag(bag: Path, reason_has: str) -> None:
    status = run_status(bag)
    assert status["complete"] == "false"
    assert reason_has in status["reason"], status["reason"]
    data = read_bag(bag)
    assert not data.truncated
    counts = [len(s.stamp_ns) for s in data.topics.values()]
    assert min(counts) > 100, "the completed steps before the fault are in the bag"
    assert status["steps"] == str(min(counts)), "run_status counts the complete steps the bag holds"


@pytest.mark.parametrize("victim", ["master_node", "plant_node"])
def test_kill_9_of_a_node_stops_the_run_and_names_it(tmp_path: Path, victim: str) -> None:
    """... and removes the shared-memory files the killed process could not (a clean run leaves none)."""
    bag = tmp_path / "run.mcap"
    shm_before = fast_dds_files()
    with launched(bag) as launcher:
        kids = wait_for_nodes(launcher, bag)
        pid = next(p for p, name in kids.items() if name.startswith(victim[:15]))
        os.kill(pid, signal.SIGKILL)
        killed_at = time.monotonic()
        _out, err = launcher.communicate(timeout=5.0 + 5.0)
        assert time.monotonic() - killed_at < 5.0 + 1.0
        assert launcher.returncode != 0
        role = victim.removesuffix("_node")
        assert f"node {role!r}" in err and "SIGKILL" in err, err
        assert "went quiet" in err, err
        assert "Traceback" not in err
        check_incomplete_bag(bag, "SIGKILL")
        assert not any(alive(p) for p in kids), "no process of the run is left"
        assert fast_dds_files() - shm_before == set()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_to_the_launcher_stops_every_process(tmp_path: Path, sig: signal.Signals) -> None:
    # As a terminal's Ctrl-C reaches a job of a shell with job control: own process group,
    # default dispositions.
    bag = tmp_path / "run.mcap"
    with launched(bag, job_control=True) as launcher:
        kids = wait_for_nodes(launcher, bag)
        launcher.send_signal(sig)
        _out, err = launcher.communicate(timeout=15.0)
        assert launcher.returncode == 128 + sig, err  # as a shell reports a job a signal ended
        assert err.startswith("error: run failed: ") and err.count("\n") == 1, err
        assert sig.name in err, err
        check_incomplete_bag(bag, sig.name)
        deadline = time.monotonic() + 5.0
        while any(alive(p) for p in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(alive(p) for p in kids), "no process of the run is left"


def test_sigterm_stops_a_direct_run_with_a_closed_bag(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    with launched(bag, scenario="iso230_2", executor="direct", job_control=True) as launcher:
        wait_for_nodes(launcher, bag, n=0)
        launcher.send_signal(signal.SIGTERM)
        _out, err = launcher.communicate(timeout=15.0)
    assert launcher.returncode == 128 + signal.SIGTERM, err
    assert err.startswith("error: run failed: interrupted by SIGTERM") and err.count("\n") == 1, err
    check_incomplete_bag(bag, "SIGTERM")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"], "no .part is left"


def test_a_stopped_node_is_named_first_and_found_within_5_s(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    with launched(bag) as launcher:
        kids = wait_for_nodes(launcher, bag)
        pid = next(p for p, name in kids.items() if name.startswith("master_node"))
        os.kill(pid, signal.SIGSTOP)
        stopped_at = time.monotonic()
        try:
            # The launcher ends the other nodes as soon as it has found the stopped one: the first of
            # them to go marks the detection (the bag is closed and the launcher exits after that).
            others = [p for p in kids if p != pid]
            while all(alive(p) for p in others) and time.monotonic() - stopped_at < 30.0:
                time.sleep(0.02)
            found_s = time.monotonic() - stopped_at
            _out, err = launcher.communicate(timeout=30.0)
        finally:
            with contextlib.suppress(ProcessLookupError):  # gone once the run has stopped it
                os.kill(pid, signal.SIGCONT)
        assert found_s < 5.0, f"the stopped node was found within 5 s (took {found_s:.2f} s)"
    assert launcher.returncode == 1, err
    assert err.startswith(f"error: run failed: node 'master' failed: process {pid} is stopped"), err
    assert err.count("\n") == 1, err
    check_incomplete_bag(bag, "is stopped")
    assert not any(alive(p) for p in kids), "no process of the run is left"


def test_a_node_process_that_reports_its_own_failure_is_named_once(tmp_path: Path) -> None:
    """A trip in the master process of ``processes`` reads as the master's own error, its process after it."""
    bag = tmp_path / "trip.mcap"
    done = subprocess.run([CKDRIVE, "run", "step", "--executor", "processes", "--no-progress", "--bag", str(bag),
                           "--set", "protection.following_error_limit_m=1e-6"],
                          capture_output=True, text=True, timeout=120, env=run_env())
    assert done.returncode == 1, done.stderr
    error, = (line for line in done.stderr.splitlines() if line.startswith("error:"))
    assert error.startswith("error: run failed: node 'master' failed: following-error trip at step "), error
    assert error.count("failed:") == 2 and "(process " in error and "went quiet" not in error, error
    check_incomplete_bag(bag, "following-error trip")


def test_a_node_killed_in_a_graph_started_by_hand_is_named_in_the_bag(tmp_path: Path) -> None:
    """The six executables started alone, as ``ros2 run`` starts them; the DOB killed (SIGKILL)
    mid-run. The others stop waiting for it, each exiting 1, and the recorder's bag, marked
    incomplete, names the DOB as the node whose output went missing first."""
    lease = DomainLease()
    procs: dict[str, subprocess.Popen[str]] = {}
    try:
        for _package, name in BY_HAND:
            procs[name] = subprocess.Popen(
                [str(Path(sys.executable).parent / name), "--ros-args", "--params-file", str(default_params_path()),
                 "-r", "__ns:=/ck", "-p", "run.scenario:=accuracy_10s", "-p", "lockstep.timeout_s:=2.0"],
                env={**os.environ, **lease.env()}, cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 120
        while not any(part.stat().st_size > 50_000 for part in tmp_path.rglob("*.part")):  # a chunk is written
            assert time.monotonic() < deadline, "the recording did not start"
            assert all(p.poll() is None for p in procs.values()), {n: p.poll() for n, p in procs.items()}
            time.sleep(0.05)
        procs["dob_node"].kill()
        outputs = {name: p.communicate(timeout=60)[0] for name, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
        lease.release()
    assert procs["dob_node"].returncode == -signal.SIGKILL
    for name in ("plant_node", "injector_node", "master_node", "slave_node", "recorder_node"):
        assert procs[name].returncode == 1, (name, outputs[name])
    bag, = tmp_path.rglob("*.mcap")
    assert not list(tmp_path.rglob("*.part"))
    check_incomplete_bag(bag, "the output of node 'dob' went missing first")
    assert "the output of node 'dob' went missing first" in outputs["recorder_node"]


def test_what_a_launcher_killed_outright_leaves_ckdrive_clean_removes(tmp_path: Path) -> None:
    """SIGKILL reaches the launcher of a processes run: its nodes end (SIGTERM on their parent's
    death), but its run folder, its recorder's Fast DDS files and its bag's ``.part`` stay.
    ``ckdrive clean --dry-run`` names the folder and the files and removes nothing; ``ckdrive
    clean`` removes them and keeps the ``.part``; run again, it finds nothing."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**run_env(), "TMPDIR": str(tmp)}
    bag = tmp_path / "run.mcap"
    part = bag.with_name(bag.name + ".part")
    shm_before = fast_dds_files()
    launcher = start_run(bag, env=env)
    try:
        wait_for_nodes(launcher, bag)
        launcher.kill()
    finally:
        stop_run(launcher)
    time.sleep(MIN_AGE_S + 1.0)  # the nodes have ended meanwhile, removing their own files
    folder, = tmp.glob(f"ckdrive-run-{launcher.pid}-*")
    left = fast_dds_files() - shm_before
    assert part.exists() and left, "the killed launcher left its run folder, Fast DDS files and bag"

    def clean(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([CKDRIVE, "clean", *args], env=env, capture_output=True, text=True, timeout=60)

    dry = clean("--dry-run")
    assert dry.returncode == 0 and dry.stderr == "", dry.stderr
    assert f"would remove {folder} (its process {launcher.pid} is gone)" in dry.stdout.splitlines(), dry.stdout
    assert "Fast DDS file" in dry.stdout and folder.exists() and left <= fast_dds_files()
    done = clean()
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert f"removed {folder} (its process {launcher.pid} is gone)" in done.stdout.splitlines(), done.stdout
    assert done.stdout.splitlines()[-1].startswith("removed "), done.stdout
    assert not folder.exists() and not left & fast_dds_files()
    assert part.exists()
    again = clean()
    assert (again.returncode, again.stdout.strip()) == (0, f"nothing left over (Fast DDS files made in the last "
                                                           f"{MIN_AGE_S:g} s are kept)"), again.stdout
