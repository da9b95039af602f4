"""The machine a benchmark ran on: CPUs, load, Python, and how fast its CPU runs Python.

The reference speed makes numbers measured on different machines (or on one machine whose host
is shared and slower some days) comparable: a benchmark's µs per step over the reference's ns per
iteration is what another machine should reproduce, not the µs alone.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any

REFERENCE_ITERATIONS = 1_000_000
"""Iterations of the reference loop (an integer addition in pure Python)."""


def reference_ns_per_iteration(repeats: int = 5) -> float:
    """CPU ns per iteration of a pure-Python ``total += i`` loop, the least of ``repeats``."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time_ns()
        total = 0
        for i in range(REFERENCE_ITERATIONS):
            total += i
        best = min(best, time.process_time_ns() - start)
    return best / REFERENCE_ITERATIONS


def machine_facts() -> dict[str, Any]:
    """``cpus``, ``load_average_1min``, ``python`` and ``reference_ns_per_iteration``."""
    return {"cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0], "python": sys.version.split()[0],
            "reference_ns_per_iteration": reference_ns_per_iteration()}


def describe(machine: dict[str, Any]) -> str:
    """``2 CPUs, load average 1.2, Python reference loop 38 ns/iteration`` for a dict of :func:`machine_facts`."""
    text = f"{machine['cpus']} CPUs, load average {machine['load_average_1min']:.1f}"
    speed = machine.get("reference_ns_per_iteration")
    return text + (f", Python reference loop {speed:.0f} ns/iteration" if speed else "")
