"""The friction characteristic of an axis from constant-speed runs: the commissioning measurement
a drive's friction feedforward is set from (SINAMICS records it as its friction characteristic;
docs/reference.md §5).

At a constant speed the carriage does not accelerate, so the force the motors put on it holds
exactly what resists the motion (guides, way covers, seals, the reducers' meshing loss):
``F = (tau_master + tau_slave) i / r`` along +x, the preload cancelling between the two. Each
constant-speed phase of the reference (its acceleration exactly zero, its speed not) gives one
point, over the phase after its first ``settle_s`` (the time the loops take to settle after the
acceleration): the carriage's mean measured speed, and the mean of ``F`` less the force of what
acceleration is left, ``m dv/dt`` (``m`` the mass the motors move, carriage and rotors; ``dv/dt``
the least-squares slope of the carriage speed over the window), so a loop still catching up
does not count its inertia as friction. The points are fitted with the form the master's feedforward
holds (:mod:`ck_master_ctrl_pkg.friction_ff`, its tanh smoothing aside: every point lies far
above it), both directions together, ``F(v) = sign(v) (F_C + sqrt(2e) F_S exp(-(|v|/v_St)²)
|v|/v_St + f |v|)`` with ``v_St = sqrt(2) v_brk``: linear least squares in ``F_C, F_S, f`` for
each ``v_brk`` of a logarithmic grid, the best fit kept (variable projection), or the fit without
a Stribeck term when that fits as well or ``F_S`` would come out negative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SQRT_2E = math.sqrt(2.0 * math.e)
AT_CONSTANT_SPEED_M_S2 = 1e-12
"""The reference is at a constant speed where its acceleration is at most this (m/s²): the
interpolator's cruise pieces hold exactly zero."""
MIN_SAMPLES = 10
"""A constant-speed phase with fewer samples after its settling time gives no point."""
SPEED_HELD_FRACTION = 0.1
"""A point whose carriage speed is further than this fraction of the reference's from it was not
held at its speed (a loop in a limit cycle, chattering in its backlash): its force is not friction
alone, which the analysis says."""
SAME_FIT_N = 1e-9
"""Two fits whose rms residuals differ by less than this (N) fit equally (rounding): the one
without a Stribeck term is kept."""
STRIBECK_GRID_M_S = tuple(float(v) for v in np.logspace(-5.0, 0.0, 251))
"""The breakaway velocities ``v_brk`` the fit tries (m/s): 10 µm/s to 1 m/s, 50 per decade."""


@dataclass(frozen=True)
class Plateau:
    """One constant-speed phase: where its settled part lies (s), the reference's speed and the
    carriage's mean speed (m/s), the friction force (N, along +x: what the drive pushes), the
    inertial force taken off it (N) and the steps averaged."""

    start_s: float
    end_s: float
    reference_velocity_m_s: float
    velocity_m_s: float
    force_N: float
    inertial_N: float
    samples: int


@dataclass(frozen=True)
class Recording:
    """What the identification reads, per step: time (s), the reference's speed (m/s) and
    acceleration (m/s²), the carriage's measured speed (m/s), the motors' force on the carriage
    (N, along +x); and the mass they move (kg)."""

    time_s: np.ndarray
    reference_velocity_m_s: np.ndarray
    reference_accel_m_s2: np.ndarray
    carriage_velocity_m_s: np.ndarray
    drive_force_N: np.ndarray
    moved_mass_kg: float


