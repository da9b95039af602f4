"""Reader of the drive's MCAP bags: per-topic arrays, metadata records and what is damaged.

:func:`read_bag` first checks the whole file: magic at both ends, footer, summary CRC and data
section CRC. An intact bag is read through its index (``mcap`` seeking reader, chunk CRCs
validated). Any other bag (cut short, such as the ``<path>.part`` a killed run leaves, or with
damaged bytes) is read as a stream of records from the start; reading stops at the first record
that is cut, fails its CRC or does not parse, and everything before it is kept. Messages only
come from chunks whose CRC holds, so what is returned is always a prefix, in file order, of
what was written.

Topics of the four message types of the graph are decoded with :mod:`ck_contract.cdr`;
channels of any other type or encoding are skipped.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)
from mcap.stream_reader import get_chunk_data_stream

from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.errors import BagError, BagTruncated

MAGIC = b"\x89MCAP0\r\n"
_FOOTER = struct.Struct("<BQQQI")  # opcode, record length, summary start, summary offset start, summary CRC
_DATA_END = struct.Struct("<BQI")  # opcode, record length, data section CRC
_RECORD = struct.Struct("<BQ")  # opcode, record length
_PARSERS: dict[int, Callable[[ReadDataStream], McapRecord]] = {
    Opcode.HEADER: Header.read,
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read,
    Opcode.ATTACHMENT: Attachment.read,
    Opcode.METADATA: Metadata.read,
    Opcode.DATA_END: DataEnd.read,
}
"""Parsers of the records that may stand in a data section, besides message records."""
_CHUNK_PARSERS: dict[int, Callable[[ReadDataStream], McapRecord]] = {
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
}
"""Parsers of the records a chunk holds besides messages (others are skipped, as mcap does)."""
_MESSAGE_HEAD = struct.Struct("<BQH")  # opcode, record length, channel id (a message record's first field)
_MESSAGE_FIELDS_BYTES = 22  # channel id, sequence, log time, publish time: a message record before its data
_DAMAGE_ERRORS = (McapError, ValueError, struct.error, zstandard.ZstdError, OverflowError, MemoryError)
"""What the mcap library and the CDR decoders raise on bytes that are cut or wrong."""


@dataclass(frozen=True)
class JointStateSeries:
    """A ``sensor_msgs/msg/JointState`` topic: one row per message, one column per joint.

    ``stamp_ns`` (int64, ns); ``position``, ``velocity``, ``effort`` float arrays
    ``[messages, joints]`` in the topic's units; a field the messages leave empty reads NaN.
    """

    stamp_ns: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def joint(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(position, velocity, effort)`` of joint ``name``: 1-D views; BagError if absent."""
        if name not in self.names:
            raise BagError(f"no joint {name!r}; joints: {', '.join(self.names) or 'none'}")
        column = self.names.index(name)
        return self.position[:, column], self.velocity[:, column], self.effort[:, column]


@dataclass(frozen=True)
class WrenchSeries:
    """A ``geometry_msgs/msg/WrenchStamped`` topic: ``stamp_ns`` (int64, ns), ``force`` (N) and
    ``torque`` (N·m) as ``[messages, 3]`` (x, y, z), and the frame id of its messages."""

    stamp_ns: np.ndarray
    frame_id: str
    force: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class TemperatureSeries:
    """A ``sensor_msgs/msg/Temperature`` topic: ``stamp_ns`` (int64, ns), ``temperature_C`` (°C)
    and ``variance_K2`` (K², 0 when unknown), one value per message, and the frame id of its messages."""

    stamp_ns: np.ndarray
    frame_id: str
    temperature_C: np.ndarray
    variance_K2: np.ndarray


@dataclass(frozen=True)
class ClockSeries:
    """A ``rosgraph_msgs/msg/Clock`` topic: ``stamp_ns`` (int64, ns)."""

    stamp_ns: np.ndarray


Series = JointStateSeries | WrenchSeries | TemperatureSeries | ClockSeries


@dataclass(frozen=True)
class BagData:
    """What :func:`read_bag` read.

    ``metadata``: record name -> key -> value. ``truncated``: the bag is cut short or damaged
    (then ``problem`` says how, and the topics hold the messages before the damage).
    ``topics``: topic name -> series.
    """

    metadata: dict[str, dict[str, str]]
    truncated: bool
    problem: str | None
    topics: dict[str, Series]


