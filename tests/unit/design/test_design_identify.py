"""Nonlinear-plant identification of the scale loop against the linear model."""

from __future__ import annotations

import pytest

from ck_analysis.design.identify import cross_check
from ck_contract.params import load


@pytest.fixture(scope="module")
def runs():
    return cross_check(load())


def test_mean_mesh_plant_matches_the_model(runs) -> None:
    run = runs["mean_mesh"]
    assert run.measured_margins.phase_margin_deg == pytest.approx(run.model_margins.phase_margin_deg, abs=1.5)
    assert run.measured_margins.gain_margin_dB == pytest.approx(run.model_margins.gain_margin_dB, abs=1.0)
    assert run.measured_margins.crossover_Hz == pytest.approx(run.model_margins.crossover_Hz, rel=0.03)
    assert run.max_phase_error_deg < 3.0


def test_time_varying_mesh_stays_within_a_few_degrees(runs) -> None:
    run = runs["parameter_file_mesh"]
    assert run.measured_margins.phase_margin_deg == pytest.approx(run.model_margins.phase_margin_deg, abs=4.0)
    assert run.measured_margins.gain_margin_dB == pytest.approx(run.model_margins.gain_margin_dB, abs=1.5)


def test_the_excitation_keeps_both_contacts_closed(runs) -> None:
    for run in runs.values():
        assert run.min_master_mesh_force_N > 0.0 > run.max_slave_mesh_force_N
