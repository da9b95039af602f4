"""CDR encoders and decoders for the message types of the drive graph.

Pure Python (``struct``, no rclpy). The byte layout is the one rmw_fastrtps writes for ROS 2
(plain CDR, XCDR version 1, little endian):

* a 4-byte encapsulation header ``00 01 00 00`` (CDR, little endian, no options);
* every primitive aligned to its size (8 at most), counted from the end of that header;
* a string is a ``uint32`` length that includes the terminating NUL, the UTF-8 bytes and the NUL;
* a sequence is a ``uint32`` element count followed by the elements; a ``float64`` sequence
  pads to 8 before its first element and, when empty, writes no padding at all.

Alignment padding is written as zero bytes and nothing follows the last field. The stream is
the one ``rclpy.serialization.serialize_message`` produces; that function's buffer differs
only in what the CDR stream leaves undefined: its padding bytes are not cleared and its length
is rmw_fastrtps' serialized-size estimate, which can exceed the stream by a few bytes.

Stamps are integer nanoseconds (``stamp_ns``), split into ``builtin_interfaces/Time``
``sec`` (int32) and ``nanosec`` (uint32, ``0 <= nanosec < 1e9``) as ROS does.

Messages:

* ``sensor_msgs/msg/JointState``: :class:`JointStateEncoder`, :func:`decode_joint_state`;
* ``geometry_msgs/msg/WrenchStamped``: :class:`WrenchStampedEncoder`,
  :func:`decode_wrench_stamped`;
* ``sensor_msgs/msg/Temperature``: :class:`TemperatureEncoder`, :func:`decode_temperature`;
* ``rosgraph_msgs/msg/Clock``: :func:`encode_clock`, :func:`decode_clock`;
* ``diagnostic_msgs/msg/DiagnosticArray`` of one status (the paced plant's reports):
  :func:`encode_diagnostic`, :func:`decode_diagnostic`.

The encoders also tell where the float64 values of their messages lie (``float64_runs``,
:class:`Float64Run`), so that a reader takes the fields of many messages of one layout at once.

A topic's contents (:mod:`ck_contract.records`) become a payload here, once, for every executor:
:func:`payload` gives the bytes the nodes publish (:mod:`ck_contract.lockstep_node`);
:func:`payload_floats` tells where each value of those contents lies in them, which is how the
direct executor packs the payloads of many steps at once into the bytes these functions give.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from functools import cache, lru_cache
from typing import Any, NamedTuple

from ck_contract import topics as t
from ck_contract.records import Fields, JointFields, TemperatureFields, WrenchFields

ENCAPSULATION = b"\x00\x01\x00\x00"
"""Encapsulation header of every payload: CDR, little endian, no options."""

_HEADER_SIZE = len(ENCAPSULATION)
_NS_PER_S = 1_000_000_000
_STAMP = struct.Struct("<iI")
_FRAME_OFFSET = _HEADER_SIZE + _STAMP.size
_UINT32 = struct.Struct("<I")
_CLOCK = struct.Struct(f"<{_HEADER_SIZE}siI")


STAMP_OFFSET = _HEADER_SIZE
"""Byte offset of the stamp in every payload: ``sec`` (int32), then ``nanosec`` (uint32)."""
JOINT_STATE_ARRAYS = ("position", "velocity", "effort")
WRENCH_VECTORS = ("force_N", "torque_Nm")
TEMPERATURE_FIELDS = ("temperature_C", "variance_K2")


class Float64Run(NamedTuple):
    """Where field ``name`` of a payload lies: ``count`` float64 values from byte ``offset``."""

    name: str
    offset: int
    count: int


class JointStateValues(NamedTuple):
    """Fields of a ``sensor_msgs/msg/JointState``; units are those the topic publishes."""

    stamp_ns: int
    frame_id: str
    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class WrenchValues(NamedTuple):
    """Fields of a ``geometry_msgs/msg/WrenchStamped``: force (N) and torque (N·m), x y z."""

    stamp_ns: int
    frame_id: str
    force_N: tuple[float, float, float]
    torque_Nm: tuple[float, float, float]


class TemperatureValues(NamedTuple):
    """Fields of a ``sensor_msgs/msg/Temperature``: the reading (°C) and its variance (K², 0 when unknown)."""

    stamp_ns: int
    frame_id: str
    temperature_C: float
    variance_K2: float


def _padding(offset: int, alignment: int) -> int:
    """Zero bytes that align absolute ``offset`` to ``alignment`` within the CDR body."""
    return -(offset - _HEADER_SIZE) % alignment


def _string_bytes(text: str, offset: int) -> bytes:
    """CDR string at absolute ``offset`` (4-aligned), padded so the next field is 4-aligned."""
    if "\x00" in text:
        raise ValueError(f"a CDR string cannot contain NUL: {text!r}")
    raw = text.encode("utf-8") + b"\x00"
    body = _UINT32.pack(len(raw)) + raw
    return body + bytes(_padding(offset + len(body), 4))


class JointStateEncoder:
    """Encoder of the JointState messages of one topic: frame id and joint names are fixed.

    The bytes from ``frame_id`` to the end of ``name`` are encoded once; each array-length
    combination gets a precompiled :class:`struct.Struct` on first use.
    """

    def __init__(self, frame_id: str, names: Sequence[str]) -> None:
        self.frame_id = frame_id
        self.names = tuple(names)
        fixed = _string_bytes(frame_id, _FRAME_OFFSET) + _UINT32.pack(len(self.names))
        for name in self.names:
            fixed += _string_bytes(name, _FRAME_OFFSET + len(fixed))
        self._fixed = fixed
        self._arrays_offset = _FRAME_OFFSET + len(fixed)
        self._structs: dict[tuple[int, int, int], struct.Struct] = {}

    def float64_runs(self, lengths: tuple[int, int, int]) -> tuple[Float64Run, ...]:
        """Where the values of :data:`JOINT_STATE_ARRAYS` lie in a message whose arrays have
        ``lengths``; an empty array has no run."""
        runs = []
        offset = self._arrays_offset
        for name, length in zip(JOINT_STATE_ARRAYS, lengths, strict=True):
            offset += _UINT32.size
            if length:
                offset += _padding(offset, 8)
                runs.append(Float64Run(name, offset, length))
                offset += 8 * length
        return tuple(runs)

    def _struct(self, lengths: tuple[int, int, int]) -> struct.Struct:
        """Struct of a whole message whose three float64 sequences have ``lengths``."""
        layout = f"<{_HEADER_SIZE}siI{len(self._fixed)}s"
        offset = self._arrays_offset
        runs = {run.name: run for run in self.float64_runs(lengths)}
        for name in JOINT_STATE_ARRAYS:
            layout += "I"
            offset += _UINT32.size
            run = runs.get(name)
            if run is not None:
                layout += f"{run.offset - offset}x{run.count}d"
                offset = run.offset + 8 * run.count
        compiled = self._structs[lengths] = struct.Struct(layout)
        return compiled

    def encode(
        self,
        stamp_ns: int,
        position: Sequence[float],
        velocity: Sequence[float] = (),
        effort: Sequence[float] = (),
    ) -> bytes:
        """CDR payload of one message; ``stamp_ns`` in ns, arrays in the topic's units."""
        lengths = (len(position), len(velocity), len(effort))
        compiled = self._structs.get(lengths) or self._struct(lengths)
        sec, nanosec = divmod(stamp_ns, _NS_PER_S)
        return compiled.pack(
            ENCAPSULATION, sec, nanosec, self._fixed,
            lengths[0], *position, lengths[1], *velocity, lengths[2], *effort,
        )


