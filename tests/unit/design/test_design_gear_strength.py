"""Gear check against hand-worked numbers and the classic ISO 6336-3 / DIN 3990 chart values."""

from __future__ import annotations

import math

import pytest

from ck_analysis.design import gear_strength as gs
from ck_contract.derived import contact_ratio
from ck_contract.params import load


@pytest.fixture(scope="module")
def report() -> gs.StrengthReport:
    return gs.strength_check(load())


def test_lewis_form_factor_is_the_tabulated_one() -> None:
    assert gs.lewis_form_factor(20) == pytest.approx(0.322)
    assert gs.lewis_form_factor(23) == pytest.approx((0.331 + 0.337) / 2)  # between z = 22 and 24


def test_lewis_stress_hand_worked() -> None:
    # 25 kN on b = 80 mm, m = 8 mm, Y = 0.322: 25000 / (0.08 * 0.008 * 0.322) = 121.3 MPa
    assert gs.lewis_stress_MPa(25e3, 0.08, 0.008, 20) == pytest.approx(121.31, abs=0.01)


def test_contact_ratio_module_8_z20_is_1_77() -> None:
    ra, rb, r, ha, a = 88.0, 80.0 * math.cos(math.radians(20.0)), 80.0, 8.0, math.radians(20.0)
    hand = (math.sqrt(ra**2 - rb**2) - r * math.sin(a) + ha / math.sin(a)) / (math.pi * 8.0 * math.cos(a))
    assert contact_ratio(0.008, 20, a, 1.0) == pytest.approx(hand)
    assert hand == pytest.approx(1.77, abs=0.005)


@pytest.mark.parametrize(("teeth", "y_fa", "y_sa"), [(20, 2.80, 1.55), (30, 2.52, 1.62), (50, 2.33, 1.70)])
def test_iso_form_factors_with_tip_load_match_the_charts(teeth: int, y_fa: float, y_sa: float) -> None:
    # contact ratio 1 puts the load at the tip: Y_Fa, Y_Sa of ISO 6336-3 / DIN 3990-3 (x = 0, rho_fP = 0.38 m)
    f = gs.iso_form_factors(teeth, math.radians(20.0), 1.0)
    assert abs(f.Y_F - y_fa) < 0.03
    assert abs(f.Y_S - y_sa) < 0.02


def test_iso_6336_shared_case_hand_worked(report: gs.StrengthReport) -> None:
    shared = report.cases[0]
    assert shared.tangential_force_N == 25e3
    eps = report.contact_ratio
    z_eps = math.sqrt((4.0 - eps) / 3.0)
    # Z_H = sqrt(2 / (sin 20° cos 20°)) = 2.495; F_t / (d1 b) = 25000 / (160 * 80) N/mm²
    sigma_h0 = 2.4946 * 189.8 * z_eps * math.sqrt(25000.0 / (160.0 * 80.0))
    assert shared.sigma_H0_MPa == pytest.approx(sigma_h0, rel=1e-4)
    assert sigma_h0 == pytest.approx(570.6, abs=0.2)
    sigma_f0 = 25000.0 / (80.0 * 8.0) * report.form.Y_F * report.form.Y_S
    assert shared.sigma_F0_MPa == pytest.approx(sigma_f0)
    k_fbeta = 1.2 ** (1.0 / (1.0 + 18.0 / 80.0 + (18.0 / 80.0) ** 2))  # h = 2.25 m = 18 mm
    k_v = 1.0 + (14.9 / (1.25 * 25000.0 / 80.0) + 0.0193) * 20 * 0.2 / 100.0
    assert shared.sigma_F_MPa == pytest.approx(sigma_f0 * 1.25 * k_v * k_fbeta * 1.0)
    assert shared.sigma_H_MPa == pytest.approx(report.factors["Z_B"] * sigma_h0 * math.sqrt(1.25 * k_v * 1.2), rel=1e-4)
    assert shared.safety_factor_F == pytest.approx(430.0 * 2.0 / shared.sigma_F_MPa)
    assert shared.safety_factor_H == pytest.approx(1500.0 / shared.sigma_H_MPa)


def test_worst_case_is_thrust_plus_preload_and_still_safe(report: gs.StrengthReport) -> None:
    worst = report.cases[1]
    assert report.preload_at_design_thrust_N == pytest.approx(7500.0)  # adaptive: 15 % of 50 kN over the 5 kN floor
    assert worst.tangential_force_N == pytest.approx(57.5e3)
    assert worst.sigma_F_MPa > report.cases[0].sigma_F_MPa
    assert worst.safety_factor_F > 1.0 and worst.safety_factor_H > 1.0
    assert worst.motor_torque_Nm == pytest.approx(57.5e3 * 0.08 / (50.0 * 0.95))


def test_helical_rack_overlap_ratio_and_helix_factor() -> None:
    r = gs.strength_check(load(overrides={"gear.helix_angle_deg": 10.0}))
    eps_b = 0.08 * math.sin(math.radians(10.0)) / (math.pi * 0.008)
    assert r.overlap_ratio == pytest.approx(eps_b)
    assert r.factors["Y_beta"] == pytest.approx(1.0 - eps_b * 10.0 / 120.0)
