"""ck_drive.bag_writer: the MCAP file as mcap, rosbags and mcap_ros2 read it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability

from ck_analysis.bag import read_bag
from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.errors import BagError
from ck_drive.bag_writer import CHUNK_SIZE_BYTES, BagWriter, message_definition, offered_qos_yaml

STEPS = 1500
PERIOD_NS = 1_000_000
NAMESPACE = "/ck"
METADATA = {"ckdrive": {"scenario": "step", "params_yaml": "control:\n  period_s: 0.001\n"}, "empty": {}}
STATUS = {"complete": "true", "reason": "", "steps": str(STEPS)}
SHARE = Path(sys.prefix, "share")
RULE = "\n" + "=" * 80 + "\n"
QOS_YAML = """- history: keep_last
  depth: 1000
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def msg_text(package: str, name: str) -> str:
    return (SHARE / package / "msg" / f"{name}.msg").read_text()


TIME = "MSG: builtin_interfaces/Time\n" + msg_text("builtin_interfaces", "Time")
HEADER = "MSG: std_msgs/Header\n" + msg_text("std_msgs", "Header") + RULE + TIME
DEFINITIONS = {
    t.JOINT_STATE: msg_text("sensor_msgs", "JointState") + RULE + HEADER,
    t.WRENCH_STAMPED: msg_text("geometry_msgs", "WrenchStamped")
    + RULE + "MSG: geometry_msgs/Wrench\n" + msg_text("geometry_msgs", "Wrench")
    + RULE + "MSG: geometry_msgs/Vector3\n" + msg_text("geometry_msgs", "Vector3")
    + RULE + HEADER,
    t.TEMPERATURE: msg_text("sensor_msgs", "Temperature") + RULE + HEADER,
    t.CLOCK_MSG: msg_text("rosgraph_msgs", "Clock") + RULE + TIME,
}


def resolved(name: str) -> str:
    return name if name.startswith("/") else f"{NAMESPACE}/{name}"


def expected_messages() -> dict[str, list]:
    """Per topic, the decoded values written: every contract topic, one message per step."""
    rng = np.random.default_rng(7)
    out: dict[str, list] = {}
    for spec in t.TOPICS:
        stamps = [k * PERIOD_NS for k in range(STEPS)]
        if spec.msg_type == t.CLOCK_MSG:
            out[spec.name] = stamps
        elif spec.msg_type == t.JOINT_STATE:
            names = t.PLANT_JOINTS if spec.name == t.PLANT_STATE else (spec.name.rsplit("/", 1)[-1],)
            rows = rng.normal(size=(STEPS, 3, len(names)))
            out[spec.name] = [
                cdr.JointStateValues(s, "", names, *map(tuple, r.tolist())) for s, r in zip(stamps, rows, strict=True)
            ]
        elif spec.msg_type == t.TEMPERATURE:
            readings = (rng.normal(size=(STEPS, 2)) + np.array([20.0, 0.0])).tolist()
            out[spec.name] = [cdr.TemperatureValues(s, t.BED_THERMOMETER, *r)
                              for s, r in zip(stamps, readings, strict=True)]
        else:
            rows = rng.normal(size=(STEPS, 2, 3)) * 1e4
            out[spec.name] = [
                cdr.WrenchValues(s, t.FRAME_CARRIAGE, tuple(r[0].tolist()), tuple(r[1].tolist()))
                for s, r in zip(stamps, rows, strict=True)
            ]
    return out


