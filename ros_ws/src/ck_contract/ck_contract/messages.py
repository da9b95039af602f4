"""rclpy message types and QoS of the contract, and the wire payloads of :mod:`ck_contract.records`.

A topic's contents become a CDR payload here, once, for every executor: the nodes publish these
bytes as they are (``Publisher.publish`` of a serialised message) and the direct executor records
them, so all executors write the same bytes by construction. Building the payload with
:mod:`ck_contract.cdr` costs a :meth:`struct.Struct.pack`; building an rclpy message instead
costs a Python object per field, then its conversion and serialisation in rclpy.
"""

from __future__ import annotations

from functools import cache

from geometry_msgs.msg import WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ck_contract import cdr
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

_NO_TORQUE_NM = (0.0, 0.0, 0.0)


def stamp_ns_of(msg: JointState | WrenchStamped | Clock) -> int:
    """Stamp of a contract message in ns (``clock`` for Clock, ``header.stamp`` otherwise)."""
    s = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


@cache
def _joint_state_encoder(names: tuple[str, ...]) -> cdr.JointStateEncoder:
    """Encoder of the JointStates with joint ``names`` (empty frame id, as every node sends)."""
    return cdr.JointStateEncoder("", names)


@cache
def _wrench_encoder(frame_id: str) -> cdr.WrenchStampedEncoder:
    """Encoder of the WrenchStampeds in ``frame_id``."""
    return cdr.WrenchStampedEncoder(frame_id)


def joint_state(stamp_ns: int, fields: JointFields) -> bytes:
    """CDR payload of a JointState from its contents, stamped ``stamp_ns`` (ns)."""
    encoder = _joint_state_encoder(fields.names)
    return encoder.encode(stamp_ns, fields.position, fields.velocity, fields.effort)


def wrench(stamp_ns: int, fields: WrenchFields) -> bytes:
    """CDR payload of a WrenchStamped from its contents (force along x only), stamped ``stamp_ns`` (ns)."""
    return _wrench_encoder(fields.frame_id).encode(stamp_ns, (fields.force_x_N, 0.0, 0.0), _NO_TORQUE_NM)


def clock(stamp_ns: int) -> bytes:
    """CDR payload of a /clock message at ``stamp_ns`` (ns)."""
    return cdr.encode_clock(stamp_ns)
