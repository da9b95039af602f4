"""ISO 230-2: statistics against a hand-worked example, target positions, the linear test cycle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ck_analysis.iso230_2 import deviation_arrays, evaluate, linear_cycle, target_positions_m
from ck_contract.errors import ScenarioError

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


def test_targets_cover_the_travel_at_five_per_metre_with_spread_pitch_phases():
    targets = target_positions_m(0.0, 2.0, RACK_PITCH_M)
    assert len(targets) == 10
    assert all(0.0 <= p < 2.0 for p in targets)
    assert np.all(np.diff(targets) > 0)
    phases = np.sort(np.mod(targets, RACK_PITCH_M))
    gaps = np.diff(np.concatenate([phases, [phases[0] + RACK_PITCH_M]]))
    assert gaps.min() > RACK_PITCH_M / (3 * len(targets))  # distinct, well-spread tooth phases


def test_targets_are_irregular_not_on_a_constant_grid():
    spacing = np.diff(target_positions_m(0.0, 2.0, RACK_PITCH_M))
    assert np.ptp(spacing) > RACK_PITCH_M / 10


def test_short_axis_gets_five_targets_and_a_too_short_one_is_rejected():
    assert len(target_positions_m(0.0, 0.5, RACK_PITCH_M)) == 5
    with pytest.raises(ScenarioError, match="length_m"):
        target_positions_m(0.0, 0.1, RACK_PITCH_M)


def test_linear_cycle_by_hand():
    # 0.1 m/s moves: 0 -> 0.09 (0.9 s), 0.1 (0.1 s, dwell 1 s, window [1.5, 2.0]),
    # 0.3 (2 s, dwell -> [4.5, 5.0]), 0.31 (0.1 s), 0.3 (0.1 s, dwell -> [5.7, 6.2]),
    # 0.1 (2 s, dwell -> [8.7, 9.2]), 0.09 (0.1 s, t = 9.3); run 2 repeats with the same 9.3 s - 0.9 s.
    cycle = linear_cycle([0.1, 0.3], lambda d: d / 0.1, from_m=0.0, runs=2, overshoot_m=0.01,
                         dwell_s=1.0, measure_s=0.5)
    to = [mv["to_m"] for mv in cycle.moves]
    assert to == pytest.approx([0.09, 0.1, 0.3, 0.31, 0.3, 0.1, 0.09, 0.1, 0.3, 0.31, 0.3, 0.1, 0.09])
    assert [mv["dwell_s"] for mv in cycle.moves[:7]] == [0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.0]
    first_run = [(s["target"], s["direction"], s["run"], s["start_s"], s["end_s"]) for s in cycle.measurements[:4]]
    expected = [(0, "up", 0, 1.5, 2.0), (1, "up", 0, 4.5, 5.0), (1, "down", 0, 5.7, 6.2), (0, "down", 0, 8.7, 9.2)]
    for got, want in zip(first_run, expected, strict=True):
        assert got[:3] == want[:3]
        assert got[3:] == pytest.approx(want[3:])
    assert cycle.measurements[4]["start_s"] == pytest.approx(9.9)
    assert len(cycle.measurements) == 8
    assert cycle.duration_s == pytest.approx(9.3 + 8.4)


def test_linear_cycle_windows_fall_in_the_trajectory_dwells():
    from ck_master_ctrl_pkg.trajectory import Move, MoveLimits, MoveTrajectory, jerk_limited_phases

    limits = MoveLimits(0.2, 1.0, 20.0)
    targets = target_positions_m(0.0, 1.0, RACK_PITCH_M)
    cycle = linear_cycle(targets, lambda d: sum(p[0] for p in jerk_limited_phases(d, limits)) if d > 0 else 0.0,
                         from_m=-0.05, start_s=0.5)
    traj = MoveTrajectory(-0.05, 0.5, "jerk_limited", [Move(mv["to_m"], mv["dwell_s"], limits) for mv in cycle.moves])
    dwell_ends = [end for (_, end), mv in zip(traj.dwell_windows_s, cycle.moves, strict=True) if mv["dwell_s"] > 0]
    assert [s["end_s"] for s in cycle.measurements] == pytest.approx(dwell_ends)
    for spec in cycle.measurements:
        assert traj.sample(spec["start_s"]).position_m == pytest.approx(targets[spec["target"]], abs=1e-12)
        assert traj.sample(spec["start_s"]).velocity_m_s == 0.0
    assert len(cycle.measurements) == 2 * 5 * len(targets)
    assert traj.duration_s == pytest.approx(0.5 + cycle.duration_s)


def test_linear_cycle_rejects_unsorted_targets_and_long_windows():
    with pytest.raises(ScenarioError):
        linear_cycle([0.3, 0.1], lambda d: d, from_m=0.0)
    with pytest.raises(ScenarioError, match="measure_s"):
        linear_cycle([0.1, 0.3], lambda d: d, from_m=0.0, dwell_s=0.2, measure_s=0.5)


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
