"""Commissioning metrics: flank contact of each pinion, standstill of the axis in each dwell.

Pure functions on numpy arrays, SI inputs, the output unit in each name; the definitions are the
ones of docs/metrics.md (``contact``, ``hold``). Undefined values are ``nan``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

# --- contact ----------------------------------------------------------------------------------


def flank_changes(force_N: np.ndarray) -> int:
    """How often the pinion changes flank: sign changes of the mesh force over its non-zero samples
    (an open gap between two contacts on the same flank is not a change)."""
    f = np.asarray(force_N, dtype=float)
    signs = np.sign(f[f != 0.0])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def open_time_s(force_N: np.ndarray, period_s: float) -> float:
    """Time (s) the pinion touches neither flank: samples whose mesh force is exactly 0 (the
    contact law gives 0 inside the gap and never pulls), times the control period."""
    return float(np.count_nonzero(np.asarray(force_N) == 0.0)) * period_s


def below_margin_time_s(flank_force_N: np.ndarray, margin_N: float, period_s: float) -> float:
    """Time (s) the force on the pinion's preloaded flank (positive in contact) is below ``margin_N``."""
    return float(np.count_nonzero(np.asarray(flank_force_N) < margin_N)) * period_s


# --- hold (standstill in each dwell) ------------------------------------------------------------


class Dwell(NamedTuple):
    """One rest of the reference: sample range ``[first, end)`` and its arrival time (s)."""

    first: int
    end: int
    arrival_s: float


def dwells(time_s: np.ndarray, reference_m: np.ndarray, reference_velocity_m_s: np.ndarray) -> list[Dwell]:
    """Maximal runs of samples where the reference rests: zero velocity and the same position as the
    sample before (the run starts at the first sample of the new position)."""
    x = np.asarray(reference_m, dtype=float)
    v = np.asarray(reference_velocity_m_s, dtype=float)
    rest = (v == 0.0) & np.concatenate(([True], x[1:] == x[:-1]))
    # a rest begins at the sample where the reference arrives (the first sample of its final value)
    begins = rest & ~np.concatenate(([False], rest[:-1]))
    out = []
    for first in np.flatnonzero(begins):
        end = first + int(np.argmin(rest[first:])) if not rest[first:].all() else rest.size
        out.append(Dwell(int(first), int(end), float(time_s[first])))
    return out


def hold_deviation_m(position_m: np.ndarray) -> float:
    """Largest ``|x − mean(x)|`` over a window (m)."""
    x = np.asarray(position_m, dtype=float)
    return math.nan if x.size == 0 else float(np.max(np.abs(x - x.mean())))
