"""Recorder node: writes every contract topic of a run, as serialised on the wire, to one MCAP.

It subscribes with ``raw=True`` (the CDR bytes rclpy received, not re-serialised), takes the
log time from the message stamp (sim time) and counts messages per topic: the run is complete
when every topic holds one message per step (and, in a paced run, the plant's final pacing report
is in: its reports are recorded too). The spin loop asks :attr:`RecorderNode.done` after every
event, so completion is kept as a count of what is still short.
"""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import String

from ck_contract import cdr, messages, pacing
from ck_contract import topics as t
from ck_contract.lockstep_node import PROGRESS_EVERY_STEPS, PROGRESS_TOPIC, READY_TOPIC, declare_contract_parameters
from ck_contract.scenarios import load_scenario
from ck_contract.timebase import n_steps, stamp_ns
from ck_drive.bag_writer import BagWriter


class RecorderNode(Node):
    """Subscribes to every topic of :data:`ck_contract.topics.TOPICS` and writes them to ``writer``."""

    def __init__(self, writer: BagWriter, **node_kwargs: Any) -> None:
        super().__init__(t.RECORDER_NODE, **node_kwargs)
        self.params = declare_contract_parameters(self)
        scenario = load_scenario(str(self.params["run.scenario"]), str(self.params["run.scenario_file"]))
        self.period_s = float(self.params["control.period_s"])
        self.n_steps = n_steps(float(scenario["duration_s"]), self.period_s)
        self.writer = writer
        self.counts: dict[str, int] = {}
        self._incomplete = len(t.TOPICS) if self.n_steps > 0 else 0
        self._subs = []
        for spec in t.TOPICS:
            # Record under the resolved name (namespace applied), as the graph sees it.
            topic = self.resolve_topic_name(spec.name)
            writer.add_topic(topic, spec.msg_type)
            self.counts[topic] = 0
            sub = self.create_subscription(
                messages.TOPIC_CLASSES[spec.name], spec.name, self._on_message(topic), messages.LOCKSTEP_QOS,
                raw=True,
            )
            self._subs.append(sub)
        if float(self.params["lockstep.pace"]) > 0:
            self._subs.append(self._record_pacing())
        self._ready_pub = self.create_publisher(String, READY_TOPIC, messages.READY_QOS)
        self._progress_pub = self.create_publisher(
            messages.TOPIC_CLASSES[t.CLOCK], PROGRESS_TOPIC, messages.LOCKSTEP_QOS)
        self._reported_steps = 0
        self._announced = False

    def _on_message(self, topic: str) -> Any:
        """Callback recording the payloads of ``topic`` (its resolved name). Every
        PROGRESS_EVERY_STEPS messages it reports the steps held completely: the last topic to
        reach a multiple reports it, whichever topic lags."""
        write = self.writer.write
        counts = self.counts
        stamp_ns_of = cdr.stamp_ns_of

        def callback(data: bytes) -> None:
            write(topic, stamp_ns_of(data), data)
            count = counts[topic] = counts[topic] + 1
            if count == self.n_steps:
                self._incomplete -= 1
            if count % PROGRESS_EVERY_STEPS == 0:
                self.report_progress()

        return callback

    def _record_pacing(self) -> Any:
        """Subscribe to the paced plant's reports and record them; the run is complete once the
        final one is in as well."""
        topic = self.resolve_topic_name(pacing.PACING_TOPIC)
        self.writer.add_topic(topic, pacing.PACING_MSG)
        if self.n_steps > 0:
            self._incomplete += 1

        def callback(data: bytes) -> None:
            self.writer.write(topic, cdr.stamp_ns_of(data), data)
            if pacing.is_final(cdr.decode_diagnostic(data)):
                self._incomplete -= 1

        return self.create_subscription(DiagnosticArray, pacing.PACING_TOPIC, callback, messages.LOCKSTEP_QOS, raw=True)

    def report_progress(self) -> None:
        """Publish the stamp of the first step not held completely, if it moved on since the last report."""
        steps = self.steps_complete()
        if steps > self._reported_steps:
            self._reported_steps = steps
            self._progress_pub.publish(cdr.encode_clock(stamp_ns(steps, self.period_s)))

    def announce_when_matched(self) -> bool:
        """Announce readiness once every topic has its publisher."""
        if not self._announced and all(sub.get_publisher_count() >= 1 for sub in self._subs):
            self._ready_pub.publish(String(data=t.RECORDER_NODE))
            self._announced = True
        return self._announced

    @property
    def done(self) -> bool:
        """True when every topic holds one message per step."""
        return self._incomplete == 0

    def steps_complete(self) -> int:
        """Number of steps for which every topic has been recorded."""
        return min(self.counts.values()) if self.counts else 0
