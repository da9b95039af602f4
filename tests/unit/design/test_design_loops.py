"""The parameter file's gains: every loop stable, targets met, margins the same two ways."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ck_analysis.design.disturbance import rejection_table
from ck_analysis.design.loops import closed_loop, loop_transfer, spectral_radius
from ck_analysis.design.margins import (
    bandwidth_Hz,
    complementary,
    gain_crossings_Hz,
    margins_control,
    margins_grid,
    peak_dB,
    response,
    sensitivity_peak,
)
from ck_analysis.design.tuning import TuningTargets, check_targets
from ck_contract.params import load

TARGETS = TuningTargets()
LOOPS = ("position", "scale", "speed", "force", "dob", "sync")
GAINS = ("master.position_gain_per_s", "master.speed_gain_Nms_per_rad", "master.speed_integral_time_s",
         "slave.force_gain", "slave.force_integral_time_s", "slave.speed_sync_gain_Nms_per_rad")


@pytest.fixture(scope="module")
def params():
    return load()


@pytest.fixture(scope="module")
def loops(params):
    out = {name: loop_transfer(params, name) for name in LOOPS}
    out["baseline"] = loop_transfer({**params, "control.drive": "single_pid"}, "baseline")
    return out


def test_every_loop_is_stable(params) -> None:
    assert spectral_radius(params) < 1.0
    assert spectral_radius({**params, "control.drive": "single"}) < 1.0
    assert spectral_radius({**params, "control.drive": "single_pid"}) < 1.0
    for sign in (-1, 1):  # the reducer losses of a steady feed either way
        assert spectral_radius(params, feed_sign=sign) < 1.0


def test_default_gains_meet_their_targets(loops) -> None:
    position = margins_grid(loops["position"])
    assert position.phase_margin_deg == pytest.approx(TARGETS.position_phase_margin_deg, abs=0.5)
    assert position.gain_margin_dB > TARGETS.position_gain_margin_dB
    # the force loop's |T| stays at or below -3 dB at and above the target, and its input keeps the
    # break floors; the tuner's gain sits on one of the two bounds
    force = complementary(loops["force"])
    force_margins = margins_grid(loops["force"])
    assert peak_dB(force, TARGETS.force_bandwidth_Hz)[0] <= -3.01 + 0.1
    assert force_margins.gain_margin_dB > TARGETS.break_gain_margin_dB - 0.1
    assert force_margins.phase_margin_deg > TARGETS.break_phase_margin_deg
    assert bandwidth_Hz(force) <= TARGETS.force_bandwidth_Hz
    assert margins_grid(loops["baseline"]).phase_margin_deg == pytest.approx(TARGETS.baseline_phase_margin_deg, abs=0.5)


def test_scale_break_keeps_the_floors_and_the_torque_break_is_named(params, loops) -> None:
    """Broken at the scale signal (master and DOB both read it) the loop keeps 12 dB / 45°; broken
    at the torque command it does not, and the design report says so with the reason."""
    from ck_analysis.design.report import _break_margins, _setpoint_filter_check

    scale = margins_grid(loops["scale"])
    assert scale.gain_margin_dB >= TARGETS.break_gain_margin_dB
    assert scale.phase_margin_deg >= TARGETS.break_phase_margin_deg
    margins = {name: dataclasses.asdict(margins_grid(loop_transfer(params, name)))
               for name in ("torque", "scale", "force")}
    rows = {row["break"]: row for row in _break_margins(margins, _setpoint_filter_check(params), params)}
    assert rows["scale"]["met"] and rows["force"]["met"]
    assert not rows["torque"]["met"] and "band-stop" in rows["torque"]["reason"]


@pytest.mark.parametrize("scale", [0.99, 1.01])
def test_force_bandwidth_is_continuous_in_the_gain(params, loops, scale: float) -> None:
    """A 1 % change of the force gain (or of every gain) moves the force bandwidth by less than 1 %."""
    nominal = bandwidth_Hz(complementary(loops["force"]))
    assert 0.0 < nominal < TARGETS.force_bandwidth_Hz
    force_only = complementary(loop_transfer({**params, "slave.force_gain": scale * params["slave.force_gain"]},
                                             "force"))
    every = complementary(loop_transfer({**params, **{k: scale * float(params[k]) for k in GAINS}}, "force"))
    for closed in (force_only, every):
        assert bandwidth_Hz(closed) == pytest.approx(nominal, rel=0.01)


def test_every_loop_keeps_gain_margin(loops) -> None:
    for name, loop in loops.items():
        m = margins_grid(loop)
        assert m.gain_margin_dB > 5.0, name
        assert abs(m.phase_margin_deg) > 30.0, name


@pytest.mark.parametrize("name", [*LOOPS, "baseline"])
def test_margins_agree_two_ways(loops, name: str) -> None:
    own, ref = margins_grid(loops[name]), margins_control(loops[name])
    assert own.phase_margin_deg == pytest.approx(ref.phase_margin_deg, abs=0.1)
    assert own.gain_margin_dB == pytest.approx(ref.gain_margin_dB, abs=0.1)
    assert own.crossover_Hz == pytest.approx(ref.crossover_Hz, rel=1e-3, nan_ok=True)


@pytest.mark.parametrize("name", ["position", "force"])
def test_response_equals_python_control_evaluation(loops, name: str) -> None:
    f = np.geomspace(0.1, 450.0, 40)
    z = np.exp(2j * np.pi * f * loops[name].dt)
    assert response(loops[name], f) == pytest.approx(np.asarray(loops[name](z)).reshape(-1), rel=1e-9)


def test_bandwidth_of_the_loop_equals_the_closed_loop_reference_response(params, loops) -> None:
    # e = x_ref - x: the position loop's L / (1 + L) is the response x / x_ref
    direct = closed_loop(params, ["x_ref"], ["x"])
    assert bandwidth_Hz(direct) == pytest.approx(bandwidth_Hz(complementary(loops["position"])), rel=1e-3)


def test_dob_rejects_low_frequency_cutting_force(params) -> None:
    rows = rejection_table(params)
    assert [r.freq_Hz for r in rows] == [0.5, 1.0, 5.0, 10.0]
    assert all(r.rejection_ratio > 1.0 for r in rows)
    assert rows[0].rejection_ratio > rows[-1].rejection_ratio
    assert all(r.rejection_ratio < r.ideal_ratio for r in rows)  # delays and the flexible plant cost some


def test_force_bandwidth_target_is_flagged_against_the_first_mode(params) -> None:
    near_mode, shortfall = check_targets(params)
    assert "first mode / 2" in near_mode
    assert "below the 50 Hz target" in shortfall


def test_the_paper_row_of_the_position_margin_says_when_the_kp_is_not_the_tuned_one():
    from ck_analysis.design.report import TARGETS, _position_margin_note

    target = TARGETS.position_phase_margin_deg
    params = {"master.position_gain_per_s": 80.0}
    assert _position_margin_note(target, params).startswith("the tuner's target")
    assert _position_margin_note(51.2, params) == (f"off the tuner's {target:g}° target: "
                                                   "master.position_gain_per_s = 80 is not the Kp solved for it")


@pytest.mark.parametrize("gain", [0.2, 0.5, 1.5])
def test_sensitivity_peak_and_crossing_of_a_discrete_integrator_are_its_closed_forms(gain: float) -> None:
    """L = a / (z - 1): |1 + L|² = 1 - a + a² / (2 (1 - cos θ)) is least at the Nyquist frequency,
    (1 - a/2)², and |L| = 1 where 2 sin(θ/2) = a."""
    import control

    dt = 1e-3
    ms_dB, ms_Hz = sensitivity_peak(control.tf([gain], [1.0, -1.0], dt))
    nyquist = 0.4999 / dt  # the grid's last point
    theta = 2 * np.pi * nyquist * dt
    assert ms_dB == pytest.approx(-10 * np.log10(1 - gain + gain**2 / (2 * (1 - np.cos(theta)))), abs=1e-9)
    assert ms_Hz == pytest.approx(nyquist)
    (crossing,) = gain_crossings_Hz(control.tf([gain], [1.0, -1.0], dt))
    assert crossing == pytest.approx(2 * np.arcsin(gain / 2) / (2 * np.pi * dt), rel=1e-9)


def test_the_design_reports_every_crossing_and_the_sensitivity_peak_of_every_break(params) -> None:
    """Where |L| crosses 0 dB more than once, the phase margin is read at one crossing; the
    sensitivity peak bounds the Nyquist curve's distance from -1 whichever it is: it is never
    below what the phase margin at each crossing gives (|1 + L| = 2 sin(|PM|/2) there)."""
    from ck_analysis.design.margins import phase_margin_deg
    from ck_analysis.design.report import _loops

    for name, m in _loops(params).items():
        loop = loop_transfer({**params, "control.drive": "single_pid"} if name == "baseline" else params, name)
        crossings = m["gain_crossings_Hz"]
        assert all(abs(abs(response(loop, np.array([f]))[0]) - 1) < 1e-6 for f in crossings), name
        if np.isfinite(m["crossover_Hz"]):
            assert min(abs(f - m["crossover_Hz"]) for f in crossings) < 1e-6 * m["crossover_Hz"], name
        for f in crossings:
            pm = phase_margin_deg(np.degrees(np.angle(response(loop, np.array([f]))[0])))
            assert m["sensitivity_peak_dB"] >= -20 * np.log10(2 * np.sin(np.radians(abs(pm)) / 2)) - 0.01, (name, f)
