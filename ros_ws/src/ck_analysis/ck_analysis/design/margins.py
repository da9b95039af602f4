"""Stability margins and bandwidths of discrete-time SISO loops, from their frequency response.

Definitions (as ``control.stability_margins``): phase margin ``PM = 180° + ∠L`` (wrapped to
(-180°, 180°]) at the gain crossover with the smallest |PM|; gain margin ``GM = 1/|L|`` at the
phase crossover (∠L = -180°) whose GM is closest to 0 dB; both in the band (0, Nyquist).
Bandwidth: first frequency where the closed-loop magnitude falls below 1/√2 of its value at the
lowest grid frequency. Frequencies in Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq

GRID_POINTS = 4000
LOWEST_HZ = 0.01


@dataclass(frozen=True)
class Margins:
    """Gain margin (dB), phase margin (deg) and the frequencies (Hz) they are read at."""

    gain_margin_dB: float
    phase_margin_deg: float
    phase_crossover_Hz: float
    crossover_Hz: float


def response(sys: control.LTI, freqs_Hz: np.ndarray) -> np.ndarray:
    """Complex frequency response of a SISO discrete system on the unit circle at ``freqs_Hz``."""
    z = np.exp(2j * np.pi * np.asarray(freqs_Hz) * sys.dt)
    return np.asarray(sys(z)).reshape(-1)


def grid_Hz(sys: control.LTI, points: int = GRID_POINTS) -> np.ndarray:
    """Log-spaced grid from :data:`LOWEST_HZ` to just below the Nyquist frequency."""
    return np.geomspace(LOWEST_HZ, 0.4999 / sys.dt, points)


def _phase_margin_deg(value: complex) -> float:
    return float(np.remainder(np.degrees(np.angle(value)), 360.0) - 180.0)


def margins_grid(loop: control.LTI, points: int = GRID_POINTS) -> Margins:
    """Margins by a dense frequency-grid search refined with Brent's method."""
    f = grid_Hz(loop, points)
    values = response(loop, f)

    def magnitude_minus_one(x: float) -> float:
        return float(abs(response(loop, np.array([x]))[0]) - 1.0)

    def imaginary(x: float) -> float:
        return float(response(loop, np.array([x]))[0].imag)

    crossings = [brentq(magnitude_minus_one, f[i], f[i + 1])
                 for i in np.flatnonzero(np.diff(np.sign(np.abs(values) - 1.0)))]
    phase_crossings = [brentq(imaginary, f[i], f[i + 1])
                       for i in np.flatnonzero(np.diff(np.sign(values.imag)))
                       if values[i].real < 0.0]
    pm, wc = math.inf, math.nan
    for fc in crossings:
        value = _phase_margin_deg(response(loop, np.array([fc]))[0])
        if abs(value) < abs(pm):
            pm, wc = value, fc
    gm, wpc = math.inf, math.nan
    for fp in phase_crossings:
        value = 1.0 / abs(response(loop, np.array([fp]))[0])
        if abs(math.log(value)) < abs(math.log(gm)):
            gm, wpc = value, fp
    return Margins(20.0 * math.log10(gm), pm, wpc, wc)


def margins_control(loop: control.LTI) -> Margins:
    """Margins by ``control.stability_margins`` (its interpolated frequency-response method)."""
    gm, pm, _, wpc, wgc, _ = control.stability_margins(loop, method="frd")
    return Margins(20.0 * math.log10(gm), float(pm), float(wpc) / (2 * math.pi), float(wgc) / (2 * math.pi))


def bandwidth_Hz(closed: control.LTI, points: int = GRID_POINTS) -> float:
    """-3 dB bandwidth of a closed-loop SISO response (Hz); NaN if it never drops that far."""
    f = grid_Hz(closed, points)
    mag = np.abs(response(closed, f))
    below = np.flatnonzero(mag < mag[0] / math.sqrt(2.0))
    if below.size == 0:
        return math.nan
    i = below[0]

    def excess(x: float) -> float:
        return float(abs(response(closed, np.array([x]))[0]) - mag[0] / math.sqrt(2.0))

    return float(brentq(excess, f[i - 1], f[i]))


def complementary(loop: control.LTI) -> control.LTI:
    """Closed-loop ``L / (1 + L)`` of a loop transfer function."""
    return control.feedback(loop, 1)
