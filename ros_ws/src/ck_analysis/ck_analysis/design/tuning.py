"""Frequency-domain tuners of the drive's gains (the ``ckdrive design`` tuner).

Each step fixes one group of gains from a target, with the loops tuned before it closed:

1. master speed PI: crossover ``ω_s = φ · 2π f_1`` (``φ`` the speed-crossover fraction) on the
   rigid inertia ``J_tot = M_tot (r/i)²`` (``Kv = ω_s J_tot``), ``Ti = speed_integral_ratio / ω_s``;
2. slave speed coupling: ``Ks`` gives the slave branch mode (slave motor on its branch spring) the
   damping ratio ``sync_damping_ratio``: ``Ks = ζ · 2 √(k_b m_motor) · (r/i)²``;
3. slave force PI: ``Ti_F = force_integral_ratio / (2π f_bw)``; ``Kf`` is the largest gain for which
   the closed force loop ``T = L/(1+L)`` stays at or below -3 dB at and above ``f_bw =
   force_bandwidth_Hz``, found by root finding on ``max_{f ≥ f_bw} |T(f)|/|T(0)|`` (continuous in
   ``Kf``), and at most the gain that keeps ``break_gain_margin_dB`` / ``break_phase_margin_deg`` at
   the force input. Where ``|T|`` rolls off monotonically this puts the -3 dB bandwidth at ``f_bw``; where a
   mode lifts ``|T|`` again above ``f_bw`` the mode's peak is held at -3 dB and the bandwidth ends
   below ``f_bw`` (:func:`check_targets` says so);
4. master position gain ``Kp`` by root finding for ``position_phase_margin_deg``;
5. baseline PID: ``Ti = baseline_integral_ratio / ω_c``; at each crossover ``ω_c`` the derivative
   time is solved for ``baseline_phase_margin_deg`` and ``Kp`` for ``|L(jω_c)| = 1``; ``ω_c`` is the
   highest that keeps ``baseline_gain_margin_dB`` at the drive-train resonance.

Steps 3-4 are repeated until no gain moves by more than 0.1 % (each changes the loop the
other sees). The default targets fix ``speed_crossover_fraction`` (0.28: the standstill needs that
speed loop, docs/results.md). Set to ``None``, ``φ`` is the largest fraction for which
the position loop, tuned for its phase margin, keeps ``position_gain_margin_dB`` and the speed loop
(position loop open) keeps ``speed_phase_margin_deg``: a bracketing root search (steps 1-4 at each
trial ``φ``) on the smaller relative excess of the two margins, each falling continuously as the
speed loop gets faster, together with the margins at the breaks of ``fraction_breaks``.
Whichever margin reaches its target first sets ``φ``. The one-motor cascade (``single.*``,
:func:`single_gains`) follows the same rules with the baseline's phase-margin target, its position
loop broken at its dual position feedback, whose time constant is ``dual_feedback_ratio / Kp``
(solved with ``Kp`` until neither moves by 0.1 %).
The force and position loops are linear in ``Kf`` and ``Kp`` (the gain multiplies every path of
the broken signal), so each search scales one loop built at unit gain. Gains in SI as named.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq

from ck_analysis.design.control_laws import baseline_law
from ck_analysis.design.loops import loop_transfer
from ck_analysis.design.margins import bandwidth_Hz, complementary, margins_grid, peak_dB, phase_margin_deg, response
from ck_analysis.design.plant_model import sampled_plant
from ck_analysis.design.stiffness_modes import modes
from ck_contract.derived import derive
from ck_plant_pkg.lumped import branch_stiffness_N_per_m

Params = Mapping[str, float | int | str | bool]
MAX_PASSES = 4
PASS_TOLERANCE = 1e-3  # relative change of every gain that ends the passes
SEARCH_XTOL = 1e-4  # relative tolerance of the root searches
FRACTION_SEARCH = (0.05, 0.5, 1.5)  # speed-crossover fraction: scan start, end, growth factor
FRACTION_XTOL = 1e-3  # relative tolerance of the fraction search (about 0.1° / 0.01 dB of the margins)
HALF_POWER_DB = 20.0 * math.log10(1.0 / math.sqrt(2.0))  # -3.01 dB
FORCE_SHORTFALL = 0.05  # relative shortfall of the force bandwidth from its target that check_targets reports
BOUND_TOLERANCE_DB = 0.1  # a force-loop peak this close to -3 dB is on the tuner's bound (gains rounded)
DEG_PER_DB = 5.0  # weighs a phase-margin excess against the dB excesses in one root search (sign is what counts)


@dataclass(frozen=True)
class TuningTargets:
    """Targets and shape ratios of the tuner (dimensionless unless named)."""

    position_phase_margin_deg: float = 62.0  # paper
    position_gain_margin_dB: float = 12.0  # paper: bounds the speed-crossover fraction
    speed_phase_margin_deg: float = 45.0  # the speed loop's own bound on the speed-crossover fraction
    break_gain_margin_dB: float = 12.0  # every break (torque command, scale, force input): paper's 12 dB
    break_phase_margin_deg: float = 45.0  # every break: the usual floor of a servo loop
    fraction_breaks: tuple[str, ...] = ("scale",)  # breaks whose margins also bound the speed-crossover fraction
    # speed-loop crossover / first mode; None: solved (module text). Fixed by the standstill requirement:
    # the ±0.5 µm hold after a stop needs the cascade this fast (docs/results.md, Design: 0.19, the solved
    # value, holds to 1.7 µm after the step); the speed loop's own PM and the torque-command break pay for it.
    speed_crossover_fraction: float | None = 0.28
    speed_integral_ratio: float = 4.0  # ω_s Ti
    sync_damping_ratio: float = 0.65
    force_bandwidth_Hz: float = 50.0  # paper; |T| of the force loop kept ≤ -3 dB at and above it
    force_integral_ratio: float = 0.3  # 2π f_bw Ti_F (integral-dominant force loop)
    force_mode_factor: float = 2.0  # warn when the force bandwidth exceeds first mode / factor
    baseline_phase_margin_deg: float = 50.0  # paper
    baseline_gain_margin_dB: float = 6.0
    baseline_integral_ratio: float = 4.0  # ω_c Ti
    dual_feedback_ratio: float = 4.0  # Kp tau of the one-motor cascade's dual position feedback: the scale's
    # share fades in a quarter of the position loop's speed, so the play stays out of the loop's crossover


MARGINS_FIRST = TuningTargets(speed_crossover_fraction=None, fraction_breaks=("scale", "torque"))
"""The tuning that puts every break's margins first: the speed-crossover fraction solved for the
largest one that also keeps 12 dB / 45° at the torque command (docs/margins_first.yaml holds its
gains; the drive then loses its standstill, docs/results.md)."""


def _lever_m_per_rad(p: Params) -> float:
    return derive(p).pitch_radius_m / float(p["reducer.ratio"])


def _rigid_inertia_kg_m2(p: Params) -> float:
    return derive(p).total_mass_kg * _lever_m_per_rad(p) ** 2


def speed_gains(p: Params, fraction: float, t: TuningTargets) -> dict[str, float]:
    """Master speed PI for a crossover at ``fraction`` of the first mode."""
    w_s = fraction * 2.0 * math.pi * modes(p)[0].frequency_Hz
    return {"master.speed_gain_Nms_per_rad": w_s * _rigid_inertia_kg_m2(p),
            "master.speed_integral_time_s": t.speed_integral_ratio / w_s}


def speed_crossover_fraction_of(p: Params) -> float:
    """Speed-loop crossover of ``p``'s speed gain on the rigid inertia over the first mode."""
    w_s = float(p["master.speed_gain_Nms_per_rad"]) / _rigid_inertia_kg_m2(p)
    return w_s / (2.0 * math.pi * modes(p)[0].frequency_Hz)


