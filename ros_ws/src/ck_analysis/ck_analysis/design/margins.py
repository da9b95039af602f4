"""Stability margins and bandwidths of discrete-time SISO loops, from their frequency response.

Definitions: phase margin ``PM = 180° + ∠L`` (wrapped to (-180°, 180°]) at the gain crossover
with the smallest |PM| (as ``control.stability_margins``); gain margin ``GM = 1/|L|`` at the phase
crossovers (∠L = -180°): the upper margin is the smallest GM above 0 dB (the gain increase that
destabilises the loop, +inf if none), the lower margin the largest GM below 0 dB (the gain
reduction that destabilises a conditionally stable loop, -inf if none); all in (0, Nyquist).
Bandwidth: first frequency where the closed-loop magnitude falls below 1/√2 of its value at the
lowest grid frequency (``bandwidth`` in MATLAB). It is a level crossing, so it jumps where a dip
of ``|T|`` touches that level (a resonance that lifts ``|T|`` again above the bandwidth): a design
read on it must keep ``|T|`` below the level beyond it, which :func:`peak_dB` measures. Frequencies
in Hz.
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
    """Gain margins (dB), phase margin (deg) and the frequencies (Hz) they are read at."""

    gain_margin_dB: float
    phase_margin_deg: float
    phase_crossover_Hz: float
    crossover_Hz: float
    lower_gain_margin_dB: float


def select_margins(gm: np.ndarray, w180_Hz: np.ndarray, pm: np.ndarray, wc_Hz: np.ndarray) -> Margins:
    """The reported margins from all crossings (GM linear, PM deg, frequencies Hz): see module text."""
    gm_dB = 20.0 * np.log10(gm)
    upper = np.flatnonzero(gm_dB > 0.0)
    lower = np.flatnonzero(gm_dB < 0.0)
    i_up = upper[np.argmin(gm_dB[upper])] if upper.size else None
    i_pm = int(np.argmin(np.abs(pm))) if pm.size else None
    return Margins(
        gain_margin_dB=float(gm_dB[i_up]) if i_up is not None else math.inf,
        phase_margin_deg=float(pm[i_pm]) if i_pm is not None else math.inf,
        phase_crossover_Hz=float(w180_Hz[i_up]) if i_up is not None else math.nan,
        crossover_Hz=float(wc_Hz[i_pm]) if i_pm is not None else math.nan,
        lower_gain_margin_dB=float(np.max(gm_dB[lower])) if lower.size else -math.inf,
    )


def response(sys: control.LTI, freqs_Hz: np.ndarray) -> np.ndarray:
    """Complex frequency response of a SISO discrete system on the unit circle at ``freqs_Hz``
    (a state-space system by one batched solve of ``(zI - A) X = B`` over all frequencies)."""
    z = np.exp(2j * np.pi * np.asarray(freqs_Hz, dtype=float).reshape(-1) * sys.dt)
    if not isinstance(sys, control.StateSpace):
        return np.asarray(sys(z)).reshape(-1)
    n = sys.nstates
    resolvent = z[:, None, None] * np.eye(n) - sys.A
    x = np.linalg.solve(resolvent, np.broadcast_to(sys.B.astype(complex), (z.size, n, 1)))
    return (sys.C @ x).reshape(-1) + sys.D[0, 0]


def grid_Hz(sys: control.LTI, points: int = GRID_POINTS) -> np.ndarray:
    """Log-spaced grid from :data:`LOWEST_HZ` to just below the Nyquist frequency."""
    return np.geomspace(LOWEST_HZ, 0.4999 / sys.dt, points)


def phase_margin_deg(phase_deg: float | np.ndarray) -> float | np.ndarray:
    """Phase margin (deg) of a loop phase ``∠L`` (deg): ``180° + ∠L`` wrapped to [-180°, 180°)."""
    return np.remainder(phase_deg, 360.0) - 180.0


def gain_crossings_Hz(loop: control.LTI, points: int = GRID_POINTS) -> list[float]:
    """Every frequency (Hz, ascending) where ``|L|`` crosses 1 in (0, Nyquist): a dense grid
    search refined with Brent's method."""
    f = grid_Hz(loop, points)
    values = response(loop, f)

    def magnitude_minus_one(x: float) -> float:
        return float(abs(response(loop, np.array([x]))[0]) - 1.0)

    return [brentq(magnitude_minus_one, f[i], f[i + 1]) for i in np.flatnonzero(np.diff(np.sign(np.abs(values) - 1.0)))]


