"""ck_contract.cdr against rclpy (the wire format of the graph) and rosbags (an independent CDR).

rclpy's ``serialize_message`` leaves alignment padding uninitialised and sizes its buffer by
rmw_fastrtps' estimate, so its bytes are compared where they carry data: rclpy must read the
message back from ours unchanged, ours may differ from its bytes only where it does not read
(and there ours is zero), and ours must equal rosbags' zero-padded serialisation exactly.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np
import pytest
import rclpy.serialization
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Header

from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.records import JointFields, TemperatureFields, WrenchFields

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
RB = TYPESTORE.types
NS_PER_S = 1_000_000_000

stamps_ns = st.integers(-(2**31) * NS_PER_S, (2**31 - 1) * NS_PER_S + NS_PER_S - 1)
ros_strings = st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=13)
floats = st.floats(width=64, allow_nan=True, allow_infinity=True)
arrays = st.lists(floats, max_size=6)
vectors = st.tuples(floats, floats, floats)


def bits(values: Sequence[float]) -> bytes:
    """Bit pattern of float64 values: compares NaN payloads and signed zeros exactly."""
    return struct.pack(f"<{len(values)}d", *values)


def rclpy_time(stamp_ns: int) -> Time:
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def rb_header(stamp_ns: int, frame_id: str) -> object:
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return RB["std_msgs/msg/Header"](stamp=RB["builtin_interfaces/msg/Time"](sec, nanosec), frame_id=frame_id)


def assert_matches_rclpy(ours: bytes, theirs: bytes) -> None:
    """Where ``ours`` differs from rclpy's buffer it is zero: padding rclpy leaves uninitialised."""
    assert len(theirs) >= len(ours)
    assert all(mine == 0 for mine, other in zip(ours, theirs, strict=False) if mine != other)


def joint_state(stamp_ns: int, frame_id: str, names: list[str], p: list[float], v: list[float], e: list[float]):
    msg = JointState(header=Header(stamp=rclpy_time(stamp_ns), frame_id=frame_id), name=names)
    msg.position, msg.velocity, msg.effort = p, v, e
    return msg


@settings(max_examples=300, deadline=None)
@given(stamps_ns, ros_strings, st.lists(ros_strings, max_size=5), arrays, arrays, arrays)
def test_joint_state_is_rclpy_cdr(stamp_ns, frame_id, names, position, velocity, effort):
    ours = cdr.JointStateEncoder(frame_id, names).encode(stamp_ns, position, velocity, effort)
    theirs = rclpy.serialization.serialize_message(joint_state(stamp_ns, frame_id, names, position, velocity, effort))

    back = rclpy.serialization.deserialize_message(ours, JointState)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(stamp_ns, NS_PER_S)
    assert (back.header.frame_id, list(back.name)) == (frame_id, names)
    assert [bits(back.position), bits(back.velocity), bits(back.effort)] == [
        bits(position), bits(velocity), bits(effort)
    ]
    assert_matches_rclpy(ours, theirs)

    rb_msg = RB["sensor_msgs/msg/JointState"](
        header=rb_header(stamp_ns, frame_id), name=names,
        position=np.array(position, dtype=np.float64), velocity=np.array(velocity, dtype=np.float64),
        effort=np.array(effort, dtype=np.float64),
    )
    assert ours == bytes(TYPESTORE.serialize_cdr(rb_msg, t.JOINT_STATE))

    for data in (ours, theirs):
        values = cdr.decode_joint_state(data)
        assert (values.stamp_ns, values.frame_id, values.names) == (stamp_ns, frame_id, tuple(names))
        assert [bits(values.position), bits(values.velocity), bits(values.effort)] == [
            bits(position), bits(velocity), bits(effort)
        ]


