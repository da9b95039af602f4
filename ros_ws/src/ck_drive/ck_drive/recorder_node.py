"""Recorder node: writes every contract topic of a run, as serialised on the wire, to one MCAP.

It subscribes with ``raw=True`` (the CDR bytes rclpy received, not re-serialised), takes the
log time from the message stamp (sim time) and counts messages per topic: the run is complete
when every topic holds one message per step. The spin loop asks :attr:`RecorderNode.done` after
every event, so completion is kept as a count of the topics still short of the last step.

Only the run's writers are recorded: a topic's next message must carry the stamp of the topic's
next step (each writer publishes one message per step, in order, reliably), so a message from
anyone else (another stamp, a step twice) is not written and stops the run; :meth:`RecorderNode.check`
also stops it as soon as a foreign publisher endpoint appears on any topic
(:class:`ck_contract.writers.WriterGuard`).
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.node import Node
from std_msgs.msg import String

from ck_contract import cdr, messages
from ck_contract import topics as t
from ck_contract.errors import BagError
from ck_contract.lockstep_node import (
    PROGRESS_EVERY_STEPS,
    PROGRESS_TOPIC,
    READY_TOPIC,
    NodeFailure,
    declare_contract_parameters,
)
from ck_contract.scenarios import load_scenario
from ck_contract.timebase import n_steps, period_ns, stamp_ns
from ck_contract.writers import NAME_WAIT_S, UNKNOWN_NODE_NAME, WriterGuard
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
        self._ready_pub = self.create_publisher(String, READY_TOPIC, messages.READY_QOS)
        self._progress_pub = self.create_publisher(
            messages.TOPIC_CLASSES[t.CLOCK], PROGRESS_TOPIC, messages.LOCKSTEP_QOS)
        self._reported_steps = 0
        self._announced = False
        self.failure: NodeFailure | None = None
        self.refused = 0
        """Messages not recorded: not from the topic's writer."""
        self._refused_first: tuple[str, int, int, float] | None = None
        self._writers = WriterGuard(self, [(self.resolve_topic_name(s.name), s.publisher) for s in t.TOPICS],
                                    self.get_namespace())

    def _on_message(self, topic: str) -> Any:
        """Callback recording the payloads of ``topic`` (its resolved name). Every
        PROGRESS_EVERY_STEPS messages it reports the steps held completely: the last topic to
        reach a multiple reports it, whichever topic lags."""
        write = self.writer.write
        counts = self.counts
        stamp_ns_of = cdr.stamp_ns_of
        period = period_ns(self.period_s)

        def callback(data: bytes) -> None:
            stamp = stamp_ns_of(data)
            if stamp != counts[topic] * period:
                self._refuse(topic, stamp)
                return
            try:
                write(topic, stamp, data)
            except BagError as exc:  # disk full ...: the run stops, the bag keeps what it holds
                self.failure = self.failure or NodeFailure(t.RECORDER_NODE, str(exc))
                return
            count = counts[topic] = counts[topic] + 1
            if count == self.n_steps:
                self._incomplete -= 1
            if count % PROGRESS_EVERY_STEPS == 0:
                self.report_progress()

        return callback

    def _refuse(self, topic: str, stamp: int) -> None:
        """Leave out a message that is not the next of ``topic``'s writer; :meth:`check` fails the run."""
        self.refused += 1
        if self._refused_first is None:
            self._refused_first = (topic, stamp, self.counts[topic], time.monotonic())

    def check(self) -> None:
        """Raise :class:`NodeFailure` when a message was refused or a foreign publisher is on a topic."""
        if self.failure is None and self._refused_first is not None:
            topic, stamp, k, when = self._refused_first
            others = self._writers.others(topic)
            if UNKNOWN_NODE_NAME not in others or time.monotonic() - when > NAME_WAIT_S:  # named, or waited
                self.failure = NodeFailure(
                    t.RECORDER_NODE,
                    f"a message on {topic!r} stamped {stamp} ns where step {k} ({stamp_ns(k, self.period_s)} ns) "
                    f"was due is not its writer's (one message per step, in order; other publishers on it: "
                    f"{others or 'none'}); it is not recorded and the run stops",
                )
        if self.failure is None:
            foreign = self._writers.foreign()
            if foreign:
                self.failure = NodeFailure(t.RECORDER_NODE, f"{foreign}; the run stops, and the bag holds only "
                                                            "its writer's messages")
        if self.failure is not None:
            raise self.failure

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
