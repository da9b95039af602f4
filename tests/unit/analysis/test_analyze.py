"""analyze_bag / analyze_data on a synthetic run with known metrics, complete and cut short."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ck_analysis.analyze import analyze_bag, analyze_data, figures, format_summary, write_plots
from ck_contract.derived import derive
from ck_contract.errors import BagError, CkDriveError, ScenarioError
from ck_contract.scenarios import iso230_2_cycle
from ck_drive.run_spec import resolve_measurements
from ck_plant_pkg.lumped import static_stiffness_N_per_m

from .synthetic import (
    CUT_END_S,
    CUT_N,
    CUT_START_S,
    LOST_MOTION_FRACTION,
    PERIOD_S,
    UM,
    fake_bag,
    params,
    run_arrays,
    write_mcap,
)


def expected_rms_um() -> float:
    a = run_arrays()
    return float(np.sqrt(np.mean((a["carriage_m"] + a["elastic_m"] - a["reference_m"]) ** 2)) / UM)


def check_known_metrics(result: dict) -> None:
    p = params()
    tracking = result["tracking"]
    assert tracking["max_abs_error_um"] == pytest.approx(8.0)
    assert tracking["rms_error_um"] == pytest.approx(expected_rms_um())
    assert tracking["servo_max_abs_error_um"] == pytest.approx(7.0)
    assert tracking["peak_force_kN"] == pytest.approx(20.0)
    reversal = result["reversal"]
    assert reversal["reversals"] == 1.0
    assert reversal["max_error_um"] == pytest.approx(5.0)
    assert reversal["mean_error_um"] == pytest.approx(5.0)
    assert "three_sigma_um" not in reversal  # one reversal: no sample standard deviation
    assert reversal["clearance_elimination_pct"] == pytest.approx(100 * (1 - LOST_MOTION_FRACTION))
    assert reversal["lost_motion_max_um"] == pytest.approx(LOST_MOTION_FRACTION * derive(p).total_backlash_m / UM)
    disturbance = result["disturbance"]
    assert disturbance["max_error_um"] == pytest.approx(8.0)
    assert disturbance["std_error_um"] == pytest.approx(6.0 * math.sqrt(0.1 * 0.9))
    assert disturbance["std_error_before_um"] == pytest.approx(0.0, abs=1e-9)
    assert disturbance["recovery_time_s"] == pytest.approx(0.05)
    assert disturbance["recovery_band_um"] == pytest.approx(1.0)  # a noise-free before window: the floor
    assert disturbance["rejection_ratio"] == pytest.approx(CUT_N / static_stiffness_N_per_m(p) / (6 * UM))
    assert disturbance["observer_residual_pct"] == pytest.approx(0.0, abs=1e-9)
    preload = result["preload"]
    assert preload == pytest.approx({"engaged_s": 0.0, "min_kN": 8.0, "mean_kN": 8.0, "max_kN": 8.0,
                                     "command_min_kN": 8.0, "command_max_kN": 8.0})


def test_synthetic_run_gives_the_known_metrics():
    result = analyze_data(fake_bag(), "synthetic.mcap")
    check_known_metrics(result)
    assert result["disturbance"]["recovery_after_removal_s"] == 0.0
    assert result["steps"] == 3000 and result["complete"] and not result["truncated"]
    assert (result["scenario"], result["drive"], result["executor"]) == ("synthetic", "dual", "direct")
    assert "iso230_2" not in result
    json.dumps(result, allow_nan=False)


def test_recovery_is_read_on_the_servo_error_while_the_cut_is_on():
    # The tool deflects 3 µm more under the cut (a static deflection the scale does not see), and the cut
    # comes off over its last 0.1 s, the servo error jumping 5 µm meanwhile: neither stops the recovery
    # (the servo error is back in ±1 µm 0.05 s after the cut starts, and stays there while the cut is on).
    a = run_arrays()
    t = a["time_s"]
    on = (t >= CUT_START_S) & (t < CUT_END_S)
    ramp = on & (t > CUT_END_S - 0.1)
    a["cutting_force_N"] = np.where(ramp, CUT_N * (CUT_END_S - t) / 0.1, a["cutting_force_N"])
    a["carriage_m"] = a["carriage_m"] + np.where(on, 3 * UM, 0.0) + np.where(ramp, 5 * UM, 0.0)
    a["scale_m"] = a["scale_m"] + np.where(ramp, 5 * UM, 0.0)
    result = analyze_data(fake_bag(a), "deflected.mcap")
    assert result["disturbance"]["recovery_time_s"] == pytest.approx(0.05)
    assert result["disturbance"]["max_error_um"] == pytest.approx(2 + 6 + 3)  # the tool's error keeps it all


def test_the_recovery_band_is_three_sigma_of_the_servo_error_before_the_cut():
    # ±0.5 µm alternating, step by step, over the before window: σ 0.5 µm, so the band is ±1.5 µm
    a = run_arrays()
    t = a["time_s"]
    before = (t >= 2 * CUT_START_S - CUT_END_S) & (t < CUT_START_S)
    noise = np.where(before, 0.5 * UM * (-1.0) ** np.arange(t.size), 0.0)
    a["scale_m"], a["carriage_m"] = a["scale_m"] + noise, a["carriage_m"] + noise
    result = analyze_data(fake_bag(a), "noisy.mcap")
    assert result["disturbance"]["std_error_before_um"] == pytest.approx(0.5, rel=1e-3)
    assert result["disturbance"]["recovery_band_um"] == pytest.approx(1.5, rel=1e-3)


def test_a_servo_error_that_never_returns_leaves_recovery_out_saying_why():
    a = run_arrays()
    t = a["time_s"]
    a["scale_m"] = a["scale_m"] + np.where((t >= CUT_START_S) & (t < CUT_END_S), 4 * UM, 0.0)
    result = analyze_data(fake_bag(a), "hunting.mcap")
    assert "recovery_time_s" not in result["disturbance"]
    assert ("disturbance: the servo error does not return into ±1 µm of its mean before the cut while the cut "
            "is on, left out: recovery_time_s") in result["notes"]


def test_a_run_cut_short_is_analysed_up_to_its_last_step_and_says_so():
    a = {k: v[:2200] for k, v in run_arrays().items()}
    bag = fake_bag(a, complete=False)
    bag.truncated, bag.problem = True, "bag ends before its footer"
    result = analyze_data(bag, "cut.mcap")
    assert result["truncated"] and result["steps"] == 2200 and not result["complete"]
    assert result["disturbance"]["recovery_time_s"] == pytest.approx(0.05)
    assert "recovery_after_removal_s" not in result["disturbance"]
    notes = " ".join(result["notes"])
    assert "incomplete" in notes and "cut at 2.2 s" in notes and "recovery_after_removal_s" in notes
    json.dumps(result, allow_nan=False)


def test_groups_the_recording_cannot_support_are_noted_not_raised():
    a = {k: v[:900] for k, v in run_arrays().items()}  # before the reversal and the cut
    result = analyze_data(fake_bag(a), "short.mcap")
    assert "reversal" not in result and "disturbance" not in result
    notes = " ".join(result["notes"])
    assert "reversal: not computed" in notes and "disturbance: not computed" in notes
    assert result["tracking"]["max_abs_error_um"] == pytest.approx(2.0)


def with_tool(a: dict, reference_m: np.ndarray, tool_m: np.ndarray) -> dict:
    """``a`` with the reference at standstill and the given tool position."""
    return a | {"reference_m": reference_m, "velocity_m_s": np.zeros_like(reference_m),
                "carriage_m": tool_m - a["elastic_m"]}


def test_step_section_adds_settling_overshoot_and_steady_state():
    # Reference 0 -> 100 µm at 0.1 s; tool 2 µm above it before, then 2 µm + 100 µm (1 - exp(-t'/5 ms)):
    # 2 % band (2 µm) reached once 100 exp(-t'/tau) <= 2, t' >= tau ln 50 = 19.6 ms -> the 20 ms sample.
    a = run_arrays()
    t = a["time_s"]
    after = np.clip(t - 0.1, 0.0, None)
    tool = 2 * UM + np.where(t >= 0.1, 100 * UM * (1 - np.exp(-after / 0.005)), 0.0)
    analysis = {"groups": ["tracking"], "step": {"time_s": 0.1, "amplitude_m": 100 * UM}}
    tracking = analyze_data(fake_bag(with_tool(a, np.where(t >= 0.1, 100 * UM, 0.0), tool), analysis=analysis),
                            "step.mcap")["tracking"]
    assert tracking["settling_time_ms"] == pytest.approx(20.0)
    assert tracking["overshoot_pct"] == 0.0
    assert tracking["steady_state_error_um"] == pytest.approx(2.0)


def test_step_times_count_from_the_end_of_the_commanded_move():
    # The command ramps 0 -> 100 µm over 0.1 .. 0.2 s; the tool follows 5 ms behind it, then closes the last
    # 0.5 µm with a 10 ms time constant: the ±2 % band (2 µm) is entered by 0.2 s, the 10 µm window too.
    a = run_arrays()
    t = a["time_s"]
    reference = 100 * UM * np.clip((t - 0.1) / 0.1, 0.0, 1.0)
    lagged = 100 * UM * np.clip((t - 0.105) / 0.1, 0.0, 1.0)
    tool = np.where(t < 0.2, lagged, 100 * UM - 0.5 * UM * np.exp(-np.clip(t - 0.2, 0.0, None) / 0.01))
    analysis = {"groups": ["tracking"], "step": {"time_s": 0.1, "amplitude_m": 100 * UM}}
    tracking = analyze_data(fake_bag(with_tool(a, reference, tool), analysis=analysis), "ramp.mcap")["tracking"]
    assert tracking["settling_time_ms"] == pytest.approx(0.0)  # inside the band when the command arrives
    assert tracking["in_position_time_ms"] == pytest.approx(0.0)
    # 20 µm behind when the command arrives, closing with a 20 ms time constant: 2 µm at 20 ms · ln 10 = 46 ms,
    # 10 µm at 20 ms · ln 2 = 13.9 ms; each time is the first sample in the band, from 0.2 s
    slow = np.where(t < 0.2, 0.8 * reference, 100 * UM - 20 * UM * np.exp(-np.clip(t - 0.2, 0.0, None) / 0.02))
    tracking = analyze_data(fake_bag(with_tool(a, reference, slow), analysis=analysis), "ramp.mcap")["tracking"]
    assert tracking["settling_time_ms"] == pytest.approx(47.0)
    assert tracking["in_position_time_ms"] == pytest.approx(14.0)


def test_a_step_still_moving_at_its_end_has_no_settling_time_or_overshoot():
    # the tool creeps on at 50 µm/s past the 100 µm target: its last 10 % move more than the 2 % band
    a = run_arrays()
    t = a["time_s"]
    reference = np.where(t >= 0.1, 100 * UM, 0.0)
    tool = np.where(t >= 0.1, 100 * UM + 50 * UM * (t - 0.1), 0.0)
    analysis = {"groups": ["tracking"], "step": {"time_s": 0.1, "amplitude_m": 100 * UM}}
    result = analyze_data(fake_bag(with_tool(a, reference, tool), analysis=analysis), "creep.mcap")
    assert "overshoot_pct" not in result["tracking"] and "settling_time_ms" not in result["tracking"]
    assert "steady_state_error_um" in result["tracking"]
    assert any("the tool has no final value" in n and "left out: overshoot_pct, settling_time_ms" in n
               for n in result["notes"])


def test_sine_section_adds_the_thd_of_the_error():
    # Error 3 sin(w t) + 0.6 sin(2 w t) + 0.8 cos(3 w t) µm from 1 s, f0 = 2 Hz: THD = 100 / 3 %.
    a = run_arrays()
    t = a["time_s"]
    w = 2 * math.pi * 2.0
    reference = 1e-3 * np.sin(w * t)
    error = (3 * np.sin(w * t) + 0.6 * np.sin(2 * w * t) + 0.8 * np.cos(3 * w * t)) * UM
    analysis = {"groups": ["tracking"], "sine": {"freq_Hz": 2.0, "start_s": 1.0}}
    tracking = analyze_data(fake_bag(with_tool(a, reference, reference + error), analysis=analysis),
                            "sine.mcap")["tracking"]
    assert tracking["thd_pct"] == pytest.approx(100 / 3, rel=1e-6)
    assert tracking["thd_n_pct"] == pytest.approx(100 / 3, rel=1e-6)


def test_iso230_2_group_reproduces_the_hand_worked_example():
    # Same deviations as test_iso230_2: target 0.1 m up [1, 2, 3] µm, down [-1, 0, 1] µm;
    # target 0.3 m up [4, 6, 8] µm, down [2, 3, 4] µm -> A = 12 µm, R = 9 µm.
    deviations_um = {(0, "up"): [1, 2, 3], (0, "down"): [-1, 0, 1], (1, "up"): [4, 6, 8], (1, "down"): [2, 3, 4]}
    targets = [0.1, 0.3]
    trajectory, measurements, duration_s = iso230_2_cycle(targets, runs=3, dwell_s=0.2, measure_s=0.1)
    scenario = {"name": "iso", "duration_s": duration_s, "trajectory": trajectory,
                "analysis": {"iso230_2": {"targets_m": targets, "measurements": measurements}}}
    resolve_measurements(scenario)
    a = run_arrays(duration_s)
    tool = np.zeros_like(a["time_s"])
    for spec in measurements:
        window = (a["time_s"] >= spec["start_s"] - 0.05) & (a["time_s"] < spec["end_s"])
        tool[window] = targets[spec["target"]] + deviations_um[(spec["target"], spec["direction"])][spec["run"]] * UM
    a["carriage_m"] = tool - a["elastic_m"]
    analysis = {"groups": ["iso230_2"], "iso230_2": {"targets_m": targets, "measurements": measurements}}
    result = analyze_data(fake_bag(a, analysis=analysis), "iso.mcap")
    assert result["iso230_2"]["accuracy_A_um"] == pytest.approx(12.0)
    assert result["iso230_2"]["repeatability_R_um"] == pytest.approx(9.0)
    assert result["iso230_2"]["runs"] == 3.0
    assert [row["target_m"] for row in result["iso230_2_targets"]] == targets
    json.dumps(result, allow_nan=False)
    # the per-target table as printed: target 0.1 m, mean up 2, down 0, 2s up and down 2, B_i 2, R_i 6 µm
    lines = format_summary(result).splitlines()
    at = lines.index("iso230_2 per target (µm): target m, mean up, mean down, 2s up, 2s down, B_i, R_i")
    assert [float(v) for v in lines[at + 1].split()] == pytest.approx([0.1, 2.0, 0.0, 2.0, 2.0, 2.0, 6.0])
    assert [float(v) for v in lines[at + 2].split()] == pytest.approx([0.3, 6.0, 3.0, 4.0, 2.0, 3.0, 9.0])
    assert [name for name, _ in figures(fake_bag(a, analysis=analysis), result)][-1] == "iso230_2"


@pytest.mark.parametrize("analysis", [{"groups": ["speed"]}, {"groups": "tracking"},
                                      {"groups": ["disturbance"], "disturbance": {"start_s": "5"}}])
def test_bad_analysis_spec_is_a_scenario_error(analysis):
    with pytest.raises(ScenarioError):
        analyze_data(fake_bag(analysis=analysis), "x.mcap")


def test_summary_shows_errors_and_preload_range():
    text = format_summary(analyze_data(fake_bag(), "synthetic.mcap"))
    assert "max_abs_error_um" in text and "rms_error_um" in text
    assert "preload  8.00 .. 8.00 kN measured, 8.00 .. 8.00 kN commanded" in text


@pytest.mark.parametrize("name", ["synthetic.mcap", "synthetic.mcap.part"])  # .part: what a killed run leaves
def test_plots_are_written_as_png(tmp_path, name):
    bag = fake_bag()
    paths = write_plots(bag, analyze_data(bag, name), tmp_path / "plots")
    assert [p.name for p in paths] == ["synthetic_position.png", "synthetic_error.png", "synthetic_forces.png"]
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in paths)


def test_mcap_round_trip_through_the_writer_and_reader(tmp_path):
    path = write_mcap(tmp_path / "synthetic.mcap")
    result = analyze_bag(path)
    check_known_metrics(result)
    assert result["bag"] == str(path) and not result["truncated"] and result["complete"]
    assert result["steps"] == 3000
    json.dumps(result, allow_nan=False)


def test_mcap_cut_short_is_read_as_truncated_and_analysed(tmp_path):
    path = write_mcap(tmp_path / "synthetic.mcap")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
    result = analyze_bag(cut)
    assert result["truncated"] and result["problem"]
    assert 0 < result["steps"] < 3000
    assert result["tracking"]["max_abs_error_um"] >= 2.0
    assert result["steps"] * PERIOD_S <= 3.0


def test_missing_or_foreign_file_raises_only_drive_errors(tmp_path):
    with pytest.raises(BagError):
        analyze_bag(tmp_path / "none.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(CkDriveError):
        analyze_bag(junk)


def _earlier_version(bag):
    """``bag`` as an earlier ckdrive recorded it: the preload strategy under its old name, the
    scale's error parameters not yet there."""
    text = bag.metadata["ckdrive"]["params_yaml"].replace("preload_strategy:", "preload_mode:")
    text = "\n".join(line for line in text.splitlines() if "accuracy_grade_m" not in line)
    text = text.replace("    scale:\n", "    scale:\n      scale_ruler_length_m: 2.0\n")  # removed since
    bag.metadata["ckdrive"]["params_yaml"] = text
    return bag