def encode(msg_type: str, value: int | cdr.JointStateValues | cdr.WrenchValues | cdr.TemperatureValues) -> bytes:
    if msg_type == t.CLOCK_MSG:
        return cdr.encode_clock(value)
    if msg_type == t.JOINT_STATE:
        return cdr.JointStateEncoder(value.frame_id, value.names).encode(value.stamp_ns, *value[3:])
    if msg_type == t.TEMPERATURE:
        return cdr.TemperatureEncoder(value.frame_id).encode(value.stamp_ns, value.temperature_C, value.variance_K2)
    return cdr.WrenchStampedEncoder(value.frame_id).encode(value.stamp_ns, value.force_N, value.torque_Nm)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, list], dict[str, list[bytes]]]:
    """A bag of every contract topic, STEPS steps, written step by step as the executors do."""
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    values = expected_messages()
    payloads = {spec.name: [encode(spec.msg_type, v) for v in values[spec.name]] for spec in t.TOPICS}
    writer = BagWriter(path, metadata=METADATA)
    for spec in t.TOPICS:
        writer.add_topic(resolved(spec.name), spec.msg_type)
    writer.write_metadata("scenario", {"json": "{}"})
    for k in range(STEPS):
        for spec in t.TOPICS:
            writer.write(resolved(spec.name), k * PERIOD_NS, payloads[spec.name][k], publish_time_ns=k * PERIOD_NS + 7)
    assert writer.close(STATUS) == path
    return path, values, payloads


def test_only_the_final_file_is_left(recorded):
    path, _, _ = recorded
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.mcap"]


def test_mcap_reader_sees_the_rosbag2_layout(recorded):
    path, _, payloads = recorded
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "ros2"
        assert header.library.startswith("ckdrive/0.1.0")
        summary = reader.get_summary()
        schemas = {s.id: s for s in summary.schemas.values()}
        assert sorted(s.name for s in schemas.values()) == sorted(DEFINITIONS)
        for schema in schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == DEFINITIONS[schema.name]
        channels = {c.topic: c for c in summary.channels.values()}
        assert sorted(channels) == sorted(resolved(spec.name) for spec in t.TOPICS)
        for spec in t.TOPICS:
            channel = channels[resolved(spec.name)]
            assert (channel.message_encoding, schemas[channel.schema_id].name) == ("cdr", spec.msg_type)
            assert channel.metadata == {"offered_qos_profiles": QOS_YAML}
        stats = summary.statistics
        assert stats.message_count == STEPS * len(t.TOPICS)
        assert set(stats.channel_message_counts.values()) == {STEPS}
        assert (stats.message_start_time, stats.message_end_time) == (0, (STEPS - 1) * PERIOD_NS)
        assert stats.chunk_count == len(summary.chunk_indexes) > 1
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert [(m.name, m.metadata) for m in reader.iter_metadata()] == [
            *METADATA.items(), ("scenario", {"json": "{}"}), ("run_status", STATUS)
        ]
        sequences: dict[str, list[int]] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            name = next(spec.name for spec in t.TOPICS if resolved(spec.name) == channel.topic)
            k = len(sequences.setdefault(name, []))
            sequences[name].append(message.sequence)
            assert message.data == payloads[name][k]
            assert (message.log_time, message.publish_time) == (k * PERIOD_NS, k * PERIOD_NS + 7)
        assert all(seq == list(range(STEPS)) for seq in sequences.values())


def test_stream_reader_validates_every_crc(recorded):
    """A linear read checks chunk CRCs and the data section CRC (written by the writer)."""
    path, _, _ = recorded
    with path.open("rb") as f:
        assert sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages()) == STEPS * len(t.TOPICS)


def test_rosbags_reads_the_bag_from_its_own_definitions(recorded):
    """rosbags builds its types from the schemas in the bag, then decodes every message."""
    path, values, _ = recorded
    with AnyReader([path]) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert sorted(connections) == sorted(resolved(spec.name) for spec in t.TOPICS)
        for spec in t.TOPICS:
            connection = connections[resolved(spec.name)]
            assert (connection.msgtype, connection.msgcount) == (spec.msg_type, STEPS)
            (qos,) = connection.ext.offered_qos_profiles
            assert (qos.history, qos.depth, qos.reliability, qos.durability, qos.liveliness) == (
                QosHistory.KEEP_LAST, t.QOS.depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
                QosLiveliness.AUTOMATIC,
            )
        counts = dict.fromkeys(values, 0)
        for connection, timestamp, raw in reader.messages():
            name = next(spec.name for spec in t.TOPICS if resolved(spec.name) == connection.topic)
            msg = reader.deserialize(raw, connection.msgtype)
            expected = values[name][counts[name]]
            counts[name] += 1
            if connection.msgtype == t.CLOCK_MSG:
                assert msg.clock.sec * 10**9 + msg.clock.nanosec == expected == timestamp
                continue
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == expected.stamp_ns == timestamp
            assert msg.header.frame_id == expected.frame_id
            if connection.msgtype == t.JOINT_STATE:
                assert tuple(msg.name) == expected.names
                assert [tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)] == list(expected[3:])
            elif connection.msgtype == t.TEMPERATURE:
                assert (msg.temperature, msg.variance) == (expected.temperature_C, expected.variance_K2)
            else:
                force, torque = msg.wrench.force, msg.wrench.torque
                assert (force.x, force.y, force.z, torque.x, torque.y, torque.z) == (
                    *expected.force_N, *expected.torque_Nm
                )
        assert set(counts.values()) == {STEPS}


