"""Reference trajectories: exact targets, limits, continuity, short moves, dwells, spec errors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from ck_contract.errors import ScenarioError
from ck_master_ctrl_pkg.trajectory import (
    RAPID_TRAVERSE_M_S,
    MoveTrajectory,
    RefSample,
    Trajectory,
    make_trajectory,
)

V_M_S, A_M_S2, J_M_S3 = 0.2, 1.0, 20.0
PROFILES = ("trapezoidal", "jerk_limited")


def moves_spec(profile: str, moves: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "kind": "moves", "start_m": 0.0, "profile": profile,
        "v_max_m_s": V_M_S, "a_max_m_s2": A_M_S2, "j_max_m_s3": J_M_S3, "moves": moves,
    }
    spec.update(extra)
    return spec


PROGRAMME = [
    {"to_m": 0.3, "dwell_s": 0.5},
    {"to_m": -0.05, "dwell_s": 0.2},
    {"to_m": -0.0495, "dwell_s": 0.1},  # 0.5 mm: neither v_max nor a_max reached
    {"to_m": -0.0495, "dwell_s": 0.1},  # zero-length move: a dwell only
    {"to_m": 0.01, "dwell_s": 0.0},  # 59.5 mm: a_max reached, v_max not
    {"to_m": 0.5, "dwell_s": 0.3},
]


def sampled(traj: Trajectory, dt_s: float, end_s: float | None = None) -> tuple[np.ndarray, ...]:
    """Time, position, velocity, acceleration sampled every ``dt_s`` from -0.1 s to past the end."""
    end = traj.duration_s + 0.1 if end_s is None else end_s
    t = np.arange(-0.1, end, dt_s)
    rows = np.array([(s.position_m, s.velocity_m_s, s.accel_m_s2) for s in map(traj.sample, t)])
    return t, rows[:, 0], rows[:, 1], rows[:, 2]


@pytest.mark.parametrize("profile", PROFILES)
def test_every_move_ends_exactly_at_its_target_and_the_dwell_holds_it(profile: str) -> None:
    traj = make_trajectory(moves_spec(profile, PROGRAMME))
    assert isinstance(traj, MoveTrajectory)
    assert len(traj.dwell_windows_s) == len(PROGRAMME)
    for move, (arrive_s, leave_s) in zip(PROGRAMME, traj.dwell_windows_s, strict=True):
        assert leave_s - arrive_s == pytest.approx(move["dwell_s"], abs=1e-12)
        assert traj.sample(arrive_s).position_m == move["to_m"]  # also when the next move starts at once
        for t in np.linspace(arrive_s, leave_s, 7)[:-1] if leave_s > arrive_s else []:
            assert traj.sample(float(t)) == RefSample(move["to_m"], 0.0, 0.0)
    assert traj.sample(traj.duration_s) == RefSample(0.5, 0.0, 0.0)
    assert traj.sample(traj.duration_s + 1e3) == RefSample(0.5, 0.0, 0.0)
    assert traj.sample(-1.0) == RefSample(0.0, 0.0, 0.0)


@pytest.mark.parametrize("profile", PROFILES)
def test_limits_hold_on_finite_differences_of_the_sampled_position(profile: str) -> None:
    traj = make_trajectory(moves_spec(profile, PROGRAMME))
    dt = 1e-3
    _, p, v, a = sampled(traj, dt)
    tol = 1e-9
    assert np.abs(np.diff(p) / dt).max() <= V_M_S + tol
    assert np.abs(np.diff(p, 2) / dt**2).max() <= A_M_S2 + 1e-6
    assert np.abs(v).max() <= V_M_S + tol
    assert np.abs(a).max() <= A_M_S2 + tol
    if profile == "jerk_limited":
        assert np.abs(np.diff(p, 3) / dt**3).max() <= J_M_S3 * (1.0 + 1e-6)


@pytest.mark.parametrize("profile", PROFILES)
def test_position_and_velocity_are_continuous_and_consistent(profile: str) -> None:
    """Steps between samples stay within what the limits allow, and the reported velocity and
    acceleration are the derivatives of the reported position (central differences)."""
    traj = make_trajectory(moves_spec(profile, PROGRAMME))
    dt = 1e-4
    _, p, v, a = sampled(traj, dt)
    assert np.abs(np.diff(p)).max() <= V_M_S * dt * (1.0 + 1e-9)
    assert np.abs(np.diff(v)).max() <= A_M_S2 * dt * (1.0 + 1e-9)
    if profile == "jerk_limited":
        assert np.abs(np.diff(a)).max() <= J_M_S3 * dt * (1.0 + 1e-9)
    assert np.abs((p[2:] - p[:-2]) / (2 * dt) - v[1:-1]).max() <= A_M_S2 * dt
    if profile == "jerk_limited":
        assert np.abs((v[2:] - v[:-2]) / (2 * dt) - a[1:-1]).max() <= J_M_S3 * dt


@pytest.mark.parametrize("profile", PROFILES)
def test_a_long_move_reaches_rapid_traverse_and_cruises(profile: str) -> None:
    traj = make_trajectory(moves_spec(profile, [{"to_m": 1.0, "dwell_s": 0.0}]))
    _, _, v, _ = sampled(traj, 1e-3)
    assert v.max() == pytest.approx(12.0 / 60.0, rel=1e-12)
    assert v.max() == pytest.approx(RAPID_TRAVERSE_M_S, rel=1e-12)
    cruise_s = np.count_nonzero(np.isclose(v, V_M_S, rtol=1e-12)) * 1e-3
    ramp_s = V_M_S / A_M_S2 + (A_M_S2 / J_M_S3 if profile == "jerk_limited" else 0.0)
    assert traj.duration_s == pytest.approx(1.0 / V_M_S + ramp_s, rel=1e-12)
    assert cruise_s == pytest.approx(1.0 / V_M_S - ramp_s, abs=2e-3)


@pytest.mark.parametrize(
    ("distance_m", "expected_duration_s"),
    [
        (1e-6, 4.0 * (1e-6 / (2.0 * J_M_S3)) ** (1.0 / 3.0)),  # jerk phases only
        (0.03, 2.0 * A_M_S2 / J_M_S3 + 2.0 * (  # a_max reached, v_max not (that needs 0.05 m)
            0.5 * (-A_M_S2**2 / J_M_S3 + math.sqrt((A_M_S2**2 / J_M_S3) ** 2 + 4.0 * 0.03 * A_M_S2)) / A_M_S2
        )),
    ],
)
def test_short_jerk_limited_moves_peak_below_the_limits_and_end_exactly(
    distance_m: float, expected_duration_s: float
) -> None:
    traj = make_trajectory(moves_spec("jerk_limited", [{"to_m": -distance_m, "dwell_s": 0.0}]))
    assert traj.duration_s == pytest.approx(expected_duration_s, rel=1e-9)
    dt = traj.duration_s / 2000.0
    _, p, v, a = sampled(traj, dt, end_s=traj.duration_s + dt)
    assert traj.sample(traj.duration_s).position_m == -distance_m
    assert p.min() >= -distance_m * (1.0 + 1e-9)  # no overshoot of the target
    assert np.abs(v).max() < V_M_S
    assert np.abs(a).max() <= A_M_S2 * (1.0 + 1e-12)
    assert np.abs(np.diff(a)).max() <= J_M_S3 * dt * (1.0 + 1e-9)


def test_a_short_trapezoidal_move_has_no_cruise() -> None:
    distance_m = 0.01
    traj = make_trajectory(moves_spec("trapezoidal", [{"to_m": distance_m, "dwell_s": 0.0}]))
    assert traj.duration_s == pytest.approx(2.0 * math.sqrt(distance_m / A_M_S2), rel=1e-12)
    assert traj.sample(traj.duration_s / 2.0).velocity_m_s == pytest.approx(math.sqrt(distance_m * A_M_S2))


def test_per_move_limits_override_the_shared_ones() -> None:
    slow = 1.0 / 60.0
    traj = make_trajectory(moves_spec("jerk_limited", [{"to_m": 0.2, "dwell_s": 0.1},
                                                       {"to_m": 0.1, "dwell_s": 0.0, "v_max_m_s": slow}]))
    assert isinstance(traj, MoveTrajectory)
    first_end_s, second_start_s = traj.dwell_windows_s[0]
    _, _, v, _ = sampled(traj, 1e-3)
    t = np.arange(-0.1, traj.duration_s + 0.1, 1e-3)
    assert v[t < first_end_s].max() == pytest.approx(V_M_S)
    assert np.abs(v[t > second_start_s]).max() == pytest.approx(slow)


def test_moves_start_at_start_s_from_start_m() -> None:
    traj = make_trajectory(moves_spec("trapezoidal", [{"to_m": 0.1, "dwell_s": 0.0}], start_m=-0.2, start_s=1.5))
    assert traj.sample(1.5 - 1e-9) == RefSample(-0.2, 0.0, 0.0)
    assert traj.sample(1.5 + 1e-3).velocity_m_s == pytest.approx(A_M_S2 * 1e-3)


def test_step() -> None:
    traj = make_trajectory({"kind": "step", "at_s": 0.1, "from_m": 0.0, "to_m": 1e-4})
    assert traj.sample(0.1 - 1e-12) == RefSample(0.0, 0.0, 0.0)
    assert traj.sample(0.1) == RefSample(1e-4, 0.0, 0.0)
    assert traj.duration_s == 0.1


def test_sine_without_ramp() -> None:
    traj = make_trajectory({"kind": "sine", "offset_m": 0.01, "amplitude_m": 0.005, "freq_Hz": 2.0, "start_s": 0.5})
    assert traj.sample(0.2) == RefSample(0.01, 0.0, 0.0)
    w = 4.0 * math.pi
    s = traj.sample(0.5 + 0.1)
    assert s.position_m == pytest.approx(0.01 + 0.005 * math.sin(w * 0.1))
    assert s.velocity_m_s == pytest.approx(0.005 * w * math.cos(w * 0.1))
    assert s.accel_m_s2 == pytest.approx(-0.005 * w * w * math.sin(w * 0.1))
    assert traj.duration_s == math.inf


@pytest.mark.parametrize("ramp_cycles", [1, 1.5])
def test_ramped_sine_starts_smoothly_and_its_derivatives_are_consistent(ramp_cycles: float) -> None:
    freq_Hz, amp_m = 2.0, 0.005
    traj = make_trajectory({"kind": "sine", "amplitude_m": amp_m, "freq_Hz": freq_Hz, "ramp_cycles": ramp_cycles})
    dt = 1e-4
    _, p, v, a = sampled(traj, dt, end_s=2.0)
    w = 2.0 * math.pi * freq_Hz
    assert np.abs(np.diff(p)).max() <= amp_m * w * dt * 1.5
    assert np.abs(np.diff(v)).max() <= amp_m * w * w * dt * 2.0
    assert np.abs(np.diff(a)).max() <= amp_m * w**3 * dt * 4.0  # no acceleration jump at start or ramp end
    assert np.abs((p[2:] - p[:-2]) / (2 * dt) - v[1:-1]).max() <= amp_m * w**3 * dt**2
    assert np.abs((v[2:] - v[:-2]) / (2 * dt) - a[1:-1]).max() <= amp_m * w**4 * dt**2 * 10.0
    steady = traj.sample(1.9)
    assert steady.position_m == pytest.approx(amp_m * math.sin(w * 1.9), abs=1e-15)


def test_o_log_n_sampling_of_a_long_programme_stays_exact() -> None:
    targets = [0.001 * ((-1) ** n) * (n % 7) for n in range(2000)]
    traj = make_trajectory(moves_spec("jerk_limited", [{"to_m": x, "dwell_s": 0.01} for x in targets]))
    assert isinstance(traj, MoveTrajectory)
    for x, (arrive_s, _) in zip(targets, traj.dwell_windows_s, strict=True):
        assert traj.sample(arrive_s).position_m == x


BAD_SPECS: list[tuple[Any, str]] = [
    ([1, 2], "'kind'"),
    ({"kind": "ramp"}, "'kind'"),
    ({"kind": "step"}, "'to_m'"),
    ({"kind": "step", "to_m": "1"}, "'to_m' = '1'"),
    ({"kind": "step", "to_m": True}, "'to_m' = True"),
    ({"kind": "step", "to_m": 0.1, "at_s": -1.0}, "'at_s' = -1.0"),
    ({"kind": "step", "to_m": 0.1, "speed": 1.0}, "'speed'"),
    ({"kind": "sine", "amplitude_m": 0.01, "freq_Hz": 0.0}, "'freq_Hz' = 0.0"),
    ({"kind": "sine", "amplitude_m": math.nan, "freq_Hz": 1.0}, "'amplitude_m' = nan"),
    ({"kind": "sine", "amplitude_m": 0.01, "freq_Hz": 1.0, "ramp_cycles": -1}, "'ramp_cycles' = -1"),
    (moves_spec("scurve", PROGRAMME), "'profile' = 'scurve'"),
    (moves_spec("trapezoidal", PROGRAMME, v_max_m_s=0.3), "'v_max_m_s' = 0.3"),
    (moves_spec("trapezoidal", PROGRAMME, a_max_m_s2=0.0), "'a_max_m_s2' = 0.0"),
    (moves_spec("trapezoidal", []), "'moves' = []"),
    (moves_spec("trapezoidal", "0.1"), "'moves' = '0.1'"),
    (moves_spec("trapezoidal", [{"to_m": 0.1}, 5]), "'moves[1]' = 5"),
    (moves_spec("trapezoidal", [{"dwell_s": 0.1}]), "'moves[0].to_m'"),
    (moves_spec("trapezoidal", [{"to_m": 0.1, "dwell_s": -0.1}]), "'moves[0].dwell_s' = -0.1"),
    (moves_spec("trapezoidal", [{"to_m": 0.1, "v_max_m_s": 0.25}]), "'moves[0].v_max_m_s' = 0.25"),
    (moves_spec("trapezoidal", [{"to_m": 0.1, "dwel_s": 1.0}]), "'moves[0].dwel_s'"),
]


@pytest.mark.parametrize(("spec", "named"), BAD_SPECS)
def test_bad_specs_raise_scenario_error_naming_field_and_value(spec: Any, named: str) -> None:
    with pytest.raises(ScenarioError, match="allowed") as info:
        make_trajectory(spec)
    assert named in str(info.value)


def test_a_jerk_limited_move_without_any_jerk_limit_names_the_move() -> None:
    spec = moves_spec("jerk_limited", [{"to_m": 0.1}, {"to_m": 0.2}])
    del spec["j_max_m_s3"]
    spec["moves"][0]["j_max_m_s3"] = 10.0
    with pytest.raises(ScenarioError, match=r"'moves\[1\]\.j_max_m_s3' is missing"):
        make_trajectory(spec)


def test_trapezoidal_moves_need_no_jerk_limit() -> None:
    spec = moves_spec("trapezoidal", [{"to_m": 0.1}])
    del spec["j_max_m_s3"]
    assert make_trajectory(spec).sample(1e3).position_m == 0.1
