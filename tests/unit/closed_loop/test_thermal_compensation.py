"""Temperature compensation in closed loop (direct executor): the carriage holds 0.4 m from the
scale's fixed point while the bed warms at a constant rate.

Without compensation the loop holds the grown scale at the reference: the carriage is off by
``alpha (x - x0) dT(t)``. With it the master offsets the reference by the measured rise, and what
is left is what the thermometer's lag has not seen yet: for a ramp ``r t`` through a first-order
lag, ``dT - T_m = r tau (1 - exp(-t / tau))``.

The offset moves the carriage at ``alpha (x - x0) r`` (19 µm/s here, a warming far faster than a
real bed's, to keep the run short), in steps of ``master.thermal_rest_step_m`` (0.25 µm, every
13 ms at this rate) while the reference rests: it creeps by stick-slip, jumps of about ±1 µm every
0.2 s (the law feeds forward the programmed velocity, zero, not the offset's). So the errors are compared as
means over 0.3 s, more than one such cycle, with a tolerance of 10 % + 0.3 µm, which also holds
the following error of the offset's rate, ``alpha (x - x0) r / K_p`` = 0.28 µm.

The scale's grade and interpolation error are set to zero here so the thermal error is all there
is to see, and the master's smoothing filter is off so the lag is the thermometer's alone; the
reading noise and the thermometer's noise and resolution are the defaults. The filter is tested
on its own (its closed form) below.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ck_contract.params import load

from .capture import Capture, run

X_M = 0.4
RISE_K = 6.0
RISE_TIME_S = 1.5
TAU_S = 0.1
SCENARIO = {
    "name": "warming_hold",
    "summary": "hold 0.4 m while the bed warms 6 K in 1.5 s",
    "duration_s": RISE_TIME_S,
    "trajectory": {"kind": "step", "at_s": 0.0, "from_m": X_M, "to_m": X_M},
    "force": {"kind": "constant", "force_N": 0.0},
    "overrides": {"thermal.temperature_rise_K": RISE_K, "thermal.rise_time_s": RISE_TIME_S,
                  "thermal.sensor_time_constant_s": TAU_S, "scale.accuracy_grade_m": 0.0,
                  "scale.interpolation_error_m": 0.0, "master.thermal_filter_time_s": 0.0},
    "analysis": {"groups": []},
}


@pytest.fixture(scope="module")
def runs() -> dict[bool, Capture]:
    return {on: run(SCENARIO, {"master.thermal_compensation": on}) for on in (False, True)}


WINDOW_S = 0.3


def window_means_um(capture: Capture, times_s: np.ndarray) -> np.ndarray:
    """Mean carriage error (µm) over the :data:`WINDOW_S` before each of ``times_s``."""
    period_s = float(capture.params["control.period_s"])
    ends = np.round(times_s / period_s).astype(int)
    width = round(WINDOW_S / period_s)
    return np.array([capture.error_m[end - width:end].mean() for end in ends]) * 1e6


def test_compensation_cuts_the_thermal_error_at_rest_and_leaves_the_lag(runs: dict[bool, Capture]) -> None:
    p = runs[True].params
    alpha = float(p["thermal.expansion_per_K"])
    rate_K_s = RISE_K / RISE_TIME_S
    times_s = np.array([0.6, 0.9, 1.2, 1.5])
    off_um = window_means_um(runs[False], times_s)
    on_um = window_means_um(runs[True], times_s)
    # Window means of the closed forms (the lag's is evaluated on the window's samples).
    t_s = np.arange(round(RISE_TIME_S / 1e-3)) * 1e-3
    width = round(WINDOW_S / 1e-3)
    lag_form_um = alpha * X_M * rate_K_s * TAU_S * (1 - np.exp(-t_s / TAU_S)) * 1e6
    lag_um = np.array([lag_form_um[end - width:end].mean() for end in np.round(times_s / 1e-3).astype(int)])
    uncompensated_um = alpha * X_M * rate_K_s * (times_s - WINDOW_S / 2) * 1e6
    print(f"at rest, windows ending {times_s} s: {np.round(off_um, 2)} µm without, {np.round(on_um, 2)} µm with "
          f"(closed forms {np.round(uncompensated_um, 2)} and {np.round(lag_um, 2)} µm)")
    np.testing.assert_allclose(off_um, uncompensated_um, rtol=0.03, atol=0.3)
    np.testing.assert_allclose(on_um, lag_um, rtol=0.1, atol=0.3)
    assert off_um[-1] / on_um[-1] > 8.0


def test_compensation_is_zero_where_the_scale_is_fixed() -> None:
    # At the scale's fixed point the bed's growth moves nothing, and the compensation adds nothing.
    at_zero = {**SCENARIO, "trajectory": {"kind": "step", "at_s": 0.0, "from_m": 0.0, "to_m": 0.0},
               "duration_s": 0.6}
    off, on = (run(at_zero, {"master.thermal_compensation": c}) for c in (False, True))
    assert math.isclose(float(np.max(np.abs(on.error_m - off.error_m))), 0.0, abs_tol=2e-8)


def test_the_smoothing_filter_is_a_first_order_lag_of_its_time_constant() -> None:
    from ck_master_ctrl_pkg.thermal_compensation import ThermalCompensation

    p = load(overrides={"master.thermal_filter_time_s": 0.5})
    filt = ThermalCompensation(p)
    assert filt.filtered_C(20.0) == 20.0  # starts at the first reading
    values = [filt.filtered_C(21.0) for _ in range(500)]  # 0.5 s of a 1 K step
    assert values[-1] == pytest.approx(20.0 + (1 - math.exp(-1.0)), rel=1e-9)
    raw = ThermalCompensation(load(overrides={"master.thermal_filter_time_s": 0.0}))
    assert [raw.filtered_C(v) for v in (20.0, 21.5, 19.0)] == [20.0, 21.5, 19.0]


def _drifting_iso_hold(tmp_path: Path, rest_step_m: float) -> dict:
    """``hold`` of the ISO 230-2 cycle over its last three targets (1.6-2.0 m, where the offset
    moves fastest), one run, the bed drifting at the rate of the 2 K-in-301 s option, compensated."""
    from ck_analysis.analyze import analyze_bag
    from ck_contract.scenarios import builtin_scenario, iso230_2_cycle, iso230_2_targets_m
    from ck_drive.run_spec import prepare
    from ck_drive.runner import execute

    spec, _, duration_s = iso230_2_cycle(iso230_2_targets_m()[-3:], runs=1)
    scenario = {**builtin_scenario("iso230_2"), "name": "drifting_dwells", "trajectory": spec,
                "duration_s": duration_s, "analysis": {"groups": []},
                "overrides": {"thermal.temperature_rise_K": 2.0 * duration_s / 301.0,
                              "thermal.rise_time_s": duration_s}}
    path = tmp_path / f"drift_{rest_step_m:g}.json"
    path.write_text(json.dumps(scenario), encoding="utf-8")
    bag = tmp_path / f"drift_{rest_step_m:g}.mcap"
    overrides = {"master.thermal_compensation": True, "master.thermal_rest_step_m": rest_step_m}
    assert execute(prepare(scenario_file=str(path), bag_path=bag, overrides=overrides), show_progress=False).complete
    return {**analyze_bag(bag)["hold"], "rest_servo_error_um": _rest_servo_error_um(bag)}


def _rest_servo_error_um(bag: Path) -> float:
    """Largest |mean(x_scale − x_f)| (µm) over the last 0.5 s of each dwell, ``x_f`` the followed
    reference as the analysis rebuilds it: the loop holds the scale there, so a rebuilt offset
    that differs from the master's (a step the master took and the analysis did not) shows."""
    from ck_analysis.bag import read_bag
    from ck_analysis.signals import extract_signals, followed_reference_m, run_params
    from ck_analysis.standstill import dwells

    data = read_bag(bag)
    params = run_params(data)
    signals = extract_signals(data, float(params["control.period_s"]))
    servo_m = signals.scale_m - followed_reference_m(signals, params)
    tail = round(0.5 / float(params["control.period_s"]))
    rests = [d for d in dwells(signals.time_s, signals.reference_m, signals.reference_velocity_m_s)
             if d.end - d.first > 2 * tail]
    return max(abs(float(servo_m[d.end - tail:d.end].mean())) for d in rests) * 1e6


