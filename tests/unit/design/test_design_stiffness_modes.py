"""Stiffness chain and modes against closed-form values of the lumped model."""

from __future__ import annotations

import math

import pytest

from ck_analysis.design.stiffness_modes import paper_mode_comparison, stiffness_report
from ck_contract.derived import derive
from ck_contract.params import load


@pytest.fixture(scope="module")
def params():
    return load()


def test_static_stiffness_is_two_series_branches_in_parallel(params) -> None:
    r = stiffness_report(params)
    d = derive(params)
    k_red = 1.4e7 / 0.08**2
    k_mesh = 14.2e6 * 80.0 * (0.75 * d.contact_ratio + 0.25)  # ISO 6336-1 c_gamma_alpha, b = 80 mm
    k_rack = 5.0e9
    assert r.formula == "K = 2 / (1/k_red + 1/k_mesh + 1/k_rack)"
    assert r.static_N_per_um * 1e6 == pytest.approx(2.0 / (1.0 / k_red + 1.0 / k_mesh + 1.0 / k_rack))


def test_modes_match_the_closed_form_of_the_symmetric_chain(params) -> None:
    r = stiffness_report(params)
    d = derive(params)
    k, m, mc = d.branch_mean_stiffness_N_per_m, d.motor_mass_kg, float(params["carriage.mass_kg"])
    anti_phase = math.sqrt(k / m) / (2 * math.pi)  # carriage still, each motor on its branch
    in_phase = math.sqrt(k * (1.0 / m + 2.0 / mc)) / (2 * math.pi)  # both motors against the carriage
    f = [mode.frequency_Hz for mode in r.modes]
    assert f == pytest.approx([anti_phase, in_phase])
    assert 85.0 < f[0] < 95.0 and 105.0 < f[1] < 115.0
    assert "anti-phase" in r.modes[0].description
    lo, hi = r.mode_range_Hz
    assert lo < f[0] < hi


def test_mesh_harmonics_and_closest_mode(params) -> None:
    r = stiffness_report(params)
    assert r.mesh_frequency_Hz == pytest.approx(0.2 / (math.pi * 0.008))
    assert [row.harmonic for row in r.mesh_table] == [1, 2, 3, 4, 5]
    for row in r.mesh_table:
        assert row.frequency_Hz == pytest.approx(row.harmonic * r.mesh_frequency_Hz)
        assert row.nearest_mode_Hz == pytest.approx(r.modes[0].frequency_Hz)  # all harmonics lie below it


def test_paper_comparison_states_the_difference(params) -> None:
    text = paper_mode_comparison(params)
    assert "120 Hz" in text and "-24 %" in text