def test_a_bag_of_an_earlier_version_is_analysed_with_a_note_and_not_rerun():
    from ck_analysis.signals import run_params

    current = analyze_data(fake_bag(), "synthetic.mcap")
    earlier = _earlier_version(fake_bag())
    result = analyze_data(earlier, "earlier.mcap")
    (note,) = [n for n in result["notes"] if "earlier ckdrive" in n]
    assert "slave.preload_mode -> slave.preload_strategy" in note and "scale.accuracy_grade_m" in note
    assert "left out: scale.scale_ruler_length_m" in note
    assert result["tracking"] == current["tracking"]
    with pytest.raises(BagError, match=r"lack scale\.accuracy_grade_m, slave\.preload_strategy and hold "
                                       r"scale\.scale_ruler_length_m, slave\.preload_mode no longer known"):
        run_params(earlier, strict=True)


def test_a_bag_that_stopped_before_its_first_step_is_analysed_as_empty(tmp_path):
    # what a run whose outside node never came leaves: every topic registered, no message, the reason
    a = {k: v[:0] for k, v in run_arrays().items()}
    result = analyze_bag(write_mcap(tmp_path / "never.mcap", a, complete=False))
    assert result["steps"] == 0 and not result["complete"] and result["stop_reason"] == "synthetic"
    assert "the recording holds no complete control step" in result["notes"]
    assert "STOPPED: synthetic" in format_summary(result)


