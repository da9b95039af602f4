"""ck_analysis.bag.read_bag: round trip, and bags cut or damaged anywhere.

Whatever is wrong with a bag, read_bag raises only BagError (BagTruncated included), and only
when no complete message precedes the damage; otherwise it reports the bag as truncated and
returns exactly the messages written before the damage, in order.
"""

from __future__ import annotations

import io
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from ck_analysis.bag import BagData, ClockSeries, JointStateSeries, TemperatureSeries, WrenchSeries, read_bag
from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.errors import BagError, BagTruncated
from ck_drive.bag_writer import BagWriter

STEPS = 400
PERIOD_NS = 1_000_000
CHUNK_BYTES = 8192
METADATA = {"ckdrive": {"drive": "dual"}}
STATUS = {"complete": "true", "reason": "", "steps": str(STEPS)}
PLANT = "/ck/plant/joint_states"
ERRORS = "/ck/plant/error_sources"
FORCE = "/ck/injector/cutting_force"
BED = "/ck/plant/bed_temperature"
ORDER = ("/clock", PLANT, ERRORS, FORCE, BED)
"""Topics in the order each step writes them."""
TYPES = (t.CLOCK_MSG, t.JOINT_STATE, t.JOINT_STATE, t.WRENCH_STAMPED, t.TEMPERATURE)
DAMAGE = settings(max_examples=120, deadline=None)


@dataclass(frozen=True)
class Written:
    """A bag and the arrays it was written from."""

    path: Path
    data: bytes
    stamps_ns: np.ndarray
    plant: np.ndarray  # [steps, field (position, velocity, effort), joint]
    errors: np.ndarray  # [steps, source]: positions only, velocity and effort left empty
    force: np.ndarray  # [steps, (force, torque), xyz]
    bed: np.ndarray  # [steps, (temperature, variance)]
    chunk_ends: list[tuple[int, int]]  # (offset after a chunk record, messages in it and all before it)

    def __repr__(self) -> str:
        return f"Written({self.path.name}, {len(self.data)} bytes)"


