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
the least-squares slope of the carriage speed over the window).

A point measures friction only where the axis was held at a constant speed with its flanks
closed (:func:`left_out_because`): its speed within :data:`SPEED_HELD_FRACTION` of the
reference's, no flank changing sides, ``m dv/dt`` within :data:`INERTIAL_FRACTION` of its force,
its force resisting the motion, and its phase not cut short by the end of the recording. The
points that pass are fitted with the form the master's feedforward holds
(:mod:`ck_master_ctrl_pkg.friction_ff`, its tanh smoothing aside: every point lies far above it),
both directions together, ``F(v) = sign(v) (F_C + sqrt(2e) F_S exp(-(|v|/v_St)²) |v|/v_St + f
|v|)`` with ``v_St = sqrt(2) v_brk``: linear least squares in ``F_C, F_S, f`` for each ``v_brk``
of a logarithmic grid that has two speeds or more on each side of it (the Stribeck peak lies at
``v_brk``: :data:`PEAK_SIDE_SPEEDS`),
the best kept (variable projection); then the fit with a Stribeck term against the one without
(``F_C + f |v|``), by the Bayesian information criterion ``n ln(RSS/n) + k ln n`` (``k`` 4 and 2
unknowns): the term is kept only when it explains more than its two unknowns would by chance.
The search over ``v_brk`` gives noise more room than two unknowns: on a line with noise at the
built-in speeds about one fit in ten keeps a spurious term of one to two noise deviations
(tests/unit/analysis/test_friction_id.py measures it).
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
held at its speed (a loop in a limit cycle)."""
INERTIAL_FRACTION = 0.1
"""A point whose inertial force ``m dv/dt`` is more than this fraction of its force was still
accelerating (a window too short, or too early, for the loop to have settled)."""
MIN_POINTS = 3
"""The fit without a Stribeck term needs this many points (two unknowns, and one to spare)."""
MIN_STRIBECK_POINTS = 5
"""The fit with a Stribeck term needs this many points (four unknowns, and one to spare)."""
PEAK_SIDE_SPEEDS = 2
"""A breakaway velocity is tried only with this many distinct speeds below it and above it: the
Stribeck peak lies at it, and its rise and its fall each need two speeds to be seen. With one
speed alone on a side the term is a bump through that one speed's points, which noise makes: on
a line with 20 N noise such bumps reached 140 N."""
RSS_FLOOR_N2 = 1e-18
"""Smallest mean squared residual the information criterion reads (N²): an exact fit is not
infinitely better than another exact one."""
STRIBECK_GRID_M_S = tuple(float(v) for v in np.logspace(-5.0, 0.0, 251))
"""The breakaway velocities ``v_brk`` the fit tries (m/s): 10 µm/s to 1 m/s, 50 per decade."""


@dataclass(frozen=True)
class Plateau:
    """One constant-speed phase: where its settled part lies (s), the reference's speed and the
    carriage's mean speed (m/s), the friction force (N, along +x: what the drive pushes), the
    inertial force taken off it (N), the steps averaged, how often a flank changed sides in it,
    and whether the recording ends inside the phase."""

    start_s: float
    end_s: float
    reference_velocity_m_s: float
    velocity_m_s: float
    force_N: float
    inertial_N: float
    samples: int
    flank_changes: int
    cut_short: bool


@dataclass(frozen=True)
class Recording:
    """What the identification reads, per step: time (s), the reference's speed (m/s) and
    acceleration (m/s²), the carriage's measured speed (m/s), the motors' force on the carriage
    (N, along +x), the mesh force of each pinion (N); and the mass the motors move (kg)."""

    time_s: np.ndarray
    reference_velocity_m_s: np.ndarray
    reference_accel_m_s2: np.ndarray
    carriage_velocity_m_s: np.ndarray
    drive_force_N: np.ndarray
    mesh_forces_N: tuple[np.ndarray, ...]
    moved_mass_kg: float


def _sign_changes(force_N: np.ndarray) -> int:
    """How often ``force_N`` changes sign (zero samples carry the sign before them)."""
    signs = np.sign(force_N)
    signs = signs[signs != 0.0]
    return int(np.count_nonzero(np.diff(signs)))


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
        inertial_N = rec.moved_mass_kg * float(np.polyfit(t - t[0], v, 1)[0])
        found.append(Plateau(
            start_s=float(t[0]), end_s=float(t[-1]), reference_velocity_m_s=float(rec.reference_velocity_m_s[first]),
            velocity_m_s=float(np.mean(v)), force_N=float(np.mean(rec.drive_force_N[settled])) - inertial_N,
            inertial_N=inertial_N, samples=int(settled.size),
            flank_changes=sum(_sign_changes(force[settled]) for force in rec.mesh_forces_N),
            cut_short=bool(end == rec.time_s.size)))
    return found


def left_out_because(point: Plateau) -> tuple[str, str]:
    """Why ``point`` does not measure friction alone, as a kind and its detail, or ``("", "")``
    when it does."""
    if point.cut_short:
        return "cut short", "by the end of the recording"
    if abs(point.velocity_m_s - point.reference_velocity_m_s) > SPEED_HELD_FRACTION * abs(point.reference_velocity_m_s):
        return "speed not held", f"{point.velocity_m_s * 1e3:.3g} mm/s for {point.reference_velocity_m_s * 1e3:.3g}"
    if point.flank_changes:
        return "flanks changing sides", f"{point.flank_changes} times"
    if point.force_N * point.velocity_m_s <= 0.0:
        return "force not resisting the motion", f"{point.force_N:.4g} N at {point.velocity_m_s * 1e3:.3g} mm/s"
    if abs(point.inertial_N) > INERTIAL_FRACTION * abs(point.force_N):
        return "still accelerating", f"m dv/dt {point.inertial_N:.3g} N of {point.force_N:.4g} N"
    return "", ""


@dataclass(frozen=True)
class FrictionFit:
    """The fitted characteristic: Coulomb level (N), Stribeck rise (N, breakaway less Coulomb)
    and its breakaway velocity (m/s, nan without a Stribeck term), viscous coefficient (N s/m),
    the rms of the points' residuals (N), and the standard errors of the three linear terms
    (``σ² (XᵀX)⁻¹`` with ``σ² = RSS / (n − k)``, the breakaway velocity taken as known; nan where
    no point is to spare, 0 for a term the fit does not hold)."""

    coulomb_N: float
    stribeck_N: float
    stribeck_velocity_m_s: float
    viscous_Ns_per_m: float
    rms_residual_N: float
    coulomb_se_N: float = math.nan
    stribeck_se_N: float = math.nan
    viscous_se_Ns_per_m: float = math.nan

    def force_N(self, velocity_m_s: np.ndarray) -> np.ndarray:
        """The characteristic's force (N, along +x, what the drive must push) at ``velocity_m_s``."""
        speed = np.abs(velocity_m_s)
        return np.sign(velocity_m_s) * (self.coulomb_N + self.viscous_Ns_per_m * speed
                                        + self.stribeck_N * _stribeck_shape(speed, self.stribeck_velocity_m_s))

    def unphysical(self, resolved_se: float) -> list[str]:
        """The terms that come out negative by more than ``resolved_se`` standard errors, which no
        friction has (one closer to zero is only not resolved)."""
        terms = (("Coulomb", self.coulomb_N, self.coulomb_se_N), ("Stribeck", self.stribeck_N, self.stribeck_se_N),
                 ("viscous", self.viscous_Ns_per_m, self.viscous_se_Ns_per_m))
        return [name for name, value, error in terms if value < 0.0 and not -value <= resolved_se * error]


