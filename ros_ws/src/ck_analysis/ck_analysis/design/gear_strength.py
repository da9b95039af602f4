"""Strength of the pinion-rack pair: Lewis, ISO 6336-3 tooth root, ISO 6336-2 flank.

Stresses in MPa, forces in N, lengths in m unless a name says mm. The pinion is the critical
member (the rack's form factor is larger and its teeth see each load once per pass). Transverse
geometry (pitch radius, contact ratio) comes from :mod:`ck_contract.derived`; for a helical rack
only ε_β and the factors built on it (Y_β, Z_β, Z_ε, Z_B) use the helix angle.

Load cases at the paper's 50 kN design thrust:
- ``shared``: both pinions carry half the thrust (preload released or exceeded by the load);
- ``worst``: the master pinion carries the whole thrust plus the preload the slave holds against it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ck_contract.derived import derive
from ck_contract.scenarios import DESIGN_THRUST_N, RAPID_M_S
from ck_slave_force_pkg.preload import PreloadScheduler

# Case-hardened steel (REF §3); ISO 6336-5 quality MQ class.
SIGMA_H_LIM_MPA = 1500.0
SIGMA_F_LIM_MPA = 430.0
Y_ST = 2.0  # stress correction factor of the reference test gear, ISO 6336-3: sigma_FE = Y_ST sigma_Flim
Z_E_SQRT_MPA = 189.8  # elasticity factor steel/steel, ISO 6336-2

# ISO 53 basic rack profile A: dedendum 1.25 m, root radius 0.38 m (generating the pinion).
BASIC_RACK_DEDENDUM_COEF = 1.25
BASIC_RACK_ROOT_RADIUS_COEF = 0.38

# Lewis form factor Y for 20° full-depth teeth, Shigley's Mechanical Engineering Design, Table 14-2
# (sigma = F_t / (b m Y)); the last entry (z = 10000) stands for the rack.
LEWIS_TEETH = (12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 24, 26, 28, 30, 34, 38, 43, 50, 60, 75, 100,
               150, 300, 400, 10000)
LEWIS_Y = (0.245, 0.261, 0.277, 0.290, 0.296, 0.303, 0.309, 0.314, 0.322, 0.328, 0.331, 0.337, 0.346,
           0.353, 0.359, 0.371, 0.384, 0.397, 0.409, 0.422, 0.435, 0.447, 0.460, 0.472, 0.480, 0.485)


@dataclass(frozen=True)
class LoadFactors:
    """ISO 6336-1 load factors (dimensionless) with the reason for each value."""

    K_A: float = 1.25  # ISO 6336-6 Table A.1: uniform driver (servo motor), moderate shocks (cutting)
    K_Hbeta: float = 1.2  # assumed: b/d1 = 0.5, stiff rack mounting, ISO 1328 grade 6 lead (1.1-1.3 usual)
    K_Halpha: float = 1.0  # ISO 6336-1 Table 9: hardened spur, grade <= 6, K_A F_t / b >= 100 N/mm
    accuracy_K1: float = 14.9  # ISO 6336-1:1996 method C (DIN 3990-1 Table 3.1), spur, ISO grade 6
    accuracy_K2: float = 0.0193  # same table, spur


@dataclass(frozen=True)
class FormFactors:
    """ISO 6336-3 method B tooth root geometry of the pinion (lengths in module units)."""

    Y_F: float
    Y_S: float
    root_chord_per_module: float
    bending_arm_per_module: float
    root_radius_per_module: float
    load_angle_rad: float


@dataclass(frozen=True)
class StrengthCase:
    """Stresses and safety factors of one load case (one pinion)."""

    name: str
    tangential_force_N: float
    sigma_lewis_MPa: float
    sigma_F0_MPa: float
    sigma_F_MPa: float
    sigma_H0_MPa: float
    sigma_H_MPa: float
    safety_factor_F: float
    safety_factor_H: float
    motor_torque_Nm: float


@dataclass(frozen=True)
class StrengthReport:
    """Gear check of the drive: geometry, factors and both load cases."""

    pitch_diameter_m: float
    face_width_m: float
    module_m: float
    teeth: int
    contact_ratio: float
    overlap_ratio: float
    lewis_Y: float
    form: FormFactors
    factors: dict[str, float]
    preload_at_design_thrust_N: float
    cases: tuple[StrengthCase, ...]


def lewis_form_factor(teeth: int) -> float:
    """Lewis form factor Y (20° full depth), interpolated in Shigley's Table 14-2."""
    return float(np.interp(teeth, LEWIS_TEETH, LEWIS_Y))


