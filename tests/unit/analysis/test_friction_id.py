"""The friction characteristic: the fit recovers the form it fits, the plateaus are the settled
constant-speed phases, and through the whole plant the constant-speed runs recover the guide
friction's own parameters where nothing else takes a force (an ideal reducer, no motor loss)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ckdrive
from ck_analysis import friction_id as fid
from ck_contract import params as params_mod
from ck_contract.scenarios import FRICTION_SETTLE_S, FRICTION_SPEEDS_M_S, builtin_scenario
from ck_plant_pkg import friction_levels

SPEEDS_M_S = np.array([s * v for v in FRICTION_SPEEDS_M_S for s in (1.0, -1.0)])


def test_the_fit_recovers_the_characteristic_it_is_made_of():
    made = fid.FrictionFit(coulomb_N=800.0, stribeck_N=400.0, stribeck_velocity_m_s=0.001 * 10 ** (0.02 * 7),
                           viscous_Ns_per_m=2000.0, rms_residual_N=0.0)
    found = fid.fit(SPEEDS_M_S, made.force_N(SPEEDS_M_S))
    assert found.stribeck_velocity_m_s == pytest.approx(made.stribeck_velocity_m_s, rel=1e-9)  # a grid point
    assert (found.coulomb_N, found.stribeck_N, found.viscous_Ns_per_m) == pytest.approx((800.0, 400.0, 2000.0))
    assert found.rms_residual_N < 1e-6


def test_without_a_stribeck_rise_the_fit_has_none_and_says_its_velocity_is_undefined():
    forces = np.sign(SPEEDS_M_S) * (1000.0 + 3000.0 * np.abs(SPEEDS_M_S))
    found = fid.fit(SPEEDS_M_S, forces)
    assert found.stribeck_N == 0.0 and math.isnan(found.stribeck_velocity_m_s)
    assert (found.coulomb_N, found.viscous_Ns_per_m) == pytest.approx((1000.0, 3000.0))


def test_a_fit_needs_three_points_at_nonzero_speed():
    with pytest.raises(ValueError, match="at least 3 points"):
        fid.fit(np.array([0.01, -0.01]), np.array([1.0, -1.0]))


def test_plateaus_are_the_constant_speed_phases_after_their_settling_time():
    period_s = 0.001
    t = np.arange(0, 3.0, period_s)
    v = np.where((t >= 0.5) & (t < 1.5), 0.01, 0.0) + np.where((t >= 2.0) & (t < 2.305), -0.02, 0.0)
    a = np.zeros_like(t)
    a[(t >= 0.4) & (t < 0.5)] = 0.1  # the speed-up is no plateau, whatever its speed
    v[(t >= 0.4) & (t < 0.5)] = 0.005
    force = 1000.0 * np.sign(v) + np.where(t < 1.0, 50.0, 0.0)  # a transient in the first half
    found = fid.plateaus(fid.Recording(t, v, a, v, force, 5000.0), settle_s=0.5)
    assert len(found) == 1, "the 0.305 s phase has no step 0.5 s after its start"
    (only,) = found
    assert (only.start_s, only.end_s, only.velocity_m_s) == pytest.approx((1.0, 1.499, 0.01))
    assert only.force_N == pytest.approx(1000.0) and only.samples == 500
    assert only.inertial_N == pytest.approx(0.0, abs=1e-9)
    assert [p.velocity_m_s for p in fid.plateaus(fid.Recording(t, v, a, v, force, 5000.0), settle_s=0.29)] \
        == pytest.approx([0.01, -0.02])


def test_a_carriage_still_catching_up_has_its_inertial_force_taken_off():
    """The reference cruises; the carriage speeds up at 0.02 m/s² over the window: 5000 kg of it
    take 100 N of the motors' force, which is no friction."""
    t = np.arange(0, 1.0, 0.001)
    v_ref = np.full_like(t, 0.01)
    carriage = 0.008 + 0.02 * t
    found = fid.plateaus(fid.Recording(t, v_ref, np.zeros_like(t), carriage, 1100.0 + 0.0 * t, 5000.0),
                         settle_s=0.5)
    (only,) = found
    assert only.inertial_N == pytest.approx(100.0)
    assert only.force_N == pytest.approx(1000.0)
    assert only.velocity_m_s == pytest.approx(0.008 + 0.02 * 0.7495)


def test_constant_speed_runs_recover_the_guide_friction_when_nothing_else_takes_a_force():
    """With an ideal reducer and no motor loss the drive's force at constant speed is the guides'
    friction alone: Coulomb mu m g + drag, the Stribeck rise (ratio - 1) F_C at its breakaway
    velocity, the viscous coefficient. What is left: the Coulomb term's tanh band at the slowest
    speed, and the mesh's ripple in 0.3 s averages."""
    overrides = {"reducer.efficiency": 1.0, "motor.viscous_Nms_per_rad": 0.0}
    result = ckdrive.run("friction_id", overrides=overrides, check=True)
    friction = result.metrics["friction"]
    params = {**params_mod.read_params_file(params_mod.default_params_path()), **overrides}
    coulomb_N = friction_levels.coulomb_force_N(params)
    assert friction["points"] == 2 * len(FRICTION_SPEEDS_M_S)
    assert friction["coulomb_N"] == pytest.approx(coulomb_N, rel=0.01)
    assert friction["stribeck_N"] == pytest.approx(friction_levels.breakaway_force_N(params) - coulomb_N, rel=0.02)
    assert friction["stribeck_velocity_m_s"] == pytest.approx(params["friction.breakaway_velocity_m_s"], rel=0.05)
    assert friction["viscous_Ns_per_m"] == pytest.approx(params["friction.viscous_Ns_per_m"], rel=0.02)
    assert friction["up_mean_N"] == pytest.approx(friction["down_mean_N"], rel=0.01)
    notes = result.metrics["notes"]
    assert any(note.startswith("friction: the feedforward holds master.friction_ff_N = 1360") and
               f"--set master.friction_ff_N={friction['coulomb_N']:.4g}" in note for note in notes), notes


def test_a_loop_that_does_not_hold_the_speeds_is_said_to_measure_more_than_friction(tmp_path):
    """The paper's PID on the one-motor drive with backlash does not hold the slow speeds; it has
    no feedforward to set either. Its characteristic is drawn all the same."""
    result = ckdrive.run("friction_id", drive="single_pid", check=True)
    notes = result.metrics["notes"]
    assert any(path.name.endswith("_friction.png") for path in result.analysis.plots(tmp_path))
    assert any(note.startswith("friction: at ") and "the loop does not hold those speeds" in note
               for note in notes), notes
    assert "friction: the single_pid drive has no friction feedforward to compare" in notes


def test_the_scenario_cruises_every_speed_longer_than_its_settling_time():
    """Each move is long enough to hold its speed for the hold time, so every speed gives a point."""
    scenario = builtin_scenario("friction_id")
    assert scenario["analysis"]["friction"]["settle_s"] == FRICTION_SETTLE_S
    speeds = sorted({move["v_max_m_s"] for move in scenario["trajectory"]["moves"]})
    assert speeds == sorted(FRICTION_SPEEDS_M_S)
