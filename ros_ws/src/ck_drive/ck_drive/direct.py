"""The ``direct`` executor: the step schedule called in-process, no ROS graph.

It records the same topics, with the same CDR bytes the nodes publish, under the same namespace.
Each step appends the values it publishes to a list (:meth:`ck_drive.schedule.StepSchedule.run`);
:class:`StepRecorder` turns a chunk's worth of steps at a time into their message records
(:meth:`ck_drive.bag_writer.BagWriter.write_steps`). Where each value lies in its payload comes
from the payload functions of :mod:`ck_contract.cdr` applied to the contents functions of
:mod:`ck_contract.records`, evaluated once on stand-ins for the step's quantities; the payload
bytes around the values are those functions' own, so the records are the ones
:func:`ck_contract.cdr.payload` of each message gives.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from operator import attrgetter
from typing import Any, NamedTuple

import numpy as np

from ck_contract import cdr, records
from ck_contract import topics as t
from ck_contract.errors import BagError
from ck_contract.pacing import PACING_MSG, PACING_TOPIC, REPORT_EVERY_STEPS, Pacer
from ck_contract.timebase import period_ns
from ck_contract.topics import resolved
from ck_drive.bag_writer import BagWriter
from ck_drive.progress import Progress
from ck_drive.run_spec import RunSpec
from ck_drive.schedule import StepSchedule, Unpack

_FLOAT64_BYTES = 8
_NS_PER_S = 1_000_000_000
_STAMP = np.dtype([("sec", "<i4"), ("nanosec", "<u4")])  # builtin_interfaces/Time at cdr.STAMP_OFFSET
_STAMP_LIMIT_NS = 2**31 * _NS_PER_S  # the first stamp whose seconds an int32 does not hold
PACED_BLOCK_S = 0.02
"""Wall time (s) of the steps a paced run writes at once: what a live viewer lags by at most."""


class _Value(NamedTuple):
    """Stands for a value a step computes: attribute ``attribute`` of quantity ``quantity``, or
    the quantity itself (``attribute`` None)."""

    quantity: str
    attribute: str | None


class _Attributes:
    """Stands for a compound quantity: each attribute read stands for that attribute's value."""

    def __init__(self, quantity: str) -> None:
        self._quantity = quantity

    def __getattr__(self, name: str) -> _Value:
        if name.startswith("__"):
            raise AttributeError(name)
        return _Value(self._quantity, name)


class _StepValues(NamedTuple):
    """Where the values one step appends go: the topic and payload template of each message of
    the step, in publish order; ``(message, byte offset in its payload, value index)`` of each
    value placed in a payload; how each compound quantity is unpacked; and, for each count of
    values a step has appended, the messages it has published by then."""

    payloads: list[tuple[str, bytes]]
    slots: list[tuple[int, int, int]]
    unpack: dict[str, Unpack]
    messages_after: list[int]


def _step_values() -> _StepValues:
    """The contents of every topic (:data:`ck_contract.records.STEP_QUANTITIES`) evaluated on
    stand-ins for the step's quantities, placed in their payloads by :func:`ck_contract.cdr.payload_floats`."""
    layout = _StepValues([], [], {}, [0])
    for quantity in records.STEP_QUANTITIES:
        source: Any = _Attributes(quantity.name) if quantity.compound else _Value(quantity.name, None)
        first_value = len(layout.messages_after) - 1
        attributes: list[str] = []
        for topic, contents in quantity.topics:
            fields = None if contents is None else contents(source)
            for offset, value in () if fields is None else cdr.payload_floats(fields):
                if not isinstance(value, _Value):
                    continue  # a constant of the contents, in the payload template
                if value.quantity != quantity.name or (value.attribute is None) == quantity.compound:
                    raise ValueError(f"topic {topic!r}: its contents take {value} from quantity {quantity.name!r}")
                index = first_value  # a float quantity is one value, a compound one a value per attribute read
                if value.attribute is not None:
                    index += len(attributes)
                    attributes.append(value.attribute)
                layout.slots.append((len(layout.payloads), offset, index))
            layout.payloads.append((resolved(topic), cdr.payload(0, records.ZERO_CONTENTS[topic])))
        if quantity.compound:
            if not attributes:
                raise ValueError(f"quantity {quantity.name!r}: no topic's contents read any of its attributes")
            layout.unpack[quantity.name] = _unpacker(attributes)
        n_values = len(attributes) if quantity.compound else 1
        layout.messages_after.extend([layout.messages_after[-1]] * (n_values - 1) + [len(layout.payloads)])
    return layout


