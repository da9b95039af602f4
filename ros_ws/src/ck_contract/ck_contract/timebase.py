"""Lockstep time base: step index, stamps and times derived the same way everywhere."""

from __future__ import annotations


def period_ns(period_s: float) -> int:
    """Control period in integer nanoseconds."""
    return round(period_s * 1e9)


def stamp_ns(k: int, period_s: float) -> int:
    """Stamp of step ``k`` in nanoseconds."""
    return k * period_ns(period_s)


def step_of(stamp_ns_: int, period_s: float) -> int:
    """Step index of a stamp (exact: stamps are multiples of the period)."""
    return stamp_ns_ // period_ns(period_s)


def time_s(k: int, period_s: float) -> float:
    """Simulated time of step ``k`` in seconds: ``k * period_s`` (the only formula used)."""
    return k * period_s


def n_steps(duration_s: float, period_s: float) -> int:
    """Number of control periods in ``duration_s`` (rounded to the nearest step)."""
    return round(duration_s / period_s)