def chunk_ends(data: bytes) -> list[tuple[int, int]]:
    stream = io.BytesIO(data)
    ends, total = [], 0
    for index in make_reader(stream).get_summary().chunk_indexes:
        stream.seek(index.chunk_start_offset + 9)  # past opcode and record length
        total += sum(isinstance(r, Message) for r in breakup_chunk(Chunk.read(ReadDataStream(stream))))
        ends.append((index.chunk_start_offset + index.chunk_length, total))
    return ends


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Written:
    """A bag of STEPS steps in small chunks: clock, plant state, error sources, cutting force, bed temperature."""
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    rng = np.random.default_rng(3)
    stamps = np.arange(STEPS, dtype=np.int64) * PERIOD_NS
    plant, force = rng.normal(size=(STEPS, 3, 4)), rng.normal(size=(STEPS, 2, 3))
    errors = rng.normal(size=(STEPS, len(t.ERROR_SOURCES)))
    bed = rng.normal(size=(STEPS, 2)) + np.array([20.0, 0.0])
    bed_enc = cdr.TemperatureEncoder(t.BED_THERMOMETER)
    plant_enc = cdr.JointStateEncoder("", t.PLANT_JOINTS)
    errors_enc = cdr.JointStateEncoder("", t.ERROR_SOURCES)
    force_enc = cdr.WrenchStampedEncoder(t.FRAME_CARRIAGE)
    writer = BagWriter(path, metadata=METADATA, chunk_size_bytes=CHUNK_BYTES)
    for topic, msg_type in zip(ORDER, TYPES, strict=True):
        writer.add_topic(topic, msg_type)
    for k, ns in enumerate(stamps.tolist()):
        writer.write("/clock", ns, cdr.encode_clock(ns))
        writer.write(PLANT, ns, plant_enc.encode(ns, *plant[k].tolist()))
        writer.write(ERRORS, ns, errors_enc.encode(ns, errors[k].tolist()))
        writer.write(FORCE, ns, force_enc.encode(ns, *force[k].tolist()))
        writer.write(BED, ns, bed_enc.encode(ns, *bed[k].tolist()))
    writer.close(STATUS)
    data = path.read_bytes()
    return Written(path, data, stamps, plant, errors, force, bed, chunk_ends(data))


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The file the damage tests overwrite, example after example."""
    return tmp_path_factory.mktemp("damaged") / "run.mcap"


def assert_prefix(bag: BagData, w: Written) -> int:
    """The topics hold exactly the first M messages written, in order; returns M."""
    m = sum(len(series.stamp_ns) for series in bag.topics.values())
    counts = Counter(ORDER[i % len(ORDER)] for i in range(m))
    for topic in ORDER:
        n = counts[topic]
        series = bag.topics.get(topic)
        if n == 0:
            assert series is None or len(series.stamp_ns) == 0
            continue
        np.testing.assert_array_equal(series.stamp_ns, w.stamps_ns[:n])
        if topic == PLANT:
            for i, field in enumerate((series.position, series.velocity, series.effort)):
                np.testing.assert_array_equal(field, w.plant[:n, i])
        elif topic == ERRORS:
            np.testing.assert_array_equal(series.position, w.errors[:n])
        elif topic == FORCE:
            np.testing.assert_array_equal(series.force, w.force[:n, 0])
            np.testing.assert_array_equal(series.torque, w.force[:n, 1])
        elif topic == BED:
            np.testing.assert_array_equal(series.temperature_C, w.bed[:n, 0])
            np.testing.assert_array_equal(series.variance_K2, w.bed[:n, 1])
    return m


def read_damaged(scratch: Path, data: bytes, w: Written) -> BagData | None:
    """read_bag of damaged ``data``: a truncated prefix, or None when it raised BagError,
    which it may only do when the damage lies in or before the first chunk."""
    scratch.write_bytes(data)
    try:
        bag = read_bag(scratch)
    except BagError:
        assert not data.startswith(w.data[: w.chunk_ends[0][0]])
        return None
    assert bag.truncated
    assert bag.problem.endswith(f"analysed the first {assert_prefix(bag, w)} complete messages")
    return bag


def test_round_trip(written):
    bag = read_bag(written.path)
    assert (bag.truncated, bag.problem) == (False, None)
    assert bag.metadata == {**METADATA, "run_status": STATUS}
    assert list(bag.topics) == list(ORDER)
    assert assert_prefix(bag, written) == STEPS * len(ORDER)
    clock, plant, errors, force, bed = (bag.topics[topic] for topic in ORDER)
    assert isinstance(clock, ClockSeries) and isinstance(plant, JointStateSeries) and isinstance(force, WrenchSeries)
    assert isinstance(bed, TemperatureSeries)
    assert clock.stamp_ns.dtype == plant.stamp_ns.dtype == force.stamp_ns.dtype == bed.stamp_ns.dtype == np.int64
    assert (plant.names, errors.names, force.frame_id) == (t.PLANT_JOINTS, t.ERROR_SOURCES, t.FRAME_CARRIAGE)
    assert bed.frame_id == t.BED_THERMOMETER and bed.temperature_C.shape == bed.variance_K2.shape == (STEPS,)
    assert plant.position.shape == (STEPS, 4) and force.torque.shape == (STEPS, 3)
    assert errors.velocity.shape == (STEPS, len(t.ERROR_SOURCES))
    assert np.isnan(errors.velocity).all() and np.isnan(errors.effort).all()


def test_joint_gives_views_of_one_column(written):
    plant = read_bag(written.path).topics[PLANT]
    position, velocity, effort = plant.joint(t.CARRIAGE)
    column = t.PLANT_JOINTS.index(t.CARRIAGE)
    np.testing.assert_array_equal(velocity, written.plant[:, 1, column])
    assert all(np.shares_memory(view, whole) for view, whole in
               ((position, plant.position), (velocity, plant.velocity), (effort, plant.effort)))
    with pytest.raises(BagError, match="no joint 'spindle'"):
        plant.joint("spindle")


def test_a_bag_has_many_chunks(written):
    assert len(written.chunk_ends) > 10


@DAMAGE
@given(st.data())
def test_cut_anywhere(written, scratch, data):
    cut = data.draw(st.integers(0, len(written.data) - 1))
    bag = read_damaged(scratch, written.data[:cut], written)
    if bag is not None:
        assert "truncated" in bag.problem


def test_cut_at_every_chunk_boundary(written, scratch):
    """A cut right after a chunk keeps that chunk; a cut one byte earlier loses it."""
    before = 0
    for end, messages in written.chunk_ends:
        for cut, expected in ((end - 1, before), (end, messages)):
            scratch.write_bytes(written.data[:cut])
            if expected == 0:
                with pytest.raises(BagTruncated, match="no complete message"):
                    read_bag(scratch)
                continue
            bag = read_bag(scratch)
            assert bag.truncated and assert_prefix(bag, written) == expected
            assert bag.problem == (
                f"bag ends at byte {cut} before its footer: truncated; analysed the first {expected} complete messages"
            )
        before = messages


def test_cut_in_the_summary_keeps_every_message(written, scratch):
    summary_start = len(written.data) - 8 - 29 - 200
    bag = read_damaged(scratch, written.data[:summary_start], written)
    assert assert_prefix(bag, written) == STEPS * len(ORDER)
    assert bag.metadata["run_status"] == STATUS


@DAMAGE
@given(st.data())
def test_flipped_bit_anywhere(written, scratch, data):
    offset = data.draw(st.integers(0, len(written.data) - 1))
    damaged = bytearray(written.data)
    damaged[offset] ^= 1 << data.draw(st.integers(0, 7))
    read_damaged(scratch, bytes(damaged), written)


@DAMAGE
@given(st.data())
def test_overwritten_span_anywhere(written, scratch, data):
    offset = data.draw(st.integers(0, len(written.data) - 1))
    junk = data.draw(st.binary(min_size=1, max_size=64))
    damaged = written.data[:offset] + junk + written.data[offset + len(junk):]
    if damaged != written.data:
        read_damaged(scratch, damaged[: len(written.data)], written)


def test_part_file_of_an_unfinished_run_is_read(written, tmp_path):
    (tmp_path / "run.mcap.part").write_bytes(written.data[: written.chunk_ends[2][0]])
    for path in (tmp_path / "run.mcap", tmp_path / "run.mcap.part"):
        bag = read_bag(path)
        assert bag.truncated and assert_prefix(bag, written) == written.chunk_ends[2][1]
    assert "run.mcap.part" in read_bag(tmp_path / "run.mcap").problem


@pytest.mark.parametrize(
    ("content", "error", "match"),
    [
        (None, BagError, "does not exist"),
        (b"", BagTruncated, "inside its magic"),
        (b"\x89MC", BagTruncated, "inside its magic"),
        (b"not a bag at all", BagError, r"not an MCAP file \(its first 8 bytes .*\); allowed: an MCAP bag"),
    ],
)
def test_unreadable_files(tmp_path, content, error, match):
    path = tmp_path / "x.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(error, match=match):
        read_bag(path)


def test_a_folder_is_no_bag(tmp_path):
    with pytest.raises(BagError, match="cannot read bag"):
        read_bag(tmp_path)


def write_joint_states(path: Path, encoders: list[tuple[str, list[str], tuple]]) -> None:
    writer = BagWriter(path, metadata={})
    writer.add_topic("js", t.JOINT_STATE)
    for k, (frame, names, arrays) in enumerate(encoders):
        writer.write("js", k, cdr.JointStateEncoder(frame, names).encode(k, *arrays))
    writer.close(STATUS)


def test_joint_names_must_stay_constant(tmp_path):
    write_joint_states(tmp_path / "b.mcap", [("", ["a"], ((1.0,),)), ("", ["b"], ((2.0,),))])
    with pytest.raises(BagError, match="'js': joint names varies"):
        read_bag(tmp_path / "b.mcap")


def test_a_field_needs_one_value_per_joint_or_none(tmp_path):
    write_joint_states(tmp_path / "b.mcap", [("", ["a", "b"], ((1.0,),))])
    with pytest.raises(BagError, match="position has neither one value per joint"):
        read_bag(tmp_path / "b.mcap")


def test_wrench_frame_must_stay_constant(tmp_path):
    writer = BagWriter(tmp_path / "b.mcap", metadata={})
    writer.add_topic("w", t.WRENCH_STAMPED)
    for k, frame in enumerate(("a", "b")):
        writer.write("w", k, cdr.WrenchStampedEncoder(frame).encode(k, (1, 2, 3), (4, 5, 6)))
    writer.close(STATUS)
    with pytest.raises(BagError, match="frame id varies"):
        read_bag(tmp_path / "b.mcap")


def test_topics_of_other_types_are_skipped_and_empty_topics_kept(tmp_path):
    writer = BagWriter(tmp_path / "b.mcap", metadata={})
    writer.add_topic("chatter", "std_msgs/msg/String")
    writer.add_topic("/clock", t.CLOCK_MSG)
    writer.add_topic("js", t.JOINT_STATE)
    writer.write("chatter", 0, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00")
    writer.write("/clock", 5, cdr.encode_clock(5))
    writer.close(STATUS)
    bag = read_bag(tmp_path / "b.mcap")
    assert sorted(bag.topics) == ["/clock", "js"]
    assert bag.topics["/clock"].stamp_ns.tolist() == [5]
    assert bag.topics["js"].names == () and bag.topics["js"].position.shape == (0, 0)


@pytest.mark.parametrize("break_at", [0, 1, 37, 98])
def test_a_step_that_breaks_the_period_is_read_as_written(tmp_path, break_at):
    """Steps repeat one period of records, which the reader takes many at a time; a step that
    writes its topics in another order and a message of another size break it there."""
    steps = 100
    rng = np.random.default_rng(break_at)
    plant, errors = rng.normal(size=(steps, 3, 4)), rng.normal(size=(steps, len(t.ERROR_SOURCES)))
    plant_enc, errors_enc = cdr.JointStateEncoder("", t.PLANT_JOINTS), cdr.JointStateEncoder("", t.ERROR_SOURCES)
    writer = BagWriter(tmp_path / "b.mcap", metadata=METADATA)
    writer.add_topic(PLANT, t.JOINT_STATE)
    writer.add_topic(ERRORS, t.JOINT_STATE)
    for k in range(steps):
        messages = [(PLANT, plant_enc.encode(k, *plant[k].tolist())),
                    (ERRORS, errors_enc.encode(k, errors[k].tolist()))]
        if k == break_at:
            messages = [(ERRORS, errors_enc.encode(k, errors[k].tolist(), errors[k].tolist())), messages[0]]
        for topic, payload in messages:
            writer.write(topic, k, payload)
    writer.close(STATUS)
    bag = read_bag(tmp_path / "b.mcap")
    assert not bag.truncated
    np.testing.assert_array_equal(bag.topics[PLANT].position, plant[:, 0])
    np.testing.assert_array_equal(bag.topics[PLANT].effort, plant[:, 2])
    np.testing.assert_array_equal(bag.topics[ERRORS].position, errors)
    velocity = bag.topics[ERRORS].velocity
    np.testing.assert_array_equal(velocity[break_at], errors[break_at])
    assert np.isnan(np.delete(velocity, break_at, axis=0)).all()
    np.testing.assert_array_equal(bag.topics[ERRORS].stamp_ns, np.arange(steps))


@pytest.mark.parametrize("spec", t.TOPICS, ids=lambda spec: spec.name)
def test_every_contract_topic_is_read_a_block_at_once(spec):
    """The reader's fast path (a whole chunk's payloads as one numpy block) takes every topic the
    graph publishes; the message-by-message decoder is only for payloads it does not write back."""
    from ck_analysis.bag import _layout
    from ck_contract.records import ZERO_CONTENTS

    payload = cdr.payload(123_000_000, ZERO_CONTENTS[spec.name])
    assert _layout(spec.msg_type, payload, cdr.decoder(spec.msg_type)(payload)) is not None