class _FramedFloat64sEncoder:
    """Encoder of the messages of one topic that are a ``std_msgs/Header`` with a fixed frame id
    followed by float64 values only (``runs``: each field's name and count of values)."""

    def __init__(self, frame_id: str, runs: tuple[tuple[str, int], ...]) -> None:
        self.frame_id = frame_id
        frame = _string_bytes(frame_id, _FRAME_OFFSET)
        frame += bytes(_padding(_FRAME_OFFSET + len(frame), 8))
        self._frame = frame
        offset = _FRAME_OFFSET + len(frame)
        placed = []
        for name, count in runs:
            placed.append(Float64Run(name, offset, count))
            offset += 8 * count
        self._runs = tuple(placed)
        self._struct = struct.Struct(f"<{_HEADER_SIZE}siI{len(frame)}s{sum(count for _, count in runs)}d")

    def float64_runs(self) -> tuple[Float64Run, ...]:
        """Where the values of each field lie in a message."""
        return self._runs

    def _encode(self, stamp_ns: int, *values: float) -> bytes:
        """CDR payload of one message: stamp (ns), then every float64 value in field order."""
        sec, nanosec = divmod(stamp_ns, _NS_PER_S)
        return self._struct.pack(ENCAPSULATION, sec, nanosec, self._frame, *values)


