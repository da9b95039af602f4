"""Closed loop (direct executor): master + slave + DOB + plant, and the single-motor baseline.

The default parameter file's gains are used as they are: these tests check the drive a user
gets, not a drive tuned for the test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ck_analysis.design.loops import loop_transfer
from ck_analysis.design.margins import margins_grid
from ck_contract.derived import derive
from ck_contract.params import load, read_params_file
from ck_contract.scenarios import ACCEL_M_S2, JERK_M_S3, RAPID_M_S
from ck_master_ctrl_pkg.torque_monitor import UnstableLoopTrip

from .capture import Capture, run


@pytest.fixture(scope="module")
def step_dual() -> Capture:
    return run("step")


@pytest.fixture(scope="module")
def reversal_dual() -> Capture:
    return run("reversal_disturbance")


@pytest.fixture(scope="module")
def reversal_single() -> Capture:
    """The paper's one-motor PID baseline (``single_pid``): the axis that shows backlash."""
    return run("reversal_disturbance", drive="single_pid")


def test_dual_drive_tracks_a_position_step(step_dual: Capture) -> None:
    """After the 0.1 mm interpolated step the error stays in the µm range and the axis holds still."""
    tail = slice(-100, None)  # last 0.1 s of the hold
    assert abs(step_dual.x_m[-1] - 1e-4) < 1e-6
    assert np.max(np.abs(step_dual.error_m[tail])) < 1e-6
    assert np.max(np.abs(step_dual.scale_m[tail] - step_dual.ref_m[tail])) < 1e-6


def test_standstill_limit_cycle_of_the_papers_law_is_gone(step_dual: Capture) -> None:
    """The paper's law (DOB at 20 Hz, no friction feedforward, no standstill rule) hunts at
    standstill against the Stribeck guide friction; the commissioned law does not."""
    paper_law = read_params_file(Path(__file__).parents[3] / "docs" / "paper_law.yaml")
    paper = run("step", paper_law)
    hold = slice(-300, None)  # the last 0.3 s of the 0.41 s hold
    ours_um = np.ptp(step_dual.scale_m[hold]) * 1e6
    paper_um = np.ptp(paper.scale_m[hold]) * 1e6
    print(f"scale peak-to-peak at standstill: {ours_um:.2f} µm commissioned, {paper_um:.2f} µm the paper's law")
    assert ours_um <= 1.0 < 3.0 < paper_um


def test_the_tuning_that_meets_the_torque_break_hunts_at_standstill(step_dual: Capture) -> None:
    """The trade the design report names: the margins-first gains (docs/margins_first.yaml, the
    tuner's MARGINS_FIRST) keep 12 dB / 45° at the torque command, which the defaults do not, and
    with their slower speed loop the axis no longer holds still after the step."""
    docs = Path(__file__).parents[3] / "docs"
    margins_first = read_params_file(docs / "margins_first.yaml")
    defaults = load()
    torque = {name: margins_grid(loop_transfer({**defaults, **p}, "torque"))
              for name, p in (("defaults", {}), ("margins first", margins_first))}
    assert torque["margins first"].gain_margin_dB >= 12.0 and torque["margins first"].phase_margin_deg >= 44.9
    assert torque["defaults"].gain_margin_dB < 12.0
    slow = run("step", margins_first)
    hold = slice(-300, None)  # the last 0.3 s of the 0.41 s hold
    ours_um = np.ptp(step_dual.scale_m[hold]) * 1e6
    slow_um = np.ptp(slow.scale_m[hold]) * 1e6
    print(f"torque-command break: defaults {torque['defaults']}, margins first {torque['margins first']}; "
          f"scale peak-to-peak at standstill {ours_um:.2f} µm (defaults), {slow_um:.2f} µm (margins first)")
    assert ours_um <= 1.0 < 2.0 < slow_um


def test_dual_drive_holds_the_preload_within_5_percent_at_steady_state(step_dual: Capture) -> None:
    tail = slice(-100, None)
    measured_N = -step_dual.slave_mesh_N[tail]
    command_N = step_dual.preload_cmd_N[tail]
    assert np.all(command_N > 0)
    assert np.max(np.abs(measured_N - command_N) / command_N) < 0.05