def test_mcap_ros2_decodes_every_message(recorded):
    """mcap_ros2 builds its decoders from the schema text in the bag."""
    path, values, _ = recorded
    counts = dict.fromkeys(values, 0)
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, _, msg in reader.iter_decoded_messages(log_time_order=False):
            name = next(spec.name for spec in t.TOPICS if resolved(spec.name) == channel.topic)
            expected = values[name][counts[name]]
            counts[name] += 1
            if schema.name == t.CLOCK_MSG:
                assert msg.clock.sec * 10**9 + msg.clock.nanosec == expected
            elif schema.name == t.JOINT_STATE:
                assert (tuple(msg.name), tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)) == (
                    expected.names, *expected[3:]
                )
            elif schema.name == t.TEMPERATURE:
                assert (msg.header.frame_id, msg.temperature, msg.variance) == tuple(expected[1:])
            else:
                force = msg.wrench.force
                assert (msg.header.frame_id, (force.x, force.y, force.z)) == (expected.frame_id, expected.force_N)
    assert set(counts.values()) == {STEPS}


@pytest.mark.parametrize("msg_type", sorted(DEFINITIONS))
def test_message_definition_is_rosbag2s(msg_type):
    assert message_definition(msg_type) == DEFINITIONS[msg_type]


def test_offered_qos_is_rosbag2_jazzy_yaml():
    assert offered_qos_yaml() == QOS_YAML


def test_a_killed_run_leaves_a_part_file_with_its_finished_chunks(tmp_path):
    path = tmp_path / "killed.mcap"
    writer = BagWriter(path, metadata=METADATA, chunk_size_bytes=4096)
    writer.add_topic("/clock", t.CLOCK_MSG)
    for k in range(2000):
        writer.write("/clock", k, cdr.encode_clock(k))
    # The process dies here: nothing after the last finished chunk reaches the file.
    assert not path.exists() and writer.part_path.exists()
    bag = read_bag(path)
    assert bag.truncated and "did not finish" in bag.problem and "before its footer" in bag.problem
    stamps = bag.topics["/clock"].stamp_ns
    assert 0 < len(stamps) < 2000
    assert stamps.tolist() == list(range(len(stamps)))
    assert bag.metadata == METADATA
    writer.close({"complete": "false", "reason": "killed"})
    assert path.exists() and not writer.part_path.exists()


def test_default_chunks_are_about_one_mebibyte():
    assert CHUNK_SIZE_BYTES == 1024 * 1024


@pytest.mark.parametrize("where", ["missing/run.mcap", "a_file/run.mcap"])
def test_an_unusable_folder_is_refused_before_anything_is_written(tmp_path, where):
    (tmp_path / "a_file").write_text("")
    path = tmp_path / where
    with pytest.raises(BagError, match=str(path)):
        BagWriter(path, metadata={})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir(mode=0o500)
    with pytest.raises(BagError, match=r"ro/run\.mcap"):
        BagWriter(folder / "run.mcap", metadata={})
    assert not any(folder.iterdir())


def test_an_existing_bag_is_not_overwritten(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"old")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(path, metadata={})
    assert path.read_bytes() == b"old" and not (tmp_path / "run.mcap.part").exists()