def plateaus(rec: Recording, settle_s: float) -> list[Plateau]:
    """The settled constant-speed phases of the reference, a point each: a phase is a run of
    steps at a constant nonzero reference speed, its first ``settle_s`` left out; phases with
    fewer than :data:`MIN_SAMPLES` steps left give none."""
    cruising = (np.abs(rec.reference_accel_m_s2) <= AT_CONSTANT_SPEED_M_S2) & (rec.reference_velocity_m_s != 0.0)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], cruising.astype(np.int8), [0]))))
    found = []
    for first, end in zip(edges[::2], edges[1::2], strict=True):
        settled = np.flatnonzero(rec.time_s[first:end] >= rec.time_s[first] + settle_s) + first
        if settled.size < MIN_SAMPLES:
            continue
        t, v = rec.time_s[settled], rec.carriage_velocity_m_s[settled]
        slope_m_s2 = float(np.polyfit(t - t[0], v, 1)[0])
        inertial_N = rec.moved_mass_kg * slope_m_s2
        found.append(Plateau(float(t[0]), float(t[-1]), float(rec.reference_velocity_m_s[first]), float(np.mean(v)),
                             float(np.mean(rec.drive_force_N[settled])) - inertial_N, inertial_N,
                             int(settled.size)))
    return found


@dataclass(frozen=True)
class FrictionFit:
    """The fitted characteristic: Coulomb level (N), Stribeck rise (N, breakaway less Coulomb)
    and its breakaway velocity (m/s, nan without a Stribeck term), viscous coefficient (N s/m),
    and the rms of the points' residuals (N)."""

    coulomb_N: float
    stribeck_N: float
    stribeck_velocity_m_s: float
    viscous_Ns_per_m: float
    rms_residual_N: float

    def force_N(self, velocity_m_s: np.ndarray) -> np.ndarray:
        """The characteristic's force (N, along +x, what the drive must push) at ``velocity_m_s``."""
        speed = np.abs(velocity_m_s)
        return np.sign(velocity_m_s) * (self.coulomb_N + self.viscous_Ns_per_m * speed
                                        + self.stribeck_N * _stribeck_shape(speed, self.stribeck_velocity_m_s))


def _stribeck_shape(speed_m_s: np.ndarray, breakaway_m_s: float) -> np.ndarray:
    """``sqrt(2e) exp(-(v/v_St)²) v/v_St`` with ``v_St = sqrt(2) v_brk`` (zero without a Stribeck term)."""
    if not math.isfinite(breakaway_m_s):
        return np.zeros_like(speed_m_s)
    u = speed_m_s / (math.sqrt(2.0) * breakaway_m_s)
    return SQRT_2E * np.exp(-u * u) * u


def fit(velocity_m_s: np.ndarray, force_N: np.ndarray) -> FrictionFit:
    """The characteristic through the points (``velocity_m_s`` nonzero, both signs allowed):
    at least three points for the fit without a Stribeck term, four with it."""
    speed = np.abs(np.asarray(velocity_m_s, dtype=float))
    along = np.sign(velocity_m_s) * np.asarray(force_N, dtype=float)  # the force resisting each motion
    if speed.size < 3 or np.any(speed == 0.0):
        raise ValueError(f"a friction fit needs at least 3 points at nonzero speeds, got {speed.size}")

    def solve(breakaway_m_s: float) -> tuple[float, np.ndarray] | None:
        shape = _stribeck_shape(speed, breakaway_m_s)
        columns = [np.ones_like(speed), speed] + ([shape] if math.isfinite(breakaway_m_s) else [])
        design = np.column_stack(columns)
        coef, *_ = np.linalg.lstsq(design, along, rcond=None)
        if len(coef) == 3 and coef[2] < 0.0:
            return None
        residual = along - design @ coef
        return float(np.sqrt(np.mean(residual * residual))), coef

    best_v, (best_rms, best_coef) = math.nan, solve(math.nan)
    if speed.size >= 4:
        for breakaway_m_s in STRIBECK_GRID_M_S:
            tried = solve(breakaway_m_s)
            if tried is not None and tried[0] < best_rms - SAME_FIT_N:
                best_v, (best_rms, best_coef) = breakaway_m_s, tried
    stribeck_N = float(best_coef[2]) if len(best_coef) == 3 else 0.0
    return FrictionFit(float(best_coef[0]), stribeck_N, best_v, float(best_coef[1]), best_rms)