@settings(max_examples=200, deadline=None)
@given(stamps_ns, ros_strings, vectors, vectors)
def test_wrench_stamped_is_rclpy_cdr(stamp_ns, frame_id, force, torque):
    ours = cdr.WrenchStampedEncoder(frame_id).encode(stamp_ns, force, torque)
    msg = WrenchStamped(
        header=Header(stamp=rclpy_time(stamp_ns), frame_id=frame_id),
        wrench=Wrench(force=Vector3(x=force[0], y=force[1], z=force[2]),
                      torque=Vector3(x=torque[0], y=torque[1], z=torque[2])),
    )
    theirs = rclpy.serialization.serialize_message(msg)

    back = rclpy.serialization.deserialize_message(ours, WrenchStamped)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(stamp_ns, NS_PER_S)
    assert back.header.frame_id == frame_id
    w = back.wrench
    assert bits([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]) == bits([*force, *torque])
    assert_matches_rclpy(ours, theirs)

    v3 = RB["geometry_msgs/msg/Vector3"]
    rb_wrench = RB["geometry_msgs/msg/Wrench"](force=v3(*force), torque=v3(*torque))
    rb_msg = RB["geometry_msgs/msg/WrenchStamped"](header=rb_header(stamp_ns, frame_id), wrench=rb_wrench)
    assert ours == bytes(TYPESTORE.serialize_cdr(rb_msg, t.WRENCH_STAMPED))

    for data in (ours, theirs):
        values = cdr.decode_wrench_stamped(data)
        assert (values.stamp_ns, values.frame_id) == (stamp_ns, frame_id)
        assert bits([*values.force_N, *values.torque_Nm]) == bits([*force, *torque])


@settings(max_examples=200, deadline=None)
@given(stamps_ns, ros_strings, floats, floats)
def test_temperature_is_rclpy_cdr(stamp_ns, frame_id, temperature_C, variance_K2):
    ours = cdr.TemperatureEncoder(frame_id).encode(stamp_ns, temperature_C, variance_K2)
    msg = Temperature(header=Header(stamp=rclpy_time(stamp_ns), frame_id=frame_id), temperature=temperature_C,
                      variance=variance_K2)
    theirs = rclpy.serialization.serialize_message(msg)

    back = rclpy.serialization.deserialize_message(ours, Temperature)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(stamp_ns, NS_PER_S)
    assert back.header.frame_id == frame_id
    assert bits([back.temperature, back.variance]) == bits([temperature_C, variance_K2])
    assert_matches_rclpy(ours, theirs)

    rb_msg = RB["sensor_msgs/msg/Temperature"](header=rb_header(stamp_ns, frame_id), temperature=temperature_C,
                                               variance=variance_K2)
    assert ours == bytes(TYPESTORE.serialize_cdr(rb_msg, t.TEMPERATURE))

    for data in (ours, theirs):
        values = cdr.decode_temperature(data)
        assert (values.stamp_ns, values.frame_id) == (stamp_ns, frame_id)
        assert bits([values.temperature_C, values.variance_K2]) == bits([temperature_C, variance_K2])


@settings(max_examples=200, deadline=None)
@given(stamps_ns)
def test_clock_is_rclpy_cdr(stamp_ns):
    ours = cdr.encode_clock(stamp_ns)
    theirs = rclpy.serialization.serialize_message(Clock(clock=rclpy_time(stamp_ns)))
    assert ours == theirs  # no padding: every byte is defined
    rb_msg = RB["rosgraph_msgs/msg/Clock"](clock=RB["builtin_interfaces/msg/Time"](*divmod(stamp_ns, NS_PER_S)))
    assert ours == bytes(TYPESTORE.serialize_cdr(rb_msg, t.CLOCK_MSG))
    assert cdr.decode_clock(ours) == stamp_ns


