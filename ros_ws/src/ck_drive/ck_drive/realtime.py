"""Real-time scheduling of a paced run: SCHED_FIFO for the launcher and what it starts (Linux).

On a loaded machine a paced step misses its deadline mostly because the process is not running
when its deadline comes: the time-sharing scheduler hands the CPU back a scheduler tick (1 ms)
or more later (docs/benchmarks.md, pacing). A SCHED_FIFO thread preempts every ordinary one as
soon as it is runnable. :func:`fifo_scheduling` puts every thread of this process under SCHED_FIFO
for the run; threads and processes started meanwhile inherit it (the node processes of
``processes`` and the DDS threads of each context), and every thread gets its own policy back
afterwards. It needs CAP_SYS_NICE (root) or an ``rtprio`` limit.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from ck_contract.errors import ParameterError

PRIORITY_PARAMETER = "parameter 'lockstep.realtime_priority'"
"""How the errors name the priority of a run."""


def refused(name: str, priority: int) -> ParameterError:
    """The one-line error of a SCHED_FIFO ``priority`` this user may not use; ``name`` names the input."""
    return ParameterError(
        f"{name} = {priority}: this user may not use SCHED_FIFO "
        "(needs CAP_SYS_NICE or an rtprio limit); allowed: 0 (ordinary scheduling)"
    )


def check_fifo(name: str, priority: int) -> None:
    """Raise :func:`refused` unless this user may run threads under SCHED_FIFO at ``priority``
    (0 always may). The probe puts the calling thread under SCHED_FIFO and gives it its own
    policy back at once."""
    if priority == 0:
        return
    policy, old = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        raise refused(name, priority) from None
    os.sched_setscheduler(0, policy, os.sched_param(old))


def check_priorities(name: str, priorities: list[int]) -> None:
    """Raise a one-line error naming ``name`` unless every priority is 0 (ordinary scheduling)
    or a SCHED_FIFO priority 1..99 this user may use (:func:`check_fifo`)."""
    if any(not 0 <= p <= 99 for p in priorities):
        raise ParameterError(f"{name} {priorities}; allowed: 0 (ordinary scheduling) .. 99")
    for priority in priorities:
        check_fifo(name, priority)


def _threads() -> list[int]:
    """Thread ids of this process."""
    return [int(entry.name) for entry in Path("/proc/self/task").iterdir()]


def _set(tid: int, policy: int, priority: int) -> None:
    with suppress(ProcessLookupError):  # the thread ended meanwhile
        os.sched_setscheduler(tid, policy, os.sched_param(priority))


@contextmanager
def fifo_scheduling(priority: int) -> Iterator[None]:
    """Every thread of this process SCHED_FIFO at ``priority`` (1..99) in the block; 0: nothing.

    Raises :class:`ParameterError` (before the block) when this user may not use SCHED_FIFO.
    """
    if priority == 0:
        yield
        return
    before = {tid: (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority) for tid in _threads()}
    try:
        for tid in before:
            _set(tid, os.SCHED_FIFO, priority)
    except PermissionError:
        for tid, (policy, old) in before.items():
            with suppress(PermissionError):  # what was not changed needs no change back
                _set(tid, policy, old)
        raise refused(PRIORITY_PARAMETER, priority) from None
    try:
        yield
    finally:
        for tid in _threads():
            policy, old = before.get(tid, (os.SCHED_OTHER, 0))
            _set(tid, policy, old)