class WrenchStampedEncoder(_FramedFloat64sEncoder):
    """Encoder of the WrenchStamped messages of one topic: the frame id is fixed."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(frame_id, tuple((name, 3) for name in WRENCH_VECTORS))

    def encode(self, stamp_ns: int, force_N: Sequence[float], torque_Nm: Sequence[float]) -> bytes:
        """CDR payload of one message: stamp (ns), force (N) and torque (N·m) as x, y, z."""
        fx, fy, fz = force_N
        tx, ty, tz = torque_Nm
        return self._encode(stamp_ns, fx, fy, fz, tx, ty, tz)


class TemperatureEncoder(_FramedFloat64sEncoder):
    """Encoder of the Temperature messages of one topic: the frame id is fixed."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(frame_id, tuple((name, 1) for name in TEMPERATURE_FIELDS))

    def encode(self, stamp_ns: int, temperature_C: float, variance_K2: float) -> bytes:
        """CDR payload of one message: stamp (ns), temperature (°C) and its variance (K²)."""
        return self._encode(stamp_ns, temperature_C, variance_K2)


def encode_clock(stamp_ns: int) -> bytes:
    """CDR payload of a ``rosgraph_msgs/msg/Clock`` at ``stamp_ns`` (ns)."""
    sec, nanosec = divmod(stamp_ns, _NS_PER_S)
    return _CLOCK.pack(ENCAPSULATION, sec, nanosec)


_NO_TORQUE_NM = (0.0, 0.0, 0.0)


@cache
def _joint_state_encoder(names: tuple[str, ...]) -> JointStateEncoder:
    """Encoder of the JointStates with joint ``names`` and an empty frame id, as every node sends them."""
    return JointStateEncoder("", names)


@cache
def _wrench_encoder(frame_id: str) -> WrenchStampedEncoder:
    """Encoder of the WrenchStampeds in ``frame_id``."""
    return WrenchStampedEncoder(frame_id)


@cache
def _temperature_encoder(frame_id: str) -> TemperatureEncoder:
    """Encoder of the Temperatures in ``frame_id``."""
    return TemperatureEncoder(frame_id)


def joint_state_payload(stamp_ns: int, fields: JointFields) -> bytes:
    """Payload of the JointState with contents ``fields``, stamped ``stamp_ns`` (ns)."""
    encoder = _joint_state_encoder(fields.names)
    return encoder.encode(stamp_ns, fields.position, fields.velocity, fields.effort)


def _wrench_vectors(fields: WrenchFields) -> tuple[tuple[Any, float, float], tuple[float, float, float]]:
    """Force (N) and torque (N·m), x y z, of the WrenchStamped with contents ``fields``: the force
    along x, the other axes and the torque zero."""
    return (fields.force_x_N, 0.0, 0.0), _NO_TORQUE_NM


def wrench_payload(stamp_ns: int, fields: WrenchFields) -> bytes:
    """Payload of the WrenchStamped with contents ``fields`` (force along x; the other axes and
    the torque zero), stamped ``stamp_ns`` (ns)."""
    return _wrench_encoder(fields.frame_id).encode(stamp_ns, *_wrench_vectors(fields))