class StepRecorder:
    """Registers every topic on ``writer`` and writes the steps whose values are in :attr:`values`.

    A step appends :attr:`n_values` floats to :attr:`values` (:meth:`StepSchedule.run` with
    :attr:`unpack`); :meth:`write` makes their records and clears the list, a block of steps at
    once.
    """

    def __init__(self, writer: BagWriter, period_s: float) -> None:
        for spec in t.TOPICS:
            writer.add_topic(resolved(spec.name), spec.msg_type)
        step_values = _step_values()
        self._writer = writer
        self._period_ns = period_ns(period_s)
        self.values: list[float] = []
        self.unpack = step_values.unpack
        self.layout = writer.step_layout(step_values.payloads)
        self.n_values = len(step_values.messages_after) - 1
        self._messages_after = step_values.messages_after
        self._stamp_offsets = tuple(offset + cdr.STAMP_OFFSET for offset in self.layout.payload_offsets)
        self._runs = _value_runs([
            (self.layout.payload_offsets[message] + offset, value) for message, offset, value in step_values.slots
        ])
        self._floats = bytearray()  # the packed values of the steps being written
        self._step = 0

    def steps_to_chunk_end(self) -> int:
        """Steps after which the chunk being built is full (at least 1)."""
        return max(self._writer.chunk_room_bytes, 0) // self.layout.step_bytes + 1

    def write(self) -> None:
        """Write the steps whose values are in :attr:`values` and clear it: every complete step
        and, of a step cut short by a failing stage, the messages it published."""
        values = self.values
        n_complete, n_cut = divmod(len(values), self.n_values)
        n_messages = n_complete * len(self.layout.channels) + self._messages_after[n_cut]
        n_steps = n_complete + (n_cut > 0)
        if n_steps == 0:
            return
        values += [0.0] * (n_steps * self.n_values - len(values))  # what a step cut short did not compute
        if len(self._floats) < len(values) * _FLOAT64_BYTES:
            self._floats = bytearray(len(values) * _FLOAT64_BYTES)
        struct.pack_into(f"<{len(values)}d", self._floats, 0, *values)
        floats = np.frombuffer(self._floats, np.uint8, len(values) * _FLOAT64_BYTES).reshape(n_steps, -1)
        values.clear()  # taken: whatever happens below, no step is written twice
        block = self.layout.records(n_steps)
        for record_offset, value_offset, size in self._runs:
            block[:, record_offset:record_offset + size] = floats[:, value_offset:value_offset + size]
        stamps_ns = (self._step + np.arange(n_steps, dtype=np.int64)) * self._period_ns
        if stamps_ns[-1] >= _STAMP_LIMIT_NS:
            raise BagError(f"stamp {int(stamps_ns[-1])} ns: its seconds do not fit a builtin_interfaces/Time")
        stamp = np.empty(n_steps, _STAMP)
        stamp["sec"], stamp["nanosec"] = np.divmod(stamps_ns, _NS_PER_S)
        stamp_bytes = stamp.view(np.uint8).reshape(n_steps, _STAMP.itemsize)
        for offset in self._stamp_offsets:
            block[:, offset:offset + _STAMP.itemsize] = stamp_bytes
        self._step += n_steps
        self._writer.write_steps(self.layout, block, stamps_ns, n_messages)