def lewis_stress_MPa(force_N: float, face_width_m: float, module_m: float, teeth: int) -> float:
    """Lewis root bending stress sigma = F_t / (b m Y), MPa."""
    return force_N / (face_width_m * module_m * lewis_form_factor(teeth)) / 1e6


def _involute(angle_rad: float) -> float:
    return math.tan(angle_rad) - angle_rad


def iso_form_factors(teeth: int, pressure_angle_rad: float, contact_ratio: float,
                     addendum_coef: float = 1.0, profile_shift: float = 0.0) -> FormFactors:
    """Y_F and Y_S of an external spur pinion, ISO 6336-3 method B (load at the outer point of
    single-pair contact, critical section at the 30° tangents of the root fillet)."""
    z, a, x = float(teeth), pressure_angle_rad, profile_shift
    h_fp, rho_fp = BASIC_RACK_DEDENDUM_COEF, BASIC_RACK_ROOT_RADIUS_COEF
    e = math.pi / 4 - h_fp * math.tan(a) - (1 - math.sin(a)) * rho_fp / math.cos(a)
    g = rho_fp - h_fp + x
    h = 2 / z * (math.pi / 2 - e) - math.pi / 3
    theta = math.pi / 6
    for _ in range(20):
        theta = 2 * g / z * math.tan(theta) - h
    s_fn = z * math.sin(math.pi / 3 - theta) + math.sqrt(3) * (g / math.cos(theta) - rho_fp)
    rho_f = rho_fp + 2 * g**2 / (math.cos(theta) * (z * math.cos(theta) ** 2 - 2 * g))
    d_b = z * math.cos(a)
    d_a = z + 2 * (addendum_coef + x)
    # diameter through the outer point of single-pair contact
    d_en = 2 * math.hypot(math.sqrt((d_a / 2) ** 2 - (d_b / 2) ** 2) - math.pi * math.cos(a) * (contact_ratio - 1),
                          d_b / 2)
    a_en = math.acos(d_b / d_en)
    gamma_e = (math.pi / 2 + 2 * x * math.tan(a)) / z + _involute(a) - _involute(a_en)
    a_fen = a_en - gamma_e
    h_fe = 0.5 * ((math.cos(gamma_e) - math.sin(gamma_e) * math.tan(a_fen)) * d_en
                  - z * math.cos(math.pi / 3 - theta) - g / math.cos(theta) + rho_fp)
    y_f = 6 * h_fe * math.cos(a_fen) / (s_fn**2 * math.cos(a))
    arm = s_fn / h_fe
    notch = s_fn / (2 * rho_f)
    y_s = (1.2 + 0.13 * arm) * notch ** (1 / (1.21 + 2.3 / arm))
    return FormFactors(y_f, y_s, s_fn, h_fe, rho_f, a_fen)


def dynamic_factor(factors: LoadFactors, teeth: int, speed_m_s: float, force_N: float, face_width_m: float) -> float:
    """K_v, ISO 6336-1:1996 method C for spur gears, rack mate (u -> inf):
    K_v = 1 + (K1 / (K_A F_t / b) + K2) z1 v / 100, F_t / b in N/mm (at least 100)."""
    line_load = max(factors.K_A * force_N / (face_width_m * 1e3), 100.0)
    return 1.0 + (factors.accuracy_K1 / line_load + factors.accuracy_K2) * teeth * speed_m_s / 100.0


def face_load_exponent(face_width_m: float, tooth_depth_m: float) -> float:
    """N_F of K_Fbeta = K_Hbeta^N_F, ISO 6336-3: 1 / (1 + h/b + (h/b)^2), h/b at most 1/3."""
    hb = min(tooth_depth_m / face_width_m, 1.0 / 3.0)
    return 1.0 / (1.0 + hb + hb**2)


def design_preload_N(p: Mapping[str, float | int | str | bool], thrust_N: float = DESIGN_THRUST_N) -> float:
    """Preload (N) the slave holds once a steady cutting force ``thrust_N`` is estimated: the
    preload scheduler stepped until its rate limiter has settled."""
    scheduler = PreloadScheduler(p)
    previous, preload = math.nan, scheduler.initial_N
    while preload != previous:
        previous, preload = preload, scheduler.step(thrust_N)
    return preload


