"""The ``direct`` executor: the step schedule called in-process, no ROS graph.

It records the same topics, with the same CDR bytes rclpy would put on the wire
(ck_contract.cdr, tested byte for byte against rclpy), under the same namespace.
"""

from __future__ import annotations

from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.records import JointFields, WrenchFields
from ck_contract.timebase import stamp_ns
from ck_drive.bag_writer import BagWriter
from ck_drive.progress import Progress
from ck_drive.run_spec import RunSpec
from ck_drive.schedule import StepSchedule

NAMESPACE = "/ck"
_ZERO3 = (0.0, 0.0, 0.0)


def resolved(topic: str) -> str:
    """Topic name as the graph resolves it under the run namespace (absolute names stay)."""
    return topic if topic.startswith("/") else f"{NAMESPACE}/{topic}"


class BagSink:
    """Encodes each step's topic contents and writes them to the bag."""

    def __init__(self, writer: BagWriter, period_s: float) -> None:
        self._writer = writer
        self._period_s = period_s
        self._joint: dict[str, cdr.JointStateEncoder] = {}
        self._wrench: dict[str, cdr.WrenchStampedEncoder] = {}
        self._names = {spec.name: resolved(spec.name) for spec in t.TOPICS}
        for spec in t.TOPICS:
            writer.add_topic(self._names[spec.name], spec.msg_type)

    def __call__(self, k: int, topic: str, fields: JointFields | WrenchFields | None) -> None:
        ns = stamp_ns(k, self._period_s)
        if fields is None:
            data = cdr.encode_clock(ns)
        elif isinstance(fields, JointFields):
            enc = self._joint.get(topic)
            if enc is None:
                enc = self._joint[topic] = cdr.JointStateEncoder("", fields.names)
            data = enc.encode(ns, fields.position, fields.velocity, fields.effort)
        else:
            wenc = self._wrench.get(topic)
            if wenc is None:
                wenc = self._wrench[topic] = cdr.WrenchStampedEncoder(fields.frame_id)
            data = wenc.encode(ns, (fields.force_x_N, 0.0, 0.0), _ZERO3)
        self._writer.write(self._names[topic], ns, data)


def run_direct(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """Run every step of ``spec`` in-process; returns the number of steps completed."""
    schedule = StepSchedule(spec.params, spec.scenario)
    sink = BagSink(writer, schedule.period_s)
    for k in range(schedule.n_steps):
        schedule.step(k, sink)
        progress.update(k + 1)
    return schedule.n_steps