def _unpacker(attributes: list[str]) -> Unpack:
    """The values of ``attributes`` of a quantity, as a tuple."""
    if len(attributes) == 1:
        single = attrgetter(attributes[0])
        return lambda quantity: (single(quantity),)
    return attrgetter(*attributes)


def _value_runs(slots: list[tuple[int, int]]) -> tuple[tuple[int, int, int], ...]:
    """``(offset in a step's records, offset in a step's packed values, bytes)`` of each run of
    values that lie one after the other in both, from ``(record offset, value index)`` of each."""
    runs: list[list[int]] = []
    for record_offset, value in slots:
        value_offset = value * _FLOAT64_BYTES
        last = runs[-1] if runs else None
        if last is not None and last[0] + last[2] == record_offset and last[1] + last[2] == value_offset:
            last[2] += _FLOAT64_BYTES
        else:
            runs.append([record_offset, value_offset, _FLOAT64_BYTES])
    return tuple((record_offset, value_offset, size) for record_offset, value_offset, size in runs)


def record_steps(
    recorder: StepRecorder, n_steps: int, step: Callable[[int], None], progress: Progress,
    block_steps: int | None = None,
) -> None:
    """Call ``step(k)`` for ``k = 0 .. n_steps-1``, each appending its values to
    ``recorder.values``, and write the steps a block at a time: the first step alone, so that
    ``progress`` hears of it at once, then as many steps as fill the chunk being built (at most
    ``block_steps`` when given); progress is told after each block. When a step raises, what was
    recorded before it is written, then the error is raised."""
    start = 0
    try:
        while start < n_steps:
            block = recorder.steps_to_chunk_end()
            if block_steps is not None:
                block = min(block, block_steps)
            end = min(n_steps, (start + block) if start else 1)
            for k in range(start, end):
                step(k)
            recorder.write()
            progress.update(end)
            start = end
    finally:
        recorder.write()


def run_direct(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """Run every step of ``spec`` in-process; returns the number of steps completed.

    Paced (``lockstep.pace`` > 0), step ``k`` starts at its deadline (:class:`ck_contract.pacing.Pacer`),
    the steps are written in blocks of :data:`PACED_BLOCK_S` of wall time (a block costs about what
    one step written alone does), and the pacing reports go on the
    :data:`ck_contract.pacing.PACING_TOPIC` channel as the plant node sends them.
    """
    schedule = StepSchedule(spec.params, spec.scenario)
    recorder = StepRecorder(writer, schedule.period_s)
    run, values = schedule.run, recorder.values
    unpack_outputs, unpack_reference = recorder.unpack["outputs"], recorder.unpack["reference"]

    changes: dict[int, list[tuple[str, str, Any]]] = {}
    for k, node, name, value in spec.changes:
        changes.setdefault(k, []).append((node, name, value))

    def plain_step(k: int) -> None:
        run(k, values, unpack_outputs, unpack_reference)

    def step_with_changes(k: int) -> None:
        for node, name, value in changes.get(k, ()):
            schedule.retune(node, name, value)
        run(k, values, unpack_outputs, unpack_reference)

    step = step_with_changes if changes else plain_step
    pace = float(spec.params["lockstep.pace"])
    if pace == 0:
        record_steps(recorder, schedule.n_steps, step, progress)
        return schedule.n_steps
    pacer = Pacer(period_ns(schedule.period_s), pace, str(spec.params["lockstep.on_deadline_miss"]))
    topic = resolved(PACING_TOPIC)
    writer.add_topic(topic, PACING_MSG, per_step=False)
    n = schedule.n_steps

    def paced_step(k: int) -> None:
        pacer.release(k)
        step(k)
        if (k + 1) % REPORT_EVERY_STEPS == 0 or k + 1 == n:
            stamp = k * pacer.period_ns
            writer.write(topic, stamp, cdr.encode_diagnostic(pacer.report(k, stamp, final=k + 1 == n)))

    record_steps(recorder, n, paced_step, progress, block_steps=max(1, int(PACED_BLOCK_S / pacer.wall_step_s)))
    return n