class _Damage(NamedTuple):
    """Why a bag is not intact; ``cut`` when it ends early rather than holding wrong bytes."""

    description: str
    cut: bool


def _check(data: bytes) -> _Damage | None:
    """Damage of the whole file ``data``, None if intact; BagError if it is no MCAP file."""
    size = len(data)
    if not data.startswith(MAGIC):
        if MAGIC.startswith(data):
            return _Damage(f"bag ends at byte {size}, inside its magic: truncated", cut=True)
        raise BagError("not an MCAP file (its first 8 bytes are not the MCAP magic); "
                       "allowed: an MCAP bag (ros2 profile)")
    footer_offset = size - len(MAGIC) - _FOOTER.size
    if footer_offset < len(MAGIC) or not data.endswith(MAGIC):
        return _Damage(f"bag ends at byte {size} before its footer: truncated", cut=True)
    opcode, length, summary_start, _, summary_crc = _FOOTER.unpack_from(data, footer_offset)
    data_end_offset = (summary_start or footer_offset) - _DATA_END.size
    footer_fits = opcode == Opcode.FOOTER and length == _FOOTER.size - _RECORD.size
    if not footer_fits or not len(MAGIC) <= data_end_offset < footer_offset:
        return _Damage("footer is damaged", cut=False)
    if summary_crc and zlib.crc32(data[summary_start or footer_offset:size - len(MAGIC) - 4]) != summary_crc:
        return _Damage("summary section fails its CRC: damaged", cut=False)
    opcode, length, data_crc = _DATA_END.unpack_from(data, data_end_offset)
    if opcode != Opcode.DATA_END or length != _DATA_END.size - _RECORD.size:
        return _Damage(f"no data end record at byte {data_end_offset}: damaged", cut=False)
    if data_crc and zlib.crc32(data[:data_end_offset]) != data_crc:
        return _Damage("data section fails its CRC: damaged", cut=False)
    return None


class _Block(NamedTuple):
    """Messages of one channel read at once: the first message's decoded fields (names, frame id,
    array lengths: the same in every message of the block), stamps (ns) and float64 fields by
    name (:data:`ck_contract.cdr.JOINT_STATE_ARRAYS`, :data:`ck_contract.cdr.WRENCH_VECTORS`,
    :data:`ck_contract.cdr.TEMPERATURE_FIELDS`),
    ``[messages, values]``."""

    first: Any
    stamp_ns: np.ndarray
    float64s: dict[str, np.ndarray]


class _Layout:
    """The byte layout of a channel's payloads, taken from one of them: every payload of the
    layout has its bytes except in the stamp and the float64 values (``runs``), so the fields of
    many payloads are read at once, as the numpy structured type ``dtype``."""

    __slots__ = ("constant", "dtype", "first", "runs", "template")

    def __init__(self, payload: bytes, first: Any, runs: tuple[cdr.Float64Run, ...]) -> None:
        self.first = first
        self.runs = runs
        template = np.frombuffer(payload, np.uint8)
        variable = np.zeros(len(payload), bool)
        variable[cdr.STAMP_OFFSET:cdr.STAMP_OFFSET + 8] = True
        for run in runs:
            variable[run.offset:run.offset + 8 * run.count] = True
        self.constant = np.flatnonzero(~variable)
        self.template = template[self.constant]
        self.dtype = np.dtype({
            "names": ["sec", "nanosec", *(run.name for run in runs)],
            "formats": ["<i4", "<u4", *(("<f8", (run.count,)) for run in runs)],
            "offsets": [cdr.STAMP_OFFSET, cdr.STAMP_OFFSET + 4, *(run.offset for run in runs)],
            "itemsize": len(payload),
        })

    def read(self, payloads: _Payloads) -> _Block | None:
        """The fields of ``payloads`` when every one has this layout, else None."""
        raw = payloads.rows(self.dtype.itemsize)
        if raw is None or not (raw[:, self.constant] == self.template).all():
            return None
        rows = raw.view(self.dtype).reshape(-1)
        stamp_ns = rows["sec"].astype(np.int64) * 1_000_000_000 + rows["nanosec"]
        return _Block(self.first, stamp_ns, {run.name: rows[run.name].copy() for run in self.runs})