def test_plant_state_bytes_are_fixed():
    """The plant's JointState as the wire carries it, byte by byte (zero padding)."""
    data = cdr.JointStateEncoder("", t.PLANT_JOINTS).encode(1_500_000_000, (1.0,) * 4, (2.0,) * 4, (0.5,) * 4)
    expected = (
        "00010000" "01000000" "0065cd1d" "01000000" "00000000"  # header, sec 1, nanosec 5e8, frame ""
        "04000000"  # 4 names
        "0d000000" "6d61737465725f6d6f746f7200" "000000"  # "master_motor", pad 3
        "0c000000" "736c6176655f6d6f746f7200"  # "slave_motor"
        "09000000" "636172726961676500" "000000"  # "carriage", pad 3
        "0f000000" "63617272696167655f7363616c6500" "00"  # "carriage_scale", pad 1
        "04000000" + "000000000000f03f" * 4  # positions: already 8-aligned
        + "04000000" "00000000" + "0000000000000040" * 4  # velocities: pad 4
        + "04000000" "00000000" + "000000000000e03f" * 4  # efforts: pad 4
    )
    assert data.hex() == expected


def test_empty_float64_sequences_take_no_padding():
    """An empty float64 sequence is its count only; the next count follows at once."""
    data = cdr.JointStateEncoder("ab", ["x"]).encode(0, (), (), (3.0,))
    # body offsets: stamp 0, "ab" 8 (pad 1), 1 name 16, "x" 20 (pad 2), counts 0 0 1 at 28 32 36, 3.0 at 40
    assert len(data) == 4 + 48
    assert data[4 + 36:4 + 48] == struct.pack("<Id", 1, 3.0)
    assert cdr.decode_joint_state(data).effort == (3.0,)
    back = rclpy.serialization.deserialize_message(data, JointState)
    assert list(back.effort) == [3.0] and not back.position and not back.velocity


def test_decoder_reuses_names_and_follows_changes():
    decode = cdr.JointStateDecoder()
    first = decode(cdr.JointStateEncoder("f", ["a", "b"]).encode(1, (1.0, 2.0)))
    again = decode(cdr.JointStateEncoder("f", ["a", "b"]).encode(2, (3.0, 4.0)))
    other = decode(cdr.JointStateEncoder("f", ["a", "c"]).encode(3, (5.0, 6.0)))
    assert again.names is first.names and again.position == (3.0, 4.0)
    assert other.names == ("a", "c") and other.stamp_ns == 3


@pytest.mark.parametrize(
    ("decode", "data"),
    [
        (cdr.decode_clock, b""),
        (cdr.decode_clock, b"\x00\x00\x00\x00" + bytes(8)),  # big endian encapsulation
        (cdr.decode_joint_state, cdr.JointStateEncoder("f", ["a"]).encode(0, (1.0,))[:-1]),
        (cdr.decode_joint_state, cdr.encode_clock(0) + b"\xff\xff\xff\x7f"),  # string longer than the payload
        (cdr.decode_joint_state, cdr.encode_clock(0) + b"\x02\x00\x00\x00ab"),  # string without its NUL
        (cdr.decode_joint_state, cdr.encode_clock(0) + b"\x02\x00\x00\x00\xff\x00\x00\x00" + bytes(16)),  # not UTF-8
        (cdr.decode_wrench_stamped, cdr.WrenchStampedEncoder("f").encode(0, (1, 2, 3), (4, 5, 6))[:60]),
        (cdr.decode_temperature, cdr.TemperatureEncoder("f").encode(0, 20.0, 0.1)[:-1]),
    ],
)
def test_malformed_payloads_raise_value_error(decode, data):
    with pytest.raises(ValueError, match="does not decode"):
        decode(data)


def test_strings_with_nul_are_refused():
    with pytest.raises(ValueError, match="NUL"):
        cdr.JointStateEncoder("", ["a\x00b"])


def test_stamp_split_follows_ros_time():
    """Negative stamps keep 0 <= nanosec < 1e9, as builtin_interfaces/Time requires."""
    back = rclpy.serialization.deserialize_message(cdr.encode_clock(-1), Clock)
    assert (back.clock.sec, back.clock.nanosec) == (-1, NS_PER_S - 1)
    assert math.isclose(cdr.decode_clock(cdr.encode_clock(-1_700_000_000)) / NS_PER_S, -1.7)


@given(stamp_ns=st.integers(0, 2**40), names=st.lists(ros_strings, max_size=4), position=arrays, velocity=arrays,
       effort=arrays, frame_id=ros_strings, force_x=floats, variance=floats)
