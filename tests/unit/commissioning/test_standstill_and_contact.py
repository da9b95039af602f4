"""Commissioning acceptance on recorded runs (direct executor, default parameters): the axis holds
still in its dwells and both pinions keep their flanks, as ``ckdrive analyze`` reads the bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ck_analysis import standstill as st
from ck_analysis.analyze import HOLD_BOUND_M, analyze_bag
from ck_contract.params import load
from ck_contract.scenarios import iso230_2_targets_m
from ck_drive.run_spec import prepare
from ck_drive.runner import execute
from ck_plant_pkg.sensors import ScaleError


def _record(tmp: Path, name: str) -> dict:
    bag = tmp / f"{name}.mcap"
    assert execute(prepare(name, bag_path=bag), show_progress=False).complete
    return analyze_bag(bag)


@pytest.fixture(scope="module")
def step(tmp_path_factory) -> dict:
    return _record(tmp_path_factory.mktemp("step"), "step")


@pytest.fixture(scope="module")
def iso(tmp_path_factory) -> dict:
    """The built-in ISO 230-2 cycle: 11 targets over 2 m, 5 runs each way, 120 dwells after 12 m/min
    rapids, with the scale as it is (grade, interpolation error, noise)."""
    return _record(tmp_path_factory.mktemp("iso"), "iso230_2")


@pytest.fixture(scope="module")
def accuracy(tmp_path_factory) -> dict:
    return _record(tmp_path_factory.mktemp("accuracy"), "accuracy_10s")


def test_step_holds_within_half_a_micrometre_after_in_position(step: dict) -> None:
    hold = step["hold"]
    assert hold["dwells"] >= 1
    assert hold["max_deviation_um"] <= HOLD_BOUND_M * 1e6
    assert hold["dwells_beyond_bound"] == 0.0


def test_step_settles_into_the_two_percent_band(step: dict) -> None:
    assert "settling_time_ms" in step["tracking"]
    assert 0.0 <= step["tracking"]["settling_time_ms"] < 500.0


@pytest.mark.parametrize("fixture", ["iso", "accuracy"])
def test_every_dwell_holds_within_half_a_micrometre(fixture: str, request) -> None:
    hold = request.getfixturevalue(fixture)["hold"]
    print(f"{fixture}: {hold['dwells']:.0f} dwells, worst {hold['max_deviation_um']:.3f} µm")
    assert hold["dwells"] >= (120 if fixture == "iso" else 1)
    assert hold["max_deviation_um"] <= HOLD_BOUND_M * 1e6
    assert hold["dwells_beyond_bound"] == 0.0


def test_iso_accuracy_is_the_scales_error_at_the_targets(iso: dict) -> None:
    # The loop holds the scale's reading at each target, so the carriage is off by minus the
    # scale's own error there: A spans the range of that error over the targets (µm, a real
    # machine's range), plus what the dwells and the noise scatter (R, sub-µm at a constant
    # temperature).
    p = load()
    scale = ScaleError(p["scale.accuracy_grade_m"], p["scale.signal_period_m"], p["scale.interpolation_error_m"],
                       0.0, p["plant.seed"], p["thermal.reference_position_m"])
    errors_um = np.array([scale.grade_m(x) + scale.interpolation_m(x) for x in iso230_2_targets_m()]) * 1e6
    result = iso["iso230_2"]
    print(f"ISO cycle: A {result['accuracy_A_um']:.3f} µm, R {result['repeatability_R_um']:.3f} µm, "
          f"scale error at the targets {np.round(errors_um, 3)} µm")
    assert result["accuracy_A_um"] >= 1.0
    # A = max(mean + 2s) - min(mean - 2s): the range of the mean deviations plus at most R (R = 4 s_max);
    # 0.5 µm for the hold (the bound of the dwells) and the interpolation error's slope.
    assert np.ptp(errors_um) - 0.5 <= result["accuracy_A_um"] <= np.ptp(errors_um) + result["repeatability_R_um"] + 0.5
    assert result["repeatability_R_um"] < result["accuracy_A_um"]


@pytest.mark.parametrize("fixture", ["step", "iso", "accuracy"])
def test_both_flanks_stay_loaded_above_the_margin(fixture: str, request) -> None:
    contact = request.getfixturevalue(fixture)["contact"]
    assert contact["master_min_kN"] >= contact["margin_kN"]
    assert contact["slave_min_kN"] >= contact["margin_kN"]
    assert contact["master_open_ms"] == contact["slave_open_ms"] == 0.0
    assert contact["master_flank_changes"] == contact["slave_flank_changes"] == 0.0


def test_ideal_step_opens_a_flank_and_the_contact_group_says_so(tmp_path: Path) -> None:
    contact = _record(tmp_path, "step_ideal")["contact"]
    assert min(contact["master_min_kN"], contact["slave_min_kN"]) < contact["margin_kN"]
    assert contact["master_below_margin_ms"] + contact["slave_below_margin_ms"] > 0.0


def test_flank_counting_on_known_forces() -> None:
    force = np.array([5.0, 3.0, 0.0, 0.0, 2.0, -1.0, 0.0, -2.0, 4.0])
    assert st.flank_changes(force) == 2
    assert st.open_time_s(force, 1e-3) == pytest.approx(3e-3)
    assert st.below_margin_time_s(force, 2.5, 1e-3) == pytest.approx(6e-3)


def test_dwells_are_the_rests_of_the_reference() -> None:
    t = np.arange(8) * 1e-3
    x = np.array([0.0, 0.0, 1.0, 2.0, 2.0, 2.0, 3.0, 3.0])
    v = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    got = st.dwells(t, x, v)
    assert [(d.first, d.end) for d in got] == [(0, 2), (4, 6), (7, 8)]
