"""A lockstep node reads its inputs as raw CDR: its clock is left to ``use_sim_time``, a payload
it cannot decode stops it with a message naming the topic, and the plant runs at most
RECORDER_WINDOW_STEPS ahead of the recorder's reported progress."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ck_contract import cdr, params
from ck_contract import topics as t
from ck_contract.lockstep_node import PROGRESS_TOPIC, RECORDER_WINDOW_STEPS, NodeFailure
from ck_contract.messages import LOCKSTEP_QOS
from ck_contract.node_params import LIVE_PARAMETERS, NODE_PARAMETERS
from ck_contract.params_doc import sources
from ck_contract.timebase import stamp_ns
from ck_contract.topics import NAMESPACE
from ck_dob_pkg.dob_node import DobNode
from ck_drive.domains import DomainLease
from ck_drive.graph import ros_context
from ck_master_ctrl_pkg.master_node import MasterNode
from ck_plant_pkg.injector_node import InjectorNode
from ck_plant_pkg.plant_node import PlantNode
from ck_slave_force_pkg.slave_node import SlaveNode


@pytest.fixture
def context(tmp_path: Path) -> Iterator[Context]:
    """An rclpy context of a domain of its own with the default parameter file."""
    lease = DomainLease()
    params_path = tmp_path / "params.yaml"
    params_path.write_text(params.params_to_yaml(params.read_params_file(params.default_params_path())))
    try:
        with ros_context(lease, params_path) as ctx:
            yield ctx
    finally:
        lease.release()


@contextmanager
def spinning(context: Context, *nodes: Node) -> Iterator[EventsExecutor]:
    """An executor holding ``nodes``; on exit it shuts down, then the nodes are destroyed."""
    executor = EventsExecutor(context=context)
    try:
        for node in nodes:
            executor.add_node(node)
        yield executor
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


def clock_subscriptions(node: DobNode) -> list[str]:
    """Topics of the node's subscriptions named /clock."""
    return [sub.topic_name for sub in node.subscriptions if sub.topic_name == t.CLOCK]


def test_node_clock_follows_clock_only_with_use_sim_time(context: Context) -> None:
    plain = DobNode(context=context, namespace=NAMESPACE)
    timed = DobNode(context=context, namespace="/other",
                    parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    try:
        assert plain.get_parameter("use_sim_time").value is False
        assert clock_subscriptions(plain) == []
        assert timed.get_parameter("use_sim_time").value is True
        assert clock_subscriptions(timed) == [t.CLOCK]
    finally:
        plain.destroy_node()
        timed.destroy_node()


def test_undecodable_input_stops_the_node_naming_the_topic(context: Context) -> None:
    node = DobNode(context=context, namespace=NAMESPACE)
    sender = rclpy.create_node("sender", namespace=NAMESPACE, context=context)
    with spinning(context, node, sender) as executor:
        pub = sender.create_publisher(JointState, t.PLANT_STATE, LOCKSTEP_QOS)
        deadline = time.monotonic() + 10.0
        while node.failure is None and time.monotonic() < deadline:
            pub.publish(b"\x00\x01\x00\x00not a JointState")
            executor.spin_once(timeout_sec=0.05)
        assert node.failure is not None, "a malformed payload went unnoticed"
        assert node.failure.node == t.DOB_NODE
        assert repr(t.PLANT_STATE) in node.failure.reason
        assert node.step == 0, "no step runs on an undecodable input"


def test_plant_holds_back_until_the_recorder_reports(context: Context) -> None:
    plant = PlantNode(context=context, namespace=NAMESPACE)
    recorder = rclpy.create_node("progress_sender", namespace=NAMESPACE, context=context)
    with spinning(context, plant, recorder) as executor:
        assert plant.may_compute(RECORDER_WINDOW_STEPS - 1)
        assert not plant.may_compute(RECORDER_WINDOW_STEPS)
        assert (PROGRESS_TOPIC, t.RECORDER_NODE) in plant.waiting_for(RECORDER_WINDOW_STEPS)
        pub = recorder.create_publisher(Clock, PROGRESS_TOPIC, LOCKSTEP_QOS)
        recorded = 300
        deadline = time.monotonic() + 10.0
        while not plant.may_compute(RECORDER_WINDOW_STEPS) and time.monotonic() < deadline:
            pub.publish(cdr.encode_clock(stamp_ns(recorded, plant.period_s)))
            executor.spin_once(timeout_sec=0.05)
        assert plant.may_compute(recorded + RECORDER_WINDOW_STEPS - 1)
        assert not plant.may_compute(recorded + RECORDER_WINDOW_STEPS)
        assert (PROGRESS_TOPIC, t.RECORDER_NODE) not in plant.waiting_for(recorded)


def test_only_the_recorder_may_report_progress_to_the_plant(context: Context) -> None:
    plant = PlantNode(context=context, namespace=NAMESPACE)
    intruder = rclpy.create_node("intruder", namespace=NAMESPACE, context=context)
    try:
        intruder.create_publisher(Clock, PROGRESS_TOPIC, LOCKSTEP_QOS)
        deadline = time.monotonic() + 10.0
        named = r"foreign publisher '/ck/intruder' \(endpoint [0-9a-f]{32}\) on lockstep topic '/ck/recorder/progress'"
        with pytest.raises(NodeFailure, match=named):
            while time.monotonic() < deadline:
                plant.check_intruders()
                time.sleep(0.05)
    finally:
        intruder.destroy_node()
        plant.destroy_node()


@pytest.mark.parametrize("node_class", [PlantNode, DobNode, MasterNode, SlaveNode, InjectorNode])
def test_a_node_declares_its_parameters_with_descriptors(context: Context, node_class: type) -> None:
    """Only the parameters it reads, each with its unit and source, type, range and read-only flag."""
    node = node_class(context=context, namespace="/descriptors")
    try:
        role = node.role
        declared = {name for name in node._parameters if name not in ("use_sim_time", "start_type_description_service")}
        assert declared == set(NODE_PARAMETERS[role])
        notes = sources()
        for name, descriptor in zip(sorted(declared), node.describe_parameters(sorted(declared)), strict=True):
            spec = params.SCHEMA[name]
            assert descriptor.description == notes[name] != "", name
            assert descriptor.read_only == (name not in LIVE_PARAMETERS[role]), name
            assert spec.allowed() in descriptor.additional_constraints
            if spec.kind is float and spec.lo is not None and spec.hi is not None:
                assert (descriptor.floating_point_range[0].from_value,
                        descriptor.floating_point_range[0].to_value) == (spec.lo, spec.hi), name
    finally:
        node.destroy_node()


def test_a_live_set_is_checked_and_staged_for_the_next_step(context: Context) -> None:
    node = MasterNode(context=context, namespace="/live")
    try:
        gain = "master.position_gain_per_s"
        refused = [
            node.set_parameters([Parameter(gain, value="banana")])[0],
            node.set_parameters([Parameter(gain, value=-100.0)])[0],
            node.set_parameters([Parameter(gain, value=0.0)])[0],  # the range's open lower bound
            node.set_parameters([Parameter("carriage.mass_kg", value=9000.0)])[0],
        ]
        assert [r.successful for r in refused] == [False] * 4
        assert "type" in refused[0].reason.lower() and "range" in refused[1].reason.lower()
        assert "out of range" in refused[2].reason and "read-only" in refused[3].reason
        assert node.params[gain] == params.default_values()[gain]
        assert node.set_parameters([Parameter(gain, value=250.0)])[0].successful
        assert node.params[gain] == params.default_values()[gain]  # not before the next step
        assert node._pending == {gain: 250.0}
    finally:
        node.destroy_node()
