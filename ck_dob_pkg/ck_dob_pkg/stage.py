"""The DOB node's work for one step, shared by the node and the direct executor."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ck_dob_pkg.dob import DisturbanceObserver


class DobStage:
    """Drive force of step ``k-1`` and motor speed of step ``k`` -> estimate of step ``k``."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._dob = DisturbanceObserver(params)

    def step(
        self, master_speed_rad_s: float, master_torque_prev_Nm: float | None, slave_torque_prev_Nm: float | None
    ) -> float:
        """External force estimate (N, on the carriage along +x). Torques of step ``k-1`` are
        ``None`` at ``k = 0`` (0 Nm)."""
        force_N = self._dob.drive_force_N(
            0.0 if master_torque_prev_Nm is None else master_torque_prev_Nm,
            0.0 if slave_torque_prev_Nm is None else slave_torque_prev_Nm,
        )
        return self._dob.step(force_N, self._dob.velocity_m_s(master_speed_rad_s))