def _stribeck_shape(speed_m_s: np.ndarray, breakaway_m_s: float) -> np.ndarray:
    """``sqrt(2e) exp(-(v/v_St)²) v/v_St`` with ``v_St = sqrt(2) v_brk`` (zero without a Stribeck term)."""
    if not math.isfinite(breakaway_m_s):
        return np.zeros_like(speed_m_s)
    u = speed_m_s / (math.sqrt(2.0) * breakaway_m_s)
    return SQRT_2E * np.exp(-u * u) * u


def _information(rss_N2: float, n: int, unknowns: int) -> float:
    """Bayesian information criterion of a least-squares fit: ``n ln(RSS/n) + k ln n``."""
    return n * math.log(max(rss_N2 / n, RSS_FLOOR_N2)) + unknowns * math.log(n)


def fit(velocity_m_s: np.ndarray, force_N: np.ndarray, commanded_m_s: np.ndarray | None = None) -> FrictionFit:
    """The characteristic through the points (``velocity_m_s`` nonzero, both signs allowed):
    at least :data:`MIN_POINTS`; a Stribeck term needs :data:`MIN_STRIBECK_POINTS` and
    :data:`PEAK_SIDE_SPEEDS` distinct speeds on each side of its breakaway velocity, counted on
    ``commanded_m_s`` (the speeds the points were run at; by default ``velocity_m_s``: measured
    speeds differ by a little between the two directions, and are not two speeds)."""
    speed = np.abs(np.asarray(velocity_m_s, dtype=float))
    along = np.sign(velocity_m_s) * np.asarray(force_N, dtype=float)  # the force resisting each motion
    if speed.size < MIN_POINTS or np.any(speed == 0.0):
        raise ValueError(f"a friction fit needs at least {MIN_POINTS} points at nonzero speeds, got {speed.size}")

    def design_of(breakaway_m_s: float) -> np.ndarray:
        columns = [np.ones_like(speed), speed]
        if math.isfinite(breakaway_m_s):
            columns.append(_stribeck_shape(speed, breakaway_m_s))
        return np.column_stack(columns)

    def solve(breakaway_m_s: float) -> tuple[float, np.ndarray]:
        design = design_of(breakaway_m_s)
        coef, *_ = np.linalg.lstsq(design, along, rcond=None)
        residual = along - design @ coef
        return float(residual @ residual), coef

    best_v = math.nan
    best_rss, best_coef = solve(math.nan)
    best_score = _information(best_rss, speed.size, 2)
    if speed.size >= MIN_STRIBECK_POINTS:
        speeds = np.unique(np.abs(commanded_m_s if commanded_m_s is not None else speed))
        admissible = [v for v in STRIBECK_GRID_M_S
                      if min(np.count_nonzero(speeds < v), np.count_nonzero(speeds > v)) >= PEAK_SIDE_SPEEDS]
        stribeck = min(((solve(v), v) for v in admissible), key=lambda tried: tried[0][0], default=None)
        if stribeck is not None:
            (rss, coef), v = stribeck
            if coef[2] >= 0.0 and _information(rss, speed.size, 4) < best_score:
                best_v, best_rss, best_coef = v, rss, coef
    stribeck_N = float(best_coef[2]) if len(best_coef) == 3 else 0.0
    errors = _standard_errors(design_of(best_v), best_rss)
    return FrictionFit(float(best_coef[0]), stribeck_N, best_v, float(best_coef[1]),
                       math.sqrt(best_rss / speed.size), coulomb_se_N=errors[0],
                       stribeck_se_N=errors[2] if len(errors) == 3 else 0.0, viscous_se_Ns_per_m=errors[1])


def _standard_errors(design: np.ndarray, rss_N2: float) -> list[float]:
    """Standard errors of a least-squares fit's coefficients, ``sqrt(diag(σ² (XᵀX)⁻¹))`` with
    ``σ² = RSS / (n − k)``; nan each when no point is to spare or ``XᵀX`` is singular."""
    n, k = design.shape
    if n <= k:
        return [math.nan] * k
    try:
        covariance = rss_N2 / (n - k) * np.linalg.inv(design.T @ design)
    except np.linalg.LinAlgError:
        return [math.nan] * k
    return [float(math.sqrt(max(c, 0.0))) for c in np.diag(covariance)]