_FRAMED_FLOAT64S: dict[str, tuple[Callable[[str], Any], tuple[str, ...]]] = {
    t.WRENCH_STAMPED: (cdr.WrenchStampedEncoder, ("force_N", "torque_Nm")),
    t.TEMPERATURE: (cdr.TemperatureEncoder, ("temperature_C", "variance_K2")),
}
"""Header-plus-float64s message types: the encoder made from a frame id, and the decoded fields
it encodes after the stamp, in order."""


def _layout(msg_type: str, payload: bytes, first: Any) -> _Layout | None:
    """The layout of the payloads like ``payload`` (decoded: ``first``), or None when the encoder
    of ``msg_type`` does not write ``payload`` back byte for byte from ``first`` (padding that is
    not zero, a stamp out of range, a string that does not encode): such a channel is decoded
    message by message."""
    try:
        if msg_type == t.JOINT_STATE:
            encoder = cdr.JointStateEncoder(first.frame_id, first.names)
            lengths = (len(first.position), len(first.velocity), len(first.effort))
            runs: tuple[cdr.Float64Run, ...] = encoder.float64_runs(lengths)
            encoded = encoder.encode(first.stamp_ns, first.position, first.velocity, first.effort)
        elif msg_type in _FRAMED_FLOAT64S:
            make_encoder, fields = _FRAMED_FLOAT64S[msg_type]
            framed = make_encoder(first.frame_id)
            runs = framed.float64_runs()
            encoded = framed.encode(first.stamp_ns, *(getattr(first, field) for field in fields))
        else:
            runs, encoded = (), cdr.encode_clock(first)
    except (ValueError, struct.error, OverflowError):
        return None
    return _Layout(payload, first, runs) if encoded == payload else None


class _Channel:
    """A channel being read: topic, message type, decoder, layout and the messages read so far,
    in file order, as blocks read at once and lists of values decoded one by one."""

    __slots__ = ("decode", "layout", "layout_known", "msg_type", "parts", "topic")

    def __init__(self, topic: str, msg_type: str, decode: Callable[[bytes], Any]) -> None:
        self.topic = topic
        self.msg_type = msg_type
        self.decode = decode
        self.layout: _Layout | None = None
        self.layout_known = False
        self.parts: list[_Block | list[Any]] = []

    def read_at_once(self, payloads: _Payloads) -> _Block | None:
        """``payloads`` read as one block, or None when they are not all of the channel's layout
        (its first payload fixes the layout)."""
        if not self.layout_known:
            payload = payloads.first()
            try:
                first = self.decode(payload)
            except _DAMAGE_ERRORS:
                return None
            self.layout, self.layout_known = _layout(self.msg_type, payload, first), True
        return None if self.layout is None else self.layout.read(payloads)

    def add_value(self, value: Any) -> None:
        """Append one message decoded on its own."""
        if not self.parts or isinstance(self.parts[-1], _Block):
            self.parts.append([])
        self.parts[-1].append(value)


class _Payloads:
    """The payloads of one channel in a run of messages, in order: each part is one payload
    (bytes) or the payloads of equal size of many messages (``[messages, bytes]`` uint8 array)."""

    __slots__ = ("parts",)

    def __init__(self) -> None:
        self.parts: list[bytes | np.ndarray] = []

    def first(self) -> bytes:
        part = self.parts[0]
        return part if isinstance(part, bytes) else part[0].tobytes()

    def __iter__(self) -> Iterator[bytes]:
        for part in self.parts:
            if isinstance(part, bytes):
                yield part
            else:
                yield from (row.tobytes() for row in part)

    def rows(self, size: int) -> np.ndarray | None:
        """Every payload as a row of a ``[messages, size]`` uint8 array; None unless all have ``size`` bytes."""
        blocks: list[np.ndarray] = []
        singles: list[bytes] = []
        for part in self.parts:
            if isinstance(part, bytes):
                if len(part) != size:
                    return None
                singles.append(part)
                continue
            if part.shape[1] != size:
                return None
            if singles:
                blocks.append(np.frombuffer(b"".join(singles), np.uint8).reshape(-1, size))
                singles = []
            blocks.append(part)
        if singles:
            blocks.append(np.frombuffer(b"".join(singles), np.uint8).reshape(-1, size))
        return np.ascontiguousarray(blocks[0] if len(blocks) == 1 else np.concatenate(blocks))


