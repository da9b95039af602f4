"""Replay metrics: pure functions on numpy arrays, SI inputs, the output unit in each name.

Every definition here is the one stated in docs/metrics.md. A metric that is undefined for its
input (no samples, a zero denominator, a signal that never settles) is ``nan``; callers drop it
and say why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

UM_PER_M = 1e6
MS_PER_S = 1e3
KN_PER_N = 1e-3
MOVING_SPEED_M_S = 1e-6
"""Reference speeds at or below this (1 µm/s) count as standing still when reversals are found."""


# --- positions and errors ---------------------------------------------------------------------

def tool_position_m(carriage_m: np.ndarray, elastic_m: np.ndarray) -> np.ndarray:
    """Tool position (m): true carriage position plus the tool-side elastic deflection."""
    return np.asarray(carriage_m) + np.asarray(elastic_m)


def positioning_error_m(position_m: np.ndarray, reference_m: np.ndarray) -> np.ndarray:
    """Positioning error ``e = position − reference`` (m)."""
    return np.asarray(position_m) - np.asarray(reference_m)


def window_mask(time_s: np.ndarray, start_s: float, end_s: float) -> np.ndarray:
    """Boolean mask of the samples in the half-open window ``start_s <= t < end_s``."""
    t = np.asarray(time_s)
    return (t >= start_s) & (t < end_s)


def _empty(values: np.ndarray) -> bool:
    return np.asarray(values).size == 0


# --- tracking ---------------------------------------------------------------------------------

def max_abs_error_um(error_m: np.ndarray) -> float:
    """Maximum absolute error ``max |e|`` (µm)."""
    e = np.asarray(error_m, dtype=float)
    return math.nan if _empty(e) else float(np.max(np.abs(e)) * UM_PER_M)


def rms_error_um(error_m: np.ndarray) -> float:
    """Root-mean-square error ``sqrt(mean e²)`` (µm), the mean not removed."""
    e = np.asarray(error_m, dtype=float)
    return math.nan if _empty(e) else float(np.sqrt(np.mean(e**2)) * UM_PER_M)


def std_um(error_m: np.ndarray) -> float:
    """Standard deviation of the error about its mean, population form (``ddof = 0``) (µm)."""
    e = np.asarray(error_m, dtype=float)
    return math.nan if _empty(e) else float(np.std(e) * UM_PER_M)


def tail(values: np.ndarray, fraction: float = 0.1) -> np.ndarray:
    """The last ``ceil(fraction · n)`` samples (at least one) of ``values``."""
    v = np.asarray(values)
    return v[len(v) - max(1, math.ceil(fraction * len(v))):] if len(v) else v


def steady_state_error_um(error_m: np.ndarray, tail_fraction: float = 0.1) -> float:
    """Steady-state error: mean of ``e`` over the last ``tail_fraction`` of the window (µm)."""
    e = tail(np.asarray(error_m, dtype=float), tail_fraction)
    return math.nan if _empty(e) else float(np.mean(e) * UM_PER_M)


def overshoot_pct(response_m: np.ndarray, initial_m: float, final_m: float) -> float:
    """Step overshoot: ``100 · max(0, max_t s (y − y_final)) / |y_final − y_0|`` (%).

    ``s = sign(y_final − y_0)``: only excursions beyond the final value in the direction of the
    step count. ``nan`` when ``y_final = y_0``.
    """
    y = np.asarray(response_m, dtype=float)
    amplitude = final_m - initial_m
    if amplitude == 0.0 or _empty(y):
        return math.nan
    beyond = np.max(np.sign(amplitude) * (y - final_m))
    return float(100.0 * max(0.0, beyond) / abs(amplitude))


def time_to_band_s(time_s: np.ndarray, signal: np.ndarray, centre: float, half_band: float, start_s: float) -> float:
    """Time from ``start_s`` until ``signal`` enters ``centre ± half_band`` for good (s).

    The instant is the sample after the last sample outside the band; 0 when no sample is
    outside; ``nan`` when the last sample is outside (it never settles within the record), when
    there are no samples, or when the band is not finite.
    """
    t = np.asarray(time_s, dtype=float)
    if not (math.isfinite(centre) and math.isfinite(half_band)):
        return math.nan
    outside = np.flatnonzero(np.abs(np.asarray(signal, dtype=float) - centre) > half_band)
    if outside.size == 0:
        return 0.0 if t.size else math.nan
    last = int(outside[-1])
    return math.nan if last + 1 >= t.size else float(t[last + 1] - start_s)


@dataclass(frozen=True)
class HarmonicFit:
    """Least-squares fit ``e(t) ≈ c_0 + Σ_k A_k sin(2π k f_0 t + φ_k)``, ``k = 1 … N``.

    ``amplitudes_m[k − 1]`` is ``A_k`` (m); ``residual_rms_m`` the RMS of ``e`` minus the DC term
    and the fundamental (everything that is not ``c_0`` or ``k = 1``).
    """

    freq_Hz: float
    amplitudes_m: np.ndarray
    residual_rms_m: float

    @property
    def thd_pct(self) -> float:
        """THD of the error: ``100 · sqrt(Σ_{k=2..N} A_k²) / A_1`` (%): harmonics of the reference
        frequency ``f_0`` (``k ≥ 2``) against the error's component at ``f_0``."""
        a = self.amplitudes_m
        return math.nan if a.size == 0 or a[0] == 0.0 else float(100.0 * np.sqrt(np.sum(a[1:] ** 2)) / a[0])

    @property
    def thd_n_pct(self) -> float:
        """THD+N of the error: ``100 · rms(e − c_0 − fundamental) / (A_1 / √2)`` (%): all content
        that is not DC or the fundamental (mesh-frequency ripple, noise included)."""
        a = self.amplitudes_m
        return math.nan if a.size == 0 or a[0] == 0.0 else float(100.0 * self.residual_rms_m * math.sqrt(2.0) / a[0])


