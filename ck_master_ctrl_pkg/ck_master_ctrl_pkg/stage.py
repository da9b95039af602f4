"""The master node's work for one step, shared by the node and the direct executor.

Dual drive: :class:`~ck_master_ctrl_pkg.master_law.MasterController`; one-motor drive
(``single``): the same cascade with the one-motor gains on its dual position feedback with the
backlash compensation (:func:`~ck_master_ctrl_pkg.master_law.single_cascade_params`,
:mod:`~ck_master_ctrl_pkg.dual_feedback`); the paper's baseline
(``single_pid``): :class:`~ck_master_ctrl_pkg.baseline.BaselinePid`. The following-error protection
trips here, as a CNC drive's position controller does, and so do the torque protections
(:mod:`ck_master_ctrl_pkg.torque_monitor`) on the command it gives. With
``master.thermal_compensation`` the position the law follows is the programmed one shifted by the
temperature compensation (:class:`~ck_master_ctrl_pkg.thermal_compensation.ThermalCompensation`);
the published reference stays the programmed one, what the machine is asked to do.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ck_contract.derived import initial_preload_N
from ck_contract.errors import CkDriveError
from ck_contract.timebase import time_s
from ck_master_ctrl_pkg.baseline import BaselinePid
from ck_master_ctrl_pkg.dual_feedback import DualPositionFeedback
from ck_master_ctrl_pkg.master_law import MasterController, single_cascade_params
from ck_master_ctrl_pkg.thermal_compensation import ThermalCompensation
from ck_master_ctrl_pkg.torque_monitor import TorqueMonitor
from ck_master_ctrl_pkg.trajectory import RefSample, make_trajectory


class FollowingErrorTrip(CkDriveError):
    """|reference - scale position| exceeded protection.following_error_limit_m."""


class MasterStage:
    """Reference sampling + position control for step ``k``."""

    def __init__(self, params: Mapping[str, Any], trajectory_spec: Mapping[str, Any]) -> None:
        self._period_s = float(params["control.period_s"])
        self._limit_m = float(params["protection.following_error_limit_m"])
        self._sample = make_trajectory(trajectory_spec).sample
        drive = params["control.drive"]
        self._dual = drive == "dual"
        self._pid = drive == "single_pid"
        self._master = (MasterController(params) if self._dual
                        else MasterController(single_cascade_params(params), DualPositionFeedback(params)))
        self._master_step = self._master.step
        self._baseline_step = BaselinePid(params).step
        self._initial_preload_N = initial_preload_N(params)
        self._check_torque = TorqueMonitor(params).check
        self._compensation = ThermalCompensation(params) if params["master.thermal_compensation"] else None

    def retune(self, params: Mapping[str, Any]) -> None:
        """Take the dual drive's gains from ``params`` from the next step on (a live change; the
        nodes accept live gains of the dual drive only)."""
        self._master.retune(params)

    def step(
        self, k: int, scale_position_m: float, master_speed_rad_s: float, dob_prev_N: float | None,
        preload_prev_N: float | None, bed_temperature_C: float,
    ) -> tuple[float, RefSample]:
        """Torque command (Nm) and the (programmed) reference sample of step ``k``.

        ``dob_prev_N`` and ``preload_prev_N`` are the DOB estimate and the slave's preload command
        of step ``k-1``; at ``k = 0`` they are 0 N and the preload the run starts with.
        ``bed_temperature_C`` is the bed thermometer's reading (°C) at step ``k``.
        Raises :class:`FollowingErrorTrip` when the following error exceeds its limit, and a
        :mod:`~ck_master_ctrl_pkg.torque_monitor` trip when the torque command calls for one.
        """
        ref = self._sample(time_s(k, self._period_s))
        compensation = self._compensation
        if compensation is None:
            followed = ref
        else:
            followed = compensation.shifted(ref, compensation.applied_C(ref, bed_temperature_C))
        error_m = followed.position_m - scale_position_m
        if abs(error_m) > self._limit_m:
            raise FollowingErrorTrip(
                f"following-error trip at step {k}: |x_ref - x_scale| = {abs(error_m):.6g} m exceeds "
                f"protection.following_error_limit_m = {self._limit_m:.6g} m"
            )
        if self._pid:
            torque_Nm = self._baseline_step(followed, scale_position_m)
        else:
            torque_Nm = self._master_step(
                followed, scale_position_m, master_speed_rad_s, 0.0 if dob_prev_N is None else dob_prev_N,
                self._initial_preload_N if preload_prev_N is None else preload_prev_N,
            )
        self._check_torque(k, torque_Nm)
        return torque_Nm, ref
