"""ElastoBacklash contact: zero in the gap, no jump at contact, never pulls, energy consistent."""

from __future__ import annotations

import numpy as np
import pytest

from ck_plant_pkg.backlash import contact_force_N, spring_energy_J

HALF_GAP_M = 86.6e-6
K_N_PER_M = 8.2e8
C_NS_PER_M = 8.6e4
RATES_M_S = (-1.0, -1e-3, 0.0, 1e-3, 1.0)


@pytest.mark.parametrize("rate_m_s", RATES_M_S)
def test_zero_inside_the_gap(rate_m_s):
    for deflection_m in np.linspace(-HALF_GAP_M, HALF_GAP_M, 41):
        assert contact_force_N(deflection_m, rate_m_s, HALF_GAP_M, K_N_PER_M, C_NS_PER_M) == 0.0


def test_spring_force_in_contact():
    assert contact_force_N(HALF_GAP_M + 1e-5, 0.0, HALF_GAP_M, K_N_PER_M, C_NS_PER_M) == pytest.approx(8200.0)
    assert contact_force_N(-HALF_GAP_M - 1e-5, 0.0, HALF_GAP_M, K_N_PER_M, C_NS_PER_M) == pytest.approx(-8200.0)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_no_jump_at_first_contact(side):
    # Closing fast: the damper would add c v = 86 kN; the force still starts from zero.
    closing_m_s = side * 1.0
    forces = [
        contact_force_N(side * (HALF_GAP_M + pen), closing_m_s, HALF_GAP_M, K_N_PER_M, C_NS_PER_M)
        for pen in (1e-12, 1e-10, 1e-8)
    ]
    for pen, force in zip((1e-12, 1e-10, 1e-8), forces, strict=True):
        assert side * force > 0.0
        assert abs(force) <= 2.0 * K_N_PER_M * pen * (1 + 1e-12)  # damping is capped by the spring force


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_never_pulls(side):
    for pen in np.geomspace(1e-9, 1e-4, 11):
        for rate_m_s in np.linspace(-10.0, 10.0, 41):
            force = contact_force_N(side * (HALF_GAP_M + pen), rate_m_s, HALF_GAP_M, K_N_PER_M, C_NS_PER_M)
            assert side * force >= 0.0
    # Separating faster than the spring can hold: exactly no force.
    assert contact_force_N(side * (HALF_GAP_M + 1e-6), -side * 1.0, HALF_GAP_M, K_N_PER_M, C_NS_PER_M) == 0.0


def test_damping_in_contact():
    pen_m, rate_m_s = 1e-5, 1e-3
    force = contact_force_N(HALF_GAP_M + pen_m, rate_m_s, HALF_GAP_M, K_N_PER_M, C_NS_PER_M)
    assert force == pytest.approx(K_N_PER_M * pen_m + C_NS_PER_M * rate_m_s)


def test_spring_energy_is_the_force_potential():
    assert spring_energy_J(0.5 * HALF_GAP_M, HALF_GAP_M, K_N_PER_M) == 0.0
    for deflection_m in (HALF_GAP_M + 3e-6, -HALF_GAP_M - 7e-6, HALF_GAP_M + 2e-5):
        h = 1e-9
        above = spring_energy_J(deflection_m + h, HALF_GAP_M, K_N_PER_M)
        below = spring_energy_J(deflection_m - h, HALF_GAP_M, K_N_PER_M)
        slope = (above - below) / (2 * h)
        assert slope == pytest.approx(contact_force_N(deflection_m, 0.0, HALF_GAP_M, K_N_PER_M, 0.0), rel=1e-6)
