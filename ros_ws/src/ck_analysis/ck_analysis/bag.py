"""Reader of the drive's MCAP bags: per-topic arrays, metadata records and what is damaged.

:func:`read_bag` first checks the whole file: magic at both ends, footer, summary CRC and data
section CRC. An intact bag is read through its index (``mcap`` seeking reader, chunk CRCs
validated). Any other bag (cut short, such as the ``<path>.part`` a killed run leaves, or with
damaged bytes) is read as a stream of records from the start; reading stops at the first record
that is cut, fails its CRC or does not parse, and everything before it is kept. Messages only
come from chunks whose CRC holds, so what is returned is always a prefix, in file order, of
what was written.

Topics of the three message types of the graph are decoded with :mod:`ck_contract.cdr`;
channels of any other type or encoding are skipped.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable, Iterable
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
from mcap.stream_reader import breakup_chunk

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
class ClockSeries:
    """A ``rosgraph_msgs/msg/Clock`` topic: ``stamp_ns`` (int64, ns)."""

    stamp_ns: np.ndarray


Series = JointStateSeries | WrenchSeries | ClockSeries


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
        raise BagError("not an MCAP file (its first 8 bytes are not the MCAP magic)")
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


def _decoder(msg_type: str) -> Callable[[bytes], Any] | None:
    """CDR decoder of one channel of ``msg_type``; None for a type outside the graph."""
    if msg_type == t.JOINT_STATE:
        return cdr.JointStateDecoder()
    return {t.WRENCH_STAMPED: cdr.decode_wrench_stamped, t.CLOCK_MSG: cdr.decode_clock}.get(msg_type)


class _Channel:
    """A channel being read: topic, message type, decoder and the decoded messages."""

    __slots__ = ("decode", "msg_type", "topic", "values")

    def __init__(self, topic: str, msg_type: str, decode: Callable[[bytes], Any]) -> None:
        self.topic = topic
        self.msg_type = msg_type
        self.decode = decode
        self.values: list[Any] = []


class _Collector:
    """Takes the records of a bag in file order and keeps the schemas, channels, decoded
    messages and metadata; a record that contradicts the ones before raises ValueError."""

    def __init__(self) -> None:
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, _Channel] = {}
        self.skipped: set[int] = set()
        self.metadata: dict[str, dict[str, str]] = {}
        self.messages = 0

    def add(self, record: McapRecord) -> None:
        if isinstance(record, Message):
            self.add_message(record)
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
        decode = _decoder(msg_type) if channel.message_encoding == "cdr" else None
        if decode is None:
            self.skipped.add(channel.id)
        else:
            self.channels[channel.id] = _Channel(channel.topic, msg_type, decode)

    def add_message(self, message: Message) -> None:
        channel = self.channels.get(message.channel_id)
        if channel is None:
            if message.channel_id in self.skipped:
                return
            raise ValueError(f"message on unknown channel {message.channel_id}")
        channel.values.append(channel.decode(message.data))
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
            if isinstance(record, Chunk):
                if not record.uncompressed_crc:
                    raise ValueError(f"chunk at byte {offset} has no CRC")
                for inner in breakup_chunk(record, validate_crc=True):
                    collector.add(inner)
            else:
                collector.add(record)
            offset = end
    except _DAMAGE_ERRORS as exc:
        return _Stop(offset, exc)


def _read_indexed(data: bytes, collector: _Collector) -> _Stop | None:
    """Read an intact bag through its summary; linearly when it has none."""
    stream = io.BytesIO(data)
    try:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            return _read_linear(data, collector)
        for schema in summary.schemas.values():
            collector.add(schema)
        for channel in summary.channels.values():
            collector.add(channel)
        for _, _, message in reader.iter_messages(log_time_order=False):
            collector.add_message(message)
        for metadata in reader.iter_metadata():
            collector.add(metadata)
    except _DAMAGE_ERRORS as exc:
        return _Stop(stream.tell(), exc)
    return None


def _stamps_ns(values: list[Any]) -> np.ndarray:
    return np.fromiter((value.stamp_ns for value in values), dtype=np.int64, count=len(values))


def _constant(values: Iterable[Any], what: str, topic: str) -> Any:
    """The one value of ``values`` (None if empty); BagError if it varies over the topic."""
    distinct = set(values)
    if len(distinct) > 1:
        raise BagError(f"topic {topic!r}: {what} varies over the bag ({len(distinct)} different); allowed: constant")
    return next(iter(distinct), None)


def _joint_array(rows: list[tuple[float, ...]], joints: int, field: str, topic: str) -> np.ndarray:
    """``[messages, joints]`` array of one JointState field; empty rows read as NaN."""
    nan_row = (float("nan"),) * joints
    if any(len(row) not in (0, joints) for row in rows):
        raise BagError(f"topic {topic!r}: {field} has neither one value per joint ({joints}) nor none")
    return np.array([row or nan_row for row in rows], dtype=float).reshape(len(rows), joints)


def _joint_series(channel: _Channel) -> JointStateSeries:
    values = channel.values
    names = _constant((value.names for value in values), "joint names", channel.topic) or ()
    return JointStateSeries(
        _stamps_ns(values),
        names,
        *(_joint_array([getattr(value, field) for value in values], len(names), field, channel.topic)
          for field in ("position", "velocity", "effort")),
    )


def _wrench_series(channel: _Channel) -> WrenchSeries:
    values = channel.values
    frame_id = _constant((value.frame_id for value in values), "frame id", channel.topic) or ""
    return WrenchSeries(
        _stamps_ns(values),
        frame_id,
        np.array([value.force_N for value in values], dtype=float).reshape(len(values), 3),
        np.array([value.torque_Nm for value in values], dtype=float).reshape(len(values), 3),
    )


def _series(channel: _Channel) -> Series:
    if channel.msg_type == t.JOINT_STATE:
        return _joint_series(channel)
    if channel.msg_type == t.WRENCH_STAMPED:
        return _wrench_series(channel)
    return ClockSeries(np.array(channel.values, dtype=np.int64))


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