class _MessageRun:
    """Messages that follow each other in a bag: their payloads by channel id, and the channel id
    of each message in file order."""

    __slots__ = ("channel_ids", "payloads")

    def __init__(self) -> None:
        self.payloads: dict[int, _Payloads] = {}
        self.channel_ids: list[int] = []

    def _of(self, channel_id: int) -> _Payloads:
        payloads = self.payloads.get(channel_id)
        if payloads is None:
            payloads = self.payloads[channel_id] = _Payloads()
        return payloads

    def add(self, channel_id: int, payload: bytes) -> None:
        self._of(channel_id).parts.append(payload)
        self.channel_ids.append(channel_id)

    def add_periods(self, channel_ids: list[int], blocks: list[np.ndarray]) -> None:
        """Add ``len(blocks[0])`` repetitions of one message on each of ``channel_ids`` in turn;
        ``blocks[i]`` holds the payloads of ``channel_ids[i]``, one row per repetition."""
        for channel_id, block in zip(channel_ids, blocks, strict=True):
            self._of(channel_id).parts.append(block)
        self.channel_ids.extend(channel_ids * len(blocks[0]))

    def in_file_order(self) -> Iterator[tuple[int, bytes]]:
        """``(channel id, payload)`` of every message, in file order."""
        remaining = {channel_id: iter(payloads) for channel_id, payloads in self.payloads.items()}
        for channel_id in self.channel_ids:
            yield channel_id, next(remaining[channel_id])


_PERIOD_SEARCH_RECORDS = 64
"""How many message records :func:`_periods` reads one by one looking for the first to repeat."""
_MESSAGE_HEAD_BYTES = _MESSAGE_HEAD.size  # opcode, record length, channel id: what a period repeats


def _periods(data: bytes, offset: int, size: int, run: _MessageRun) -> int:
    """Add to ``run`` the longest sequence of message records from ``offset`` that repeats a
    period: the records up to where the channel of the first recurs, each later period with
    the same opcode, record length and channel id at the same place in it (checked for every
    record, so these are the records a record-by-record reading finds). Returns the offset
    after them; ``offset`` itself when there is no such period twice."""
    heads: list[tuple[int, int, int]] = []  # (offset in the period, record length, channel id)
    at = offset
    while len(heads) < _PERIOD_SEARCH_RECORDS and at + _MESSAGE_HEAD_BYTES <= size:
        opcode, length, channel_id = _MESSAGE_HEAD.unpack_from(data, at)
        if opcode != Opcode.MESSAGE or length < _MESSAGE_FIELDS_BYTES:
            return offset
        if heads and channel_id == heads[0][2]:
            break
        heads.append((at - offset, length, channel_id))
        at += _RECORD.size + length
    else:
        return offset
    period = at - offset
    n = (size - offset) // period
    if n < 2:
        return offset
    table = np.frombuffer(data, np.uint8, n * period, offset).reshape(n, period)
    head_bytes = np.concatenate([np.arange(start, start + _MESSAGE_HEAD_BYTES) for start, _, _ in heads])
    same = (table[:, head_bytes] == table[0, head_bytes]).all(axis=1)
    whole = n if same.all() else int(np.argmin(same))
    if whole < 2:
        return offset
    blocks = [table[:whole, start + _RECORD.size + _MESSAGE_FIELDS_BYTES:start + _RECORD.size + length]
              for start, length, _ in heads]
    run.add_periods([channel_id for _, _, channel_id in heads], blocks)
    return offset + whole * period


def _chunk_records(chunk: Chunk) -> list[McapRecord | _MessageRun]:
    """The records of ``chunk`` in order (its CRC checked): schemas and channels parsed, each run
    of messages between them as a :class:`_MessageRun`, other records left out; raises before
    returning any when one is cut or does not parse."""
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    run = _MessageRun()
    records: list[McapRecord | _MessageRun] = [run]
    offset = 0
    look_for_periods = True
    while offset < size:
        if look_for_periods:
            offset = _periods(data, offset, size, run)
            look_for_periods = False
            if offset >= size:
                break
        if offset + _MESSAGE_HEAD.size <= size:
            opcode, length, channel_id = _MESSAGE_HEAD.unpack_from(data, offset)
        elif offset + _RECORD.size <= size:
            (opcode, length), channel_id = _RECORD.unpack_from(data, offset), None
        else:
            raise EndOfFile(f"a record in the chunk runs past the end of its records (at byte {offset} of them)")
        start = offset + _RECORD.size
        end = start + length
        if end > size:
            raise EndOfFile(f"a record in the chunk runs past the end of its records (at byte {offset} of them)")
        if opcode == Opcode.MESSAGE:
            if length < _MESSAGE_FIELDS_BYTES:
                raise ValueError(f"message record of {length} bytes in a chunk; allowed: >= {_MESSAGE_FIELDS_BYTES}")
            run.add(channel_id, data[start + _MESSAGE_FIELDS_BYTES:end])
        elif opcode in _CHUNK_PARSERS:
            records.append(_CHUNK_PARSERS[opcode](ReadDataStream(io.BytesIO(data[start:end]))))
            run = _MessageRun()
            records.append(run)
            look_for_periods = True
        offset = end
    return records


