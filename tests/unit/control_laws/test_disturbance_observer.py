"""Disturbance observer: first-order lag of the true external force on a rigid mass.

Test plant: the exact discrete rigid mass ``v_{k+1} = v_k + T (u_k + d_k) / M``; the observer at
step ``k`` takes the drive force of step ``k - 1`` and the velocity at step ``k``, as in the step
schedule.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from ck_contract.derived import derive
from ck_contract.params import Params
from ck_dob_pkg.dob import DisturbanceObserver

from .conftest import ParamsFactory

DISTURBANCE_N = -20_000.0
ONSET_STEP = 10


def observe(
    params: Params, mass_kg: float, n_steps: int, drive: Callable[[int, float], float]
) -> list[float]:
    """Estimates of steps 0..n-1 for a mass driven by ``drive(k, v_k)`` plus a disturbance step."""
    dob = DisturbanceObserver(params)
    period_s = float(params["control.period_s"])
    v_m_s, u_prev_N, estimates = 0.0, 0.0, []
    for k in range(n_steps):
        estimates.append(dob.step(u_prev_N, v_m_s))
        u_N = drive(k, v_m_s)
        d_N = DISTURBANCE_N if k >= ONSET_STEP else 0.0
        v_m_s += period_s * (u_N + d_N) / mass_kg
        u_prev_N = u_N
    return estimates


def time_constant_steps(params: Params) -> int:
    return round(1.0 / (2.0 * math.pi * float(params["dob.cutoff_Hz"]) * float(params["control.period_s"])))


def test_constant_disturbance_on_the_nominal_mass_is_a_first_order_lag(make_params: ParamsFactory) -> None:
    params = make_params()
    nominal_kg = derive(params).total_mass_kg
    n_tau = time_constant_steps(params)

    def drive(k: int, _v: float) -> float:
        return 3000.0 * math.sin(0.05 * k)  # any known drive force: it must not leak into the estimate

    d_hat = observe(params, nominal_kg, ONSET_STEP + 6 * n_tau, drive)
    assert max(abs(x) for x in d_hat[: ONSET_STEP + 1]) < 1e-6 * abs(DISTURBANCE_N)
    one_tau = d_hat[ONSET_STEP + n_tau] / DISTURBANCE_N
    assert one_tau == pytest.approx(1.0 - math.exp(-1.0), abs=0.05)
    five_tau = d_hat[ONSET_STEP + 5 * n_tau] / DISTURBANCE_N
    assert five_tau == pytest.approx(1.0, abs=0.02)
    pole = math.exp(-2.0 * math.pi * float(params["dob.cutoff_Hz"]) * float(params["control.period_s"]))
    for n in (1, 3, n_tau, 4 * n_tau):  # the exact discrete lag 1 - a^n
        assert d_hat[ONSET_STEP + n] == pytest.approx(DISTURBANCE_N * (1.0 - pole**n), rel=1e-9)


@pytest.mark.parametrize("nominal_mass_scale", [0.7, 1.4])
def test_mass_mismatch_keeps_the_steady_estimate_of_a_constant_disturbance(
    make_params: ParamsFactory, nominal_mass_scale: float
) -> None:
    """Held at constant velocity by a speed loop, the drive force balances d: the estimate is -u = d."""
    params = make_params({"dob.nominal_mass_scale": nominal_mass_scale})
    true_kg = derive(params).total_mass_kg

    def speed_loop(_k: int, v_m_s: float) -> float:
        return true_kg * 100.0 * (0.05 - v_m_s)

    d_hat = observe(params, true_kg, 1000, speed_loop)
    assert d_hat[-1] == pytest.approx(DISTURBANCE_N, rel=1e-3)


def test_first_velocity_seen_is_the_previous_velocity(make_params: ParamsFactory) -> None:
    dob = DisturbanceObserver(make_params())
    assert dob.step(0.0, 0.1) == 0.0  # moving at step 0 is not an acceleration
    dob.reset()
    assert dob.step(1000.0, 0.1) < 0.0


def test_conversions_use_ratio_and_pitch_radius(make_params: ParamsFactory) -> None:
    params = make_params()
    ratio, r_m = float(params["reducer.ratio"]), derive(params).pitch_radius_m
    assert DisturbanceObserver(params).drive_force_N(10.0, -4.0) == pytest.approx(6.0 * ratio / r_m)
    assert DisturbanceObserver(params).velocity_m_s(100.0) == pytest.approx(100.0 * r_m / ratio)
