"""MCAP bag writer in the layout rosbag2 (Jazzy) writes, for the CDR payloads of the graph.

One file, profile ``ros2``; one schema per message type (encoding ``ros2msg``, the complete
message definition as rosbag2 builds it); one channel per topic (message encoding ``cdr``, channel
metadata ``offered_qos_profiles`` in rosbag2's YAML); messages in zstd-compressed chunks of about
1 MiB; metadata records; summary with statistics, chunk and metadata indexes; footer.

Crash safety: the bag is written to ``<path>.part`` and renamed to ``<path>`` by :meth:`close`.
Each finished chunk reaches the operating system at once, so a killed process loses at most the
chunk being built and leaves ``<path>.part`` without summary and footer, which
:func:`ck_analysis.bag.read_bag` reports as truncated. A file at ``<path>`` is always complete.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import BinaryIO

from ament_index_python.packages import get_package_share_directory
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from ck_contract.errors import BagError
from ck_contract.topics import QOS, QosSpec
from ck_drive.version import __version__

PROFILE = "ros2"
LIBRARY = f"ckdrive/{__version__}; {LIBRARY_IDENTIFIER}"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
CHUNK_SIZE_BYTES = 1024 * 1024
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


class _FlushedFile:
    """Binary file whose every write reaches the operating system at once.

    ``mcap.Writer`` writes a finished chunk, its message indexes, a metadata record or the
    summary with one call each, so flushing each write flushes the file after every chunk.
    """

    def __init__(self, file: BinaryIO) -> None:
        self._file = file

    def write(self, data: bytes) -> int:
        written = self._file.write(data)
        self._file.flush()
        return written

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()


class _Channel:
    """A registered topic: its MCAP channel id and the sequence number of its next message."""

    __slots__ = ("id", "sequence")

    def __init__(self, channel_id: int) -> None:
        self.id = channel_id
        self.sequence = 0


def _checked_record(name: str, data: Mapping[str, str]) -> dict[str, str]:
    """``data`` as a dict; BagError unless every key and value is a str."""
    if not all(isinstance(key, str) and isinstance(value, str) for key, value in data.items()):
        raise BagError(f"metadata record {name!r}: keys and values must be str, got {dict(data)!r}")
    return dict(data)


def _write_error(part_path: Path, exc: OSError) -> BagError:
    return BagError(f"cannot write bag {str(part_path)!r}: {exc.strerror or exc}")


class _IoErrors:
    """Context that reports an OSError while writing ``part_path`` as BagError."""

    def __init__(self, part_path: Path) -> None:
        self._part_path = part_path

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, _tb: object) -> bool:
        if isinstance(exc, OSError):
            raise _write_error(self._part_path, exc) from None
        return False


class BagWriter:
    """Writes one MCAP bag to ``path`` (via ``<path>.part``, renamed on :meth:`close`).

    ``metadata`` (record name -> str key/value pairs) is written as metadata records right
    after the header. A chunk is closed once its uncompressed records exceed
    ``chunk_size_bytes``. Raises :class:`BagError`, naming the path, when ``path`` already exists
    or its folder is missing or not writable; nothing is written then. Every method raises
    :class:`BagError` when writing fails or the bag is closed.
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
            self._file: BinaryIO | None = open(self.part_path, "wb")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            raise BagError(f"cannot write bag {str(self.path)!r}: {exc.strerror or exc}") from None
        self._io_errors = _IoErrors(self.part_path)
        self._writer = Writer(
            _FlushedFile(self._file),
            chunk_size=chunk_size_bytes,
            compression=CompressionType.ZSTD,
            enable_data_crcs=True,
        )
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._qos_yaml = offered_qos_yaml()
        with self._io_errors:
            self._writer.start(profile=PROFILE, library=LIBRARY)
            for name, data in records.items():
                self._writer.add_metadata(name, data)

    def _open_file(self) -> BinaryIO:
        """The ``.part`` file being written; BagError once the bag is closed."""
        if self._file is None:
            raise BagError(f"bag {str(self.path)!r} is closed")
        return self._file

    def add_topic(self, topic: str, msg_type: str) -> None:
        """Register ``topic`` with ``msg_type`` (``pkg/msg/Type``); BagError if already registered."""
        self._open_file()
        if topic in self._channels:
            raise BagError(f"bag {str(self.path)!r}: topic {topic!r} is already registered")
        with self._io_errors:
            schema_id = self._schemas.get(msg_type)
            if schema_id is None:
                definition = message_definition(msg_type).encode("utf-8")
                schema_id = self._schemas[msg_type] = self._writer.register_schema(
                    msg_type, SCHEMA_ENCODING, definition
                )
            channel_id = self._writer.register_channel(
                topic, MESSAGE_ENCODING, schema_id, {"offered_qos_profiles": self._qos_yaml}
            )
        self._channels[topic] = _Channel(channel_id)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Append one CDR payload on ``topic``; times in ns (publish time defaults to log time).

        Messages of a topic are numbered 0, 1, 2, ... in their ``sequence`` field.
        """
        channel = self._channels.get(topic)
        if channel is None:
            self._open_file()
            raise BagError(f"bag {str(self.path)!r}: topic {topic!r} is not registered (add_topic)")
        sequence = channel.sequence
        channel.sequence = sequence + 1
        try:
            self._writer.add_message(
                channel.id, log_time_ns, data, log_time_ns if publish_time_ns is None else publish_time_ns, sequence
            )
        except OSError as exc:
            raise _write_error(self.part_path, exc) from None

    def write_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record ``name`` of str key/value pairs (not ``run_status``)."""
        self._open_file()
        if name == RUN_STATUS:
            raise BagError(f"metadata record {RUN_STATUS!r} is written by close()")
        record = _checked_record(name, data)
        with self._io_errors:
            self._writer.add_metadata(name, record)

    def close(self, status: Mapping[str, str]) -> Path:
        """Finish the bag and rename it to :attr:`path`, which is returned.

        ``status`` becomes the last metadata record, ``run_status``; it must hold ``complete``
        (``"true"`` or ``"false"``), e.g. with ``reason`` and ``steps``.
        """
        file = self._open_file()
        record = _checked_record(RUN_STATUS, status)
        if record.get("complete") not in ("true", "false"):
            raise BagError(f"run status needs complete='true' or 'false', got {record!r}")
        with self._io_errors:
            self._writer.add_metadata(RUN_STATUS, record)
            self._writer.finish()
            os.fsync(file.fileno())
            file.close()
            self._file = None
            self._channels.clear()
            os.replace(self.part_path, self.path)
        return self.path