class _Collector:
    """Takes the records of a bag in file order and keeps the schemas, channels, messages and
    metadata; a record that contradicts the ones before raises ValueError.

    The messages of a chunk are read per channel at once when every one has its channel's
    layout; otherwise they are decoded one by one, in file order, so that reading stops at the
    first that does not decode.
    """

    def __init__(self) -> None:
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, _Channel] = {}
        self.skipped: set[int] = set()
        self.metadata: dict[str, dict[str, str]] = {}
        self.messages = 0

    def add(self, record: McapRecord) -> None:
        if isinstance(record, Message):
            run = _MessageRun()
            run.add(record.channel_id, record.data)
            self.add_run(run)
        elif isinstance(record, Chunk):
            self.add_chunk(record)
        elif isinstance(record, Schema):
            self.schemas[record.id] = record.name
        elif isinstance(record, Channel):
            self.add_channel(record)
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)

    def add_channel(self, channel: Channel) -> None:
        if channel.schema_id not in self.schemas:
            raise ValueError(f"channel {channel.topic!r} refers to unknown schema {channel.schema_id}")
        msg_type = self.schemas[channel.schema_id]
        decode = cdr.decoder(msg_type) if channel.message_encoding == "cdr" else None
        if decode is None:
            self.skipped.add(channel.id)
        else:
            self.channels[channel.id] = _Channel(channel.topic, msg_type, decode)

    def add_chunk(self, chunk: Chunk) -> None:
        """The records of ``chunk``, each run of messages at once."""
        for record in _chunk_records(chunk):
            if isinstance(record, _MessageRun):
                self.add_run(record)
            else:
                self.add(record)

    def add_run(self, run: _MessageRun) -> None:
        """The messages of ``run``: one block per channel, or one by one in file order."""
        if not self._add_at_once(run):
            for channel_id, data in run.in_file_order():
                self.add_message(channel_id, data)

    def _add_at_once(self, run: _MessageRun) -> bool:
        """Add ``run`` as one block per channel; False (nothing added) unless every message is on
        a known channel and has its channel's layout."""
        blocks: list[tuple[_Channel, _Block]] = []
        for channel_id, payloads in run.payloads.items():
            channel = self.channels.get(channel_id)
            if channel is None:
                if channel_id in self.skipped:
                    continue
                return False
            block = channel.read_at_once(payloads)
            if block is None:
                return False
            blocks.append((channel, block))
        for channel, block in blocks:
            channel.parts.append(block)
            self.messages += len(block.stamp_ns)
        return True

    def add_message(self, channel_id: int, data: bytes) -> None:
        channel = self.channels.get(channel_id)
        if channel is None:
            if channel_id in self.skipped:
                return
            raise ValueError(f"message on unknown channel {channel_id}")
        channel.add_value(channel.decode(data))
        self.messages += 1


def _describe(error: Exception) -> str:
    return str(error) or type(error).__name__


class _Stop(NamedTuple):
    """Where (byte offset of the record) and why reading stopped before the data end record."""

    offset: int
    error: Exception


def _record_at(data: bytes, offset: int) -> tuple[McapRecord, int]:
    """The data section record at ``offset`` and the offset after it.

    Raises EndOfFile when the record runs past the end of ``data``, ValueError when its opcode
    does not belong in a data section or its fields do not fill exactly its length.
    """
    if offset + _RECORD.size > len(data):
        raise EndOfFile(f"the record at byte {offset} runs past the end of the file")
    opcode, length = _RECORD.unpack_from(data, offset)
    start = offset + _RECORD.size
    if start + length > len(data):
        raise EndOfFile(f"the record at byte {offset} runs past the end of the file")
    if opcode != Opcode.MESSAGE and opcode not in _PARSERS:
        raise ValueError(f"unexpected record (opcode {opcode:#04x}) at byte {offset}")
    stream = ReadDataStream(io.BytesIO(data[start:start + length]))
    record = Message.read(stream, length) if opcode == Opcode.MESSAGE else _PARSERS[opcode](stream)
    if stream.count != length:
        raise ValueError(f"{type(record).__name__} record at byte {offset}: {stream.count} bytes of fields in {length}")
    return record, start + length


