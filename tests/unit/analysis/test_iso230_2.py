"""ISO 230-2: statistics against a hand-worked example; the targets and linear test cycle that runs use
(ck_contract.scenarios) and their measurement windows (ck_drive.run_spec)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ck_analysis.iso230_2 import deviation_arrays, evaluate
from ck_contract.errors import ScenarioError
from ck_contract.scenarios import builtin_scenario, iso230_2_cycle, iso230_2_targets_m
from ck_drive.run_spec import resolve_measurements
from ck_master_ctrl_pkg.trajectory import make_trajectory

UM = 1e-6
RACK_PITCH_M = math.pi * 0.008

# Hand-worked example, deviations x_ij in µm, 2 targets, 3 runs per direction.
#   target 1: up [1, 2, 3]  -> mean 2, s 1;   down [-1, 0, 1] -> mean 0, s 1
#   target 2: up [4, 6, 8]  -> mean 6, s 2;   down [2, 3, 4]  -> mean 3, s 1
# x̄_i = (2+0)/2 = 1, (6+3)/2 = 4.5;  B_i = 2, 3;  B = 3;  mean reversal = 2.5
# R↑_i = 4, 8;  R↓_i = 4, 4
# R_1 = max(2·1 + 2·1 + 2, 4, 4) = 6;  R_2 = max(2·2 + 2·1 + 3, 8, 4) = 9;  R = 9
#   (the wrong R = max(R↑, R↓) gives 8)
# E = max(2, 0, 6, 3) - min(2, 0, 6, 3) = 6;  M = 4.5 - 1 = 3.5
# A = max(2+2, 0+2, 6+4, 3+2) - min(2-2, 0-2, 6-4, 3-2) = 10 - (-2) = 12
#   (s↑ and s↓ swapped: max(2+2, 0+2, 6+2, 3+4) - min(2-2, 0-2, 6-2, 3-4) = 8 - (-2) = 10)
TARGETS_M = [0.1, 0.3]
UP_UM = np.array([[1.0, 2.0, 3.0], [4.0, 6.0, 8.0]])
DOWN_UM = np.array([[-1.0, 0.0, 1.0], [2.0, 3.0, 4.0]])


def hand_worked():
    return evaluate(TARGETS_M, UP_UM * UM, DOWN_UM * UM)


def test_axis_values_match_the_hand_worked_example():
    res = hand_worked()
    assert res.repeatability_R_m == pytest.approx(9 * UM)
    assert res.accuracy_A_m == pytest.approx(12 * UM)
    assert res.reversal_B_m == pytest.approx(3 * UM)
    assert res.mean_reversal_m == pytest.approx(2.5 * UM)
    assert res.systematic_E_m == pytest.approx(6 * UM)
    assert res.mean_range_M_m == pytest.approx(3.5 * UM)
    assert res.repeatability_up_m == pytest.approx(8 * UM)
    assert res.repeatability_down_m == pytest.approx(4 * UM)
    assert res.runs == 3


def test_repeatability_is_not_the_larger_unidirectional_value():
    res = hand_worked()
    wrong_r = max(res.repeatability_up_m, res.repeatability_down_m)
    assert wrong_r == pytest.approx(8 * UM)
    assert res.repeatability_R_m == pytest.approx(9 * UM)


def test_accuracy_pairs_each_mean_with_its_own_direction_std():
    res = hand_worked()
    rows = res.table
    swapped_hi = max(max(r.mean_up_m + 2 * r.std_down_m, r.mean_down_m + 2 * r.std_up_m) for r in rows)
    swapped_lo = min(min(r.mean_up_m - 2 * r.std_down_m, r.mean_down_m - 2 * r.std_up_m) for r in rows)
    assert swapped_hi - swapped_lo == pytest.approx(10 * UM)
    assert res.accuracy_A_m == pytest.approx(12 * UM)


def test_per_target_table_matches_the_hand_worked_example():
    names = ("mean_up_m", "mean_down_m", "mean_m", "std_up_m", "std_down_m", "reversal_m",
             "repeatability_up_m", "repeatability_down_m", "repeatability_m")
    expected_um = {0.1: (2, 0, 1, 1, 1, 2, 4, 4, 6), 0.3: (6, 3, 4.5, 2, 1, 3, 8, 4, 9)}
    rows = hand_worked().table_rows()
    assert [row["target_m"] for row in rows] == TARGETS_M
    for row in rows:
        want = dict(zip(names, (v * UM for v in expected_um[row["target_m"]]), strict=True))
        assert row == pytest.approx({"target_m": row["target_m"], **want})


def test_evaluate_rejects_one_run_and_mismatched_shapes():
    with pytest.raises(ScenarioError, match="at least 2 runs"):
        evaluate([0.1], np.zeros((1, 1)), np.zeros((1, 1)))
    with pytest.raises(ScenarioError, match="targets, runs"):
        evaluate([0.1, 0.2], np.zeros((2, 3)), np.zeros((2, 2)))


def test_deviation_arrays_subtract_the_target_and_keep_complete_runs():
    measurements = [
        {"target": i, "direction": d, "run": j, "start_s": 0.0, "end_s": 1.0}
        for j in range(3) for d in ("up", "down") for i in range(2)
    ]
    measured = [TARGETS_M[s["target"]] + (1 + s["run"]) * UM for s in measurements]
    measured[-1] = math.nan  # run 2, down, target 1 not recorded
    up, down, kept = deviation_arrays(TARGETS_M, measurements, measured)
    assert kept == [0, 1]
    np.testing.assert_allclose(up, [[1 * UM, 2 * UM], [1 * UM, 2 * UM]], rtol=1e-6)
    np.testing.assert_allclose(down, up)


@pytest.mark.parametrize("bad", [{"target": 5, "direction": "up", "run": 0},
                                 {"target": 0, "direction": "sideways", "run": 0}])
def test_deviation_arrays_reject_unknown_target_or_direction(bad):
    with pytest.raises(ScenarioError, match="ISO 230-2 measurement"):
        deviation_arrays(TARGETS_M, [bad], [0.0])


def iso_scenario(targets: list[float], **cycle) -> dict:
    """A scenario of the ISO 230-2 cycle built by ck_contract, its windows resolved as runs do."""
    spec, measurements, duration_s = iso230_2_cycle(targets, **cycle)
    scenario = {"name": "iso", "duration_s": duration_s, "trajectory": spec,
                "analysis": {"iso230_2": {"targets_m": targets, "measurements": measurements}}}
    resolve_measurements(scenario)
    return scenario


def test_targets_cover_the_travel_at_five_per_metre_with_distinct_pitch_phases():
    targets = iso230_2_targets_m()
    assert len(targets) >= 5 * 2
    assert targets[0] >= 0.0 and targets[-1] <= 2.0
    assert np.all(np.diff(targets) > 0)
    phases = np.sort(np.mod(targets, RACK_PITCH_M))
    gaps = np.diff(np.concatenate([phases, [phases[0] + RACK_PITCH_M]]))
    assert gaps.min() > RACK_PITCH_M / 100  # no two targets at the same tooth phase


def test_targets_are_irregular_not_on_a_constant_grid():
    spacing = np.diff(iso230_2_targets_m())
    assert np.ptp(spacing) > RACK_PITCH_M / 10


def test_cycle_by_hand():
    # From P_1 - overshoot: up 0.1, 0.3 (1 s dwells), overshoot 0.31, down 0.3, 0.1, back to 0.09; twice.
    spec, measurements, _ = iso230_2_cycle([0.1, 0.3], runs=2, overshoot_m=0.01, dwell_s=1.0, measure_s=0.5)
    assert spec["kind"] == "moves" and spec["start_m"] == pytest.approx(0.09)
    assert [mv["to_m"] for mv in spec["moves"]] == pytest.approx([0.1, 0.3, 0.31, 0.3, 0.1, 0.09] * 2)
    assert [mv["dwell_s"] for mv in spec["moves"][:6]] == [1.0, 1.0, 0.2, 1.0, 1.0, 0.2]
    got = [(s["move"], s["target"], s["direction"], s["run"]) for s in measurements]
    assert got == [(0, 0, "up", 0), (1, 1, "up", 0), (3, 1, "down", 0), (4, 0, "down", 0),
                   (6, 0, "up", 1), (7, 1, "up", 1), (9, 1, "down", 1), (10, 0, "down", 1)]


def test_each_target_is_approached_from_its_directions_side():
    targets = iso230_2_targets_m(length_m=1.0)
    spec, measurements, _ = iso230_2_cycle(targets)
    positions = [spec["start_m"]] + [mv["to_m"] for mv in spec["moves"]]
    for s in measurements:
        came_from, target = positions[s["move"]], positions[s["move"] + 1]
        assert target == targets[s["target"]]
        assert (came_from < target) if s["direction"] == "up" else (came_from > target)
    assert len(measurements) == 2 * 5 * len(targets)


def test_resolved_windows_are_the_last_part_of_each_dwell():
    targets = iso230_2_targets_m(length_m=1.0)
    scenario = iso_scenario(targets, measure_s=0.5)
    traj = make_trajectory(scenario["trajectory"])
    for s in scenario["analysis"]["iso230_2"]["measurements"]:
        arrival_s, end_s = traj.dwell_windows_s[s["move"]]
        assert s["end_s"] == end_s and s["start_s"] == pytest.approx(end_s - 0.5)
        assert s["start_s"] >= arrival_s
        for t_s in np.linspace(s["start_s"], s["end_s"], 5):
            ref = traj.sample(float(t_s))
            assert ref.position_m == pytest.approx(targets[s["target"]], abs=1e-12)
            assert ref.velocity_m_s == 0.0
    assert traj.duration_s <= scenario["duration_s"]


def test_a_window_longer_than_its_dwell_starts_at_the_arrival():
    scenario = iso_scenario([0.1, 0.3], runs=2, dwell_s=0.3, measure_s=0.5)
    windows = make_trajectory(scenario["trajectory"]).dwell_windows_s
    for s in scenario["analysis"]["iso230_2"]["measurements"]:
        assert (s["start_s"], s["end_s"]) == windows[s["move"]]


def test_the_builtin_scenario_holds_the_whole_cycle():
    scenario = builtin_scenario("iso230_2")
    iso = scenario["analysis"]["iso230_2"]
    assert iso["targets_m"] == iso230_2_targets_m()
    resolve_measurements(scenario)
    assert max(s["end_s"] for s in iso["measurements"]) <= scenario["duration_s"]


def test_a_cycle_longer_than_the_scenario_is_refused():
    spec, measurements, _ = iso230_2_cycle([0.1, 0.3], runs=2)
    scenario = {"name": "short", "duration_s": 5.0, "trajectory": spec,
                "analysis": {"iso230_2": {"targets_m": [0.1, 0.3], "measurements": measurements}}}
    with pytest.raises(ScenarioError, match="duration_s"):
        resolve_measurements(scenario)


deviations = st.lists(st.floats(-50.0, 50.0), min_size=12, max_size=12)


@settings(max_examples=50, deadline=None)
@given(deviations, deviations, st.floats(-100.0, 100.0))
def test_iso_values_ignore_a_common_offset_and_keep_their_order(up, down, offset_um):
    up_m = np.reshape(up, (3, 4)) * UM
    down_m = np.reshape(down, (3, 4)) * UM
    base = evaluate([0.1, 0.2, 0.3], up_m, down_m)
    shifted = evaluate([0.1, 0.2, 0.3], up_m + offset_um * UM, down_m + offset_um * UM)
    for name in ("accuracy_A_m", "repeatability_R_m", "reversal_B_m", "systematic_E_m", "mean_range_M_m"):
        assert getattr(shifted, name) == pytest.approx(getattr(base, name), abs=1e-12)
    assert base.mean_range_M_m <= base.systematic_E_m + 1e-15
    assert base.systematic_E_m <= base.accuracy_A_m + 1e-15
    assert base.repeatability_R_m <= base.accuracy_A_m + 1e-15
    permuted = evaluate([0.1, 0.2, 0.3], up_m[:, ::-1], down_m[:, [2, 0, 3, 1]])
    assert permuted.accuracy_A_m == pytest.approx(base.accuracy_A_m, abs=1e-15)
