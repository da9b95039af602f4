"""ck_drive.bag_writer on a disk that fills up at any byte: the bag is still closed, every reader
reads it with its CRCs, and its run status says what it kept.

The disk is simulated: the writer's one way to the file (``_write_all``) takes bytes up to a
limit, writes what fits and raises ENOSPC, as ``write(2)`` does on a full disk.
"""

from __future__ import annotations

import errno
import os
from collections import Counter
from pathlib import Path
from typing import BinaryIO

import pytest
from mcap.reader import make_reader

from ck_analysis.bag import read_bag
from ck_contract import cdr
from ck_contract import topics as t
from ck_drive import bag_writer
from ck_drive.bag_writer import BagWriter

STEPS = 600
CHUNK_BYTES = 4096
PERIOD_NS = 1_000_000
METADATA = {"ckdrive": {"scenario": "step"}}
TOPICS = {"/clock": t.CLOCK_MSG, "/ck/plant/joint_states": t.JOINT_STATE, "/ck/plant/bed_temperature": t.TEMPERATURE}
PLANT = cdr.JointStateEncoder("", t.PLANT_JOINTS)
BED = cdr.TemperatureEncoder(t.BED_THERMOMETER)


def payload(topic: str, k: int) -> bytes:
    stamp_ns = k * PERIOD_NS
    if topic == "/clock":
        return cdr.encode_clock(stamp_ns)
    if topic.endswith("joint_states"):
        return PLANT.encode(stamp_ns, (k * 1e-3,) * 4, (0.5,) * 4, (float(k),) * 4)
    return BED.encode(stamp_ns, 20.0 + k * 1e-4, 3e-5)


def record(path: Path) -> BagWriter:
    """Write STEPS steps as a run does, until the bag refuses a message; close it with the
    complete steps, as the runner does; the writer is returned."""
    writer = BagWriter(path, metadata=METADATA, chunk_size_bytes=CHUNK_BYTES)
    for topic, msg_type in TOPICS.items():
        writer.add_topic(topic, msg_type)
    failed = False
    try:
        for k in range(STEPS):
            for topic in TOPICS:
                writer.write(topic, k * PERIOD_NS, payload(topic, k))
    except bag_writer.BagError:
        failed = True
    writer.close({"complete": "false" if failed else "true", "reason": "", "steps": str(writer.complete_steps())})
    return writer


def full_disk(monkeypatch: pytest.MonkeyPatch, limit_bytes: int) -> None:
    """From now on the bag's file may not grow past ``limit_bytes``."""
    write_all = bag_writer._write_all

    def limited(file: BinaryIO, data: bytes) -> None:
        room = limit_bytes - file.tell()
        if len(data) > room:
            if room > 0:
                write_all(file, data[:room])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        write_all(file, data)

    monkeypatch.setattr(bag_writer, "_write_all", limited)


def chunk_ends(tmp_path: Path) -> tuple[list[int], int]:
    """Where each chunk (with its message indexes) of the bag on a roomy disk ends, and the bag's size."""
    path = tmp_path / "roomy.mcap"
    record(path)
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    ends = [index.chunk_start_offset + index.chunk_length + index.message_index_length
            for index in summary.chunk_indexes]
    size = path.stat().st_size
    path.unlink()
    return ends, size


def smallest_bag_bytes(path: Path) -> int:
    """Size of the bag at ``path`` (deleted again) of a run whose first message found the disk
    full: header, metadata, run status (which names the path) and summary."""
    writer = BagWriter(path, metadata=METADATA, chunk_size_bytes=CHUNK_BYTES)
    for topic, msg_type in TOPICS.items():
        writer.add_topic(topic, msg_type)
    writer.write_error = bag_writer.BagError(f"cannot write bag {str(writer.part_path)!r}: {os.strerror(errno.ENOSPC)}")
    writer.close({"complete": "false", "reason": "", "steps": "0"})
    size = path.stat().st_size
    path.unlink()
    return size


def test_a_disk_that_fills_anywhere_leaves_a_closed_bag_of_the_steps_before(tmp_path, monkeypatch):
    ends, size = chunk_ends(tmp_path)
    smallest = smallest_bag_bytes(tmp_path / "full999.mcap")
    assert len(ends) > 10 and smallest < ends[-1]
    # just after a chunk (the tail must then give up chunks to fit), inside chunks, and past the end
    limits = sorted({end + d for end in ends[1::3] for d in (0, 1, 64) if end + d >= smallest}
                    | {smallest, ends[-2] + 1000, size - 1, size})
    kept_steps = []
    for i, limit in enumerate(limits):
        path = tmp_path / f"full{i:03d}.mcap"
        with monkeypatch.context() as patched:
            full_disk(patched, limit)
            record(path)
        assert sorted(p.name for p in tmp_path.iterdir()) == [f"full{j:03d}.mcap" for j in range(i + 1)], \
            f"limit {limit}: no .part left"
        assert path.stat().st_size <= limit
        with path.open("rb") as f:
            reader = make_reader(f, validate_crcs=True)
            counts = Counter(channel.topic for _, channel, _ in reader.iter_messages())
            status = next(m.metadata for m in reader.iter_metadata() if m.name == "run_status")
        steps = min(counts.get(topic, 0) for topic in TOPICS)
        assert status["steps"] == str(steps), f"limit {limit}: {status} but {steps} steps kept"
        if limit >= size:
            assert status["complete"] == "true" and steps == STEPS
        else:
            assert status["complete"] == "false" and "No space left on device" in status["write_error"], status
            assert steps < STEPS
        bag = read_bag(path)
        assert not bag.truncated, bag.problem
        for topic in TOPICS:
            stamps = bag.topics[topic].stamp_ns.tolist()
            assert stamps == [k * PERIOD_NS for k in range(len(stamps))], "a prefix of the steps, in order"
        kept_steps.append(steps)
    assert kept_steps == sorted(kept_steps) and kept_steps[-1] == STEPS, "more room keeps more steps"


def test_a_disk_too_full_for_any_bag_leaves_no_file(tmp_path, monkeypatch):
    smallest = smallest_bag_bytes(tmp_path / "none.mcap")
    for limit in (50, smallest - 1):  # the header does not fit; an empty bag does not
        with monkeypatch.context() as patched:
            full_disk(patched, limit)
            with pytest.raises(bag_writer.BagError, match=r"No space left on device; no bag was left"):
                record(tmp_path / "none.mcap")
        assert list(tmp_path.iterdir()) == [], f"limit {limit}"
