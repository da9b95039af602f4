"""Recorder-side taps: every message a run writes to its bag, handed on as it is written.

:class:`TappedWriter` stands for the run's :class:`ck_drive.bag_writer.BagWriter`: the executors
write to it as to the bag (one message at a time, or a block of steps), it writes the bag and
then gives each message, its topic and log time, to every :class:`Tap` (a live viewer server)
and keeps the plant's pacing reports for the run's ``run_status``. The bag is written first, so
what a tap does never changes it; a tap must not block (it runs on the recorder's thread, which
the plant's recorder window waits for).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from ck_contract import cdr, pacing
from ck_drive.bag_writer import BagWriter, StepLayout


class Tap(Protocol):
    """What receives the messages of a run."""

    def add_topic(self, topic: str, msg_type: str) -> None:
        """A topic the run records, its type ``pkg/msg/Type``."""

    def message(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """One CDR payload of ``topic``, its log time (ns, sim time)."""


class TappedWriter:
    """A :class:`BagWriter` (every other attribute is the writer's) that also feeds ``taps``."""

    def __init__(self, writer: BagWriter, taps: Sequence[Tap] = ()) -> None:
        self._writer = writer
        self._taps = tuple(taps)
        self._layout_topics: dict[int, tuple[str, ...]] = {}
        self.pacing_reports: list[dict[str, str]] = []
        """The key/value pairs of every pacing report written, in order."""

    def __getattr__(self, name: str) -> Any:
        return getattr(self._writer, name)

    def add_topic(self, topic: str, msg_type: str, per_step: bool = True) -> None:
        """Register ``topic`` in the bag and with every tap."""
        self._writer.add_topic(topic, msg_type, per_step)
        for tap in self._taps:
            tap.add_topic(topic, msg_type)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Write one message to the bag, then hand it to the taps."""
        self._writer.write(topic, log_time_ns, data, publish_time_ns)
        if topic.endswith("/" + pacing.PACING_TOPIC):
            self.pacing_reports.append(pacing.report_fields(cdr.decode_diagnostic(data)))
        for tap in self._taps:
            tap.message(topic, log_time_ns, data)

    def step_layout(self, payloads: Sequence[tuple[str, bytes]]) -> StepLayout:
        """The writer's step layout, its topics remembered for the taps."""
        layout = self._writer.step_layout(payloads)
        self._layout_topics[id(layout)] = tuple(topic for topic, _ in payloads)
        return layout

    def write_steps(
        self, layout: StepLayout, records: np.ndarray, log_times_ns: np.ndarray, n_messages: int | None = None
    ) -> None:
        """Write a block of steps to the bag, then hand each of its messages to the taps."""
        self._writer.write_steps(layout, records, log_times_ns, n_messages)
        if not self._taps:
            return
        topics = self._layout_topics[id(layout)]
        end = len(log_times_ns) * len(topics) if n_messages is None else n_messages
        for i in range(end):
            step, message = divmod(i, len(topics))
            offset = layout.payload_offsets[message]
            data = records[step, offset:offset + layout.payload_sizes[message]].tobytes()
            for tap in self._taps:
                tap.message(topics[message], int(log_times_ns[step]), data)

    def status(self) -> Mapping[str, str]:
        """``run_status`` entries of what the taps saw: the pacing of the run (none unpaced)."""
        return pacing.status_fields(self.pacing_reports)
