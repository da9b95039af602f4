"""Frequency-domain tuners of the drive's gains (the ``ckdrive design`` tuner).

Each step fixes one group of gains from a target, with the loops tuned before it closed:

1. master speed PI: crossover ``ω_s = speed_crossover_fraction · 2π f_1`` on the rigid inertia
   ``J_tot = M_tot (r/i)²`` (``Kv = ω_s J_tot``), ``Ti = speed_integral_ratio / ω_s``;
2. slave speed coupling: ``Ks`` gives the slave branch mode (slave motor on its branch spring) the
   damping ratio ``sync_damping_ratio``: ``Ks = ζ · 2 √(k_b m_motor) · (r/i)²``;
3. slave force PI: ``Ti_F = force_integral_ratio / (2π f_bw)``, ``Kf`` by root finding for the force
   loop's closed-loop bandwidth ``force_bandwidth_Hz`` (checked against the first mode);
4. master position gain ``Kp`` by root finding for ``position_phase_margin_deg``;
5. baseline PID: ``Ti = baseline_integral_ratio / ω_c``; at each crossover ``ω_c`` the derivative
   time is solved for ``baseline_phase_margin_deg`` and ``Kp`` for ``|L(jω_c)| = 1``; ``ω_c`` is the
   highest that keeps ``baseline_gain_margin_dB`` at the drive-train resonance.

Steps 3-4 are repeated until no gain moves by more than 0.1 % (each changes the loop the
other sees). Gains in SI as named.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ck_analysis.design.control_laws import baseline_law
from ck_analysis.design.loops import loop_transfer
from ck_analysis.design.margins import bandwidth_Hz, complementary, margins_grid, phase_margin_deg, response
from ck_analysis.design.plant_model import sampled_plant
from ck_analysis.design.stiffness_modes import modes
from ck_contract.derived import derive
from ck_plant_pkg.lumped import branch_stiffness_N_per_m

Params = Mapping[str, float | int | str | bool]
MAX_PASSES = 4
PASS_TOLERANCE = 1e-3  # relative change of every gain that ends the passes
SEARCH_XTOL = 1e-4  # relative tolerance of the root searches


@dataclass(frozen=True)
class TuningTargets:
    """Targets and shape ratios of the tuner (dimensionless unless named)."""

    position_phase_margin_deg: float = 62.0  # paper
    speed_crossover_fraction: float = 0.25  # speed-loop crossover / first mode
    speed_integral_ratio: float = 4.0  # ω_s Ti
    sync_damping_ratio: float = 0.65
    force_bandwidth_Hz: float = 50.0  # paper
    force_integral_ratio: float = 0.3  # 2π f_bw Ti_F (integral-dominant force loop)
    force_mode_factor: float = 2.0  # warn when the force bandwidth exceeds first mode / factor
    baseline_phase_margin_deg: float = 50.0  # paper
    baseline_gain_margin_dB: float = 6.0
    baseline_integral_ratio: float = 4.0  # ω_c Ti


def _lever_m_per_rad(p: Params) -> float:
    return derive(p).pitch_radius_m / float(p["reducer.ratio"])


def speed_gains(p: Params, t: TuningTargets) -> dict[str, float]:
    """Master speed PI from the crossover fraction of the first mode."""
    w_s = t.speed_crossover_fraction * 2.0 * math.pi * modes(p)[0].frequency_Hz
    inertia = derive(p).total_mass_kg * _lever_m_per_rad(p) ** 2
    return {"master.speed_gain_Nms_per_rad": w_s * inertia,
            "master.speed_integral_time_s": t.speed_integral_ratio / w_s}


def sync_gain(p: Params, t: TuningTargets) -> dict[str, float]:
    """Slave speed coupling for the slave branch mode's damping ratio."""
    critical = 2.0 * math.sqrt(branch_stiffness_N_per_m(p) * derive(p).motor_mass_kg)
    return {"slave.speed_sync_gain_Nms_per_rad": t.sync_damping_ratio * critical * _lever_m_per_rad(p) ** 2}


def _root(fn: Callable[[float], float], lo: float, hi: float, grow: float) -> float:
    """Root of ``fn`` (positive at ``lo``) on a geometric scan from ``lo`` up to ``hi``, refined by brentq."""
    a, fa = lo, fn(lo)
    if fa <= 0.0:
        return lo
    while a < hi:
        b = min(a * grow, hi)
        fb = fn(b)
        if fb <= 0.0:
            return float(brentq(fn, a, b, xtol=SEARCH_XTOL * a))
        a = b
    return hi


