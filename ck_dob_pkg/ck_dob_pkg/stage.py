"""The DOB node's work for one step, shared by the node and the direct executor."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ck_dob_pkg.dob import DisturbanceObserver


class DobStage:
    """Drive force of step ``k-1`` and the carriage velocity at step ``k`` -> estimate of step ``k``.

    The velocity comes from ``dob.velocity_source``: ``scale`` differentiates the linear-scale
    reading, ``(x_k - x_{k-1}) / T`` (0 at ``k = 0``); ``motor`` uses the master motor speed
    ``w r / i``. The motor-fed observer sees, above the first mode, only the master rotor's
    reflected mass (≈ 2.5 t against a 15 t nominal mass), which multiplies its loop gain by about
    six and drives the compensated loop unstable with this chain (docs/architecture.md).
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._dob = DisturbanceObserver(params)
        self._drive_force_N = self._dob.drive_force_N
        self._observe = self._dob.step
        self._from_scale = params["dob.velocity_source"] == "scale"
        self._period_s = float(params["control.period_s"])
        self._scale_prev_m: float | None = None

    def retune(self, params: Mapping[str, Any]) -> None:
        """Take the observer's bandwidth from ``params`` from the next step on (a live change)."""
        self._dob.retune(params)

    def velocity_m_s(self, scale_position_m: float, master_speed_rad_s: float) -> float:
        """Carriage velocity (m/s) the observer uses at this step."""
        if not self._from_scale:
            return self._dob.velocity_m_s(master_speed_rad_s)
        prev = scale_position_m if self._scale_prev_m is None else self._scale_prev_m
        self._scale_prev_m = scale_position_m
        return (scale_position_m - prev) / self._period_s

    def step(
        self, scale_position_m: float, master_speed_rad_s: float, master_torque_prev_Nm: float | None,
        slave_torque_prev_Nm: float | None,
    ) -> float:
        """External force estimate (N, on the carriage along +x). Torques of step ``k-1`` are
        ``None`` at ``k = 0`` (0 Nm)."""
        force_N = self._drive_force_N(
            0.0 if master_torque_prev_Nm is None else master_torque_prev_Nm,
            0.0 if slave_torque_prev_Nm is None else slave_torque_prev_Nm,
        )
        return self._observe(force_N, self.velocity_m_s(scale_position_m, master_speed_rad_s))
