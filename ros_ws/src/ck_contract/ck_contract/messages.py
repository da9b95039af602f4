"""rclpy message types of the contract, and conversions to and from :mod:`ck_contract.records`."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ck_contract import topics as t
from ck_contract.records import JointFields, WrenchFields

MSG_CLASSES = {t.JOINT_STATE: JointState, t.WRENCH_STAMPED: WrenchStamped, t.CLOCK_MSG: Clock}
TOPIC_CLASSES = {spec.name: MSG_CLASSES[spec.msg_type] for spec in t.TOPICS}

LOCKSTEP_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=t.QOS.depth,
)
READY_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
)


def stamp(stamp_ns: int) -> Time:
    """builtin_interfaces/Time of a stamp in ns."""
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def stamp_ns_of(msg: JointState | WrenchStamped | Clock) -> int:
    """Stamp of a contract message in ns (``clock`` for Clock, ``header.stamp`` otherwise)."""
    s = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


def joint_state(stamp_ns: int, fields: JointFields) -> JointState:
    """A JointState from its contents."""
    msg = JointState()
    msg.header.stamp = stamp(stamp_ns)
    msg.name = list(fields.names)
    msg.position = list(fields.position)
    msg.velocity = list(fields.velocity)
    msg.effort = list(fields.effort)
    return msg


def wrench(stamp_ns: int, fields: WrenchFields) -> WrenchStamped:
    """A WrenchStamped from its contents (force along x only)."""
    msg = WrenchStamped()
    msg.header.stamp = stamp(stamp_ns)
    msg.header.frame_id = fields.frame_id
    msg.wrench.force.x = fields.force_x_N
    return msg


def clock(stamp_ns: int) -> Clock:
    """A /clock message."""
    return Clock(clock=stamp(stamp_ns))