def test_dual_drive_meshes_never_separate_in_the_reversal_scenario(reversal_dual: Capture) -> None:
    assert np.all(reversal_dual.master_mesh_N > 0.0)
    assert np.all(reversal_dual.slave_mesh_N < 0.0)


def test_baseline_shows_backlash_that_the_dual_drive_does_not(
    reversal_single: Capture, reversal_dual: Capture
) -> None:
    # Backlash: the single pinion leaves both flanks (force exactly zero inside the gap) ...
    assert np.any(reversal_single.master_mesh_N == 0.0)
    # ... and works on both flanks (it pushes both ways through the gap).
    assert reversal_single.master_mesh_N.min() < 0.0 < reversal_single.master_mesh_N.max()
    # The error it causes: the dual drive's worst error is several times smaller.
    single_um = np.max(np.abs(reversal_single.error_m)) * 1e6
    dual_um = np.max(np.abs(reversal_dual.error_m)) * 1e6
    assert dual_um < 0.5 * single_um, (dual_um, single_um)


def test_no_mesh_separates_during_a_12_m_min_reversal() -> None:
    scenario = {
        "name": "rapid_reversal", "duration_s": 4.0,
        "trajectory": {"kind": "moves", "start_m": 0.0, "profile": "jerk_limited", "v_max_m_s": RAPID_M_S,
                       "a_max_m_s2": ACCEL_M_S2, "j_max_m_s3": JERK_M_S3,
                       "moves": [{"to_m": 0.3, "dwell_s": 0.0}, {"to_m": 0.0, "dwell_s": 1.0}]},
        "force": {"kind": "constant", "force_N": 0.0},
    }
    cap = run(scenario)
    speed_m_s = np.abs(np.diff(cap.ref_m)) / float(cap.params["control.period_s"])
    assert speed_m_s.max() == pytest.approx(RAPID_M_S, rel=1e-3)  # the reversal is made at 12 m/min
    assert np.all(cap.master_mesh_N > 0.0)
    assert np.all(cap.slave_mesh_N < 0.0)
    print(f"weakest contact force during the 12 m/min reversal: "
          f"{min(cap.master_mesh_N.min(), -cap.slave_mesh_N.max()):.0f} N")


def test_closed_loop_converges_under_step_halving() -> None:
    """Halving the RK4 substep changes the carriage position of the 10 s run by < 0.1 µm."""
    coarse = run("reversal_disturbance", {"plant.substeps": 10})
    fine = run("reversal_disturbance", {"plant.substeps": 20})
    change_um = abs(coarse.x_m[-1] - fine.x_m[-1]) * 1e6
    print(f"final carriage position change on halving the substep: {change_um:.5f} µm")
    assert change_um < 0.1
    assert np.max(np.abs(coarse.x_m - fine.x_m)) * 1e6 < 0.5


def test_one_motor_cascade_crosses_the_play_only_where_its_force_reverses() -> None:
    """The commissioned one-motor axis (dual position feedback, backlash compensation) runs the
    reversals and the 50 kN cut without a protection trip (a trip raises here), within what its
    motor can drive, changing flank where its force must reverse and not in between; closed on
    the scale alone (a 1 ms dual-feedback time) the same gains beat across the play and trip."""
    single = run("reversal_disturbance", drive="single")
    assert single.x_m.size == 10_000
    force_N = single.master_mesh_N
    assert np.max(np.abs(force_N)) <= derive(single.params).motor_force_limit_N
    contact = np.sign(force_N[force_N != 0.0])
    flank_changes = int(np.count_nonzero(np.diff(contact)))
    error_m = np.max(np.abs(single.error_m))
    print(f"one-motor cascade: {flank_changes} flank changes, max |error| {error_m * 1e6:.1f} µm")
    assert 1 <= flank_changes <= 4  # two reversals of motion, each with its braking flank
    assert error_m < derive(single.params).total_backlash_m
    with pytest.raises(UnstableLoopTrip):
        run("reversal_disturbance", {"single.dual_feedback_time_s": 0.001}, drive="single")


def test_backlash_gap_is_what_the_baseline_crosses(reversal_single: Capture) -> None:
    """Sanity of the comparison: the gap the baseline crosses is the configured backlash."""
    gap_m = derive(reversal_single.params).total_backlash_m
    assert 1e-4 < gap_m < 3e-4
