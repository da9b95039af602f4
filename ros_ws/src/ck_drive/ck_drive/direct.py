"""The ``direct`` executor: the step schedule called in-process, no ROS graph.

It records the same topics, with the same CDR bytes the nodes publish (their payloads come from
the same functions, in :mod:`ck_contract.cdr`), under the same namespace.
"""

from __future__ import annotations

from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.records import JointFields, WrenchFields
from ck_contract.timebase import period_ns
from ck_drive.bag_writer import BagWriter
from ck_drive.progress import Progress
from ck_drive.run_spec import RunSpec
from ck_drive.schedule import StepSchedule

NAMESPACE = "/ck"


def resolved(topic: str) -> str:
    """Topic name as the graph resolves it under the run namespace (absolute names stay)."""
    return topic if topic.startswith("/") else f"{NAMESPACE}/{topic}"


class BagSink:
    """Encodes each step's topic contents and writes them to the bag."""

    def __init__(self, writer: BagWriter, period_s: float) -> None:
        self._write = writer.write
        self._period_ns = period_ns(period_s)
        self._names = {spec.name: resolved(spec.name) for spec in t.TOPICS}
        for spec in t.TOPICS:
            writer.add_topic(self._names[spec.name], spec.msg_type)

    def __call__(self, k: int, topic: str, fields: JointFields | WrenchFields | None) -> None:
        stamp_ns = k * self._period_ns  # ck_contract.timebase.stamp_ns, with the period in ns taken once
        if fields is None:
            data = cdr.encode_clock(stamp_ns)
        elif type(fields) is JointFields:
            data = cdr.joint_state_payload(stamp_ns, fields)
        else:
            data = cdr.wrench_payload(stamp_ns, fields)
        self._write(self._names[topic], stamp_ns, data)


def run_direct(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """Run every step of ``spec`` in-process; returns the number of steps completed."""
    schedule = StepSchedule(spec.params, spec.scenario)
    sink = BagSink(writer, schedule.period_s)
    for k in range(schedule.n_steps):
        schedule.step(k, sink)
        progress.update(k + 1)
    return schedule.n_steps