def sync_gain(p: Params, t: TuningTargets) -> dict[str, float]:
    """Slave speed coupling for the slave branch mode's damping ratio."""
    critical = 2.0 * math.sqrt(branch_stiffness_N_per_m(p) * derive(p).motor_mass_kg)
    return {"slave.speed_sync_gain_Nms_per_rad": t.sync_damping_ratio * critical * _lever_m_per_rad(p) ** 2}


def _root(fn: Callable[[float], float], lo: float, hi: float, grow: float, xtol: float = SEARCH_XTOL) -> float:
    """First root of ``fn`` (positive at ``lo``) on a geometric scan from ``lo`` up to ``hi``, refined by
    brentq to the relative tolerance ``xtol``; ``lo`` or ``hi`` when ``fn`` has no sign change there."""
    a, fa = lo, fn(lo)
    if fa <= 0.0:
        return lo
    while a < hi:
        b = min(a * grow, hi)
        fb = fn(b)
        if fb <= 0.0:
            return float(brentq(fn, a, b, xtol=xtol * a))
        a = b
    return hi


def force_gains(p: Params, t: TuningTargets) -> dict[str, float]:
    """Slave force PI: integral time from the target, ``Kf`` the largest gain that keeps the closed
    force loop at or below -3 dB at and above ``force_bandwidth_Hz`` (module text, step 3)."""
    ti = t.force_integral_ratio / (2.0 * math.pi * t.force_bandwidth_Hz)
    unit = loop_transfer({**p, "slave.force_gain": 1.0, "slave.force_integral_time_s": ti}, "force")

    def headroom_dB(kf: float) -> float:
        closed = HALF_POWER_DB - peak_dB(complementary(kf * unit), t.force_bandwidth_Hz)[0]
        margins = margins_grid(kf * unit)
        return min(closed, margins.gain_margin_dB - t.break_gain_margin_dB,
                   (margins.phase_margin_deg - t.break_phase_margin_deg) / DEG_PER_DB)

    return {"slave.force_gain": _root(headroom_dB, 1e-3, 10.0, 2.0), "slave.force_integral_time_s": ti}


