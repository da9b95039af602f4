"""Slave force loop: hold the slave mesh force at ``-preload`` on the opposite tooth flank.

The slave pinion pulls the carriage towards -x while the master drives it, which closes the
backlash of both branches. At each control step ``k`` (period ``T``), with ``r`` the pitch radius
and ``i`` the reducer ratio:

- ``F_target = -preload`` (N, force on the carriage along +x);
- ``e_F = F_target - F_slave``, ``F_slave`` the MEASURED slave mesh force (N): the plant publishes
  it as a load cell on the slave pinion would;
- ``tau = F_target r / i + Kf (r / i) (e_F + J_F) + Ks (w_master - w_slave)`` (Nm): preload
  feedforward, PI force correction (``J_F`` the integral state, N) and speed coupling to the
  master motor;
- ``tau`` clipped at ``+-motor.torque_limit_Nm``; after the output is formed
  ``J_F += T e_F / Ti_F`` unless the output is saturated and ``e_F`` drives it further into
  saturation (conditional-integration anti-windup, the rule of the master's speed PI).

In single-drive mode (``control.drive == 'single'``) there is no slave: the output is 0.
"""

from __future__ import annotations

from collections.abc import Mapping

from ck_contract.derived import derive
from ck_contract.params import Value


class SlaveForceController:
    """Torque command (Nm) of the slave motor."""

    def __init__(self, params: Mapping[str, Value]) -> None:
        self.retune(params)
        self.reset()

    def retune(self, params: Mapping[str, Value]) -> None:
        """Take the gains and constants from ``params``; the state (:meth:`reset`) is kept, so a
        gain set on a running drive applies from the next step on."""
        self._active = params["control.drive"] == "dual"
        self._Nm_per_N = derive(params).pitch_radius_m / float(params["reducer.ratio"])
        self._kf = float(params["slave.force_gain"])
        self._integral_step = float(params["control.period_s"]) / float(params["slave.force_integral_time_s"])
        self._ks_Nms_per_rad = float(params["slave.speed_sync_gain_Nms_per_rad"])
        self._torque_limit_Nm = float(params["motor.torque_limit_Nm"])

    def reset(self) -> None:
        """Clear the force integral and the saturation flag (state at step 0)."""
        self._integral_N = 0.0
        self.saturated = False

    def step(
        self, preload_N: float, slave_mesh_force_N: float, slave_speed_rad_s: float, master_speed_rad_s: float
    ) -> float:
        """Torque command (Nm) from the preload magnitude (N), the measured slave mesh force (N, on the
        carriage along +x) and the slave and master motor speeds (rad/s)."""
        if not self._active:
            return 0.0
        target_N = -preload_N
        error_N = target_N - slave_mesh_force_N
        raw_Nm = (
            self._Nm_per_N * (target_N + self._kf * (error_N + self._integral_N))
            + self._ks_Nms_per_rad * (master_speed_rad_s - slave_speed_rad_s)
        )
        limit = self._torque_limit_Nm
        torque_Nm = min(max(raw_Nm, -limit), limit)
        self.saturated = torque_Nm != raw_Nm
        if -limit <= raw_Nm <= limit or raw_Nm * error_N < 0.0:
            self._integral_N += self._integral_step * error_N
        return torque_Nm
