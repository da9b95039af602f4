"""Tuner steps: closed-form speed and coupling gains; root searches reproduce the parameter file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ck_analysis.design import tuning
from ck_analysis.design.loops import loop_transfer
from ck_analysis.design.margins import response
from ck_analysis.design.report import TUNED_DIGITS
from ck_analysis.design.stiffness_modes import modes
from ck_contract.derived import derive
from ck_contract.params import load, read_params_file

TARGETS = tuning.TuningTargets()
ROUNDING = 0.5 * 10.0 ** (1 - TUNED_DIGITS)  # largest relative change of rounding to the file's digits


@pytest.fixture(scope="module")
def params():
    return load()


def test_speed_gains_follow_the_first_mode(params) -> None:
    g = tuning.speed_gains(params, 0.3, TARGETS)
    w = 0.3 * 2 * math.pi * modes(params)[0].frequency_Hz
    inertia = derive(params).total_mass_kg * (0.08 / 50.0) ** 2
    assert g["master.speed_gain_Nms_per_rad"] == pytest.approx(w * inertia)
    assert g["master.speed_integral_time_s"] == pytest.approx(4.0 / w)
    assert tuning.speed_crossover_fraction_of({**params, **g}) == pytest.approx(0.3)


def test_sync_gain_damps_the_slave_branch_mode(params) -> None:
    d = derive(params)
    critical_Ns_per_m = 2.0 * math.sqrt(d.branch_mean_stiffness_N_per_m * d.motor_mass_kg)
    ks = tuning.sync_gain(params, TARGETS)["slave.speed_sync_gain_Nms_per_rad"]
    assert ks * (50.0 / 0.08) ** 2 == pytest.approx(0.65 * critical_Ns_per_m)


@pytest.mark.parametrize(("loop", "gain"), [("force", "slave.force_gain"), ("position", "master.position_gain_per_s")])
def test_searched_loops_are_linear_in_their_gain(params, loop: str, gain: str) -> None:
    """The tuner scales a loop built at unit gain: L(K) = K L(1)."""
    f = np.geomspace(1.0, 400.0, 50)
    unit = response(loop_transfer({**params, gain: 1.0}, loop), f)
    assert response(loop_transfer(params, loop), f) == pytest.approx(float(params[gain]) * unit, rel=1e-9)


def _file_speed_gains(p, t):
    return tuning.speed_gains(p, tuning.speed_crossover_fraction_of(p), t)


@pytest.mark.parametrize("step", [_file_speed_gains, tuning.sync_gain, tuning.force_gains, tuning.position_gain])
def test_parameter_file_holds_the_tuner_output(params, step) -> None:
    for name, value in step(params, TARGETS).items():
        assert float(params[name]) == pytest.approx(value, rel=ROUNDING), name


def test_the_file_speed_crossover_is_the_fixed_target_beyond_the_margin_bound(params) -> None:
    """The speed-crossover fraction is fixed by the standstill requirement (TuningTargets): the file
    holds it, and it lies beyond the largest fraction the margin rules alone would allow (the excess
    is negative there and positive at two thirds of it), which the design report names."""
    fraction = tuning.speed_crossover_fraction_of(params)
    assert fraction == pytest.approx(TARGETS.speed_crossover_fraction, rel=ROUNDING)
    free = tuning.TuningTargets(speed_crossover_fraction=None)
    excess = {f: tuning.margin_excess({**params, **tuning.cascade_gains(params, f, free)}, free)
              for f in (2.0 / 3.0 * fraction, fraction)}
    assert excess[2.0 / 3.0 * fraction] > 0.0 > excess[fraction]


def test_parameter_file_holds_the_one_motor_tuner_output(params) -> None:
    for name, value in tuning.single_gains(params, TARGETS).items():
        assert float(params[name]) == pytest.approx(value, rel=ROUNDING), name


@pytest.fixture(scope="module")
def margins_first(params):
    """The defaults with docs/margins_first.yaml over them."""
    return {**params, **read_params_file(Path(__file__).parents[3] / "docs" / "margins_first.yaml")}


@pytest.mark.parametrize("step", [_file_speed_gains, tuning.force_gains, tuning.position_gain])
def test_margins_first_file_holds_the_tuner_output(margins_first, step) -> None:
    for name, value in step(margins_first, tuning.MARGINS_FIRST).items():
        assert float(margins_first[name]) == pytest.approx(value, rel=ROUNDING), name


def test_margins_first_speed_crossover_is_the_largest_meeting_every_break(margins_first) -> None:
    """Its speed crossover is the root of the margin search with the torque break among the bounds:
    the margins' excess changes sign across it (a 2 % step either way), and it is under half the
    defaults' fixed fraction."""
    t = tuning.MARGINS_FIRST
    fraction = tuning.speed_crossover_fraction_of(margins_first)
    excess = {f: tuning.margin_excess({**margins_first, **tuning.cascade_gains(margins_first, f, t)}, t)
              for f in (0.98 * fraction, 1.02 * fraction)}
    assert excess[0.98 * fraction] > 0.0 > excess[1.02 * fraction]
    assert fraction < 0.5 * TARGETS.speed_crossover_fraction