def position_gain(p: Params, t: TuningTargets) -> dict[str, float]:
    """Master position gain for the phase-margin target."""
    unit = loop_transfer({**p, "master.position_gain_per_s": 1.0}, "position")

    def excess_deg(kp: float) -> float:
        return margins_grid(kp * unit).phase_margin_deg - t.position_phase_margin_deg

    return {"master.position_gain_per_s": _root(excess_deg, 0.5, 1e4, 2.0)}


def _pid_loop(p: Params, plant: control.StateSpace, crossover_Hz: float) -> complex:
    """Baseline loop ``L = -C P`` at one frequency (``plant``: master torque -> position)."""
    f = np.array([crossover_Hz])
    return complex(-(response(baseline_law(p)[0, 1], f) * response(plant, f))[0])


def _pid_shape(p: Params, plant: control.StateSpace, crossover_Hz: float, derivative_ratio: float,
               t: TuningTargets) -> dict[str, float]:
    """Parallel PID gains with the given shape scaled to |L| = 1 at the crossover."""
    w = 2.0 * math.pi * crossover_Hz
    unit = {"baseline.kp_N_per_m": 1.0, "baseline.ki_N_per_m_s": w / t.baseline_integral_ratio,
            "baseline.kd_Ns_per_m": derivative_ratio / w}
    scale = abs(_pid_loop({**p, **unit}, plant, crossover_Hz))
    return {name: gain / scale for name, gain in unit.items()}


def _pid_at(p: Params, plant: control.StateSpace, crossover_Hz: float, t: TuningTargets) -> dict[str, float]:
    def excess_deg(ratio: float) -> float:
        value = _pid_loop({**p, **_pid_shape(p, plant, crossover_Hz, ratio, t)}, plant, crossover_Hz)
        return t.baseline_phase_margin_deg - float(phase_margin_deg(math.degrees(np.angle(value))))

    return _pid_shape(p, plant, crossover_Hz, _root(excess_deg, 1e-2, 1e2, 1.5), t)


def baseline_gains(p: Params, t: TuningTargets) -> dict[str, float]:
    """Baseline PID of the single-motor drive for the phase-margin target (see module text)."""
    single = {**p, "control.drive": "single_pid"}
    plant = sampled_plant(single)[0, 0]

    def excess_dB(crossover_Hz: float) -> float:
        q = {**single, **_pid_at(single, plant, crossover_Hz, t)}
        return margins_grid(loop_transfer(q, "baseline")).gain_margin_dB - t.baseline_gain_margin_dB

    return _pid_at(single, plant, _root(excess_dB, 0.2, modes(single)[0].frequency_Hz, 1.3), t)


def cascade_gains(p: Params, fraction: float, t: TuningTargets) -> dict[str, float]:
    """Master and slave gains (steps 1-4) for a speed crossover at ``fraction`` of the first mode."""
    gains = {**speed_gains(p, fraction, t), **sync_gain(p, t)}
    w_s = gains["master.speed_gain_Nms_per_rad"] / _rigid_inertia_kg_m2(p)
    gains["master.position_gain_per_s"] = w_s / 4.0  # provisional, well inside the speed loop
    for _ in range(MAX_PASSES):
        before = dict(gains)
        gains.update(force_gains({**p, **gains}, t))
        gains.update(position_gain({**p, **gains}, t))
        if all(abs(gains[k] / before[k] - 1.0) < PASS_TOLERANCE for k in before):
            break
    return gains


def margin_excess(p: Params, t: TuningTargets) -> float:
    """Smaller relative excess of the position loop's gain margin and the speed loop's phase margin
    over their targets (``GM / GM_target - 1``, ``PM / PM_target - 1``): negative once either falls short."""
    position = margins_grid(loop_transfer(p, "position")).gain_margin_dB / t.position_gain_margin_dB
    speed = margins_grid(loop_transfer(p, "speed")).phase_margin_deg / t.speed_phase_margin_deg
    excess = [position, speed]
    for loop in t.fraction_breaks:
        margins = margins_grid(loop_transfer(p, loop))
        excess += [margins.gain_margin_dB / t.break_gain_margin_dB, margins.phase_margin_deg / t.break_phase_margin_deg]
    return min(excess) - 1.0


