"""Replay metrics on synthetic signals whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ck_analysis import metrics as m

UM = 1e-6
DT_S = 1e-3


def test_error_statistics_of_a_two_sample_error():
    e = np.array([3.0, -4.0]) * UM
    assert m.max_abs_error_um(e) == pytest.approx(4.0)
    assert m.rms_error_um(e) == pytest.approx(math.sqrt(12.5))
    assert m.std_um(e) == pytest.approx(3.5)
    assert math.isnan(m.max_abs_error_um(np.zeros(0)))


def test_tool_position_adds_the_elastic_component_and_error_is_position_minus_reference():
    tool = m.tool_position_m(np.array([1.0, 2.0]), np.array([1e-6, -2e-6]))
    np.testing.assert_allclose(m.positioning_error_m(tool, np.array([1.0, 2.0])), [1e-6, -2e-6])


def test_window_is_half_open():
    t = np.arange(10) * 0.5
    assert m.window_mask(t, 1.0, 2.0).tolist() == [t_ in (1.0, 1.5) for t_ in t]


def test_steady_state_is_the_mean_of_the_last_tenth():
    e = np.concatenate([np.full(90, 50.0), np.full(10, 2.0)]) * UM
    assert m.steady_state_error_um(e) == pytest.approx(2.0)


def test_first_order_step_settles_at_tau_ln50():
    # y = 1 - exp(-t/tau): |y - 1| <= 0.02 once t >= tau ln 50 = 39.12 ms; first such sample 40 ms.
    tau = 0.01
    t = np.arange(0, 0.5, DT_S)
    y = 1.0 - np.exp(-t / tau)
    assert m.time_to_band_s(t, y, 1.0, 0.02, 0.0) == pytest.approx(0.040)
    assert m.overshoot_pct(y, 0.0, 1.0) == 0.0


def test_second_order_step_overshoot_and_settling_bounds():
    zeta, wn = 0.2, 2 * math.pi * 50.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(0, 0.3, 1e-5)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    expected_pct = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))  # 52.66 %
    assert m.overshoot_pct(y, 0.0, 1.0) == pytest.approx(expected_pct, rel=1e-4)
    # 2 % settling lies within half a damped period before the envelope bound.
    t_env = math.log(1 / (0.02 * math.sqrt(1 - zeta**2))) / (zeta * wn)
    ts = m.time_to_band_s(t, y, 1.0, 0.02, 0.0)
    assert t_env - math.pi / wd <= ts <= t_env + 1e-5


def test_overshoot_counts_only_excursions_in_the_step_direction():
    y = np.array([0.0, -0.5, -1.2, -1.0])  # negative step of -1 with 20 % overshoot
    assert m.overshoot_pct(y, 0.0, -1.0) == pytest.approx(20.0)
    assert math.isnan(m.overshoot_pct(y, 1.0, 1.0))


def test_time_to_band_is_undefined_when_the_last_sample_is_outside():
    t = np.arange(5.0)
    assert math.isnan(m.time_to_band_s(t, np.array([0, 0, 0, 0, 5.0]), 0.0, 1.0, 0.0))
    assert m.time_to_band_s(t, np.zeros(5), 0.0, 1.0, 0.0) == 0.0
    assert m.time_to_band_s(t, np.array([9, 9, 0, 0, 0.0]), 0.0, 1.0, 0.5) == pytest.approx(1.5)


def test_thd_of_a_sine_error_with_known_harmonics():
    # e = 0.5 + 3 sin(w t) + 0.6 sin(2 w t + 0.3) + 0.8 cos(3 w t) + 0.5 sin(2 pi 37 t), f0 = 2 Hz:
    # THD = 100 sqrt(0.6² + 0.8²) / 3 = 33.33 %  (37 Hz is not a harmonic of 2 Hz, THD ignores it);
    # THD+N = 100 rms(0.6 sin + 0.8 cos + 0.5 sin) / (3 / sqrt 2) = 100 sqrt(1.25) / 3 = 37.27 %.
    f0 = 2.0
    t = np.arange(0, 2.2, DT_S)  # 4.4 periods: the fit uses the first 4
    w = 2 * math.pi * f0
    e = (0.5 + 3 * np.sin(w * t) + 0.6 * np.sin(2 * w * t + 0.3) + 0.8 * np.cos(3 * w * t)
         + 0.5 * np.sin(2 * math.pi * 37 * t)) * UM
    fit = m.harmonic_fit(t, e, f0)
    assert fit.amplitudes_m[:3] == pytest.approx([3 * UM, 0.6 * UM, 0.8 * UM], rel=1e-9)
    assert fit.thd_pct == pytest.approx(100 / 3, rel=1e-9)
    assert fit.thd_n_pct == pytest.approx(100 * math.sqrt(1.25) / 3, rel=1e-9)


def test_thd_keeps_harmonics_below_nyquist_and_needs_one_period():
    t = np.arange(0, 1.0, 0.01)  # 100 Hz sampling, f0 = 10 Hz: only k = 1 .. 4 lie below 50 Hz
    assert m.harmonic_fit(t, np.sin(2 * math.pi * 10 * t), 10.0).amplitudes_m.size == 4
    assert math.isnan(m.harmonic_fit(t[:50], np.sin(2 * math.pi * 1 * t[:50]), 1.0).thd_pct)


def test_peak_force_is_the_largest_magnitude():
    assert m.peak_force_kN(np.array([1e3, -52e3, 40e3])) == pytest.approx(52.0)


def reversal_run():
    """Reference +v for t < 1 s, -v for 1 <= t < 2 s, +v from 2 s; reversals at 1.0 s and 2.0 s."""
    t = np.arange(0, 3.0, DT_S)
    v = np.where((t >= 1.0) & (t < 2.0), -0.01, 0.01)
    return t, v


def test_reversal_indices_find_each_change_of_direction_once():
    t, v = reversal_run()
    v[500:600] = 0.0  # a stop in the same direction is no reversal
    assert t[m.reversal_indices(t, v, 0.1)] == pytest.approx([1.0, 2.0])
    v[1000:1100] = 0.0  # a dwell at the reversal: reversal at the first sample moving back
    assert t[m.reversal_indices(t, v, 0.1)] == pytest.approx([1.1, 2.0])
    assert t[m.reversal_indices(t, v, 1.5)] == pytest.approx([1.1])  # 2.0 + 1.5 s is beyond the record


def test_reversal_errors_and_three_sigma():
    t, v = reversal_run()
    e = np.zeros_like(t)
    e[(t >= 1.02) & (t < 1.05)] = 5 * UM
    e[(t >= 2.03) & (t < 2.04)] = -8 * UM
    e[(t >= 1.5) & (t < 1.6)] = 30 * UM  # outside both windows
    rev = m.reversal_indices(t, v, 0.1)
    errors = m.reversal_errors_um(t, e, rev, 0.1)
    assert errors == pytest.approx([5.0, 8.0])
    assert m.three_sigma_um(errors) == pytest.approx(3 * math.sqrt(4.5))  # std([5, 8], ddof=1) = 2.121
    assert math.isnan(m.three_sigma_um(errors[:1]))


@pytest.mark.parametrize(("lost_fraction", "expected_pct"), [(0.0, 100.0), (0.1, 90.0), (1.0, 0.0)])
def test_clearance_elimination_from_a_synthetic_lost_motion_jump(lost_fraction, expected_pct):
    # Master flank deflection r θ / i - x jumps by lost_fraction · gap across the reversal at 1 s.
    gap, r, ratio = 170e-6, 0.08, 50.0
    t, v = reversal_run()
    x = np.cumsum(v) * DT_S
    delta = np.where(t < 1.0, 20e-6, 20e-6 - lost_fraction * gap)
    theta = (delta + x) * ratio / r
    deflection = m.pitch_line_deflection_m(theta, x, r, ratio)
    np.testing.assert_allclose(deflection, delta, atol=1e-15)
    rev = m.reversal_indices(t, v, 0.1)[:1]
    lost = m.lost_motion_m(t, deflection, rev, 0.1)
    assert lost == pytest.approx([lost_fraction * gap], abs=1e-15)
    assert m.clearance_elimination_pct(lost, gap) == pytest.approx(expected_pct)
    assert math.isnan(m.clearance_elimination_pct(lost, 0.0))


def test_rejection_ratio_is_static_deflection_over_max_deviation():
    # 50 kN on 1e9 N/m is 50 µm of static deflection; the drive lets 25 µm through: ratio 2.
    force = np.array([0.0, 20e3, 50e3, 50e3])
    dev = np.array([0.0, 10.0, -25.0, 5.0]) * UM
    assert m.rejection_ratio(force, dev, 1e9) == pytest.approx(2.0)
    assert math.isnan(m.rejection_ratio(force, np.zeros(4), 1e9))


def test_observer_residual():
    force = np.array([0.0, 10e3, 50e3, 50e3])
    assert m.observer_residual_pct(force, force + 700.0, 700.0) == pytest.approx(0.0)
    assert m.observer_residual_pct(force, 0.5 * force + 700.0, 700.0) == pytest.approx(50.0)
    assert math.isnan(m.observer_residual_pct(np.zeros(3), np.ones(3), 0.0))


def test_preload_is_minus_slave_mesh_force_and_engages_at_ninety_percent():
    slave = -np.array([0.0, 2e3, 4.6e3, 5e3, 7e3, 6e3])
    command = np.array([0.0, 5e3, 5e3, 5e3, 8e3, 6e3])
    measured = m.measured_preload_N(slave)
    assert m.preload_engaged_index(measured, command) == 2
    assert m.range_kN(measured[2:]) == pytest.approx((4.6, 5.65, 7.0))
    assert m.preload_engaged_index(measured, command * 10) is None
