"""The drive's current-setpoint band-stop: its closed forms, python-control's Tustin, and the plant with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ck_contract.errors import ParameterError
from ck_contract.params import load
from ck_plant_pkg import layout
from ck_plant_pkg.plant import DrivePlant
from ck_plant_pkg.setpoint_filter import SetpointFilter, band_stop_coefficients

PERIOD_S, CENTRE_HZ, DAMPING, DEPTH = 0.001, 120.0, 0.3, 0.2


def _response(coefficients: tuple[float, ...], f_Hz: float) -> complex:
    b0, b1, b2, a1, a2 = coefficients
    z1 = np.exp(-2j * math.pi * f_Hz * PERIOD_S)
    return complex((b0 + b1 * z1 + b2 * z1**2) / (1.0 + a1 * z1 + a2 * z1**2))


def test_dc_gain_is_one_and_the_centre_gain_is_the_depth() -> None:
    c = band_stop_coefficients(PERIOD_S, CENTRE_HZ, DAMPING, DEPTH)
    assert (c[0] + c[1] + c[2]) / (1.0 + c[3] + c[4]) == pytest.approx(1.0, rel=1e-12)
    assert abs(_response(c, CENTRE_HZ)) == pytest.approx(DEPTH, rel=1e-9)  # prewarped: the continuous value
    assert abs(_response(c, 20.0)) == pytest.approx(1.0, abs=0.02) and abs(_response(c, 400.0)) > 0.9


def test_the_coefficients_are_python_controls_tustin_prewarped_at_the_centre() -> None:
    import control

    w = 2 * math.pi * CENTRE_HZ
    continuous = control.tf([1 / w**2, 2 * DEPTH * DAMPING / w, 1], [1 / w**2, 2 * DAMPING / w, 1])
    sampled = control.sample_system(continuous, PERIOD_S, "tustin", prewarp_frequency=w)
    num, den = np.ravel(sampled.num[0][0]), np.ravel(sampled.den[0][0])
    expected = (*(num / den[0]), *(den[1:] / den[0]))
    assert band_stop_coefficients(PERIOD_S, CENTRE_HZ, DAMPING, DEPTH) == pytest.approx(expected, rel=1e-12)


def test_reset_is_the_steady_state_of_a_constant_command() -> None:
    f = SetpointFilter(band_stop_coefficients(PERIOD_S, CENTRE_HZ, DAMPING, DEPTH))
    f.reset(12.5)
    assert [f.step(12.5) for _ in range(5)] == pytest.approx([12.5] * 5, rel=1e-12)


def _torque_amplitude_Nm(overrides: dict[str, float]) -> float:
    """The master's air-gap torque amplitude over the last 100 ms of a 120 Hz, 1 Nm command about rest."""
    plant = DrivePlant(load(overrides={"protection.state_limit_m": 10.0, **overrides}))
    plant.reset(0.0, 5000.0)
    hold = float(plant.state[layout.Y_TAU_M]), float(plant.state[layout.Y_TAU_S])
    torque = []
    for k in range(600):
        plant.advance(hold[0] + math.sin(2 * math.pi * CENTRE_HZ * k * PERIOD_S), hold[1], 0.0, k)
        torque.append(plant.state[layout.Y_TAU_M] - hold[0])
    return float(np.ptp(torque[-100:]) / 2)


def test_the_plant_integrates_the_filtered_command_and_passes_it_unchanged_when_off() -> None:
    off = _torque_amplitude_Nm({})
    on = _torque_amplitude_Nm({"servo.setpoint_filter_Hz": CENTRE_HZ})
    assert on / off == pytest.approx(DEPTH, rel=0.1)  # the 600 Hz current loop is the same in both
    assert _torque_amplitude_Nm({"servo.setpoint_filter_Hz": 0.0, "servo.setpoint_filter_depth": 0.5}) == off


def test_a_centre_at_or_above_the_nyquist_frequency_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"servo.setpoint_filter_Hz = 500.0 .*below the Nyquist frequency 500 Hz"):
        load(overrides={"servo.setpoint_filter_Hz": 500.0})


def test_the_design_model_holds_the_drives_filter() -> None:
    from ck_analysis.design.loops import loop_transfer
    from ck_analysis.design.margins import margins_grid
    from ck_analysis.design.setpoint_filter import band_stop, filtered_torque_break

    p = load()
    with_filter = margins_grid(loop_transfer(load(overrides={"servo.setpoint_filter_Hz": CENTRE_HZ}), "torque"))
    expected = filtered_torque_break(p, band_stop(p))
    assert with_filter.gain_margin_dB == pytest.approx(expected.gain_margin_dB, abs=1e-6)
    assert with_filter.phase_margin_deg == pytest.approx(expected.phase_margin_deg, abs=1e-6)
