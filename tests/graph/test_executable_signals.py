"""A node executable started by hand, as ``ros2 run`` starts it, ends the way a shell expects: SIGINT
gives 130 and SIGTERM 143, each with a line naming the node; a parameter file that does not open
gives one error line and 1; the recorder closes its bag with the reason in every case."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import run_status

from ck_analysis.bag import read_bag
from ck_contract.lockstep_node import failed_waiting
from ck_contract.params import default_params_path
from ck_drive.domains import DomainLease

BIN = Path(sys.executable).parent
WAIT_S = 4.0
"""How long a node waits at the start barrier (alone, it waits there until stopped) before the signal."""


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _start(executable: str, lease: DomainLease, cwd: Path, *ros_args: str,
           sigint_ignored: bool = False) -> subprocess.Popen[str]:
    """``sigint_ignored``: started as ``exe &`` in a script starts it, SIGINT ignored (Python then
    installs no KeyboardInterrupt handler; rclpy's own handler still shuts the context down)."""
    return subprocess.Popen(
        [str(BIN / executable), "--ros-args", "--params-file", str(default_params_path()), "-r", "__ns:=/ck",
         "-p", "run.scenario:=step", *ros_args],
        env={**os.environ, **lease.env()}, cwd=cwd, stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_ignore_sigint if sigint_ignored else None)


@pytest.mark.parametrize(("sig", "code", "said", "sigint_ignored"), [
    (signal.SIGINT, 130, "interrupted (SIGINT)", False), (signal.SIGINT, 130, "interrupted (SIGINT)", True),
    (signal.SIGTERM, 143, "stopped (SIGTERM)", False)], ids=["SIGINT", "SIGINT-background", "SIGTERM"])
def test_a_waiting_node_ends_on_a_signal_with_the_shell_code(tmp_path: Path, sig: signal.Signals, code: int,
                                                           said: str, sigint_ignored: bool) -> None:
    lease = DomainLease()
    try:
        node = _start("master_node", lease, tmp_path, sigint_ignored=sigint_ignored)
        time.sleep(WAIT_S)
        node.send_signal(sig)
        _out, err = node.communicate(timeout=20)
    finally:
        lease.release()
    assert node.returncode == code, err
    assert f"node master: {said}" in err.splitlines() and "Traceback" not in err


def test_the_recorder_closes_its_bag_on_sigterm(tmp_path: Path) -> None:
    bag = tmp_path / "stopped.mcap"
    lease = DomainLease()
    try:
        recorder = _start("recorder_node", lease, tmp_path, "-p", f"recorder.bag_path:={bag}")
        time.sleep(WAIT_S)
        recorder.send_signal(signal.SIGTERM)
        out, err = recorder.communicate(timeout=20)
    finally:
        lease.release()
    assert recorder.returncode == 143, err
    assert f"bag: {bag} (incomplete: stopped (SIGTERM), 0 of 600 steps)" in out.splitlines(), out
    assert run_status(bag) == {**run_status(bag), "complete": "false", "reason": "stopped (SIGTERM)"}
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("executable", ["plant_node", "recorder_node"])
def test_a_parameter_file_that_does_not_open_is_one_error_line(tmp_path: Path, executable: str) -> None:
    lease = DomainLease()
    try:
        done = subprocess.run([str(BIN / executable), "--ros-args", "--params-file", str(tmp_path / "none.yaml")],
                              env={**os.environ, **lease.env()}, cwd=tmp_path, capture_output=True,
                              text=True, timeout=60)
    finally:
        lease.release()
    assert done.returncode == 1, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert errors == [f"error: cannot start: Couldn't parse params file: '--params-file {tmp_path / 'none.yaml'}'. "
                      "Error: Error opening YAML file"], done.stderr
    assert "Traceback" not in done.stderr and list(tmp_path.iterdir()) == []


def test_a_node_started_in_the_root_namespace_says_where_the_graph_runs(tmp_path: Path) -> None:
    lease = DomainLease()
    try:
        done = subprocess.run([str(BIN / "dob_node"), "--ros-args", "-p", "lockstep.start_timeout_s:=2.0"],
                              env={**os.environ, **lease.env()}, cwd=tmp_path, capture_output=True, text=True,
                              timeout=60)
    finally:
        lease.release()
    assert done.returncode == 1
    error, = (line for line in done.stderr.splitlines() if line.startswith("error:"))
    assert "still waiting after lockstep.start_timeout_s = 2 s" in error
    assert failed_waiting(error.removeprefix("error: node 'dob' failed: "))  # the launcher reads it so
    assert error.endswith("(this node runs in the root namespace '/'; the launcher and the launch file run the "
                          "graph in '/ck': -r __ns:=/ck)")


@pytest.mark.parametrize("sigint_ignored", [False, True], ids=["foreground", "background"])
def test_the_recorder_of_a_graph_started_by_hand_closes_an_interrupted_bag_as_incomplete(
        tmp_path: Path, sigint_ignored: bool) -> None:
    """SIGINT to the recorder mid-run, also one started as a background job (there rclpy's handler
    alone acts: it shuts the context down under a call): exit 130, and the bag says it is
    incomplete, with the steps it holds."""
    bag = tmp_path / "cut.mcap"
    lease = DomainLease()
    scenario = ("-p", "run.scenario:=reversal_disturbance")
    nodes: list[subprocess.Popen[str]] = []
    try:
        recorder = _start("recorder_node", lease, tmp_path, *scenario, "-p", f"recorder.bag_path:={bag}",
                          sigint_ignored=sigint_ignored)
        nodes = [_start(exe, lease, tmp_path, *scenario)
                 for exe in ("plant_node", "injector_node", "dob_node", "master_node", "slave_node")]
        part = bag.with_name(bag.name + ".part")
        deadline = time.monotonic() + 120
        while not (part.exists() and part.stat().st_size > 200_000):
            assert time.monotonic() < deadline and recorder.poll() is None, "the graph did not start recording"
            time.sleep(0.05)
        recorder.send_signal(signal.SIGINT)
        out, err = recorder.communicate(timeout=30)
    finally:
        for node in nodes:
            node.terminate()
        for node in nodes:
            node.communicate(timeout=30)
        lease.release()
    assert recorder.returncode == 130, err
    assert "Traceback" not in err
    status = run_status(bag)
    assert status["complete"] == "false" and status["reason"] == "interrupted (SIGINT)", status
    assert 0 < int(status["steps"]) < int(status["n_steps"])
    assert f"bag: {bag} (incomplete: interrupted (SIGINT), {status['steps']} of {status['n_steps']} steps)" in out
    assert not part.exists()
    # the metadata a ckdrive run writes: the run's domain and the wall-clock start
    metadata = read_bag(bag).metadata
    assert metadata["ckdrive"]["ros_domain_id"] == str(lease.domain_id)
    assert metadata["wall_clock"]["run_start_utc"].startswith(time.strftime("%Y-", time.gmtime()))


HANGING_TEARDOWN = """
import sys, time
import rclpy.node
rclpy.node.Node.destroy_node = lambda self: time.sleep(1000)  # a teardown that never returns
from ck_master_ctrl_pkg.master_node import main
sys.exit(main())
"""


def test_a_node_whose_teardown_hangs_ends_itself(tmp_path: Path) -> None:
    """As the shutdown of Fast DDS's participant once spun for minutes, deaf to signals: the
    process writes its stacks and exits 1 after SHUTDOWN_LIMIT_S, instead of staying forever.
    While it tears down, all its threads run on one CPU (ck_contract.teardown)."""
    from ck_contract.executable import SHUTDOWN_LIMIT_S

    lease = DomainLease()
    try:
        node = subprocess.Popen(
            [sys.executable, "-c", HANGING_TEARDOWN, "--ros-args", "--params-file", str(default_params_path()),
             "-r", "__ns:=/ck", "-p", "run.scenario:=step"],
            env={**os.environ, **lease.env()}, cwd=tmp_path, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(WAIT_S)
        running_on = _cpus_of_threads(node.pid)
        node.send_signal(signal.SIGTERM)
        stopped = time.monotonic()
        time.sleep(2.0)
        tearing_down_on = _cpus_of_threads(node.pid)
        _out, err = node.communicate(timeout=SHUTDOWN_LIMIT_S + 30)
        took_s = time.monotonic() - stopped
    finally:
        if node.poll() is None:  # the guard failed: leave no process behind
            node.kill()
            node.communicate()
        lease.release()
    assert node.returncode == 1, err
    assert "node master: stopped (SIGTERM)" in err and "Timeout (0:00:10)!" in err, err
    assert "in spin_standalone" in err  # the stack says where it hung
    assert took_s >= SHUTDOWN_LIMIT_S
    assert len(running_on) > 5 and set(running_on.values()) == {frozenset(os.sched_getaffinity(0))}
    assert len(tearing_down_on) > 5 and len(set(tearing_down_on.values())) == 1, tearing_down_on
    assert len(next(iter(tearing_down_on.values()))) == 1


def _cpus_of_threads(pid: int) -> dict[int, frozenset[int]]:
    """The CPUs each thread of process ``pid`` may run on."""
    return {int(tid): frozenset(os.sched_getaffinity(int(tid))) for tid in os.listdir(f"/proc/{pid}/task")}


DEFECT_AT_START = """
import sys
from ck_master_ctrl_pkg import master_node

def broken_init(self, **kwargs):
    raise KeyError("gain_table")  # a defect of the node's own code

master_node.MasterNode.__init__ = broken_init
sys.exit(master_node.main())
"""


def test_a_node_with_a_defect_exits_1_on_one_line_naming_where_it_was_raised(tmp_path: Path) -> None:
    lease = DomainLease()
    try:
        done = subprocess.run(
            [sys.executable, "-c", DEFECT_AT_START, "--ros-args", "--params-file", str(default_params_path()),
             "-r", "__ns:=/ck", "-p", "run.scenario:=step"],
            env={**os.environ, **lease.env()}, cwd=tmp_path, stdin=subprocess.DEVNULL, capture_output=True,
            text=True, timeout=60)
    finally:
        lease.release()
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().count("\n") == 0, done.stderr
    assert done.stderr.strip() == "error: node 'start-up': KeyError: 'gain_table' (<string>:6 in broken_init)"
    assert not list(tmp_path.iterdir())