@settings(max_examples=60, deadline=None)
def test_payload_floats_say_where_each_value_of_the_contents_lies(stamp_ns, names, position, velocity, effort,
                                                                  frame_id, force_x, variance):
    joints = JointFields(tuple(names), tuple(position), tuple(velocity), tuple(effort))
    wrench = WrenchFields(frame_id, force_x)
    temperature = TemperatureFields(frame_id, force_x, variance)
    assert cdr.payload(stamp_ns, joints) == cdr.joint_state_payload(stamp_ns, joints)
    assert cdr.payload(stamp_ns, wrench) == cdr.wrench_payload(stamp_ns, wrench)
    assert cdr.payload(stamp_ns, temperature) == cdr.temperature_payload(stamp_ns, temperature)
    assert cdr.payload(stamp_ns, None) == cdr.encode_clock(stamp_ns)
    for fields, values in ((joints, (*position, *velocity, *effort)), (wrench, (force_x, 0.0, 0.0, 0.0, 0.0, 0.0)),
                           (temperature, (force_x, variance))):
        data = cdr.payload(stamp_ns, fields)
        found = cdr.payload_floats(fields)
        assert bits([value for _, value in found]) == bits(values)
        assert bits([struct.unpack_from("<d", data, offset)[0] for offset, _ in found]) == bits(values)
        assert len({offset for offset, _ in found}) == len(found)
        assert all(cdr.STAMP_OFFSET + 8 <= offset <= len(data) - 8 for offset, _ in found)


def test_payload_floats_keep_entries_that_stand_for_values_to_come():
    marker = object()
    (offset_x, x), *zeros = cdr.payload_floats(WrenchFields(t.FRAME_CARRIAGE, marker))
    assert x is marker and [value for _, value in zeros] == [0.0] * 5
    assert offset_x == cdr.WrenchStampedEncoder(t.FRAME_CARRIAGE).float64_runs()[0].offset


@settings(max_examples=200, deadline=None)
@given(stamps_ns, ros_strings, st.lists(ros_strings, max_size=3), arrays, vectors)
def test_stamp_of_any_payload_is_its_decoded_stamp(stamp_ns, frame_id, names, position, force):
    joints = cdr.JointStateEncoder(frame_id, names).encode(stamp_ns, position, position, position)
    wrench = cdr.WrenchStampedEncoder(frame_id).encode(stamp_ns, force, force)
    temperature = cdr.TemperatureEncoder(frame_id).encode(stamp_ns, *force[:2])
    clock = cdr.encode_clock(stamp_ns)
    assert cdr.stamp_ns_of(joints) == cdr.decode_joint_state(joints).stamp_ns == stamp_ns
    assert cdr.stamp_ns_of(wrench) == cdr.decode_wrench_stamped(wrench).stamp_ns == stamp_ns
    assert cdr.stamp_ns_of(temperature) == cdr.decode_temperature(temperature).stamp_ns == stamp_ns
    assert cdr.stamp_ns_of(clock) == stamp_ns


def test_diagnostic_array_bytes_are_rclpys() -> None:
    """encode_diagnostic gives the stream rclpy serialises; decode_diagnostic reads rclpy's bytes."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import deserialize_message, serialize_message

    values = cdr.DiagnosticValues(1_234_567_890_123, 1, "ckdrive/pacing", "3 misses", "hw", (("a", "1"), ("bc", "")))
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1234, 567_890_123
    msg.status = [DiagnosticStatus(level=b"\x01", name="ckdrive/pacing", message="3 misses", hardware_id="hw",
                                   values=[KeyValue(key="a", value="1"), KeyValue(key="bc", value="")])]
    ours = cdr.encode_diagnostic(values)
    assert deserialize_message(ours, DiagnosticArray) == msg
    assert cdr.decode_diagnostic(serialize_message(msg)) == values
    with pytest.raises(ValueError, match="DiagnosticArray"):
        cdr.decode_diagnostic(ours[:-3])