def temperature_payload(stamp_ns: int, fields: TemperatureFields) -> bytes:
    """Payload of the Temperature with contents ``fields``, stamped ``stamp_ns`` (ns)."""
    return _temperature_encoder(fields.frame_id).encode(stamp_ns, fields.temperature_C, fields.variance_K2)


def payload(stamp_ns: int, fields: Fields | None) -> bytes:
    """Payload of a topic with contents ``fields`` stamped ``stamp_ns`` (ns): a JointState, a
    WrenchStamped or a Temperature (:func:`joint_state_payload`, :func:`wrench_payload`,
    :func:`temperature_payload`), a Clock for ``None``."""
    if fields is None:
        return encode_clock(stamp_ns)
    if isinstance(fields, JointFields):
        return joint_state_payload(stamp_ns, fields)
    if isinstance(fields, TemperatureFields):
        return temperature_payload(stamp_ns, fields)
    return wrench_payload(stamp_ns, fields)


def payload_floats(fields: Fields) -> tuple[tuple[int, Any], ...]:
    """``(byte offset, value)`` of every float64 in the payload of contents ``fields``, in payload
    order: a JointState's position, velocity and effort values, a WrenchStamped's force and
    torque (x, y, z each, the zeros :func:`wrench_payload` adds included), a Temperature's
    temperature and variance.

    The values are taken from ``fields`` as they are, so contents whose entries stand for
    values still to be computed tell where each of those values will lie.
    """
    runs: tuple[Float64Run, ...]
    if isinstance(fields, JointFields):
        arrays = tuple(getattr(fields, name) for name in JOINT_STATE_ARRAYS)
        runs = _joint_state_encoder(fields.names).float64_runs(tuple(len(array) for array in arrays))
        values = tuple(value for array in arrays for value in array)
    elif isinstance(fields, TemperatureFields):
        runs = _temperature_encoder(fields.frame_id).float64_runs()
        values = (fields.temperature_C, fields.variance_K2)
    else:
        force, torque = _wrench_vectors(fields)
        runs = _wrench_encoder(fields.frame_id).float64_runs()
        values = (*force, *torque)
    offsets = tuple(run.offset + 8 * i for run in runs for i in range(run.count))
    return tuple(zip(offsets, values, strict=True))


@lru_cache(maxsize=64)
def _float64s_struct(count: int) -> struct.Struct:
    """Struct of ``count`` little-endian float64 values."""
    return struct.Struct(f"<{count}d")


def _check_encapsulation(data: bytes | memoryview) -> None:
    """ValueError unless ``data`` starts with :data:`ENCAPSULATION`."""
    if data[:_HEADER_SIZE] != ENCAPSULATION:
        raise ValueError(f"unsupported CDR encapsulation {bytes(data[:_HEADER_SIZE]).hex()}")


def _string(data: bytes | memoryview, offset: int) -> tuple[str, int]:
    """String whose length field is at absolute ``offset``; the string and the offset after it."""
    offset += -offset % 4
    (length,) = _UINT32.unpack_from(data, offset)
    start = offset + _UINT32.size
    raw = data[start:start + length]
    if len(raw) != length or (length and raw[-1]):
        raise ValueError(f"CDR string of {length} bytes at byte {start} is cut or unterminated")
    return str(raw[:-1], "utf-8"), start + length


def _count(data: bytes | memoryview, offset: int) -> tuple[int, int]:
    """Element count of the sequence at absolute ``offset`` (4-aligned first); it and the offset after it."""
    offset += -offset % 4
    (count,) = _UINT32.unpack_from(data, offset)
    return count, offset + _UINT32.size


def _float64s(data: bytes | memoryview, offset: int) -> tuple[tuple[float, ...], int]:
    """float64 sequence whose count is at absolute ``offset``; its values and the offset after it."""
    offset += -offset % 4
    (count,) = _UINT32.unpack_from(data, offset)
    offset += _UINT32.size
    if not count:
        return (), offset
    offset += _padding(offset, 8)
    compiled = _float64s_struct(count)
    return compiled.unpack_from(data, offset), offset + compiled.size


