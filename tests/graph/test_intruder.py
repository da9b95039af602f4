"""Only the run's own writers may talk to it: an outside publisher on any topic of the run stops it,
whatever its name, and none of its messages is recorded."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import rclpy
from helpers import environ_of, launched, messages_by_topic, run_status, wait_for_nodes
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from ck_contract import cdr
from ck_contract.messages import LOCKSTEP_QOS, TOPIC_CLASSES
from ck_contract.topics import CUTTING_FORCE, MASTER_REFERENCE, PLANT_STATE

STOP_WITHIN_S = 20.0
PERIOD_NS = 1_000_000


def intrude(domain_id: int, name: str, namespace: str, topic: str, until: float, stopped: Callable[[], bool]) -> int:
    """Publish on ``topic`` (relative to the run's ``/ck``) from node ``namespace/name`` in
    ``domain_id`` until ``stopped()`` or the monotonic time ``until``; returns how many it sent."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    sent = 0
    try:
        node = rclpy.create_node(name, namespace=namespace, context=context)
        try:
            msg_class: Any = TOPIC_CLASSES[topic]
            publisher = node.create_publisher(msg_class, f"/ck/{topic}", LOCKSTEP_QOS)
            message = JointState(name=["carriage"], position=[1.0]) if msg_class is JointState else msg_class()
            while not stopped() and time.monotonic() < until:
                publisher.publish(message)
                sent += 1
                time.sleep(0.02)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return sent


@pytest.mark.parametrize(("name", "namespace", "topic"), [
    ("intruder", "/", PLANT_STATE),        # a lockstep input of three nodes
    ("injector", "/ck", CUTTING_FORCE),    # the name and namespace of the topic's own writer
    ("intruder", "/", MASTER_REFERENCE),   # read by the recorder alone
], ids=["foreign-name", "writer's-name", "recorder-only-topic"])
def test_an_outside_publisher_stops_the_run_and_none_of_its_messages_is_recorded(
    tmp_path: Path, name: str, namespace: str, topic: str
) -> None:
    bag = tmp_path / "run.mcap"
    with launched(bag) as launcher:
        kids = wait_for_nodes(launcher, bag)
        envs = [environ_of(pid) for pid in kids]
        assert {env["ROS_AUTOMATIC_DISCOVERY_RANGE"] for env in envs} == {"LOCALHOST"}, "host-only discovery"
        (domain_id,) = {env["ROS_DOMAIN_ID"] for env in envs}
        sent = intrude(int(domain_id), name, namespace, topic, time.monotonic() + STOP_WITHIN_S,
                       lambda: launcher.poll() is not None)
        assert launcher.poll() is not None, f"the run went on for {STOP_WITHIN_S} s with a foreign publisher"
        _out, err = launcher.communicate()
    assert sent > 0
    assert launcher.returncode == 1, err
    assert err.startswith("error: run failed: ") and err.count("\n") == 1, err
    # Found by its endpoint, or by its first message (not the step the topic's writer is due to send).
    assert ("foreign publisher" in err or "another publisher sent it" in err) and f"/ck/{topic}" in err, err
    assert f"{namespace.rstrip('/')}/{name}" in err, err
    assert run_status(bag)["complete"] == "false"
    for recorded_topic, msgs in messages_by_topic(bag).items():
        stamps = [cdr.stamp_ns_of(data) for _log, data in msgs]
        assert stamps == [k * PERIOD_NS for k in range(len(msgs))], f"{recorded_topic}: a message not its writer's"