def test_misuse_raises_bag_error(tmp_path):
    writer = BagWriter(tmp_path / "run.mcap", metadata={})
    writer.add_topic("/clock", t.CLOCK_MSG)
    with pytest.raises(BagError, match="already registered"):
        writer.add_topic("/clock", t.CLOCK_MSG)
    with pytest.raises(BagError, match="not registered"):
        writer.write("/nope", 0, cdr.encode_clock(0))
    with pytest.raises(BagError, match="no message definition"):
        writer.add_topic("/x", "std_msgs/msg/NoSuchType")
    with pytest.raises(BagError, match="not 'package/Type'"):
        writer.add_topic("/x", "NoPackage")
    with pytest.raises(BagError, match="must be str"):
        writer.write_metadata("bad", {"n": 1})
    with pytest.raises(BagError, match="written by close"):
        writer.write_metadata("run_status", {"complete": "true"})
    with pytest.raises(BagError, match="complete='true' or 'false'"):
        writer.close({"reason": "no status"})
    writer.close({"complete": "false", "reason": "stopped"})
    for call in (lambda: writer.write("/clock", 0, b""), lambda: writer.close(STATUS),
                 lambda: writer.add_topic("/y", t.CLOCK_MSG), lambda: writer.write_metadata("m", {})):
        with pytest.raises(BagError, match="is closed"):
            call()
    assert read_bag(tmp_path / "run.mcap").metadata["run_status"] == {"complete": "false", "reason": "stopped"}


def test_metadata_with_non_str_values_is_refused_before_the_file_exists(tmp_path):
    with pytest.raises(BagError, match="must be str"):
        BagWriter(tmp_path / "run.mcap", metadata={"ckdrive": {"steps": 3}})
    assert not any(tmp_path.iterdir())


# --- blocks of steps (write_steps) ------------------------------------------------------------

PAYLOADS = {spec.name: [encode(spec.msg_type, v) for v in expected_messages()[spec.name]] for spec in t.TOPICS}


def write_messages(writer: BagWriter, first: int, end: int) -> None:
    """Steps ``first .. end-1`` of PAYLOADS, one :meth:`BagWriter.write` per message."""
    for k in range(first, end):
        for spec in t.TOPICS:
            writer.write(resolved(spec.name), k * PERIOD_NS, PAYLOADS[spec.name][k])


def write_block(writer: BagWriter, first: int, end: int, n_messages: int | None = None) -> None:
    """Steps ``first .. end-1`` of PAYLOADS as one block of :meth:`BagWriter.write_steps`."""
    layout = writer.step_layout([(resolved(spec.name), PAYLOADS[spec.name][0]) for spec in t.TOPICS])
    records = layout.records(end - first)
    for offset, spec in zip(layout.payload_offsets, t.TOPICS, strict=True):
        size = len(PAYLOADS[spec.name][0])
        records[:, offset:offset + size] = np.frombuffer(
            b"".join(PAYLOADS[spec.name][first:end]), np.uint8
        ).reshape(end - first, size)
    writer.write_steps(layout, records, np.arange(first, end) * PERIOD_NS, n_messages)


def bag_bytes(path: Path, chunk_size_bytes: int, write) -> bytes:
    """The bytes of the bag ``write(writer)`` writes, every contract topic registered first."""
    writer = BagWriter(path, metadata=METADATA, chunk_size_bytes=chunk_size_bytes)
    for spec in t.TOPICS:
        writer.add_topic(resolved(spec.name), spec.msg_type)
    write(writer)
    return writer.close(STATUS).read_bytes()


@pytest.mark.parametrize("chunk_size_bytes", [4096, 50_000, CHUNK_SIZE_BYTES])
@pytest.mark.parametrize("block_steps", [1, 7, 333, STEPS])
def test_blocks_of_steps_write_the_bag_message_by_message_writes(tmp_path, chunk_size_bytes, block_steps):
    """Byte for byte: records, sequences, message indexes, chunk boundaries, CRCs, summary."""
    expected = bag_bytes(tmp_path / "messages.mcap", chunk_size_bytes, lambda w: write_messages(w, 0, STEPS))

    def blocks(writer: BagWriter) -> None:
        for first in range(0, STEPS, block_steps):
            write_block(writer, first, min(STEPS, first + block_steps))

    assert bag_bytes(tmp_path / "blocks.mcap", chunk_size_bytes, blocks) == expected


