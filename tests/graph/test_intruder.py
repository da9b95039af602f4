"""Only the run's own nodes may talk to it: an outside publisher on a lockstep topic stops the run."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from helpers import launched, wait_for_nodes
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from ck_contract.messages import LOCKSTEP_QOS

LOCKSTEP_TOPIC = "/ck/plant/joint_states"
INTRUDER = "intruder"
STOP_WITHIN_S = 20.0


def environ_of(pid: int) -> dict[str, str]:
    """The environment process ``pid`` was started with."""
    entries = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(entry.decode().split("=", 1) for entry in entries if b"=" in entry)


def intrude(domain_id: int, until: float, stopped: Callable[[], bool]) -> None:
    """Publish JointState on the run's lockstep topic from a node named INTRUDER in ``domain_id``
    until ``stopped()`` or the monotonic time ``until``."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(INTRUDER, context=context)
        try:
            publisher = node.create_publisher(JointState, LOCKSTEP_TOPIC, LOCKSTEP_QOS)
            while not stopped() and time.monotonic() < until:
                publisher.publish(JointState(name=["carriage"], position=[1.0]))
                time.sleep(0.1)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_an_outside_publisher_on_a_lockstep_topic_stops_the_run_and_is_named(tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    with launched(bag) as launcher:
        kids = wait_for_nodes(launcher, bag)
        envs = [environ_of(pid) for pid in kids]
        assert {env["ROS_AUTOMATIC_DISCOVERY_RANGE"] for env in envs} == {"LOCALHOST"}, "host-only discovery"
        (domain_id,) = {env["ROS_DOMAIN_ID"] for env in envs}
        intrude(int(domain_id), time.monotonic() + STOP_WITHIN_S, lambda: launcher.poll() is not None)
        assert launcher.poll() is not None, f"the run went on for {STOP_WITHIN_S} s with a foreign publisher"
        _out, err = launcher.communicate()
    assert launcher.returncode != 0
    assert f"/{INTRUDER}" in err and LOCKSTEP_TOPIC in err, err
    assert "Traceback" not in err