def test_the_compensation_changes_in_steps_at_rest_so_the_axis_holds_still(tmp_path: Path) -> None:
    """Followed continuously at rest, the drifting offset makes the carriage creep by stick-slip
    and dwells read beyond ±0.5 µm; changed in steps of ``master.thermal_rest_step_m`` (the default)
    while the reference rests, every dwell holds."""
    default_step_m = float(load()["master.thermal_rest_step_m"])
    stepped, continuous = (_drifting_iso_hold(tmp_path, step) for step in (default_step_m, 0.0))
    print(f"hold with the offset in {default_step_m * 1e6:g} µm steps at rest: {stepped['max_deviation_um']:.3f} µm; "
          f"followed continuously: {continuous['max_deviation_um']:.3f} µm "
          f"({continuous['dwells_beyond_bound']:.0f} of {continuous['dwells']:.0f} dwells beyond)")
    assert stepped["dwells"] == continuous["dwells"] >= 6
    assert stepped["dwells_beyond_bound"] == 0.0
    assert continuous["dwells_beyond_bound"] >= 2.0
    # in steps the loop holds the scale on the followed reference the analysis rebuilds, step for
    # step (continuously, the creeping carriage lags the moving offset, so it is not compared)
    print(f"largest mean servo error at rest: {stepped['rest_servo_error_um']:.3f} µm in steps, "
          f"{continuous['rest_servo_error_um']:.3f} µm continuously")
    assert stepped["rest_servo_error_um"] < 0.05
