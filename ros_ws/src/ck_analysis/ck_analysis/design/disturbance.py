"""Disturbance rejection: a force on the carriage to the position error, with and without the DOB.

The error is ``e = x_ref - x``, so with ``x_ref`` fixed ``|e / F| = |x / F|`` (the closed-loop
compliance, m/N; reported in µm/kN). Rejection ratio at a frequency (our definition, the paper
gives none): compliance without the DOB compensation divided by the compliance with it; above 1
the DOB helps. The ideal first-order DOB (plant = nominal model, no delay) would scale the
compliance by ``|1 - Q| = (f/fc) / √(1 + (f/fc)²)`` (REF §3), listed beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ck_analysis.design.loops import closed_loop
from ck_analysis.design.margins import response

Params = Mapping[str, float | int | str | bool]
REJECTION_FREQS_HZ = (0.5, 1.0, 5.0, 10.0)
UM_PER_KN = 1e9  # m/N -> µm/kN


@dataclass(frozen=True)
class RejectionRow:
    """Compliance with and without the DOB at one frequency."""

    freq_Hz: float
    with_dob_um_per_kN: float
    without_dob_um_per_kN: float
    rejection_ratio: float
    ideal_ratio: float  # 1 / |1 - Q| of the ideal observer


def compliance_m_per_N(p: Params, freqs_Hz: np.ndarray, dob: bool) -> np.ndarray:
    """Complex closed-loop compliance x / F (m/N) of a carriage force, DOB compensation on or off."""
    sys = closed_loop({**p, "master.dob_compensation": dob}, ["f_dist"], ["x"])
    return response(sys, freqs_Hz)


def rejection_table(p: Params, freqs_Hz: Sequence[float] = REJECTION_FREQS_HZ) -> tuple[RejectionRow, ...]:
    """Compliance and rejection ratio at ``freqs_Hz`` (dual drive)."""
    f = np.asarray(freqs_Hz, dtype=float)
    with_dob = np.abs(compliance_m_per_N(p, f, True))
    without = np.abs(compliance_m_per_N(p, f, False))
    fc = float(p["dob.cutoff_Hz"])
    return tuple(
        RejectionRow(float(fi), float(w * UM_PER_KN), float(wo * UM_PER_KN), float(wo / w),
                     math.sqrt(1.0 + (fc / fi) ** 2))
        for fi, w, wo in zip(f, with_dob, without, strict=True)
    )