def test_a_dwell_never_in_position_is_named_as_the_reason_hold_and_stops_are_left_out():
    # the command rests at 100 µm from 0.1 s on; the tool stays 20 µm short of it, outside the 10 µm window
    a = run_arrays()
    t = a["time_s"]
    reference = np.where(t >= 0.1, 100 * UM, 0.0)
    analysis = {"groups": ["positioning"]}
    result = analyze_data(fake_bag(with_tool(a, reference, reference - 20 * UM), analysis=analysis), "short.mcap")
    assert "hold" not in result and "at_rest_max_um" not in result.get("positioning", {})
    why = "the scale never comes and stays within 10 µm of the target for 10 samples in the one dwell of the reference"
    assert any(n.startswith("hold: not computed: " + why) for n in result["notes"]), result["notes"]
    assert any(n.startswith("positioning: " + why) and n.endswith("left out: at_rest_max_um, stops")
               for n in result["notes"]), result["notes"]


def test_pacing_that_counts_more_steps_than_the_bag_holds_is_noted():
    bag = fake_bag()
    bag.metadata["run_status"] = {**bag.metadata["run_status"], "pacing_pace": "1.0",
                                  "pacing_on_deadline_miss": "hold", "pacing_released_steps": "3004",
                                  "pacing_deadline_misses": "3004"}
    result = analyze_data(bag, "held.mcap")
    assert result["pacing"]["released_steps"] == 3004 and result["steps"] == 3000
    assert any(n.startswith("pacing: the plant released 3004 steps, the bag holds 3000 complete ones")
               for n in result["notes"]), result["notes"]
