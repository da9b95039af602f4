"""A run talks in the user's ROS_DOMAIN_ID when it is set, says so, records it, and an outside
subscriber in that domain watches it without changing a byte; domain leases are seen by every run."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import rclpy
from helpers import messages_by_topic, run_env, start_run, stop_run
from mcap.reader import make_reader
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from ck_contract.messages import LOCKSTEP_QOS
from ck_drive.domains import DomainLease
from ck_drive.run_spec import prepare
from ck_drive.runner import execute

WATCHED_TOPIC = "/ck/plant/joint_states"
RUN_TIMEOUT_S = 120.0


def test_a_lease_is_seen_by_runs_with_another_tmpdir(tmp_path: Path) -> None:
    lease = DomainLease()
    try:
        probe = ("from ck_drive.domains import DomainBusy, DomainLease\n"
                 f"try:\n    DomainLease({lease.domain_id})\nexcept DomainBusy as exc:\n    print(exc)\n")
        env = {**os.environ, "TMPDIR": str(tmp_path)}
        done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=60)
    finally:
        lease.release()
    assert done.returncode == 0, done.stderr
    assert f"domain {lease.domain_id} is held by another ckdrive run (pid {os.getpid()})" in done.stdout, done.stdout


class Watcher:
    """An outside subscriber (plain rclpy, default QoS depth) on one topic of the run, in ``domain_id``."""

    def __init__(self, domain_id: int) -> None:
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, args=(domain_id,))
        self._thread.start()

    def _spin(self, domain_id: int) -> None:
        context = Context()
        rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = rclpy.create_node("watcher", context=context)
            node.create_subscription(JointState, WATCHED_TOPIC, self._on_message, LOCKSTEP_QOS)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            while not self._stop.is_set():
                executor.spin_once(timeout_sec=0.05)
            executor.shutdown()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)

    def _on_message(self, _msg: JointState) -> None:
        self.received += 1

    def stop(self) -> int:
        """Stop watching; the number of messages received."""
        self._stop.set()
        self._thread.join()
        return self.received


def test_a_run_in_the_users_domain_says_it_records_it_and_a_watcher_changes_nothing(tmp_path: Path) -> None:
    free = DomainLease()
    domain_id = free.domain_id
    free.release()  # the run takes it
    watcher = Watcher(domain_id)
    bag = tmp_path / "run.mcap"
    launcher = start_run(bag, "step", env={**run_env(), "ROS_DOMAIN_ID": str(domain_id)})
    try:
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        received = watcher.stop()
        stop_run(launcher)
    assert launcher.returncode == 0, err
    assert out.splitlines()[0] == f"domain {domain_id} (ROS_DOMAIN_ID)", out
    with open(bag, "rb") as f:
        ckdrive = next(m for m in make_reader(f).iter_metadata() if m.name == "ckdrive").metadata
    assert ckdrive["ros_domain_id"] == str(domain_id)
    assert received > 0, "the watcher saw the run live"

    reference = execute(prepare("step", bag_path=tmp_path / "direct.mcap"), show_progress=False).bag_path
    assert messages_by_topic(bag) == messages_by_topic(reference), "a watched run records the bytes of any run"
