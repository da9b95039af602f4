"""The Python API (``import ckdrive``) does what the CLI does, and says what went wrong the same way."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

import ckdrive
from ck_analysis import metrics as m
from ck_analysis.bag import read_bag
from ck_analysis.signals import run_params
from ck_contract.errors import ParameterError
from ck_contract.scenarios import SCENARIO_NAMES, builtin_scenario

STEP_STEPS = round(builtin_scenario("step")["duration_s"] * 1000)
"""Steps of the step scenario at the default 1 kHz."""


def _run_dirs() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("ckdrive-api-*")}


def test_a_run_without_a_bag_is_analysed_and_leaves_no_file():
    before = _run_dirs()
    result = ckdrive.run("step")
    assert result.complete and result.reason == "" and result.steps == result.n_steps == STEP_STEPS
    assert result.bag_path is None and result.metrics["bag"] == ""
    assert result.sim_s == pytest.approx(STEP_STEPS * 1e-3) and result.real_time_factor > 0
    assert _run_dirs() <= before  # its temporary folder is gone
    error_um = np.max(np.abs(result.analysis.positioning_error_m)) * m.UM_PER_M
    assert result.analysis.metric("tracking.max_abs_error_um") == error_um
    assert set(result.metrics) >= {"tracking", "preload", "protection", "notes"}


def test_overrides_and_parameter_files_reach_the_run(tmp_path: Path):
    params = tmp_path / "gains.yaml"
    params.write_text("/**:\n  ros__parameters:\n    master:\n      velocity_ff: 0.5\n", encoding="utf-8")
    bag = tmp_path / "step.mcap"
    result = ckdrive.run("step", params_file=params, overrides={"master.position_gain_per_s": 40.0}, bag=bag)
    recorded = run_params(read_bag(bag))
    assert recorded["master.position_gain_per_s"] == 40.0 and recorded["master.velocity_ff"] == 0.5
    assert result.bag_path == bag
    default = ckdrive.run("step")
    assert result.analysis.metric("tracking.overshoot_pct") != default.analysis.metric("tracking.overshoot_pct")


def test_a_run_that_trips_returns_incomplete_or_raises_with_check(tmp_path: Path):
    trip = {"protection.following_error_limit_m": 1e-6}  # 1 µm: the interpolated step trips mid-move
    result = ckdrive.run("step", overrides=trip)
    assert not result.complete and 0 < result.steps < 500 and "following-error trip" in result.reason
    assert any("incomplete" in note for note in result.metrics["notes"])
    with pytest.raises(ckdrive.RunFailed, match="following-error trip"):
        ckdrive.run("step", overrides=trip, bag=tmp_path / "trip.mcap", check=True)
    assert read_bag(tmp_path / "trip.mcap").metadata["run_status"]["complete"] == "false"


@pytest.mark.parametrize(("kwargs", "error", "message"), [
    ({"drive": "triple"}, ParameterError, "drive 'triple'; allowed: dual, single"),
    ({"overrides": {"master.position_gain_per_s": -1.0}}, ParameterError, "master.position_gain_per_s"),
    ({"scenario": "nope"}, ParameterError, "nope"),
])
def test_bad_input_raises_naming_it_and_records_nothing(tmp_path: Path, kwargs, error, message):
    with pytest.raises(error, match=message):
        ckdrive.run(**{"scenario": "step", **kwargs}, bag=tmp_path / "never.mcap")
    assert list(tmp_path.iterdir()) == []


def test_analyze_names_the_metrics_it_holds(tmp_path: Path):
    bag = tmp_path / "single.mcap"
    ckdrive.run("step", drive="single", bag=bag)
    analysis = ckdrive.analyze(bag)
    assert analysis.metrics["drive"] == "single" and "preload" not in analysis.metrics
    with pytest.raises(KeyError, match=r"no metric 'preload.mean_kN' in this analysis; it holds: .*tracking.rms"):
        analysis.metric("preload.mean_kN")
    assert "scenario step" in analysis.summary()
    names = sorted(p.name for p in analysis.plots(tmp_path / "plots"))
    assert names == ["single_error.png", "single_forces.png", "single_position.png"]


def test_design_and_scenarios():
    design = ckdrive.design(overrides={"master.position_gain_per_s": 50.0}, tune_gains=False)
    nominal = ckdrive.design(tune_gains=False)
    assert design["schema_version"] == 2 and design["stability"]["stable"]
    assert design["crossover_Hz"] < nominal["crossover_Hz"]  # a lower position gain crosses over lower
    assert list(ckdrive.scenarios()) == list(SCENARIO_NAMES)


@pytest.mark.parametrize(("drive", "preload_traces"), [("dual", True), ("single", False), ("single_pid", False)])
def test_the_forces_figure_shows_a_slave_and_a_preload_only_for_the_dual_drive(tmp_path: Path, drive: str,
                                                                              preload_traces: bool):
    from ck_analysis.analyze import analyze_bag, figures

    bag = tmp_path / f"{drive}.mcap"
    ckdrive.run("step", drive=drive, bag=bag)
    drawn = dict(figures(read_bag(bag), analyze_bag(bag)))
    labels = [line.get_label() for line in drawn["forces"].axes[0].get_lines()]
    assert labels[0] == "master mesh force" and labels[-2:] == ["cutting force", "DOB estimate"]
    slave = ["slave mesh force", "measured preload (magnitude)", "commanded preload (magnitude)"]
    assert (labels[1:-2] == slave) if preload_traces else (labels[1:-2] == [])


def test_the_error_figure_draws_the_servo_error_the_metrics_read(tmp_path: Path):
    """With the temperature compensation on, the servo followed the programmed reference plus the
    compensation: the error figure's servo trace is the scale against that, as
    ``following_error_peak_um`` reads it, not against the programmed reference."""
    from ck_analysis.analyze import analyze_bag, figures
    from ck_analysis.signals import followed_reference_m, plotted_signals, run_params

    bag = tmp_path / "warm.mcap"
    warm = {"master.thermal_compensation": True, "thermal.initial_temperature_C": 25.0,
            "thermal.reference_position_m": -1.0, "master.thermal_reference_position_m": -1.0}
    ckdrive.run("step", overrides=warm, bag=bag)
    data = read_bag(bag)
    result = analyze_bag(bag)
    servo = next(line for line in dict(figures(data, result))["error"].axes[0].get_lines()
                 if line.get_label().startswith("servo error"))
    s = plotted_signals(data)
    followed = followed_reference_m(s, run_params(data))
    assert np.max(np.abs(followed - s.reference_m)) > 10e-6  # the compensation is tens of µm here
    assert np.array_equal(servo.get_ydata(), (s.scale_m - followed) * 1e6)
    assert np.max(np.abs(servo.get_ydata())) == pytest.approx(result["tracking"]["servo_max_abs_error_um"], rel=1e-9)
    assert "thermal compensation" in servo.get_label()
    analysis = ckdrive.analyze(bag)  # the API gives the same followed reference and servo error
    assert np.array_equal(analysis.followed_reference_m, followed)
    assert np.max(np.abs(analysis.servo_error_m)) * 1e6 == pytest.approx(
        result["tracking"]["servo_max_abs_error_um"], rel=1e-12)


def test_an_rms_torque_above_the_rated_one_is_noted(tmp_path: Path):
    normal = ckdrive.run("step", bag=tmp_path / "a.mcap")
    assert not any("rms torque" in note for note in normal.metrics["notes"])
    weak = ckdrive.run("step", overrides={"motor.rated_torque_Nm": 1.0}, bag=tmp_path / "b.mcap")
    rms_Nm = weak.analysis.metric("drive_cost.master_rms_torque_Nm")
    assert rms_Nm > 1.0
    (note,) = [n for n in weak.metrics["notes"] if "master motor's rms torque" in n]
    assert f"{rms_Nm:.3g} Nm" in note and "rated 1 Nm" in note