class _Malformed:
    """Context that reports any failure while decoding a ``kind`` payload as one ValueError."""

    __slots__ = ("kind",)

    def __init__(self, kind: str) -> None:
        self.kind = kind

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, _tb: object) -> bool:
        if exc_type is not None and issubclass(exc_type, (struct.error, ValueError)):
            raise ValueError(f"{self.kind} payload does not decode: {exc}") from exc
        return False


_JOINT_STATE_MALFORMED = _Malformed("JointState")
_WRENCH_MALFORMED = _Malformed("WrenchStamped")
_TEMPERATURE_MALFORMED = _Malformed("Temperature")
_CLOCK_MALFORMED = _Malformed("Clock")


class JointStateDecoder:
    """Decoder of the JointState messages of one topic.

    Frame id and names are parsed once and reused while the bytes that hold them repeat, so a
    topic with fixed names decodes at the cost of its three arrays.
    """

    __slots__ = ("_frame_id", "_names", "_prefix")

    def __init__(self) -> None:
        self._prefix: bytes | None = None
        self._frame_id = ""
        self._names: tuple[str, ...] = ()

    def _parse_prefix(self, data: bytes | memoryview) -> int:
        """Parse frame id and names, remember their bytes; the offset after them."""
        self._frame_id, offset = _string(data, _FRAME_OFFSET)
        count, offset = _count(data, offset)
        names = []
        for _ in range(count):
            name, offset = _string(data, offset)
            names.append(name)
        self._names = tuple(names)
        self._prefix = bytes(data[_FRAME_OFFSET:offset])
        return offset

    def __call__(self, data: bytes | memoryview) -> JointStateValues:
        """Fields of one payload; ValueError if it is malformed."""
        with _JOINT_STATE_MALFORMED:
            _check_encapsulation(data)
            sec, nanosec = _STAMP.unpack_from(data, _HEADER_SIZE)
            prefix = self._prefix
            offset = _FRAME_OFFSET + len(prefix) if prefix is not None else 0
            if prefix is None or data[_FRAME_OFFSET:offset] != prefix:
                offset = self._parse_prefix(data)
            position, offset = _float64s(data, offset)
            velocity, offset = _float64s(data, offset)
            effort, offset = _float64s(data, offset)
            return JointStateValues(
                sec * _NS_PER_S + nanosec, self._frame_id, self._names, position, velocity, effort
            )


def stamp_ns_of(data: bytes | memoryview) -> int:
    """Stamp (ns) of any contract payload, read without checking the rest: every one starts with
    a builtin_interfaces/Time right after the CDR header (:data:`STAMP_OFFSET`)."""
    sec, nanosec = _STAMP.unpack_from(data, STAMP_OFFSET)
    return sec * _NS_PER_S + nanosec


def decode_joint_state(data: bytes | memoryview) -> JointStateValues:
    """Fields of a ``sensor_msgs/msg/JointState`` payload; ValueError if it is malformed."""
    return JointStateDecoder()(data)


def _framed_float64s(data: bytes | memoryview, count: int) -> tuple[int, str, tuple[float, ...]]:
    """Stamp (ns), frame id and the ``count`` float64 values of a payload that is a header followed
    by float64 values only (a WrenchStamped, a Temperature)."""
    _check_encapsulation(data)
    sec, nanosec = _STAMP.unpack_from(data, _HEADER_SIZE)
    frame_id, offset = _string(data, _FRAME_OFFSET)
    return sec * _NS_PER_S + nanosec, frame_id, _float64s_struct(count).unpack_from(data, offset + _padding(offset, 8))


def decode_wrench_stamped(data: bytes | memoryview) -> WrenchValues:
    """Fields of a ``geometry_msgs/msg/WrenchStamped`` payload; ValueError if it is malformed."""
    with _WRENCH_MALFORMED:
        stamp_ns, frame_id, values = _framed_float64s(data, 6)
        return WrenchValues(stamp_ns, frame_id, values[:3], values[3:])