def _read_linear(data: bytes, collector: _Collector) -> _Stop | None:
    """Read the records from the start to the data end record; stop at the first that fails.

    Only messages in chunks whose CRC holds, or in unchunked message records, are taken.
    """
    offset = len(MAGIC)
    try:
        while True:
            record, end = _record_at(data, offset)
            if isinstance(record, DataEnd):
                return None
            if isinstance(record, Chunk) and not record.uncompressed_crc:
                raise ValueError(f"chunk at byte {offset} has no CRC")
            collector.add(record)
            offset = end
    except _DAMAGE_ERRORS as exc:
        return _Stop(offset, exc)


def _read_indexed(data: bytes, collector: _Collector) -> _Stop | None:
    """Read an intact bag through its summary, chunk by chunk in file order; linearly when it has none."""
    stream = io.BytesIO(data)
    chunk_offset = 0  # of the chunk being read
    try:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            return _read_linear(data, collector)
        for schema in summary.schemas.values():
            collector.add(schema)
        for channel in summary.channels.values():
            collector.add(channel)
        for index in sorted(summary.chunk_indexes, key=lambda index: index.chunk_start_offset):
            chunk_offset = index.chunk_start_offset
            chunk, _ = _record_at(data, chunk_offset)
            if not isinstance(chunk, Chunk):
                raise ValueError(f"the chunk index points at a {type(chunk).__name__} record at byte {chunk_offset}")
            collector.add(chunk)
        chunk_offset = 0
        for metadata in reader.iter_metadata():
            collector.add(metadata)
    except _DAMAGE_ERRORS as exc:
        return _Stop(chunk_offset or stream.tell(), exc)
    return None


def _constant(values: Iterable[Any], what: str, topic: str) -> Any:
    """The one value of ``values`` (None if empty); BagError if it varies over the topic."""
    distinct = set(values)
    if len(distinct) > 1:
        raise BagError(f"topic {topic!r}: {what} varies over the bag ({len(distinct)} different); allowed: constant")
    return next(iter(distinct), None)


def _firsts(channel: _Channel, field: str) -> Iterator[Any]:
    """``field`` of every message of ``channel`` (of a block: its first message's, the same in all)."""
    for part in channel.parts:
        if isinstance(part, _Block):
            yield getattr(part.first, field)
        else:
            yield from (getattr(value, field) for value in part)


def _stamps_ns(channel: _Channel) -> np.ndarray:
    """Stamps (ns, int64) of every message of ``channel``."""
    return np.concatenate([
        part.stamp_ns if isinstance(part, _Block)
        else np.fromiter((value if isinstance(value, int) else value.stamp_ns for value in part), np.int64, len(part))
        for part in channel.parts
    ] or [np.empty(0, np.int64)])


def _check_values_per_joint(count: int, joints: int, field: str, topic: str) -> None:
    """BagError unless a JointState field holds one value per joint or none."""
    if count not in (0, joints):
        raise BagError(f"topic {topic!r}: {field} has neither one value per joint ({joints}) nor none")


def _joint_array(channel: _Channel, field: str, joints: int) -> np.ndarray:
    """``[messages, joints]`` array of one JointState field; a message with the field empty reads NaN."""
    arrays = []
    for part in channel.parts:
        if isinstance(part, _Block):
            count = len(getattr(part.first, field))
            _check_values_per_joint(count, joints, field, channel.topic)
            rows = len(part.stamp_ns)
            arrays.append(part.float64s[field] if count else np.full((rows, joints), np.nan))
        else:
            for value in part:
                _check_values_per_joint(len(getattr(value, field)), joints, field, channel.topic)
            nan_row = (float("nan"),) * joints
            rows_ = [getattr(value, field) or nan_row for value in part]
            arrays.append(np.array(rows_, dtype=float).reshape(len(part), joints))
    return np.concatenate(arrays) if arrays else np.empty((0, joints))


