"""Baseline single-motor position PID: plain PID on the scale error, no feedforward, no preload.

At each control step ``k`` (period ``T``), with ``r`` the pitch radius and ``i`` the reducer ratio:

- ``e_k = x_ref - x_scale`` (m);
- filtered derivative (first-order, cut-off ``f = baseline.derivative_filter_Hz``, exact
  exponential ``a = exp(-2 pi f T)``): ``D_k = a D_{k-1} + (1 - a) (e_k - e_{k-1}) / T``, ``D_0 = 0``;
- force ``F = Kp e + Ki S + Kd D`` (N), ``S`` the running integral of ``e`` (m s);
- torque ``tau = clip(F r / i, -T_max, T_max)`` (Nm), ``T_max = motor.torque_limit_Nm``;
- after the output is formed, ``S += T e`` under the conditional-integration anti-windup of
  :func:`ck_master_ctrl_pkg.master_law.may_integrate`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ck_contract.derived import derive
from ck_contract.params import Value
from ck_master_ctrl_pkg.master_law import may_integrate
from ck_master_ctrl_pkg.trajectory import RefSample


class BaselinePid:
    """Position PID of the single-motor baseline drive (torque command in Nm).

    Parameters used: ``baseline.*``, ``reducer.ratio``, ``motor.torque_limit_Nm``,
    ``control.period_s`` and the derived pitch radius.
    """

    def __init__(self, params: Mapping[str, Value]) -> None:
        period_s = float(params["control.period_s"])
        self._period_s = period_s
        self._kp_N_per_m = float(params["baseline.kp_N_per_m"])
        self._ki_N_per_m_s = float(params["baseline.ki_N_per_m_s"])
        self._kd_Ns_per_m = float(params["baseline.kd_Ns_per_m"])
        self._filter_pole = math.exp(-2.0 * math.pi * float(params["baseline.derivative_filter_Hz"]) * period_s)
        self._Nm_per_N = derive(params).pitch_radius_m / float(params["reducer.ratio"])
        self._torque_limit_Nm = float(params["motor.torque_limit_Nm"])
        self.reset()

    def reset(self) -> None:
        """Clear the integral, the derivative filter and the saturation flag (state at step 0)."""
        self._integral_m_s = 0.0
        self._derivative_m_s = 0.0
        self._previous_error_m: float | None = None
        self.saturated = False

    def step(self, ref: RefSample, scale_position_m: float) -> float:
        """Torque command (Nm) from the reference and the scale position (m)."""
        error_m = ref.position_m - scale_position_m
        if self._previous_error_m is not None:
            a = self._filter_pole
            slope_m_s = (error_m - self._previous_error_m) / self._period_s
            self._derivative_m_s = a * self._derivative_m_s + (1.0 - a) * slope_m_s
        self._previous_error_m = error_m
        force_N = (
            self._kp_N_per_m * error_m
            + self._ki_N_per_m_s * self._integral_m_s
            + self._kd_Ns_per_m * self._derivative_m_s
        )
        raw_Nm = force_N * self._Nm_per_N
        limit = self._torque_limit_Nm
        torque_Nm = min(max(raw_Nm, -limit), limit)
        self.saturated = torque_Nm != raw_Nm
        if may_integrate(raw_Nm, limit, error_m):
            self._integral_m_s += self._period_s * error_m
        return torque_Nm
