"""One writer per lockstep topic: foreign publishers are found by their endpoint identity (GID).

Every topic of the contract has exactly one publisher, a node of the run. A reader checks the
publisher endpoints the graph reports for each topic it relies on; it pins the GID of the first
sole endpoint with the expected node name and namespace and the topic's message type, and from
then on any other endpoint is foreign, whatever its name (a node may be called ``injector`` and
sit in ``/ck`` without being the run's injector). Before a writer is pinned, an endpoint with
another node's name, or a second endpoint, is foreign as well. An endpoint of the expected node
with another message type is not pinned (no message of it reaches the reader, and the start
barrier names it as a writer of the wrong type), so the node that replaces it is the run's.

Per-message writer identity is not checked here: rclpy's EventsExecutor hands a raw callback the
bytes only (no message info, so no publisher GID). Readers keep foreign messages out by what the
lockstep fixes instead: one message per topic and step, with the step's stamp (see the recorder).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo

UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
"""The node name the graph reports for an endpoint before discovery has told whose it is."""
NAME_WAIT_S = 1.0
"""How long a foreign endpoint without a node name yet is given to be named before it is reported (s)."""


def gid_hex(gid: Sequence[int]) -> str:
    """An endpoint GID as hex (its first 16 bytes: the DDS GUID)."""
    return bytes(gid[:16]).hex()


class WriterGuard:
    """Checks that each of ``topics`` (``(resolved topic, expected publishing node, its message
    type)``) has only its writer: one endpoint, of node ``expected`` in ``namespace``, of the
    topic's type, the same endpoint all run long."""

    def __init__(self, node: Node, topics: Sequence[tuple[str, str, str]], namespace: str) -> None:
        self._node = node
        self._topics = list(topics)
        self._namespace = namespace
        self._writers: dict[str, bytes] = {}
        self._unnamed_since: dict[bytes, float] = {}

    def writer_gid(self, topic: str) -> bytes | None:
        """The GID pinned as the writer of ``topic``, once there is one."""
        return self._writers.get(topic)

    def foreign(self) -> str:
        """A description of the foreign publishers of the first topic that has any; '' when every
        topic has only its writer."""
        now = time.monotonic()
        for topic, expected, msg_type in self._topics:
            foreign = self._foreign_on(topic, expected, msg_type, self._node.get_publishers_info_by_topic(topic))
            unnamed = {bytes(info.endpoint_gid) for info in foreign if info.node_name == UNKNOWN_NODE_NAME}
            if unnamed and len(unnamed) == len(foreign):
                first_s = min(self._unnamed_since.setdefault(gid, now) for gid in unnamed)
                if now - first_s < NAME_WAIT_S:
                    continue  # give discovery a moment to tell whose endpoint it is
            if foreign:
                who = ", ".join(f"{self._who(info)!r} (endpoint {gid_hex(info.endpoint_gid)})" for info in foreign)
                return (f"foreign publisher {who} on lockstep topic {topic!r} (only {expected!r} may publish "
                        "there, from one endpoint)")
        return ""

    def others(self, topic: str) -> str:
        """The publisher endpoints of ``topic`` other than its pinned writer, described; '' if none."""
        pinned = self._writers.get(topic)
        return ", ".join(f"{self._who(info)!r} (endpoint {gid_hex(info.endpoint_gid)})"
                         for info in self._node.get_publishers_info_by_topic(topic)
                         if bytes(info.endpoint_gid) != pinned)

    def _foreign_on(self, topic: str, expected: str, msg_type: str,
                    infos: list[TopicEndpointInfo]) -> list[TopicEndpointInfo]:
        pinned = self._writers.get(topic)
        if pinned is not None:
            return [info for info in infos if bytes(info.endpoint_gid) != pinned]
        if len(infos) > 1:
            named_otherwise = [info for info in infos if not self._is_expected(info, expected)]
            return named_otherwise or infos  # same names: which one is the run's cannot be told
        if len(infos) == 1 and infos[0].node_name != UNKNOWN_NODE_NAME:
            if not self._is_expected(infos[0], expected):
                return infos
            if infos[0].topic_type == msg_type:
                self._writers[topic] = bytes(infos[0].endpoint_gid)
            return []  # of another type: no writer of the run's, which the start barrier says
        return []  # no writer yet, or discovery has not told whose endpoint it is

    def _is_expected(self, info: TopicEndpointInfo, expected: str) -> bool:
        return info.node_name == UNKNOWN_NODE_NAME or (info.node_name == expected
                                                       and info.node_namespace == self._namespace)

    @staticmethod
    def _who(info: TopicEndpointInfo) -> str:
        return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def type_name(msg_class: type) -> str:
    """The ROS type name of a message class (``sensor_msgs/msg/JointState``)."""
    return f"{msg_class.__module__.split('.')[0]}/msg/{msg_class.__name__}"


def unmatched_writer(node: Node, subscription: Subscription, publisher: str) -> str | None:
    """What is wrong with ``subscription``'s writer, or None when it has one: no publisher at all
    on the topic (``publisher``, the node that should be one, named), or publishers the
    subscription does not match, with their type where it is not the subscription's (the likely
    mistake of a node of one's own) or their QoS where the type is the same."""
    if subscription.get_publisher_count() > 0:
        return None
    topic = subscription.topic_name
    said = f"{topic!r} (from {publisher!r})"
    expected = type_name(subscription.msg_type)
    endpoints = node.get_publishers_info_by_topic(topic)
    wrong_type = sorted({info.topic_type for info in endpoints if info.topic_type != expected})
    if wrong_type:
        return f"{said}: a writer of {', '.join(wrong_type)} is on it; allowed: {expected}"
    if endpoints:
        qos = sorted({f"{info.qos_profile.reliability.name.lower()}, {info.qos_profile.durability.name.lower()}"
                      for info in endpoints})
        return (f"{said}: a writer of {expected} with QoS it does not match is on it ({'; '.join(qos)}); allowed: "
                "the contract's QoS (docs/contract.md)")
    return said