def test_blocks_mix_with_single_messages_and_a_cut_step(tmp_path):
    """Single messages before and between blocks continue the sequences; a block may end
    inside its last step."""
    cut = 4  # messages of the last step written

    def mixed(writer: BagWriter) -> None:
        write_messages(writer, 0, 10)
        write_block(writer, 10, 500)
        write_messages(writer, 500, 501)
        write_block(writer, 501, 900, n_messages=(899 - 501) * len(t.TOPICS) + cut)

    def one_by_one(writer: BagWriter) -> None:
        write_messages(writer, 0, 899)
        for spec in t.TOPICS[:cut]:
            writer.write(resolved(spec.name), 899 * PERIOD_NS, PAYLOADS[spec.name][899])

    for chunk_size_bytes in (4096, 100_000):
        assert bag_bytes(tmp_path / f"mixed{chunk_size_bytes}.mcap", chunk_size_bytes, mixed) == bag_bytes(
            tmp_path / f"one_by_one{chunk_size_bytes}.mcap", chunk_size_bytes, one_by_one
        )


def test_a_bag_of_blocks_reads_back_with_every_reader(tmp_path):
    path = tmp_path / "blocks.mcap"
    bag_bytes(path, 50_000, lambda w: write_block(w, 0, STEPS))
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_summary().statistics.message_count == STEPS * len(t.TOPICS)
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
        assert [m.data for _, _, m, _ in decoded] == [PAYLOADS[spec.name][k] for k in range(STEPS) for spec in t.TOPICS]
    with path.open("rb") as f:
        assert sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages()) == STEPS * len(t.TOPICS)
    with AnyReader([path]) as reader:
        assert sum(1 for _ in reader.messages()) == STEPS * len(t.TOPICS)
        assert {c.msgcount for c in reader.connections} == {STEPS}


def test_step_layout_misuse_raises_bag_error(tmp_path):
    writer = BagWriter(tmp_path / "run.mcap", metadata={})
    writer.add_topic("/clock", t.CLOCK_MSG)
    with pytest.raises(BagError, match="not registered"):
        writer.step_layout([("/nope", cdr.encode_clock(0))])
    with pytest.raises(BagError, match="twice in one step layout"):
        writer.step_layout([("/clock", cdr.encode_clock(0))] * 2)
    layout = writer.step_layout([("/clock", cdr.encode_clock(0))])
    with pytest.raises(BagError, match="3 messages of a block of 2 steps"):
        writer.write_steps(layout, layout.records(2), np.arange(2), n_messages=3)
    with pytest.raises(BagError, match=r"allowed: StepLayout.records\(3\)"):
        writer.write_steps(layout, layout.records(2), np.arange(3))
    writer.close({"complete": "false"})
    with pytest.raises(BagError, match="is closed"):
        writer.write_steps(layout, layout.records(1), np.arange(1))


def test_two_writers_of_one_bag_never_mix(tmp_path):
    path = tmp_path / "shared.mcap"
    first = BagWriter(path, metadata=METADATA)
    with pytest.raises(BagError, match=r"shared\.mcap\.part' exists"):
        BagWriter(path, metadata=METADATA)
    first.add_topic("/clock", t.CLOCK_MSG)
    first.write("/clock", 0, cdr.encode_clock(0))
    first.close(STATUS)
    with pytest.raises(BagError, match="already exists"):
        BagWriter(path, metadata=METADATA)
    assert read_bag(path).topics["/clock"].stamp_ns.tolist() == [0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shared.mcap"]


def test_a_bag_that_appears_meanwhile_is_not_overwritten(tmp_path):
    path = tmp_path / "run.mcap"
    writer = BagWriter(path, metadata=METADATA)
    path.write_bytes(b"someone else's")
    with pytest.raises(BagError, match="appeared while this run wrote it"):
        writer.close(STATUS)
    assert path.read_bytes() == b"someone else's"
    assert read_bag(tmp_path / "run.mcap.part").metadata["run_status"] == STATUS
