"""Values derived from the parameters: gear geometry, mesh stiffness, reflected inertia.

Nothing here is typed in: each value is a formula of the parameters (docs/reference.md §2-3).
Translational quantities are at the pinion pitch line (radius ``r = m z / 2``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ck_contract.errors import ParameterError

ARCMIN_RAD = math.pi / (180.0 * 60.0)
PRELOAD_HEADROOM_SHARE = 0.9  # preload cap as a share of the motor force limit: room for the force loop
RK4_STABILITY_LIMIT = 2.5  # |lambda| dt_sub must stay below this (RK4 real-axis limit is 2.785)


@dataclass(frozen=True)
class Derived:
    """Derived drive quantities (SI units, translational at the pitch line)."""

    pitch_radius_m: float
    pitch_m: float
    base_radius_m: float
    tip_radius_m: float
    contact_ratio: float
    overlap_ratio: float
    single_pair_stiffness_N_per_m: float
    double_pair_stiffness_N_per_m: float
    mean_mesh_stiffness_N_per_m: float
    reducer_stiffness_N_per_m: float
    branch_mean_stiffness_N_per_m: float
    branch_max_stiffness_N_per_m: float
    reducer_backlash_m: float
    total_backlash_m: float
    motor_mass_kg: float
    total_mass_kg: float
    branch_damping_Ns_per_m: float
    motor_force_limit_N: float
    rapid_mesh_freq_Hz: float


def series(*stiffness_N_per_m: float) -> float:
    """Stiffness of springs in series: 1 / sum(1 / k_i)."""
    return 1.0 / sum(1.0 / k for k in stiffness_N_per_m)


def contact_ratio(module_m: float, teeth: int, pressure_angle_rad: float, addendum_coef: float) -> float:
    """Transverse contact ratio of a pinion with a rack (z2 -> infinity).

    eps_a = [sqrt(ra1^2 - rb1^2) - r1 sin(a) + ha2 / sin(a)] / (pi m cos(a)), ha2 = ha* m.
    """
    r1 = module_m * teeth / 2.0
    ra1 = r1 + addendum_coef * module_m
    rb1 = r1 * math.cos(pressure_angle_rad)
    ha2 = addendum_coef * module_m
    s = math.sin(pressure_angle_rad)
    return (math.sqrt(ra1**2 - rb1**2) - r1 * s + ha2 / s) / (math.pi * module_m * math.cos(pressure_angle_rad))


def mesh_frequency_Hz(speed_m_s: float, module_m: float) -> float:
    """Tooth-mesh frequency f_m = |v| / (pi m) of a pinion rolling on a rack."""
    return abs(speed_m_s) / (math.pi * module_m)


def derive(p: Mapping[str, float | int | str | bool]) -> Derived:
    """Compute the derived quantities of a validated parameter set."""
    m = float(p["gear.module_m"])
    z = int(p["gear.teeth"])
    alpha = math.radians(float(p["gear.pressure_angle_deg"]))
    beta = math.radians(float(p["gear.helix_angle_deg"]))
    b = float(p["gear.face_width_m"])
    r = m * z / 2.0
    eps = contact_ratio(m, z, alpha, float(p["gear.addendum_coef"]))
    k1 = float(p["gear.single_pair_stiffness_N_per_mm_um"]) * 1e6 * (b * 1e3)  # N/(mm um) * mm -> N/m
    k_mean = k1 * (0.75 * eps + 0.25)  # ISO 6336-1 c_gamma_alpha
    # Double-pair stiffness chosen so the rectangular wave's mean equals the ISO mean:
    # k1 (2 - eps) + k2 (eps - 1) = k_mean.
    k2 = (k_mean - k1 * (2.0 - eps)) / (eps - 1.0) if eps > 1.0 else k1
    i = float(p["reducer.ratio"])
    k_red = float(p["reducer.stiffness_Nm_per_rad"]) / r**2
    k_rack = float(p["rack.mount_stiffness_N_per_m"])
    k_branch_mean = series(k_red, k_mean, k_rack)
    k_branch_max = series(k_red, max(k1, k2), k_rack)
    b_red = float(p["reducer.backlash_arcmin"]) * ARCMIN_RAD * r
    m_motor = float(p["motor.inertia_kgm2"]) * i**2 / r**2
    n_motors = 2 if p["control.drive"] == "dual" else 1
    m_total = float(p["carriage.mass_kg"]) + n_motors * m_motor
    c_branch = 2.0 * float(p["reducer.damping_ratio"]) * math.sqrt(k_branch_mean * m_motor)
    f_motor = float(p["motor.torque_limit_Nm"]) * i * float(p["reducer.efficiency"]) / r
    return Derived(
        pitch_radius_m=r,
        pitch_m=math.pi * m,
        base_radius_m=r * math.cos(alpha),
        tip_radius_m=r + float(p["gear.addendum_coef"]) * m,
        contact_ratio=eps,
        overlap_ratio=b * math.sin(beta) / (math.pi * m),
        single_pair_stiffness_N_per_m=k1,
        double_pair_stiffness_N_per_m=k2,
        mean_mesh_stiffness_N_per_m=k_mean,
        reducer_stiffness_N_per_m=k_red,
        branch_mean_stiffness_N_per_m=k_branch_mean,
        branch_max_stiffness_N_per_m=k_branch_max,
        reducer_backlash_m=b_red,
        total_backlash_m=float(p["gear.backlash_m"]) + b_red,
        motor_mass_kg=m_motor,
        total_mass_kg=m_total,
        branch_damping_Ns_per_m=c_branch,
        motor_force_limit_N=f_motor,
        rapid_mesh_freq_Hz=mesh_frequency_Hz(0.2, m),
    )


def fastest_rate_per_s(p: Mapping[str, float | int | str | bool], d: Derived) -> float:
    """Largest eigenvalue magnitude of the plant (rad/s): stiffest branch mode or servo lag."""
    w_branch = math.sqrt(d.branch_max_stiffness_N_per_m * (1.0 / d.motor_mass_kg + 2.0 / float(p["carriage.mass_kg"])))
    zeta = float(p["servo.damping_ratio"])
    wn = 2.0 * math.pi * float(p["servo.natural_freq_Hz"])
    w_servo = wn * (zeta + math.sqrt(max(zeta**2 - 1.0, 0.0)))
    return max(w_branch, w_servo)


MAX_PACED_STEP_S = 3600.0
"""Longest wall time (s) a paced step may last: one hour (a pace far below it is a mistake, and past
the platform's clock range)."""


def cross_check(p: Mapping[str, float | int | str | bool]) -> None:
    """Checks that involve several parameters. Raises :class:`ParameterError`."""
    eps = contact_ratio(
        float(p["gear.module_m"]), int(p["gear.teeth"]), math.radians(float(p["gear.pressure_angle_deg"])),
        float(p["gear.addendum_coef"]),
    )
    if eps <= 1.0:
        raise ParameterError(
            f"gear geometry gives contact ratio {eps:.3f}; allowed: > 1 (check gear.teeth, gear.addendum_coef)"
        )
    d = derive(p)
    dt_sub = float(p["control.period_s"]) / int(p["plant.substeps"])
    rate = fastest_rate_per_s(p, d)
    if rate * dt_sub > RK4_STABILITY_LIMIT:
        raise ParameterError(
            f"control.period_s = {p['control.period_s']!r} with plant.substeps = {p['plant.substeps']!r} gives an "
            f"integration step of {dt_sub:.3g} s, too long for the plant's fastest mode ({rate:.4g} rad/s); "
            f"allowed: control.period_s / plant.substeps <= {RK4_STABILITY_LIMIT / rate:.3g} s"
        )
    nyquist_Hz = 0.5 / float(p["control.period_s"])
    if float(p["servo.setpoint_filter_Hz"]) >= nyquist_Hz:
        raise ParameterError(
            f"servo.setpoint_filter_Hz = {p['servo.setpoint_filter_Hz']!r} at control.period_s = "
            f"{p['control.period_s']!r}; allowed: 0 (off) or below the Nyquist frequency {nyquist_Hz:g} Hz"
        )
    pace = float(p["lockstep.pace"])
    if pace > 0 and float(p["control.period_s"]) / pace > MAX_PACED_STEP_S:
        raise ParameterError(
            f"lockstep.pace = {pace!r} makes a step of control.period_s = {p['control.period_s']!r} s last "
            f"{float(p['control.period_s']) / pace:.3g} s of wall time; allowed: 0 (as fast as possible), or a pace "
            f">= {float(p['control.period_s']) / MAX_PACED_STEP_S:.3g} (a step of at most {MAX_PACED_STEP_S:g} s)"
        )
    if float(p["motor.rated_torque_Nm"]) > float(p["motor.torque_limit_Nm"]):
        raise ParameterError(
            f"motor.rated_torque_Nm = {p['motor.rated_torque_Nm']!r} exceeds motor.torque_limit_Nm = "
            f"{p['motor.torque_limit_Nm']!r}; allowed: rated <= limit"
        )
    if float(p["slave.engage_torque_Nm"]) >= float(p["slave.release_torque_Nm"]):
        raise ParameterError(
            f"slave.engage_torque_Nm = {p['slave.engage_torque_Nm']!r} is not below slave.release_torque_Nm = "
            f"{p['slave.release_torque_Nm']!r}; allowed: engage < release (the hysteresis of load_release)"
        )
    for name in ("slave.preload_fixed_N", "slave.preload_min_N"):
        if float(p[name]) > d.motor_force_limit_N:
            raise ParameterError(
                f"parameter {name!r} = {p[name]!r} N is beyond what one motor can hold at the rack "
                f"({d.motor_force_limit_N:.0f} N = torque_limit * ratio * efficiency / pitch radius); "
                f"allowed: [0, {d.motor_force_limit_N:.0f}]"
            )


def preload_cap_N(p: Mapping[str, float | int | str | bool]) -> float:
    """Largest preload the slave may hold (N): PRELOAD_HEADROOM_SHARE of one motor's force limit."""
    return PRELOAD_HEADROOM_SHARE * derive(p).motor_force_limit_N


def initial_preload_N(p: Mapping[str, float | int | str | bool]) -> float:
    """Preload the run starts with (N): the fixed preload (``fixed``, and the bias of ``load_release``),
    or the adaptive floor (``adaptive``, ``acceleration_aware``: the target for a zero disturbance
    estimate at rest), capped by :func:`preload_cap_N`; 0 for the one-motor baseline."""
    if p["control.drive"] != "dual":
        return 0.0
    constant = p["slave.preload_strategy"] in ("fixed", "load_release")
    target = float(p["slave.preload_fixed_N"] if constant else p["slave.preload_min_N"])
    return min(target, preload_cap_N(p))
