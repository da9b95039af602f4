"""ck_contract.teardown: while a process deletes its DDS participant, all its threads run on one CPU."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from typing import Any

import pytest

PROBE = r"""
import os, threading, time
from ck_contract.teardown import current_cpu, one_cpu

def allowed():
    return {int(tid): os.sched_getaffinity(int(tid)) for tid in os.listdir("/proc/self/task")}

stop = threading.Event()
workers = [threading.Thread(target=stop.wait) for _ in range(3)]
for w in workers:
    w.start()
os.sched_setaffinity(workers[0].native_id, {0})  # a thread with a narrower set of its own
before = allowed()
with one_cpu():
    cpu = current_cpu()
    inside = allowed()
after = allowed()
stop.set()
for w in workers:
    w.join()
print(repr({"cpu": cpu, "process": os.sched_getaffinity(0), "narrowed": workers[0].native_id,
            "before": before, "inside": inside, "after": after}))
"""


def _probe() -> dict[str, Any]:
    """What a process with three threads besides its main one saw of their CPUs."""
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60, check=True)
    return ast.literal_eval(out.stdout)


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="one CPU: every thread shares it already")
def test_every_thread_runs_on_the_callers_cpu_within_the_block_and_where_it_could_after() -> None:
    seen = _probe()
    before, inside, after = seen["before"], seen["inside"], seen["after"]
    assert len(before) >= 4 and seen["cpu"] in seen["process"]
    assert all(cpus == {seen["cpu"]} for cpus in inside.values()), inside
    assert after == before, (before, after)
    assert after[seen["narrowed"]] == {0}  # its own narrower set, not the process's
    assert {tid: cpus for tid, cpus in after.items() if tid != seen["narrowed"]} == dict.fromkeys(
        set(after) - {seen["narrowed"]}, seen["process"])


def test_the_current_cpu_is_one_the_thread_may_run_on() -> None:
    from ck_contract.teardown import current_cpu

    assert current_cpu() in os.sched_getaffinity(0)
