"""MCAP bag writer in the layout rosbag2 (Jazzy) writes, for the CDR payloads of the graph.

One file, profile ``ros2``; one schema per message type (encoding ``ros2msg``, the complete
message definition as rosbag2 builds it); one channel per topic (message encoding ``cdr``, channel
metadata ``offered_qos_profiles`` in rosbag2's YAML); messages in zstd-compressed chunks of about
1 MiB; metadata records; summary with statistics, chunk and metadata indexes; footer.

Messages are written one at a time (:meth:`BagWriter.write`) or, for a run of steps that each
write one message on every topic of a fixed list with payloads of fixed size, a block of steps
at a time (:meth:`BagWriter.write_steps` with a :class:`StepLayout`): the same records, message
indexes and chunks as writing each of those messages with :meth:`BagWriter.write`, with the
message headers and index entries computed for the whole block.

Crash safety: the bag is written to ``<path>.part`` and renamed to ``<path>`` by :meth:`close`.
Each finished chunk (with its message indexes) reaches the operating system at once, so a killed
process loses at most the chunk being built and leaves ``<path>.part`` without summary and
footer, which :func:`ck_analysis.bag.read_bag` reports as truncated. A file at ``<path>`` is
always complete.
"""

from __future__ import annotations

import contextlib
import os
import re
import struct
import sys
import zlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np
import zstandard
from ament_index_python.packages import get_package_share_directory
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Channel as ChannelRecord
from mcap.records import (
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import LIBRARY_IDENTIFIER, MCAP0_MAGIC

from ck_contract.errors import BagError
from ck_contract.topics import QOS, QosSpec
from ck_drive.version import __version__

PROFILE = "ros2"
LIBRARY = f"ckdrive/{__version__}; {LIBRARY_IDENTIFIER}"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
CHUNK_SIZE_BYTES = 1024 * 1024
ZSTD_LEVEL = 1
"""Chunk compression level: the mcap C++ writer's default (``CompressionLevel::Default``)."""
MAGIC = MCAP0_MAGIC
RUN_STATUS = "run_status"
"""Name of the metadata record :meth:`BagWriter.close` writes last."""

# --- complete message definitions (rosbag2_cpp LocalMessageDefinitionSource, format MSG) ------

_DELIMITER = "=" * 80 + "\n"
# A field type at the start of a line ("pkg/Type" in "pkg/Type[] name"), as rosbag2 matches it.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
     "int32", "uint32", "int64", "uint64", "string")
)
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?([a-zA-Z][a-zA-Z0-9_]*)$")


def _share_dir(package: str) -> Path:
    """``share/<package>`` from the ament index, or under ``sys.prefix`` when there is none."""
    try:
        return Path(get_package_share_directory(package))
    except (OSError, LookupError):  # no ament environment, or the package is not indexed
        return Path(sys.prefix, "share", package)


def _msg_text(type_name: str) -> tuple[str, str]:
    """Text of the ``.msg`` file of ``pkg/Type`` or ``pkg/msg/Type`` and its package."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f"message type {type_name!r} is not 'package/Type' or 'package/msg/Type'")
    package, namespace, name = match.group(1), match.group(2) or "msg", match.group(3)
    path = _share_dir(package) / namespace / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8"), package
    except OSError as exc:
        raise BagError(f"no message definition for {type_name!r}: cannot read {path}: {exc.strerror}") from None


def _dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, qualified with ``package``, sorted."""
    found = {field for field in _FIELD_TYPE.findall(text) if field not in _PRIMITIVES}
    return sorted(field if "/" in field else f"{package}/{field}" for field in found)


def message_definition(msg_type: str) -> str:
    """Complete ``ros2msg`` definition of ``msg_type``, byte for byte as rosbag2 stores it.

    The type's ``.msg`` text, then each dependency not yet included, depth first in sorted
    order: a newline, a line of 80 ``=``, ``MSG: <pkg/Type>`` and the dependency's text.
    """
    seen: set[str] = set()

    def complete(type_name: str) -> str:
        text, package = _msg_text(type_name)
        result = text
        for dependency in _dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                result += f"\n{_DELIMITER}MSG: {dependency}\n{complete(dependency)}"
        return result

    return complete(msg_type)


# --- channel metadata ------------------------------------------------------------------------

_INFINITE_DURATION = "\n    sec: 9223372036\n    nsec: 854775807"


