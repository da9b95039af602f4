"""rclpy message types and QoS of the contract.

The nodes publish serialised payloads as they are (``Publisher.publish`` of ``bytes``): the ones
:func:`ck_contract.cdr.payload` builds from a topic's contents, which the direct executor records
too, so every executor writes the same bytes by construction. Building them costs a
:meth:`struct.Struct.pack`; an rclpy message instead costs a Python object per field, then its
conversion and serialisation in rclpy.
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Temperature

from ck_contract import topics as t

MSG_CLASSES = {t.JOINT_STATE: JointState, t.WRENCH_STAMPED: WrenchStamped, t.TEMPERATURE: Temperature,
               t.CLOCK_MSG: Clock}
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
