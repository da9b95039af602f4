"""Where a process's threads run while it deletes its DDS participant: all on one CPU.

Fast DDS 2.14 deletes a participant by waiting, under its getter mutex, until no discovery
callback is running (``DomainParticipant::set_listener``); a reception thread that ends such a
callback needs that mutex to say so. Seen, a few times in a thousand node teardowns when the
nodes of a run leave together (they send each other the removal of their endpoints): the main
thread running in ``set_listener`` under ``destroy_node``, a reception thread in
``onReaderDiscovery`` waiting for the mutex, for more than 40 s. The reception thread, woken on
another CPU as the mutex is let go, finds it taken again. With every thread on the CPU the
deleting thread runs on, it runs in the deleting thread's place.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path


def current_cpu() -> int:
    """The CPU the calling thread runs on (field 39 of ``/proc/thread-self/stat``)."""
    stat = Path("/proc/thread-self/stat").read_text(encoding="ascii", errors="replace")
    return int(stat[stat.rindex(")") + 2:].split()[36])


def _threads() -> list[int]:
    return [int(tid) for tid in os.listdir("/proc/self/task")]


@contextmanager
def one_cpu() -> Iterator[None]:
    """Within the block, every thread of this process runs on the CPU the calling thread runs
    on; after it, each thread that was there before runs where it could before."""
    cpu = current_cpu()
    allowed: dict[int, set[int]] = {}
    for tid in _threads():
        try:
            allowed[tid] = os.sched_getaffinity(tid)
            os.sched_setaffinity(tid, {cpu})
        except OSError:  # the thread ended meanwhile
            allowed.pop(tid, None)
    try:
        yield
    finally:
        for tid, cpus in allowed.items():
            with suppress(OSError):  # the thread ended meanwhile
                os.sched_setaffinity(tid, cpus)
