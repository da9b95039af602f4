"""Hardware in the loop: a processes or composed run at --pace 1 with an outside master (rclpy and message
types only, as in test_contract) that answers some steps late on purpose. With ``wait`` the run
is bit-identical to an unpaced lockstep run of the same law; with ``hold`` it keeps real time and
the bag says which steps were held."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest
from helpers import CKDRIVE, messages_by_topic, run_status
from rclpy.context import Context
from sensor_msgs.msg import JointState
from test_contract import HoldPositionMaster, run_with_outside_master

from ck_contract import pacing

LATE_STEPS = (100, 101, 300)
LATE_BY_S = 0.02


class LateMaster(HoldPositionMaster):
    """The hold-position master, answering :data:`LATE_STEPS` :data:`LATE_BY_S` late (as a slow
    controller on a bench would: it holds its own executor meanwhile)."""

    def __init__(self, context: Context, late: bool) -> None:
        super().__init__(context)
        self.late = late

    def on_state(self, msg: JointState) -> None:
        k = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) // 1_000_000
        if self.late and k in LATE_STEPS:
            time.sleep(LATE_BY_S)
        super().on_state(msg)


def model_topics(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    return {k: v for k, v in messages_by_topic(path).items() if not k.endswith(("pacing", "parameter_changes"))}


@pytest.mark.parametrize("executor", ["processes", "composed"])
def test_a_late_outside_master_keeps_the_lockstep_exact_with_wait_and_real_time_with_hold(
    tmp_path: Path, executor: str
) -> None:
    exact = tmp_path / "exact.mcap"
    code, err, _ = run_with_outside_master(exact, lambda c: LateMaster(c, late=False), executor=executor)
    assert code == 0, err
    # a rerun from the bag would play the shipped master in its place: refused
    rerun = subprocess.run([CKDRIVE, "run", "--from-bag", str(exact), "--bag", str(tmp_path / "rerun.mcap"),
                            "--no-progress"], capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 1 and rerun.stderr.count("\n") == 1, rerun
    assert "the run's master node ran outside ckdrive (--external master)" in rerun.stderr
    assert not (tmp_path / "rerun.mcap").exists()

    waited = tmp_path / "wait.mcap"
    code, err, _ = run_with_outside_master(waited, lambda c: LateMaster(c, late=True), "--pace", "1",
                                           "--set", "lockstep.on_deadline_miss=wait", executor=executor)
    assert code == 0, err
    status = run_status(waited)
    assert status["complete"] == "true" and int(status["pacing_deadline_misses"]) >= 2, status
    assert model_topics(waited) == model_topics(exact)

    held = tmp_path / "hold.mcap"
    code, err, _ = run_with_outside_master(held, lambda c: LateMaster(c, late=True), "--pace", "1",
                                           "--set", "lockstep.on_deadline_miss=hold", executor=executor)
    assert code == 0, err
    status = run_status(held)
    assert status["complete"] == "true", status
    held_steps = dict(pacing.parse_held(status["pacing_held"]))
    assert int(status["pacing_held_steps"]) == len(held_steps) > 0
    for k in LATE_STEPS:  # whatever else a loaded machine holds, the master's late steps are held
        assert any(topic.endswith("master/torque_command") for topic in held_steps.get(k, ())), (k, held_steps)
    assert int(status["pacing_released_steps"]) == int(status["n_steps"])