def tuned_cascade(p: Params, t: TuningTargets) -> dict[str, float]:
    """Cascade gains at the fixed ``speed_crossover_fraction``, or else at the largest fraction for
    which :func:`margin_excess` stays ≥ 0 (module text)."""
    if t.speed_crossover_fraction is not None:
        return cascade_gains(p, t.speed_crossover_fraction, t)
    trials: dict[float, dict[str, float]] = {}

    def excess(fraction: float) -> float:
        trials[fraction] = cascade_gains(p, fraction, t)
        return margin_excess({**p, **trials[fraction]}, t)

    lo, hi, grow = FRACTION_SEARCH
    fraction = _root(excess, lo, hi, grow, FRACTION_XTOL)
    return trials[fraction] if fraction in trials else cascade_gains(p, fraction, t)


def single_gains_at(p: Params, fraction: float, t: TuningTargets) -> dict[str, float]:
    """One-motor cascade (``control.drive = single``) at a speed crossover of ``fraction`` times its
    first mode: speed PI on the rigid one-motor inertia, ``Kp`` for the baseline's phase margin."""
    q = {**p, "control.drive": "single"}
    w_s = fraction * 2.0 * math.pi * modes(q)[0].frequency_Hz
    gains = {"single.speed_gain_Nms_per_rad": w_s * _rigid_inertia_kg_m2(q),
             "single.speed_integral_time_s": t.speed_integral_ratio / w_s,
             "single.dual_feedback_time_s": float(p["single.dual_feedback_time_s"])}
    for _ in range(MAX_PASSES):
        unit = loop_transfer({**q, **gains, "single.position_gain_per_s": 1.0}, "position")

        def excess_deg(kp: float, unit: control.StateSpace = unit) -> float:
            return margins_grid(kp * unit).phase_margin_deg - t.baseline_phase_margin_deg

        kp = _root(excess_deg, 0.5, 1e4, 2.0)
        tau_s = t.dual_feedback_ratio / kp
        done = abs(tau_s / gains["single.dual_feedback_time_s"] - 1.0) < PASS_TOLERANCE
        gains.update({"single.position_gain_per_s": kp, "single.dual_feedback_time_s": tau_s})
        if done:
            break
    return gains


def single_gains(p: Params, t: TuningTargets) -> dict[str, float]:
    """One-motor cascade at the largest speed crossover keeping the position loop's gain margin and
    the speed loop's phase margin (the rules of :func:`tuned_cascade`, with the scale break)."""
    q = {**p, "control.drive": "single"}

    def excess(fraction: float) -> float:
        return margin_excess({**q, **single_gains_at(p, fraction, t)}, t)

    lo, hi, grow = FRACTION_SEARCH
    return single_gains_at(p, _root(excess, lo, hi, grow, FRACTION_XTOL), t)


def tune(p: Params, targets: TuningTargets | None = None) -> dict[str, float]:
    """All tuned gains (parameter name -> value) of the parameter set ``p``."""
    t = targets or TuningTargets()
    gains = tuned_cascade(p, t)
    gains.update(baseline_gains({**p, **gains}, t))
    gains.update(single_gains({**p, **gains}, t))
    return gains


def check_targets(p: Params, t: TuningTargets | None = None) -> list[str]:
    """Warnings on targets that sit close to the structure: the force bandwidth target vs the first
    mode, and a force loop of ``p`` whose -3 dB bandwidth ends below the target."""
    t = t or TuningTargets()
    f1 = modes(p)[0].frequency_Hz
    warnings = []
    if t.force_bandwidth_Hz > f1 / t.force_mode_factor:
        warnings.append(
            f"force-loop bandwidth target {t.force_bandwidth_Hz:g} Hz is above first mode / {t.force_mode_factor:g} "
            f"= {f1 / t.force_mode_factor:.1f} Hz (first mode {f1:.1f} Hz; the paper has 50 Hz under 120 Hz, "
            f"a factor {120.0 / 50.0:.1f}): the speed coupling's damping carries the force loop"
        )
    closed = complementary(loop_transfer(p, "force"))
    bandwidth = bandwidth_Hz(closed)
    if not bandwidth >= (1.0 - FORCE_SHORTFALL) * t.force_bandwidth_Hz:
        lift_dB, lift_Hz = peak_dB(closed, t.force_bandwidth_Hz)
        if lift_dB > HALF_POWER_DB - BOUND_TOLERANCE_DB:
            reason = (f"above the target |T| rises to {lift_dB:.1f} dB at {lift_Hz:.0f} Hz (first mode {f1:.1f} Hz), "
                      "so no force gain reaches the target with |T| at or below -3 dB beyond it")
        else:
            reason = (f"the force input's gain-margin floor ({t.break_gain_margin_dB:g} dB) holds the force gain "
                      f"(|T| above the target peaks at {lift_dB:.1f} dB)")
        warnings.append(f"force-loop -3 dB bandwidth {bandwidth:.1f} Hz is below the "
                        f"{t.force_bandwidth_Hz:g} Hz target: {reason}")
    return warnings
