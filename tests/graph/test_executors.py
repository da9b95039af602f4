"""The three executors record bit-identical runs (message bytes compared one by one)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import messages_by_topic, run_by_hand, run_status

from ck_contract.log_dir import LOCATING_ENVS
from ck_contract.params import default_params_path
from ck_drive.domains import DomainLease
from ck_drive.run_spec import prepare
from ck_drive.runner import execute


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("executors")
    paths = {}
    with pytest.MonkeyPatch.context() as env:
        env.delenv("ROS_DOMAIN_ID", raising=False)  # each run leases a domain of its own
        for executor in ("direct", "composed", "processes"):
            spec = prepare("step", executor=executor, bag_path=folder / f"{executor}.mcap")
            outcome = execute(spec, show_progress=False)
            assert outcome.complete, outcome.reason
            paths[executor] = outcome.bag_path
    return paths


@pytest.mark.parametrize("executor", ["composed", "processes"])
def test_executor_matches_direct_bit_for_bit(bags: dict[str, Path], executor: str) -> None:
    reference = messages_by_topic(bags["direct"])
    other = messages_by_topic(bags[executor])
    assert sorted(other) == sorted(reference)
    n_steps = prepare("step", bag_path=Path("unused.mcap")).n_steps  # 0.6 s at 1 ms
    for topic, msgs in reference.items():
        assert len(msgs) == n_steps, topic
        assert len(other[topic]) == n_steps, topic
        for k, (a, b) in enumerate(zip(msgs, other[topic], strict=True)):
            assert a == b, f"{topic}: step {k} differs between direct and {executor}"


def _venv_run_by_hand(tmp_path: Path, environ: dict[str, str], order: list[int]) -> Path:
    """Start the six executables of .venv/bin alone in ``order`` with ``environ`` and a fresh domain,
    in ``tmp_path``; assert each exits 0 without a traceback and the recorder's one default bag,
    under the working directory, is complete. Returns the bag."""
    lease = DomainLease()
    try:
        results = run_by_hand(lambda _pkg, exe: Path(sys.executable).parent / exe, {**environ, **lease.env()},
                              tmp_path, "step", order=order)
    finally:
        lease.release()
    for name, (code, output) in results.items():
        assert code == 0, f"{name} exited {code}: {output[-2000:]}"
        assert "Traceback" not in output, name
    bags_made = sorted((tmp_path / "bags").glob("step_*.mcap"))
    assert len(bags_made) == 1 and not list((tmp_path / "bags").glob("*.part"))
    assert run_status(bags_made[0])["complete"] == "true"
    return bags_made[0]


def test_nodes_started_by_hand_record_the_same_run(bags: dict[str, Path], tmp_path: Path) -> None:
    """The six executables of .venv/bin, started alone in a shuffled order in the caller's
    ROS_DOMAIN_ID, run the scenario to its end: each exits 0, the recorder writes its default
    bag under the working directory, and the messages equal those of the processes executor."""
    bag = _venv_run_by_hand(tmp_path, dict(os.environ), order=[3, 0, 5, 2, 4, 1])
    assert messages_by_topic(bag) == messages_by_topic(bags["processes"])


def test_nodes_started_without_a_home_folder_run_and_log_to_the_temporary_folder(tmp_path: Path) -> None:
    """Started by a service or a container without HOME (nor ROS_HOME, ROS_LOG_DIR), rcl finds no
    log folder; the six executables still run the scenario to its end, each exits 0, and their log
    files go to <TMPDIR>/ros_log_<uid>."""
    environ = {name: value for name, value in os.environ.items() if name not in LOCATING_ENVS}
    _venv_run_by_hand(tmp_path, {**environ, "TMPDIR": str(tmp_path)}, order=[0, 1, 2, 3, 4, 5])
    assert len(list((tmp_path / f"ros_log_{os.getuid()}").glob("*.log"))) == 6  # one per process


def test_a_node_alone_says_what_it_waits_for_and_gives_up_at_the_start_timeout() -> None:
    """The plant started alone logs, at most once a second, which topics lack a reader or a
    writer, and exits 1 naming them once lockstep.start_timeout_s has passed."""
    lease = DomainLease()
    try:
        env = {**os.environ, **lease.env()}
        result = subprocess.run(
            [str(Path(sys.executable).parent / "plant_node"), "--ros-args", "--params-file",
             str(default_params_path()), "-r", "__ns:=/ck", "-p", "lockstep.start_timeout_s:=3.5"],
            env=env, capture_output=True, text=True, timeout=60)
    finally:
        lease.release()
    assert result.returncode == 1, result.stdout + result.stderr
    waits = [line for line in result.stdout.splitlines() + result.stderr.splitlines()
             if "waiting at the start barrier for" in line]
    assert 2 <= len(waits) <= 4, waits  # once a second from WAIT_QUIET_S = 1 s on, until 3.5 s
    assert "a writer on '/ck/master/torque_command' (from 'master')" in waits[-1]
    assert "readers of '/ck/plant/joint_states' (0 of 4; missing: dob, master, slave, recorder)" in waits[-1]
    error = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(error) == 1 and "lockstep.start_timeout_s = 3.5 s" in error[0], result.stderr


def test_a_ros_run_tells_its_start_up_from_its_stepping(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The wall time of a ROS run holds its discovery and start barrier; the outcome says how much, and
    the real-time factor from step 0 on leaves it out. A direct run has none."""
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    composed = execute(prepare("step", executor="composed", bag_path=tmp_path / "c.mcap"), show_progress=False)
    assert 0 < composed.before_first_step_s < composed.wall_s
    assert composed.stepping_real_time_factor == composed.sim_s / (composed.wall_s - composed.before_first_step_s)
    assert composed.stepping_real_time_factor > composed.real_time_factor
    direct = execute(prepare("step", bag_path=tmp_path / "d.mcap"), show_progress=False)
    assert direct.before_first_step_s == 0 and direct.stepping_real_time_factor == direct.real_time_factor