def offered_qos_yaml(qos: QosSpec = QOS) -> str:
    """``offered_qos_profiles`` of one publisher with ``qos``, as rosbag2 Jazzy dumps it (YAML).

    Deadline, lifespan and liveliness lease are the defaults a publisher offers: infinite
    (RMW_DURATION_INFINITE), liveliness automatic.
    """
    return (
        f"- history: {qos.history}\n"
        f"  depth: {qos.depth}\n"
        f"  reliability: {qos.reliability}\n"
        f"  durability: {qos.durability}\n"
        f"  deadline:{_INFINITE_DURATION}\n"
        f"  lifespan:{_INFINITE_DURATION}\n"
        "  liveliness: automatic\n"
        f"  liveliness_lease_duration:{_INFINITE_DURATION}\n"
        "  avoid_ros_namespace_conventions: false"
    )


# --- writer ----------------------------------------------------------------------------------

_MESSAGE = int(Opcode.MESSAGE)
_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIELDS_BYTES = _MESSAGE_HEAD.size - 9  # a message record's length without its data
_SEQUENCE_AT = struct.calcsize("<BQH")  # where a message record's sequence starts, then log and publish time
_TIMES_AT = _SEQUENCE_AT + struct.calcsize("<I")
_INDEX_ENTRY = np.dtype("<u8")  # a message index entry is two of these: log time, offset in the chunk
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel id, byte length of the entries
_MESSAGE_INDEX_FIELDS_BYTES = _MESSAGE_INDEX_HEAD.size - 9
_FOOTER_FIELDS = struct.Struct("<BQQQ")  # opcode, record length, summary start, summary offset start
_FOOTER_LENGTH = 20  # record length of the footer: the two offsets and the summary CRC
_NO_TIME_NS = 2**64 - 1


def _serialised(*records: McapRecord) -> bytes:
    """Bytes of ``records`` as the mcap library writes them (every record but messages and their indexes)."""
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class _Channel:
    """A registered topic: its MCAP channel id, the sequence number of its next message, and whether
    it carries one message per step."""

    __slots__ = ("id", "per_step", "sequence")

    def __init__(self, channel_id: int, per_step: bool = True) -> None:
        self.id = channel_id
        self.per_step = per_step
        self.sequence = 0