def margins_grid(loop: control.LTI, points: int = GRID_POINTS) -> Margins:
    """Margins by a dense frequency-grid search refined with Brent's method."""
    f = grid_Hz(loop, points)
    values = response(loop, f)

    def imaginary(x: float) -> float:
        return float(response(loop, np.array([x]))[0].imag)

    crossings = gain_crossings_Hz(loop, points)
    phase_crossings = [brentq(imaginary, f[i], f[i + 1])
                       for i in np.flatnonzero(np.diff(np.sign(values.imag)))
                       if values[i].real < 0.0]
    pm = phase_margin_deg(np.degrees(np.angle(response(loop, np.array(crossings)))))
    gm = np.array([1.0 / abs(response(loop, np.array([fp]))[0]) for fp in phase_crossings])
    return select_margins(gm, np.array(phase_crossings), pm, np.array(crossings))


def margins_control(loop: control.LTI, points: int = GRID_POINTS) -> Margins:
    """Margins from every crossing ``control.stability_margins`` finds on the loop's sampled
    response (its spline-interpolated FRD on the same band), selected as :func:`margins_grid` does."""
    data = control.frd(loop, 2.0 * np.pi * grid_Hz(loop, points))
    gm, pm, _, w180, wc, _ = control.stability_margins(data, returnall=True)
    to_Hz = 1.0 / (2.0 * math.pi)
    return select_margins(np.asarray(gm), np.asarray(w180) * to_Hz, np.asarray(pm), np.asarray(wc) * to_Hz)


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


def peak_dB(closed: control.LTI, from_Hz: float, points: int = GRID_POINTS) -> tuple[float, float]:
    """Largest closed-loop magnitude at and above ``from_Hz`` relative to its value at the lowest
    grid frequency (dB), and the frequency it is read at (Hz), on the grid of :func:`grid_Hz`.

    A maximum over a fixed grid, so it moves continuously with the loop's gains (unlike a level
    crossing); a grid step of 0.3 % reads a resonance with damping ratio ≥ 0.05 to 0.003 dB.
    """
    f = grid_Hz(closed, points)
    mag = np.abs(response(closed, np.concatenate(([f[0]], f[f >= from_Hz]))))
    i = int(np.argmax(mag[1:]))
    return float(20.0 * np.log10(mag[1 + i] / mag[0])), float(f[f >= from_Hz][i])


def sensitivity_peak(loop: control.LTI, points: int = GRID_POINTS) -> tuple[float, float]:
    """Peak of the sensitivity ``|S| = 1/|1 + L|`` over (0, Nyquist) in dB, and where (Hz), on the
    grid of :func:`grid_Hz`: ``1/Ms`` is the shortest distance of the Nyquist curve from -1, a
    margin that holds whichever crossing of a loop with several the phase margin is read at
    (Ms ≤ 2, 6 dB, is the usual robustness bound)."""
    f = grid_Hz(loop, points)
    distance = np.abs(1.0 + response(loop, f))
    i = int(np.argmin(distance))
    return float(-20.0 * np.log10(distance[i])), float(f[i])


def complementary(loop: control.LTI) -> control.LTI:
    """Closed-loop ``L / (1 + L)`` of a loop transfer function."""
    return control.feedback(loop, 1)
