"""The sweep removes a Fast DDS segment or port only when no process maps or holds any of its
files, judged from /proc with real processes holding them."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from ck_drive.shm_sweep import sweep

HOLDER = """
import mmap, os, sys, time
mapped = open(sys.argv[1], "r+b")
view = mmap.mmap(mapped.fileno(), 0)
lock = open(sys.argv[2], "rb")
print("holding", flush=True)
time.sleep(60)
"""

PORT = ["fastrtps_port7411", "fastrtps_port7411_el", "sem.fastrtps_port7411_mutex"]
SEGMENT = ["fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el"]


def make(folder: Path, names: list[str]) -> None:
    for name in names:
        (folder / name).write_bytes(b"\0" * 4096)


def test_a_port_in_use_stays_and_goes_with_its_semaphore_once_its_holder_ends(tmp_path: Path) -> None:
    """A holder maps the ring and holds the segment's lock open; the semaphore nobody has open
    stays with its port; once the holder is gone, both go, every file of them."""
    make(tmp_path, PORT + SEGMENT + ["unrelated_file"])
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path / PORT[0]), str(tmp_path / SEGMENT[1])],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "holding\n"
        assert sweep(0.0, tmp_path) == []
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(PORT + SEGMENT + ["unrelated_file"])
    finally:
        holder.kill()
        holder.wait()
    assert sweep(0.0, tmp_path) == sorted(PORT + SEGMENT)
    assert [p.name for p in tmp_path.iterdir()] == ["unrelated_file"]


def test_what_was_there_before_the_run_is_left_alone(tmp_path: Path) -> None:
    make(tmp_path, SEGMENT)
    assert sweep(time.time() + 60.0, tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == SEGMENT