class _Chunk:
    """The chunk being built: its records, the time span (ns) of its messages and, per channel,
    its message index, in the order channels first appear: the entries packed so far (``packed``,
    bytes of ``(log time, offset)`` pairs) followed by the flat ``(log time, offset)`` pairs of
    the messages written one at a time since (``indexes``)."""

    __slots__ = ("end_ns", "indexes", "packed", "records", "start_ns")

    def __init__(self) -> None:
        self.records = bytearray()
        self.indexes: dict[int, list[int]] = {}
        self.packed: dict[int, bytearray] = {}
        self.start_ns = _NO_TIME_NS
        self.end_ns = 0

    def add_message(self, channel: _Channel, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        """Append one message record on ``channel`` (numbered with its next sequence number)."""
        records = self.records
        index = self.indexes.get(channel.id)
        if index is None:
            index = self.indexes[channel.id] = []
        index += (log_time_ns, len(records))
        records += _MESSAGE_HEAD.pack(
            _MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel.id, channel.sequence, log_time_ns, publish_time_ns
        )
        records += data
        channel.sequence += 1
        if log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if log_time_ns > self.end_ns:
            self.end_ns = log_time_ns

    def add_entries(self, channel_id: int, entries: bytes) -> None:
        """Append packed message index entries of ``channel_id`` (after any it has)."""
        pending = self.indexes.setdefault(channel_id, [])
        packed = self.packed.setdefault(channel_id, bytearray())
        if pending:
            packed += struct.pack(f"<{len(pending)}Q", *pending)
            pending.clear()
        packed += entries

    def add_messages(
        self, channels: Sequence[_Channel], records: memoryview, log_times_ns: np.ndarray, starts: np.ndarray
    ) -> None:
        """Append the records of consecutive messages, one on each of ``channels`` in turn (the
        first on ``channels[0]``, the list repeating): their bytes, the log time (ns) and the
        byte offset in ``records`` of each."""
        entries = np.empty((len(starts), 2), _INDEX_ENTRY)
        entries[:, 0] = log_times_ns
        entries[:, 1] = starts + len(self.records)
        self.records += records
        for i, channel in enumerate(channels[:len(starts)]):
            of_channel = entries[i::len(channels)]
            self.add_entries(channel.id, of_channel.tobytes())
            channel.sequence += len(of_channel)
        self.start_ns = min(self.start_ns, int(log_times_ns.min()))
        self.end_ns = max(self.end_ns, int(log_times_ns.max()))

    def message_counts(self) -> dict[int, int]:
        """Messages of the chunk per channel id (of every channel with messages in it)."""
        return {channel_id: len(self.packed.get(channel_id, b"")) // (2 * _INDEX_ENTRY.itemsize) + len(pending) // 2
                for channel_id, pending in self.indexes.items()}

    def message_indexes(self) -> list[tuple[int, bytes]]:
        """``(channel id, MessageIndex record)`` of every channel with messages in the chunk."""
        out = []
        for channel_id, pending in self.indexes.items():
            entries = self.packed.get(channel_id, b"") + struct.pack(f"<{len(pending)}Q", *pending)
            head = _MESSAGE_INDEX_HEAD.pack(
                _MESSAGE_INDEX, _MESSAGE_INDEX_FIELDS_BYTES + len(entries), channel_id, len(entries)
            )
            out.append((channel_id, head + entries))
        return out


class StepLayout:
    """The records of one step that writes one message on each of a fixed list of channels, with
    payloads of fixed size: made by :meth:`BagWriter.step_layout`, written by
    :meth:`BagWriter.write_steps`.

    :meth:`records` gives the records of a block of steps with every byte but the sequence, log
    and publish time of each message: the payload of message ``i`` of a step lies at
    ``payload_offsets[i]`` of the step's ``step_bytes`` bytes, ``payload_sizes[i]`` bytes long, as
    the template given for it.
    """

    def __init__(self, channels: Sequence[_Channel], payloads: Sequence[bytes]) -> None:
        self.channels = tuple(channels)
        template = bytearray()
        starts: list[int] = []
        payload_offsets: list[int] = []
        for channel, data in zip(self.channels, payloads, strict=True):
            starts.append(len(template))
            template += _MESSAGE_HEAD.pack(_MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel.id, 0, 0, 0)
            payload_offsets.append(len(template))
            template += data
        self.step_bytes = len(template)
        self.payload_offsets = tuple(payload_offsets)
        self.payload_sizes = tuple(len(data) for data in payloads)
        self._template = np.frombuffer(bytes(template), np.uint8)
        self._starts = np.array(starts, np.int64)
        self._buffer = np.empty((0, self.step_bytes), np.uint8)
        self._heads = np.dtype({
            "names": [f"{field}{i}" for i in range(len(starts)) for field in ("sequence", "times")],
            "formats": ["<u4", ("<u8", 2)] * len(starts),
            "offsets": [start + at for start in starts for at in (_SEQUENCE_AT, _TIMES_AT)],
            "itemsize": self.step_bytes,
        })

    def records(self, n_steps: int) -> np.ndarray:
        """Records of ``n_steps`` steps, ``(n_steps, step_bytes)`` bytes (uint8), as the template.

        They are a buffer the layout reuses: valid until the next call.
        """
        if len(self._buffer) < n_steps:
            self._buffer = np.empty((n_steps, self.step_bytes), np.uint8)
        out = self._buffer[:n_steps]
        out[:] = self._template
        return out

    def message_starts(self, n_steps: int) -> np.ndarray:
        """Byte offset of each message of a block of ``n_steps`` steps in the block's records, and
        the block's size last (int64, ``n_steps * len(channels) + 1`` of them)."""
        steps = np.arange(n_steps, dtype=np.int64)[:, None] * self.step_bytes
        return np.append((steps + self._starts).reshape(-1), n_steps * self.step_bytes)

    def fill_headers(self, records: np.ndarray, log_times_ns: np.ndarray) -> None:
        """Give message ``i`` of step ``s`` of ``records`` its channel's sequence number plus ``s``
        and the log time of step ``s`` as log and publish time."""
        heads = records.reshape(-1).view(self._heads)
        steps = np.arange(len(log_times_ns), dtype=np.uint32)
        times = np.asarray(log_times_ns, np.uint64)[:, None]
        for i, channel in enumerate(self.channels):
            heads[f"sequence{i}"] = steps + np.uint32(channel.sequence)
            heads[f"times{i}"] = times


def _checked_record(name: str, data: Mapping[str, str]) -> dict[str, str]:
    """``data`` as a dict; BagError unless every key and value is a str."""
    if not all(isinstance(key, str) and isinstance(value, str) for key, value in data.items()):
        raise BagError(f"metadata record {name!r}: keys and values must be str, got {dict(data)!r}")
    return dict(data)


def _write_error(part_path: Path, exc: OSError) -> BagError:
    return BagError(f"cannot write bag {str(part_path)!r}: {exc.strerror or exc}")


def _write_all(file: BinaryIO, data: bytes) -> None:
    """Write all of ``data`` to the unbuffered ``file`` (a raw write may take part of it)."""
    view = memoryview(data)
    while view:
        view = view[file.write(view):]


class _IoErrors:
    """Context that reports an OSError while writing ``part_path`` as BagError, after calling
    ``on_error`` with it."""

    def __init__(self, part_path: Path, on_error: Callable[[BagError], None]) -> None:
        self._part_path = part_path
        self._on_error = on_error

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, _tb: object) -> bool:
        if isinstance(exc, OSError):
            error = _write_error(self._part_path, exc)
            self._on_error(error)
            raise error from None
        return False


