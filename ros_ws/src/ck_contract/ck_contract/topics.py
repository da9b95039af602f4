"""Topic names, joint names, frame ids and QoS of the drive graph: defined once, here.

Pure data (no rclpy), and :func:`find_topic` to look a topic up by its relative name;
:mod:`ck_contract.qos` turns :data:`QOS` into rclpy profiles.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ck_contract.errors import BagError

NAMESPACE = "/ck"
"""The namespace the launcher and the launch file run the graph in (``-r __ns:=/ck``)."""


def resolved(topic: str) -> str:
    """Topic name as the graph resolves it under :data:`NAMESPACE` (absolute names stay)."""
    return topic if topic.startswith("/") else f"{NAMESPACE}/{topic}"

# Joint names in sensor_msgs/JointState messages.
MASTER_MOTOR = "master_motor"
SLAVE_MOTOR = "slave_motor"
CARRIAGE = "carriage"
CARRIAGE_SCALE = "carriage_scale"
CARRIAGE_REFERENCE = "carriage_reference"
PLANT_JOINTS = (MASTER_MOTOR, SLAVE_MOTOR, CARRIAGE, CARRIAGE_SCALE)

# Error sources published by the plant (JointState position, m, at the carriage). The scale's
# own error (grade, interpolation, noise) is added to the reading, the quantisation is what the
# rounding added.
ERROR_SOURCES = (
    "thermal", "geometric", "elastic", "scale_quantisation", "scale_grade", "scale_interpolation", "scale_noise",
)

# Frame ids. The bed thermometer's readings (sensor_msgs/Temperature, degrees Celsius) on
# BED_TEMPERATURE are in the thermometer's frame.
BED_THERMOMETER = "bed_thermometer"
FRAME_CARRIAGE = "carriage"
FRAME_MASTER_PINION = "master_pinion"
FRAME_SLAVE_PINION = "slave_pinion"

# Topics (relative names: a run's namespace is prepended by the node).
CLOCK = "/clock"
PLANT_STATE = "plant/joint_states"
MASTER_MESH_FORCE = "plant/mesh_force/master"
SLAVE_MESH_FORCE = "plant/mesh_force/slave"
ERROR_SOURCES_TOPIC = "plant/error_sources"
BED_TEMPERATURE = "plant/bed_temperature"
CUTTING_FORCE = "injector/cutting_force"
DOB_ESTIMATE = "dob/estimate"
MASTER_TORQUE = "master/torque_command"
MASTER_REFERENCE = "master/reference"
SLAVE_TORQUE = "slave/torque_command"
PRELOAD_COMMAND = "slave/preload_command"
EVENTS = "events"

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TEMPERATURE = "sensor_msgs/msg/Temperature"
CLOCK_MSG = "rosgraph_msgs/msg/Clock"

# Node names (executables carry the same name).
PLANT_NODE = "plant"
INJECTOR_NODE = "injector"
MASTER_NODE = "master"
SLAVE_NODE = "slave"
DOB_NODE = "dob"
RECORDER_NODE = "recorder"


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the graph: name, message type, publishing node."""

    name: str
    msg_type: str
    publisher: str


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(CLOCK, CLOCK_MSG, PLANT_NODE),
    TopicSpec(PLANT_STATE, JOINT_STATE, PLANT_NODE),
    TopicSpec(MASTER_MESH_FORCE, WRENCH_STAMPED, PLANT_NODE),
    TopicSpec(SLAVE_MESH_FORCE, WRENCH_STAMPED, PLANT_NODE),
    TopicSpec(ERROR_SOURCES_TOPIC, JOINT_STATE, PLANT_NODE),
    TopicSpec(BED_TEMPERATURE, TEMPERATURE, PLANT_NODE),
    TopicSpec(CUTTING_FORCE, WRENCH_STAMPED, INJECTOR_NODE),
    TopicSpec(DOB_ESTIMATE, WRENCH_STAMPED, DOB_NODE),
    TopicSpec(MASTER_TORQUE, JOINT_STATE, MASTER_NODE),
    TopicSpec(MASTER_REFERENCE, JOINT_STATE, MASTER_NODE),
    TopicSpec(SLAVE_TORQUE, JOINT_STATE, SLAVE_NODE),
    TopicSpec(PRELOAD_COMMAND, WRENCH_STAMPED, SLAVE_NODE),
)


@dataclass(frozen=True)
class QosSpec:
    """QoS of every lockstep topic: reliable, volatile, keep-last ``depth``."""

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 1000


QOS = QosSpec()


def find_topic(topics: Mapping[str, Any], name: str) -> str | None:
    """The key of ``topics`` (a bag's, by full name) holding topic ``name``: exact, or ending with
    ``/name`` (a relative name in the run's namespace); ``None`` if absent.

    Raises :class:`ck_contract.errors.BagError` when several namespaces hold the topic.
    """
    keys = [key for key in topics if key == name or key.endswith("/" + name)]
    if len(keys) > 1:
        raise BagError(f"bag holds topic {name!r} under several namespaces: {', '.join(sorted(keys))}")
    return keys[0] if keys else None