def force_gains(p: Params, t: TuningTargets) -> dict[str, float]:
    """Slave force PI for the closed-loop bandwidth target (integral time from the target)."""
    ti = t.force_integral_ratio / (2.0 * math.pi * t.force_bandwidth_Hz)

    def shortfall_Hz(kf: float) -> float:
        loop = loop_transfer({**p, "slave.force_gain": kf, "slave.force_integral_time_s": ti}, "force")
        return t.force_bandwidth_Hz - bandwidth_Hz(complementary(loop))

    return {"slave.force_gain": _root(shortfall_Hz, 1e-3, 10.0, 2.0), "slave.force_integral_time_s": ti}


def position_gain(p: Params, t: TuningTargets) -> dict[str, float]:
    """Master position gain for the phase-margin target."""
    def excess_deg(kp: float) -> float:
        pm = margins_grid(loop_transfer({**p, "master.position_gain_per_s": kp}, "position")).phase_margin_deg
        return pm - t.position_phase_margin_deg

    return {"master.position_gain_per_s": _root(excess_deg, 0.5, 1e4, 2.0)}


def _pid_shape(p: Params, crossover_Hz: float, derivative_ratio: float, t: TuningTargets) -> dict[str, float]:
    """Parallel PID gains with the given shape scaled to |L| = 1 at the crossover."""
    w = 2.0 * math.pi * crossover_Hz
    unit = {"baseline.kp_N_per_m": 1.0, "baseline.ki_N_per_m_s": w / t.baseline_integral_ratio,
            "baseline.kd_Ns_per_m": derivative_ratio / w}
    q = {**p, **unit}
    f = np.array([crossover_Hz])
    plant = sampled_plant(q)[0, 0]  # master torque -> position
    value = -(response(baseline_law(q)[0, 1], f) * response(plant, f))[0]
    return {name: gain / abs(value) for name, gain in unit.items()}


def _pid_phase_margin_deg(p: Params, crossover_Hz: float, derivative_ratio: float, t: TuningTargets) -> float:
    q = {**p, **_pid_shape(p, crossover_Hz, derivative_ratio, t)}
    value = response(loop_transfer(q, "baseline"), np.array([crossover_Hz]))[0]
    return float(phase_margin_deg(np.degrees(np.angle(value))))


def _pid_at(p: Params, crossover_Hz: float, t: TuningTargets) -> dict[str, float]:
    def excess_deg(ratio: float) -> float:
        return t.baseline_phase_margin_deg - _pid_phase_margin_deg(p, crossover_Hz, ratio, t)

    return _pid_shape(p, crossover_Hz, _root(excess_deg, 1e-2, 1e2, 1.5), t)


def baseline_gains(p: Params, t: TuningTargets) -> dict[str, float]:
    """Baseline PID of the single-motor drive for the phase-margin target (see module text)."""
    single = {**p, "control.drive": "single"}

    def excess_dB(crossover_Hz: float) -> float:
        q = {**single, **_pid_at(single, crossover_Hz, t)}
        return margins_grid(loop_transfer(q, "baseline")).gain_margin_dB - t.baseline_gain_margin_dB

    return _pid_at(single, _root(excess_dB, 0.2, modes(single)[0].frequency_Hz, 1.3), t)


def tune(p: Params, targets: TuningTargets | None = None) -> dict[str, float]:
    """All tuned gains (parameter name -> value) of the parameter set ``p``."""
    t = targets or TuningTargets()
    gains = {**speed_gains(p, t), **sync_gain(p, t)}
    w_s = gains["master.speed_gain_Nms_per_rad"] / (derive(p).total_mass_kg * _lever_m_per_rad(p) ** 2)
    gains["master.position_gain_per_s"] = w_s / 4.0  # provisional, well inside the speed loop
    for _ in range(MAX_PASSES):
        before = dict(gains)
        gains.update(force_gains({**p, **gains}, t))
        gains.update(position_gain({**p, **gains}, t))
        if all(abs(gains[k] / before[k] - 1.0) < PASS_TOLERANCE for k in before):
            break
    gains.update(baseline_gains({**p, **gains}, t))
    return gains


def check_targets(p: Params, t: TuningTargets | None = None) -> list[str]:
    """Warnings on targets that sit close to the structure: force bandwidth vs the first mode."""
    t = t or TuningTargets()
    f1 = modes(p)[0].frequency_Hz
    warnings = []
    if t.force_bandwidth_Hz > f1 / t.force_mode_factor:
        warnings.append(
            f"force-loop bandwidth target {t.force_bandwidth_Hz:g} Hz is above first mode / {t.force_mode_factor:g} "
            f"= {f1 / t.force_mode_factor:.1f} Hz (first mode {f1:.1f} Hz; the paper has 50 Hz under 120 Hz, "
            f"a factor {120.0 / 50.0:.1f}): the speed coupling's damping carries the force loop"
        )
    return warnings