def decode_temperature(data: bytes | memoryview) -> TemperatureValues:
    """Fields of a ``sensor_msgs/msg/Temperature`` payload; ValueError if it is malformed."""
    with _TEMPERATURE_MALFORMED:
        stamp_ns, frame_id, (temperature_C, variance_K2) = _framed_float64s(data, 2)
        return TemperatureValues(stamp_ns, frame_id, temperature_C, variance_K2)


def decode_clock(data: bytes | memoryview) -> int:
    """Stamp (ns) of a ``rosgraph_msgs/msg/Clock`` payload; ValueError if it is malformed."""
    with _CLOCK_MALFORMED:
        _check_encapsulation(data)
        sec, nanosec = _STAMP.unpack_from(data, _HEADER_SIZE)
        return sec * _NS_PER_S + nanosec


def decoder(msg_type: str) -> Callable[[bytes | memoryview], Any] | None:
    """A decoder of the payloads of one topic of the contract's ``msg_type`` (a
    :class:`JointStateDecoder` keeps state of its own, so each topic gets a new one): it gives
    :class:`JointStateValues`, :class:`WrenchValues`, :class:`TemperatureValues` or the stamp (ns)
    of a Clock; None for a type outside the contract."""
    if msg_type == t.JOINT_STATE:
        return JointStateDecoder()
    return {t.WRENCH_STAMPED: decode_wrench_stamped, t.TEMPERATURE: decode_temperature,
            t.CLOCK_MSG: decode_clock}.get(msg_type)


class DiagnosticValues(NamedTuple):
    """One ``diagnostic_msgs/msg/DiagnosticStatus`` in a ``DiagnosticArray`` stamped ``stamp_ns``:
    level (0 OK, 1 WARN, 2 ERROR, 3 STALE), name, message, hardware id and key/value pairs."""

    stamp_ns: int
    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


_DIAGNOSTIC_MALFORMED = _Malformed("DiagnosticArray")


def encode_diagnostic(diagnostic: DiagnosticValues, frame_id: str = "") -> bytes:
    """Payload of a ``diagnostic_msgs/msg/DiagnosticArray`` holding the one status ``diagnostic``."""
    sec, nanosec = divmod(diagnostic.stamp_ns, _NS_PER_S)
    out = bytearray(ENCAPSULATION + _STAMP.pack(sec, nanosec))

    def uint32(value: int) -> None:
        out.extend(bytes(_padding(len(out), 4)) + _UINT32.pack(value))

    def string(text: str) -> None:
        if "\x00" in text:
            raise ValueError(f"a CDR string cannot contain NUL: {text!r}")
        raw = text.encode("utf-8") + b"\x00"
        uint32(len(raw))
        out.extend(raw)

    string(frame_id)
    uint32(1)
    out.append(diagnostic.level)
    for text in (diagnostic.name, diagnostic.message, diagnostic.hardware_id):
        string(text)
    uint32(len(diagnostic.values))
    for key, value in diagnostic.values:
        string(key)
        string(value)
    return bytes(out)


def decode_diagnostic(data: bytes | memoryview) -> DiagnosticValues:
    """The first status of a ``diagnostic_msgs/msg/DiagnosticArray`` payload; ValueError if it is
    malformed or holds no status."""
    with _DIAGNOSTIC_MALFORMED:
        _check_encapsulation(data)
        sec, nanosec = _STAMP.unpack_from(data, _HEADER_SIZE)
        _frame, offset = _string(data, _FRAME_OFFSET)
        count, offset = _count(data, offset)
        if count < 1:
            raise ValueError("no status in the array")
        (level,) = struct.unpack_from("<B", data, offset)
        name, offset = _string(data, offset + 1)
        message, offset = _string(data, offset)
        hardware_id, offset = _string(data, offset)
        n_values, offset = _count(data, offset)
        values = []
        for _ in range(n_values):
            key, offset = _string(data, offset)
            value, offset = _string(data, offset)
            values.append((key, value))
        return DiagnosticValues(sec * _NS_PER_S + nanosec, level, name, message, hardware_id, tuple(values))