class _Rollback(NamedTuple):
    """The bag as it was before one chunk was written: where its data section ended, the CRC of
    that section, how many metadata records it held, and the messages the chunk added per channel id."""

    offset: int
    data_crc: int
    metadata_records: int
    messages: dict[int, int]


class BagWriter:
    """Writes one MCAP bag to ``path`` (via ``<path>.part``, renamed on :meth:`close`).

    ``metadata`` (record name -> str key/value pairs) is written as metadata records right
    after the header. A chunk is closed once its uncompressed records exceed
    ``chunk_size_bytes``. Raises :class:`BagError`, naming the path, when ``path`` already exists
    or its folder is missing or not writable; nothing is written then. Every method raises
    :class:`BagError` when writing fails or the bag is closed.

    Message records and their indexes are packed here with :mod:`struct` (the hot path: one call
    per message); every other record is written with the mcap library's record classes. The
    layout is the one ``mcap.writer.Writer`` produces: schemas and channels open the first chunk,
    each chunk is followed by its message indexes, the summary repeats schemas and channels and
    holds statistics, chunk and metadata indexes and their summary offsets.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        metadata: Mapping[str, Mapping[str, str]],
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
    ) -> None:
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + ".part")
        records = {name: _checked_record(name, data) for name, data in metadata.items()}
        if self.path.exists():
            raise BagError(f"cannot write bag {str(self.path)!r}: it already exists")
        try:
            # Exclusive: a second run on the same path fails here instead of writing into this one.
            # Unbuffered: what the OS took is exactly what _offset counts (see _drop_unwritten).
            self._file: BinaryIO | None = open(self.part_path, "xb", buffering=0)  # noqa: SIM115 - closed by close()
        except FileExistsError:
            raise BagError(f"cannot write bag {str(self.path)!r}: {str(self.part_path)!r} exists (another run "
                           "writes this bag, or one was killed)") from None
        except OSError as exc:
            raise BagError(f"cannot write bag {str(self.path)!r}: {exc.strerror or exc}") from None
        self._io_errors = _IoErrors(self.part_path, self._drop_unwritten)
        self.write_error: BagError | None = None
        """The first failed write (disk full ...): the bag then takes no more messages."""
        self._chunk_size_bytes = chunk_size_bytes
        self._compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        self._offset = 0
        self._data_crc = 0
        self._chunk = _Chunk()
        self._chunk_indexes: list[ChunkIndex] = []
        self._rollbacks: list[_Rollback] = []  # one per chunk index
        self._metadata_indexes: list[MetadataIndex] = []
        self._schemas: dict[str, Schema] = {}
        self._channel_records: list[ChannelRecord] = []
        self._channels: dict[str, _Channel] = {}
        self._qos_yaml = offered_qos_yaml()
        try:
            with self._io_errors:
                self._emit(MAGIC + _serialised(Header(profile=PROFILE, library=LIBRARY)))
                for name, data in records.items():
                    self._add_metadata(name, data)
        except BagError as exc:
            self._remove_part()
            raise BagError(f"{exc}; no bag was left") from None

    def _remove_part(self) -> None:
        """Close and delete the ``.part`` file: what it holds is no bag."""
        if self._file is not None:
            self._file.close()
            self._file = None
        with contextlib.suppress(OSError):
            os.unlink(self.part_path)

    def _open_file(self) -> BinaryIO:
        """The ``.part`` file being written; BagError once the bag is closed."""
        if self._file is None:
            raise BagError(f"bag {str(self.path)!r} is closed")
        return self._file

    def _emit(self, data: bytes) -> None:
        """Append ``data`` to the data section and hand it to the operating system at once."""
        _write_all(self._open_file(), data)
        self._offset += len(data)
        self._data_crc = zlib.crc32(data, self._data_crc)

    def _drop_unwritten(self, error: BagError) -> None:
        """After a failed write: cut the file back to the records written whole, forget the chunk
        being built (its messages are not in the bag), and take no more messages. The space
        the cut frees lets :meth:`close` still write the run status and the summary."""
        if self.write_error is None:
            self.write_error = error
        file = self._open_file()
        with contextlib.suppress(OSError):
            os.ftruncate(file.fileno(), self._offset)
            file.seek(self._offset)
        self._forget_messages(self._chunk.message_counts())
        self._chunk = _Chunk()  # schemas and channels are in the summary as well

    def _forget_messages(self, counts: dict[int, int]) -> None:
        """Take ``counts`` (messages per channel id) off the channels' message counts."""
        by_id = {channel.id: channel for channel in self._channels.values()}
        for channel_id, count in counts.items():
            by_id[channel_id].sequence -= count

    def _refuse_after_error(self) -> None:
        if self.write_error is not None:
            raise BagError(f"{self.write_error}; the bag takes no more messages")

    def _add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _serialised(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(record), name=name))
        self._emit(record)

    def _finish_chunk(self) -> None:
        """Write the chunk being built, compressed, and its message indexes; start a new one.

        A chunk without messages stays open (its schema and channel records go with the next).
        """
        chunk = self._chunk
        if not chunk.indexes:
            return
        raw = chunk.records
        compressed = self._compressor.compress(raw)
        record = _serialised(Chunk(
            compression="zstd", data=compressed, message_start_time=chunk.start_ns,
            message_end_time=chunk.end_ns, uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw),
        ))
        start = self._offset
        offsets: dict[int, int] = {}
        indexes = bytearray()
        for channel_id, index in chunk.message_indexes():
            offsets[channel_id] = start + len(record) + len(indexes)
            indexes += index
        rollback = _Rollback(start, self._data_crc, len(self._metadata_indexes), chunk.message_counts())
        self._emit(record + indexes)
        self._rollbacks.append(rollback)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.start_ns, message_end_time=chunk.end_ns, chunk_start_offset=start,
            chunk_length=len(record), message_index_offsets=offsets, message_index_length=len(indexes),
            compression="zstd", compressed_size=len(compressed), uncompressed_size=len(raw),
        ))
        self._chunk = _Chunk()

    def add_topic(self, topic: str, msg_type: str, per_step: bool = True) -> None:
        """Register ``topic`` with ``msg_type`` (``pkg/msg/Type``); BagError if already registered.
        ``per_step``: the topic has one message per step (it counts in :meth:`complete_steps`); an
        event topic (parameter changes, pacing reports) does not."""
        self._open_file()
        if topic in self._channels:
            raise BagError(f"bag {str(self.path)!r}: topic {topic!r} is already registered")
        schema = self._schemas.get(msg_type)
        if schema is None:
            definition = message_definition(msg_type).encode("utf-8")
            schema = self._schemas[msg_type] = Schema(
                id=len(self._schemas) + 1, name=msg_type, encoding=SCHEMA_ENCODING, data=definition
            )
            self._chunk.records += _serialised(schema)
        channel = ChannelRecord(
            id=len(self._channel_records) + 1, topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema.id,
            metadata={"offered_qos_profiles": self._qos_yaml},
        )
        self._channel_records.append(channel)
        self._chunk.records += _serialised(channel)
        self._channels[topic] = _Channel(channel.id, per_step)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Append one CDR payload on ``topic``; times in ns (publish time defaults to log time).

        Messages of a topic are numbered 0, 1, 2, ... in their ``sequence`` field.
        """
        channel = self._channels.get(topic)
        if channel is None:
            self._open_file()
            raise BagError(f"bag {str(self.path)!r}: topic {topic!r} is not registered (add_topic)")
        self._refuse_after_error()
        chunk = self._chunk
        chunk.add_message(channel, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns, data)
        if len(chunk.records) > self._chunk_size_bytes:
            with self._io_errors:
                self._finish_chunk()

    def complete_steps(self) -> int:
        """Messages of the per-step topic with the fewest, written or buffered (one per step and
        topic: the number of complete steps); 0 without topics or once closed."""
        return min((channel.sequence for channel in self._channels.values() if channel.per_step), default=0)

    @property
    def chunk_room_bytes(self) -> int:
        """Bytes of records the chunk being built takes before the next message closes it."""
        return self._chunk_size_bytes - len(self._chunk.records)

    def step_layout(self, payloads: Sequence[tuple[str, bytes]]) -> StepLayout:
        """Layout of a step writing, in order, one message on each ``(topic, payload)``'s topic,
        every one a payload of the size of the one given, whose bytes the layout starts from."""
        channels = []
        for topic, _ in payloads:
            channel = self._channels.get(topic)
            if channel is None:
                self._open_file()
                raise BagError(f"bag {str(self.path)!r}: topic {topic!r} is not registered (add_topic)")
            if channel in channels:
                raise BagError(f"bag {str(self.path)!r}: topic {topic!r} is twice in one step layout")
            channels.append(channel)
        return StepLayout(channels, [data for _, data in payloads])

    def write_steps(
        self, layout: StepLayout, records: np.ndarray, log_times_ns: np.ndarray, n_messages: int | None = None
    ) -> None:
        """Append a block of steps of ``layout``: ``records`` (from :meth:`StepLayout.records`,
        payloads filled in) and the log time (ns) of each step, also its publish time.

        Only the first ``n_messages`` messages of the block are written when it is given (a step
        cut short). The file is the one :meth:`write` of each message in turn gives: each channel
        numbers its messages on, and a chunk closes after the message that takes it past its size.
        """
        self._open_file()
        self._refuse_after_error()
        n_channels = len(layout.channels)
        end = len(log_times_ns) * n_channels if n_messages is None else n_messages
        if not 0 <= end <= len(log_times_ns) * n_channels:
            raise BagError(f"bag {str(self.path)!r}: {end} messages of a block of {len(log_times_ns)} steps")
        if records.shape != (len(log_times_ns), layout.step_bytes) or not records.flags.c_contiguous:
            raise BagError(f"bag {str(self.path)!r}: records of shape {records.shape} for {len(log_times_ns)} steps "
                           f"of {layout.step_bytes} bytes; allowed: StepLayout.records({len(log_times_ns)})")
        if end == 0:
            return
        layout.fill_headers(records, log_times_ns)
        data = memoryview(records.reshape(-1))
        starts = layout.message_starts(len(log_times_ns))
        times = np.repeat(np.asarray(log_times_ns, np.uint64), n_channels)
        first = 0
        while first < end:
            start = int(starts[first])
            past = int(np.searchsorted(starts[1:end + 1], start + self.chunk_room_bytes, side="right"))
            last = min(max(past, first), end - 1)  # the message that takes the chunk past its size, or the block's last
            channels = layout.channels[first % n_channels:] + layout.channels[:first % n_channels]
            self._chunk.add_messages(
                channels, data[start:starts[last + 1]], times[first:last + 1], starts[first:last + 1] - start
            )
            first = last + 1
            if len(self._chunk.records) > self._chunk_size_bytes:
                with self._io_errors:
                    self._finish_chunk()

    def write_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record ``name`` of str key/value pairs (not ``run_status``)."""
        self._open_file()
        if name == RUN_STATUS:
            raise BagError(f"metadata record {RUN_STATUS!r} is written by close()")
        record = _checked_record(name, data)
        with self._io_errors:
            self._add_metadata(name, record)

    def _summary(self, start: int) -> bytes:
        """Summary section starting at byte ``start``, its summary offsets, and the footer."""
        counts = {channel.id: channel.sequence for channel in self._channels.values() if channel.sequence}
        statistics = Statistics(
            message_count=sum(counts.values()), schema_count=len(self._schemas),
            channel_count=len(self._channel_records), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=min((c.message_start_time for c in self._chunk_indexes), default=0),
            message_end_time=max((c.message_end_time for c in self._chunk_indexes), default=0),
            channel_message_counts=counts,
        )
        groups = (
            (Opcode.SCHEMA, list(self._schemas.values())), (Opcode.CHANNEL, self._channel_records),
            (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        )
        body = bytearray()
        offsets = []
        for opcode, group in groups:
            data = _serialised(*group)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=start + len(body), group_length=len(data)))
            body += data
        offsets_start = start + len(body)
        body += _serialised(*offsets)
        footer_fields = _FOOTER_FIELDS.pack(Opcode.FOOTER, _FOOTER_LENGTH, start, offsets_start)
        crc = zlib.crc32(footer_fields, zlib.crc32(body))
        footer = Footer(summary_start=start, summary_offset_start=offsets_start, summary_crc=crc)
        return bytes(body) + _serialised(footer)

    def _write_tail(self, file: BinaryIO, record: dict[str, str]) -> None:
        """Write the ``run_status`` metadata ``record``, the data end, the summary and the closing
        magic at once, then sync; on an OSError cut the file back to where the tail began and raise it."""
        start = self._offset
        status = _serialised(Metadata(name=RUN_STATUS, metadata=record))
        self._metadata_indexes.append(MetadataIndex(offset=start, length=len(status), name=RUN_STATUS))
        data_end = _serialised(DataEnd(data_section_crc=zlib.crc32(status, self._data_crc)))
        tail = status + data_end + self._summary(start + len(status) + len(data_end)) + MAGIC
        try:
            _write_all(file, tail)
            os.fsync(file.fileno())
        except OSError:
            self._metadata_indexes.pop()
            with contextlib.suppress(OSError):
                os.ftruncate(file.fileno(), start)
                file.seek(start)
            raise

    def _drop_last_chunk(self, file: BinaryIO) -> None:
        """Give up the last chunk written, and every record after it: cut the file back to where
        the chunk began and forget its messages."""
        rollback = self._rollbacks.pop()
        self._chunk_indexes.pop()
        with contextlib.suppress(OSError):
            os.ftruncate(file.fileno(), rollback.offset)
            file.seek(rollback.offset)
        self._offset, self._data_crc = rollback.offset, rollback.data_crc
        del self._metadata_indexes[rollback.metadata_records:]
        self._forget_messages(rollback.messages)

    def close(self, status: Mapping[str, str]) -> Path:
        """Finish the bag and rename it to :attr:`path`, which is returned.

        ``status`` becomes the last metadata record, ``run_status``; it must hold ``complete``
        (``"true"`` or ``"false"``), e.g. with ``reason`` and ``steps``. After a failed write the
        status says ``complete`` false and gives ``write_error``. When the status and the summary
        do not fit in what the disk has left, the last chunks are given up, one at a time, until
        they do: the bag then holds the steps before them, and a ``steps`` entry of the status is
        brought down to :meth:`complete_steps`.
        """
        file = self._open_file()
        record = _checked_record(RUN_STATUS, status)
        if record.get("complete") not in ("true", "false"):
            raise BagError(f"run status needs complete='true' or 'false', got {record!r}")
        if self.write_error is None:
            with contextlib.suppress(BagError), self._io_errors:  # on failure write_error says why
                self._finish_chunk()
        while True:
            if self.write_error is not None:
                record.update(complete="false", write_error=str(self.write_error))
            try:
                self._write_tail(file, record)
                break
            except OSError as exc:
                error = _write_error(self.part_path, exc)
                if not self._rollbacks:
                    self._remove_part()
                    raise BagError(f"{error}; no bag was left: the disk has no room for an empty one") from None
                self.write_error = self.write_error or error
                self._drop_last_chunk(file)
                if "steps" in record:
                    record["steps"] = str(self.complete_steps())
        file.close()
        self._file = None
        self._channels.clear()
        try:
            os.link(self.part_path, self.path)  # never over a bag that appeared meanwhile
        except FileExistsError:
            raise BagError(f"bag {str(self.path)!r} appeared while this run wrote it; this run's bag is "
                           f"{str(self.part_path)!r}") from None
        except OSError as exc:
            raise _write_error(self.part_path, exc) from None
        os.unlink(self.part_path)
        return self.path