def strength_check(p: Mapping[str, float | int | str | bool], factors: LoadFactors | None = None,
                   thrust_N: float = DESIGN_THRUST_N) -> StrengthReport:
    """Lewis and ISO 6336 check of the pinion for the shared and the worst-case load split."""
    factors = factors or LoadFactors()
    d = derive(p)
    m = float(p["gear.module_m"])
    z = int(p["gear.teeth"])
    b = float(p["gear.face_width_m"])
    alpha = math.radians(float(p["gear.pressure_angle_deg"]))
    beta_deg = float(p["gear.helix_angle_deg"])
    eps_a, eps_b = d.contact_ratio, d.overlap_ratio
    d1 = 2.0 * d.pitch_radius_m
    form = iso_form_factors(z, alpha, eps_a, float(p["gear.addendum_coef"]))
    y_beta = 1.0 - min(eps_b, 1.0) * min(beta_deg, 30.0) / 120.0
    y_b = 1.0  # rim thickness factor, solid pinion (ISO 6336-3: s_R / h_t >= 1.2)
    y_dt = 1.0  # deep tooth factor, ISO 6336-3: eps_alpha_n <= 2.05
    z_h = math.sqrt(2.0 / (math.sin(alpha) * math.cos(alpha)))
    z_eps = math.sqrt((4.0 - eps_a) / 3.0 * (1.0 - min(eps_b, 1.0)) + min(eps_b, 1.0) / eps_a)
    z_beta = math.sqrt(math.cos(math.radians(beta_deg)))
    # single-pair contact factor Z_B, ISO 6336-2 M1 with the rack bracket -> tan(alpha) as z2 -> inf
    bracket1 = math.sqrt((d.tip_radius_m / d.base_radius_m) ** 2 - 1.0) - 2.0 * math.pi / z
    m1 = math.tan(alpha) / math.sqrt(bracket1 * math.tan(alpha))
    z_b = max(1.0, m1 - min(eps_b, 1.0) * (m1 - 1.0))
    k_fbeta = factors.K_Hbeta ** face_load_exponent(b, (float(p["gear.addendum_coef"]) + BASIC_RACK_DEDENDUM_COEF) * m)
    preload = design_preload_N(p, thrust_N)
    torque_per_N = d.pitch_radius_m / (float(p["reducer.ratio"]) * float(p["reducer.efficiency"]))
    cases = []
    for name, force in (("shared", thrust_N / 2.0), ("worst", thrust_N + preload)):
        k_v = dynamic_factor(factors, z, RAPID_M_S, force, b)
        sigma_f0 = force / (b * m) * form.Y_F * form.Y_S * y_beta * y_b * y_dt / 1e6
        sigma_f = sigma_f0 * factors.K_A * k_v * k_fbeta * factors.K_Halpha
        sigma_h0 = z_h * Z_E_SQRT_MPA * z_eps * z_beta * math.sqrt(force / (d1 * 1e3 * b * 1e3))
        sigma_h = z_b * sigma_h0 * math.sqrt(factors.K_A * k_v * factors.K_Hbeta * factors.K_Halpha)
        cases.append(StrengthCase(
            name=name, tangential_force_N=force, sigma_lewis_MPa=lewis_stress_MPa(force, b, m, z),
            sigma_F0_MPa=sigma_f0, sigma_F_MPa=sigma_f, sigma_H0_MPa=sigma_h0, sigma_H_MPa=sigma_h,
            safety_factor_F=SIGMA_F_LIM_MPA * Y_ST / sigma_f, safety_factor_H=SIGMA_H_LIM_MPA / sigma_h,
            motor_torque_Nm=force * torque_per_N,
        ))
    factor_values = {
        "Y_F": form.Y_F, "Y_S": form.Y_S, "Y_beta": y_beta, "Y_B": y_b, "Y_DT": y_dt, "Y_ST": Y_ST,
        "K_A": factors.K_A, "K_v_worst": dynamic_factor(factors, z, RAPID_M_S, cases[1].tangential_force_N, b),
        "K_Fbeta": k_fbeta, "K_Falpha": factors.K_Halpha, "K_Hbeta": factors.K_Hbeta, "K_Halpha": factors.K_Halpha,
        "Z_H": z_h, "Z_E": Z_E_SQRT_MPA, "Z_eps": z_eps, "Z_beta": z_beta, "Z_B": z_b,
    }
    return StrengthReport(
        pitch_diameter_m=d1, face_width_m=b, module_m=m, teeth=z, contact_ratio=eps_a, overlap_ratio=eps_b,
        lewis_Y=lewis_form_factor(z), form=form, factors=factor_values, preload_at_design_thrust_N=preload,
        cases=tuple(cases),
    )