def _joint_series(channel: _Channel) -> JointStateSeries:
    names = _constant(_firsts(channel, "names"), "joint names", channel.topic) or ()
    return JointStateSeries(
        _stamps_ns(channel), names, *(_joint_array(channel, field, len(names)) for field in cdr.JOINT_STATE_ARRAYS)
    )


def _float64_array(channel: _Channel, field: str, count: int) -> np.ndarray:
    """``[messages, count]`` array of a field of ``count`` float64 values (a WrenchStamped vector:
    x, y, z; a Temperature's temperature or variance: one)."""
    arrays = [
        part.float64s[field].reshape(len(part.stamp_ns), count) if isinstance(part, _Block)
        else np.array([getattr(value, field) for value in part], dtype=float).reshape(len(part), count)
        for part in channel.parts
    ]
    return np.concatenate(arrays) if arrays else np.empty((0, count))


def _wrench_series(channel: _Channel) -> WrenchSeries:
    frame_id = _constant(_firsts(channel, "frame_id"), "frame id", channel.topic) or ""
    force_field, torque_field = cdr.WRENCH_VECTORS
    return WrenchSeries(
        _stamps_ns(channel), frame_id, _float64_array(channel, force_field, 3), _float64_array(channel, torque_field, 3)
    )


def _temperature_series(channel: _Channel) -> TemperatureSeries:
    frame_id = _constant(_firsts(channel, "frame_id"), "frame id", channel.topic) or ""
    temperature, variance = (_float64_array(channel, field, 1)[:, 0] for field in cdr.TEMPERATURE_FIELDS)
    return TemperatureSeries(_stamps_ns(channel), frame_id, temperature, variance)


def _series(channel: _Channel) -> Series:
    if channel.msg_type == t.JOINT_STATE:
        return _joint_series(channel)
    if channel.msg_type == t.WRENCH_STAMPED:
        return _wrench_series(channel)
    if channel.msg_type == t.TEMPERATURE:
        return _temperature_series(channel)
    return ClockSeries(_stamps_ns(channel))


def _topics(collector: _Collector) -> dict[str, Series]:
    topics: dict[str, Series] = {}
    for channel in collector.channels.values():
        if channel.topic in topics:
            raise BagError(f"topic {channel.topic!r} is on more than one channel")
        topics[channel.topic] = _series(channel)
    return topics


def _bag_file(path: Path) -> tuple[Path, str | None]:
    """The file to read for ``path``: itself, or ``<path>.part`` left by a run that did not finish."""
    if path.exists():
        return path, None
    part = path.with_name(path.name + ".part")
    if part.exists():
        return part, f"{str(path)!r} does not exist; read {str(part)!r}, left by a run that did not finish"
    raise BagError(f"bag {str(path)!r} does not exist")


def read_bag(path: str | os.PathLike[str]) -> BagData:
    """Read the bag at ``path`` (or ``<path>.part``); see the module docstring.

    Raises :class:`BagTruncated` when a bag cut short holds no complete message,
    :class:`BagError` when the file is missing, unreadable, no MCAP file, damaged before its
    first complete message, or a topic's joint names or frame id vary.
    """
    file, note = _bag_file(Path(path))
    try:
        data = file.read_bytes()
    except OSError as exc:
        raise BagError(f"cannot read bag {str(file)!r}: {exc.strerror or exc}") from None
    try:
        damage = _check(data)
    except BagError as exc:
        raise BagError(f"bag {str(file)!r}: {exc}") from None
    collector = _Collector()
    stop = _read_indexed(data, collector) if damage is None else _read_linear(data, collector)
    causes = [note] if note else []
    if damage is not None:
        causes.append(damage.description)
    if stop is not None and not (damage is not None and damage.cut):  # a cut bag stops where it ends
        causes.append(f"reading stopped at byte {stop.offset}: {_describe(stop.error)}")
    truncated = damage is not None or stop is not None
    if truncated and collector.messages == 0:
        error = BagTruncated if damage is not None and damage.cut else BagError
        raise error(f"bag {str(file)!r}: {'; '.join(causes)}; no complete message")
    if truncated:
        causes.append(f"analysed the first {collector.messages} complete messages")
    return BagData(collector.metadata, truncated, "; ".join(causes) or None, _topics(collector))