def harmonic_fit(time_s: np.ndarray, signal_m: np.ndarray, freq_Hz: float, harmonics: int = 10) -> HarmonicFit:
    """Fit DC and harmonics ``k = 1 … N`` of ``freq_Hz`` to ``signal_m`` by least squares.

    The window is the longest whole number of periods ``1/f_0`` from the first sample;
    ``N = min(harmonics, k_max)`` with ``k_max`` the highest harmonic below the Nyquist
    frequency of the sampling. Fewer than one whole period gives an empty fit (THD ``nan``).
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(signal_m, dtype=float)
    empty = HarmonicFit(freq_Hz, np.zeros(0), math.nan)
    if t.size < 3 or freq_Hz <= 0.0:
        return empty
    periods = math.floor((t[-1] - t[0]) * freq_Hz + 1e-9)
    keep = t < t[0] + periods / freq_Hz - 1e-12
    t, y = t[keep] - t[0], y[keep]
    dt = float(np.median(np.diff(t))) if t.size > 1 else math.inf
    n_harm = min(harmonics, math.ceil(0.5 / (dt * freq_Hz)) - 1)
    if periods < 1 or n_harm < 1:
        return empty
    phase = 2.0 * math.pi * freq_Hz * np.outer(t, np.arange(1, n_harm + 1))
    design = np.column_stack([np.ones_like(t), np.cos(phase), np.sin(phase)])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    cos_c, sin_c = coef[1 : n_harm + 1], coef[n_harm + 1 :]
    amplitudes = np.hypot(cos_c, sin_c)
    residual = y - coef[0] - cos_c[0] * design[:, 1] - sin_c[0] * design[:, n_harm + 1]
    return HarmonicFit(freq_Hz, amplitudes, float(np.sqrt(np.mean(residual**2))))


def peak_force_kN(force_N: np.ndarray) -> float:
    """Peak absolute force ``max |F|`` (kN)."""
    f = np.asarray(force_N, dtype=float)
    return math.nan if _empty(f) else float(np.max(np.abs(f)) * KN_PER_N)


# --- reversal ---------------------------------------------------------------------------------

def reversal_indices(time_s: np.ndarray, velocity_m_s: np.ndarray, window_s: float) -> np.ndarray:
    """Samples where the direction of motion reverses, with ``window_s`` of record after them.

    Direction is ``sign(v)`` for ``|v| > MOVING_SPEED_M_S``, carried over standstill; a reversal
    is the first moving sample whose direction differs from the previous moving sample's.
    """
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    moving = np.flatnonzero(np.abs(v) > MOVING_SPEED_M_S)
    direction = np.sign(v[moving])
    reversals = moving[1:][direction[1:] != direction[:-1]]
    return reversals[t[reversals] + window_s <= t[-1]] if t.size else reversals


def reversal_errors_um(time_s: np.ndarray, error_m: np.ndarray, reversals: np.ndarray, window_s: float) -> np.ndarray:
    """Reversal error of each reversal ``r``: ``max |e|`` over ``[t_r, t_r + window_s]`` (µm)."""
    t = np.asarray(time_s, dtype=float)
    e = np.abs(np.asarray(error_m, dtype=float))
    ends = np.searchsorted(t, t[reversals] + window_s, side="right")
    return np.array([e[r:end].max() * UM_PER_M for r, end in zip(reversals, ends, strict=True)])


def three_sigma_um(values_um: np.ndarray) -> float:
    """Three sample standard deviations (``ddof = 1``) of per-event values (µm); ``nan`` below 2."""
    v = np.asarray(values_um, dtype=float)
    return math.nan if v.size < 2 else float(3.0 * np.std(v, ddof=1))


def pitch_line_deflection_m(
    motor_angle_rad: np.ndarray, carriage_m: np.ndarray, pitch_radius_m: float, ratio: float
) -> np.ndarray:
    """Branch deflection at the pitch line without the rack pitch error: ``r θ / i − x`` (m)."""
    return pitch_radius_m * np.asarray(motor_angle_rad) / ratio - np.asarray(carriage_m)


def lost_motion_m(time_s: np.ndarray, deflection_m: np.ndarray, reversals: np.ndarray, window_s: float) -> np.ndarray:
    """Lost motion at each reversal ``r``: ``|δ(t_r + w) − δ(t_r − w)|`` (m), ``w = window_s``.

    ``δ`` is the master branch's pitch-line deflection; times are taken at the nearest sample at
    or after ``t_r − w`` (the first sample when the record starts later) and at or before
    ``t_r + w``.
    """
    t = np.asarray(time_s, dtype=float)
    d = np.asarray(deflection_m, dtype=float)
    before = np.searchsorted(t, t[reversals] - window_s, side="left")
    after = np.searchsorted(t, t[reversals] + window_s, side="right") - 1
    return np.abs(d[after] - d[before])


def clearance_elimination_pct(lost_motion: np.ndarray, gap_m: float) -> float:
    """Clearance elimination: ``100 · (1 − mean_r lost_motion_r / gap)`` (%).

    100 % when the master flank never leaves contact, 0 % when each reversal crosses the whole
    gap; negative when the lost motion exceeds the gap (elastic wind-up on top of the gap).
    ``nan`` without reversals or without a gap.
    """
    lm = np.asarray(lost_motion, dtype=float)
    return math.nan if lm.size == 0 or gap_m <= 0.0 else float(100.0 * (1.0 - lm.mean() / gap_m))


# --- disturbance ------------------------------------------------------------------------------

def rejection_ratio(cutting_force_N: np.ndarray, deviation_m: np.ndarray, static_stiffness_N_per_m: float) -> float:
    """Disturbance rejection ratio: ``(max |F_cut| / K_static) / max |Δe|`` (dimensionless).

    The static deflection the peak cutting force would cause on the bare mechanics (motors
    held) over the largest error deviation the drive let through in the window; > 1 means the
    control holds the tool stiffer than the mechanics alone.
    """
    f = np.asarray(cutting_force_N, dtype=float)
    dev = np.asarray(deviation_m, dtype=float)
    if _empty(f) or _empty(dev) or np.max(np.abs(dev)) == 0.0:
        return math.nan
    return float(np.max(np.abs(f)) / static_stiffness_N_per_m / np.max(np.abs(dev)))


def observer_residual_pct(cutting_force_N: np.ndarray, estimate_N: np.ndarray, offset_N: float) -> float:
    """DOB residual: ``100 · rms(d̂ − offset − F_cut) / rms(F_cut)`` (%).

    ``offset`` is the observer's reading without the disturbance (friction, drag), i.e. the mean
    of ``d̂ − F_cut`` before the window. 0 % is a perfect estimate. ``nan`` when ``F_cut ≡ 0``.
    """
    f = np.asarray(cutting_force_N, dtype=float)
    if _empty(f) or not np.any(f):
        return math.nan
    residual = np.asarray(estimate_N, dtype=float) - offset_N - f
    return float(100.0 * np.sqrt(np.mean(residual**2)) / np.sqrt(np.mean(f**2)))


# --- preload ----------------------------------------------------------------------------------

def measured_preload_N(slave_mesh_force_N: np.ndarray) -> np.ndarray:
    """Measured preload ``−F_slave`` (N): the slave mesh force pulls the carriage in −x."""
    return -np.asarray(slave_mesh_force_N, dtype=float)


def preload_engaged_index(measured_N: np.ndarray, command_N: np.ndarray, fraction: float = 0.9) -> int | None:
    """First sample where the command is positive and the measured preload reaches
    ``fraction`` of it; ``None`` when the preload never engages."""
    cmd = np.asarray(command_N, dtype=float)
    hit = np.flatnonzero((cmd > 0.0) & (np.asarray(measured_N, dtype=float) >= fraction * cmd))
    return int(hit[0]) if hit.size else None


def range_kN(force_N: np.ndarray) -> tuple[float, float, float]:
    """``(min, mean, max)`` of a force (kN); ``nan`` each without samples."""
    f = np.asarray(force_N, dtype=float)
    if _empty(f):
        return math.nan, math.nan, math.nan
    return float(f.min() * KN_PER_N), float(f.mean() * KN_PER_N), float(f.max() * KN_PER_N)
