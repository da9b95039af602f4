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


def test_a_stribeck_term_needs_five_points_and_more_than_chance_to_be_kept():
    """Four points are too few for its four unknowns. On a line with noise the information
    criterion keeps a Stribeck term in a minority of draws, and only a small one: the search over
    the breakaway velocity gives noise more room than two unknowns (measured: about 1 in 10)."""
    made = fid.FrictionFit(1000.0, 400.0, 0.001, 3000.0, 0.0)
    four = np.array([0.0005, 0.001, -0.002, 0.01])
    assert fid.fit(four, made.force_N(four)).stribeck_N == 0.0
    rng = np.random.default_rng(3)
    noise_N = 20.0
    line = np.sign(SPEEDS_M_S) * (1000.0 + 3000.0 * np.abs(SPEEDS_M_S))
    fits = [fid.fit(SPEEDS_M_S, line + rng.normal(0.0, noise_N, SPEEDS_M_S.size)) for _ in range(200)]
    spurious = [f.stribeck_N for f in fits if f.stribeck_N > 0.0]
    assert len(spurious) < 0.15 * len(fits)
    assert max(spurious) < 3.0 * noise_N
    assert all(math.isnan(f.stribeck_velocity_m_s) for f in fits if f.stribeck_N == 0.0)


def test_the_standard_errors_are_the_spread_of_the_fit_over_repeated_noise():
    """Fitted again and again on the same speeds with new noise, the Coulomb and viscous terms
    scatter as much as one fit's standard errors say (within the 10 % a 400-fit spread allows)."""
    rng = np.random.default_rng(11)
    truth = np.sign(SPEEDS_M_S) * (1000.0 + 3000.0 * np.abs(SPEEDS_M_S))
    fits = [fid.fit(SPEEDS_M_S, truth + rng.normal(0.0, 30.0, SPEEDS_M_S.size)) for _ in range(400)]
    line_fits = [f for f in fits if f.stribeck_N == 0.0]
    assert len(line_fits) > 300  # the criterion takes a Stribeck term for a few noise draws
    coulomb = np.array([f.coulomb_N for f in line_fits])
    viscous = np.array([f.viscous_Ns_per_m for f in line_fits])
    assert np.std(coulomb) == pytest.approx(np.mean([f.coulomb_se_N for f in line_fits]), rel=0.1)
    assert np.std(viscous) == pytest.approx(np.mean([f.viscous_se_Ns_per_m for f in line_fits]), rel=0.1)


def test_a_fit_needs_three_points_at_nonzero_speed():
    with pytest.raises(ValueError, match="at least 3 points"):
        fid.fit(np.array([0.01, -0.01]), np.array([1.0, -1.0]))


def recording(t: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray, carriage: np.ndarray, force: np.ndarray,
              mesh: np.ndarray | None = None) -> fid.Recording:
    """A recording of a 5000 kg axis whose one mesh force is ``mesh`` (the drive force by default)."""
    return fid.Recording(t, v_ref, a_ref, carriage, force, (force if mesh is None else mesh,), 5000.0)


def test_plateaus_are_the_constant_speed_phases_after_their_settling_time():
    period_s = 0.001
    t = np.arange(0, 3.0, period_s)
    v = np.where((t >= 0.5) & (t < 1.5), 0.01, 0.0) + np.where((t >= 2.0) & (t < 2.305), -0.02, 0.0)
    a = np.zeros_like(t)
    a[(t >= 0.4) & (t < 0.5)] = 0.1  # the speed-up is no plateau, whatever its speed
    v[(t >= 0.4) & (t < 0.5)] = 0.005
    force = 1000.0 * np.sign(v) + np.where(t < 1.0, 50.0, 0.0)  # a transient in the first half
    found = fid.plateaus(recording(t, v, a, v, force), settle_s=0.5)
    assert len(found) == 1, "the 0.305 s phase has no step 0.5 s after its start"
    (only,) = found
    assert (only.start_s, only.end_s, only.velocity_m_s) == pytest.approx((1.0, 1.499, 0.01))
    assert only.force_N == pytest.approx(1000.0) and only.samples == 500
    assert only.inertial_N == pytest.approx(0.0, abs=1e-9)
    assert fid.left_out_because(only) == ("", "")
    assert [p.velocity_m_s for p in fid.plateaus(recording(t, v, a, v, force), settle_s=0.29)] \
        == pytest.approx([0.01, -0.02])


def test_a_carriage_still_catching_up_has_its_inertial_force_taken_off():
    """The reference cruises; the carriage speeds up at 0.02 m/s² over the window: 5000 kg of it
    take 100 N of the motors' force, which is no friction."""
    t = np.arange(0, 1.0, 0.001)
    v_ref = np.full_like(t, 0.01)
    carriage = 0.008 + 0.02 * t
    (only,) = fid.plateaus(recording(t, v_ref, np.zeros_like(t), carriage, 1100.0 + 0.0 * t), settle_s=0.5)
    assert only.inertial_N == pytest.approx(100.0)
    assert only.force_N == pytest.approx(1000.0)
    assert only.velocity_m_s == pytest.approx(0.008 + 0.02 * 0.7495)


