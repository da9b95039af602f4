"""Tuner steps: closed-form speed and coupling gains; root searches reproduce the parameter file."""

from __future__ import annotations

import math

import pytest

from ck_analysis.design import tuning
from ck_analysis.design.report import round_sig
from ck_analysis.design.stiffness_modes import modes
from ck_contract.derived import derive
from ck_contract.params import load

TARGETS = tuning.TuningTargets()


@pytest.fixture(scope="module")
def params():
    return load()


def test_speed_gains_follow_the_first_mode(params) -> None:
    g = tuning.speed_gains(params, TARGETS)
    w = 0.25 * 2 * math.pi * modes(params)[0].frequency_Hz
    inertia = derive(params).total_mass_kg * (0.08 / 50.0) ** 2
    assert g["master.speed_gain_Nms_per_rad"] == pytest.approx(w * inertia)
    assert g["master.speed_integral_time_s"] == pytest.approx(4.0 / w)


def test_sync_gain_damps_the_slave_branch_mode(params) -> None:
    d = derive(params)
    critical_Ns_per_m = 2.0 * math.sqrt(d.branch_mean_stiffness_N_per_m * d.motor_mass_kg)
    ks = tuning.sync_gain(params, TARGETS)["slave.speed_sync_gain_Nms_per_rad"]
    assert ks * (50.0 / 0.08) ** 2 == pytest.approx(0.65 * critical_Ns_per_m)


@pytest.mark.parametrize("step", [tuning.speed_gains, tuning.sync_gain, tuning.force_gains, tuning.position_gain])
def test_parameter_file_holds_the_tuner_output(params, step) -> None:
    for name, value in step(params, TARGETS).items():
        assert float(params[name]) == pytest.approx(round_sig(value), rel=2e-3), name