@pytest.mark.parametrize(("change", "kind"), [
    ("speed", "speed not held"),
    ("flank", "flanks changing sides"),
    ("sign", "force not resisting the motion"),
    ("accelerating", "still accelerating"),
    ("cut", "cut short"),
])
def test_a_point_that_does_not_measure_friction_alone_says_why(change: str, kind: str):
    t = np.arange(0, 1.0, 0.001)
    v_ref = np.where((t >= 0.1) & ((t < 0.9) | (change == "cut")), 0.02, 0.0)  # "cut": it cruises to the end
    # still accelerating: 5000 kg at 0.005 m/s² take 25 N of the 100 N, within 0.0015 m/s of the speed
    carriage = {"speed": 0.8 * v_ref, "accelerating": v_ref + 0.005 * (t - 0.6) * (v_ref != 0.0)}.get(change, v_ref)
    force = np.where(v_ref != 0.0, {"sign": -900.0, "accelerating": 100.0}.get(change, 900.0), 0.0)
    mesh = np.where(v_ref != 0.0, 900.0 * np.sign(np.sin(40.0 * t)), 0.0) if change == "flank" else None
    (point,) = fid.plateaus(recording(t, v_ref, np.zeros_like(t), carriage, force, mesh), settle_s=0.2)
    assert fid.left_out_because(point)[0] == kind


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
               f"this run suggests: --set master.friction_ff_N={friction['coulomb_N']:.4g}" in note
               for note in notes), notes


def test_a_loop_that_does_not_hold_the_speeds_is_said_to_measure_more_than_friction(tmp_path):
    """The paper's PID on the one-motor drive with backlash does not hold the slow speeds; it has
    no feedforward to set either. Its characteristic is drawn all the same."""
    result = ckdrive.run("friction_id", drive="single_pid", check=True)
    notes = result.metrics["notes"]
    assert any(path.name.endswith("_friction.png") for path in result.analysis.plots(tmp_path))
    assert any(note.startswith("friction: 20 of 20 points left out of the fit, their force not friction alone: ")
               and "speed not held at " in note and "flanks changing sides at " in note for note in notes), notes
    assert any(note.startswith("friction: not computed: 0 constant-speed phases measure friction alone")
               for note in notes), notes
    rows = result.metrics["friction_points"]
    assert len(rows) == 20 and all(row["left_out"] for row in rows)


def test_the_scenario_cruises_every_speed_longer_than_its_settling_time():
    """Each move is long enough to hold its speed for the hold time, so every speed gives a point."""
    scenario = builtin_scenario("friction_id")
    assert scenario["analysis"]["friction"]["settle_s"] == FRICTION_SETTLE_S
    speeds = sorted({move["v_max_m_s"] for move in scenario["trajectory"]["moves"]})
    assert speeds == sorted(FRICTION_SPEEDS_M_S)


def test_a_negative_settling_time_is_refused_before_the_run(tmp_path):
    from ck_contract.errors import ScenarioError
    from ck_contract.scenarios import check_scenario

    scenario = builtin_scenario("friction_id")
    scenario["analysis"]["friction"]["settle_s"] = -0.1
    with pytest.raises(ScenarioError, match=r"analysis field 'friction.settle_s' = -0.1; allowed: a number >= 0"):
        check_scenario(scenario, "mine.json")


def test_slow_speeds_alone_resolve_no_viscous_term_and_none_is_suggested(tmp_path):
    """Three speeds of 0.5 to 2 mm/s: two unknowns for six points, and the viscous force there is
    a few newtons: the fit cannot tell it from zero, and the suggestion leaves it out."""
    import json

    from ck_contract.scenarios import friction_id_cycle

    scenario = builtin_scenario("friction_id")
    scenario["name"] = "slow_friction"
    scenario["trajectory"], scenario["duration_s"] = friction_id_cycle((0.0005, 0.001, 0.002))
    path = tmp_path / "slow.json"
    path.write_text(json.dumps(scenario), encoding="utf-8")
    result = ckdrive.run(scenario_file=path, check=True)
    friction, notes = result.metrics["friction"], result.metrics["notes"]
    assert friction["points"] == 6 and friction["stribeck_N"] == 0.0
    assert abs(friction["viscous_Ns_per_m"]) < 2.0 * friction["viscous_se_Ns_per_m"]
    assert any("do not resolve master.friction_ff_viscous_Ns_per_m" in note for note in notes), notes
    suggestion, = (note for note in notes if "this run suggests" in note)
    assert "--set master.friction_ff_N=" in suggestion and "viscous" not in suggestion.split("suggests")[1]
