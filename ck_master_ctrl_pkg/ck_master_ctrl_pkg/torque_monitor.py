"""The drive's torque protections, on the master's torque command, step by step (pure).

Two trips a commissioned drive has besides the following-error limit:

- **Sustained torque limit**: the command sits at ``motor.torque_limit_Nm`` (either sign) for more
  than ``protection.torque_limit_time_s`` without a break: the drive is no longer in control of
  the axis (stalled, overloaded, or saturated by a loop that is too stiff).
- **Unstable loop**: the command swings from beyond ``+motor.rated_torque_Nm`` to beyond
  ``-motor.rated_torque_Nm`` (or back) more than ``protection.oscillation_reversals`` times within
  ``protection.oscillation_window_s``: a loop oscillating at full torque, bounded or growing.
  A move reverses the torque once at its start and once at its end; a sine of the feed, twice per
  period; neither comes near the default (the built-in scenarios reverse at most once a second).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

from ck_contract.errors import CkDriveError
from ck_contract.timebase import time_s


class TorqueLimitTrip(CkDriveError):
    """The torque command stayed at its limit longer than protection.torque_limit_time_s."""


class UnstableLoopTrip(CkDriveError):
    """The torque command reversed at full amplitude more often than a stable loop does."""


class TorqueMonitor:
    """Watches the master's torque command (Nm) of each step ``k``; raises a trip."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._period_s = float(params["control.period_s"])
        self._limit_Nm = float(params["motor.torque_limit_Nm"])
        self._swing_Nm = float(params["motor.rated_torque_Nm"])
        self._limit_steps = max(1, round(float(params["protection.torque_limit_time_s"]) / self._period_s))
        self._window_steps = max(1, round(float(params["protection.oscillation_window_s"]) / self._period_s))
        self._reversals = int(params["protection.oscillation_reversals"])
        self._at_limit_steps = 0
        self._side = 0  # +1 beyond +rated, -1 beyond -rated, 0 not yet either
        self._reversal_steps: deque[int] = deque()

    def check(self, k: int, torque_Nm: float) -> None:
        """Account for the command of step ``k``; raise TorqueLimitTrip or UnstableLoopTrip."""
        at_limit = abs(torque_Nm) >= self._limit_Nm
        self._at_limit_steps = self._at_limit_steps + 1 if at_limit else 0
        if self._at_limit_steps > self._limit_steps:
            raise TorqueLimitTrip(
                f"torque-limit trip at step {k}: the master's torque command has been at motor.torque_limit_Nm = "
                f"{self._limit_Nm:g} Nm for {self._at_limit_steps * self._period_s:.3f} s, more than "
                f"protection.torque_limit_time_s = {self._limit_steps * self._period_s:g} s"
            )
        side = 1 if torque_Nm > self._swing_Nm else -1 if torque_Nm < -self._swing_Nm else 0
        if side and side != self._side:
            if self._side:
                self._reversal_steps.append(k)
            self._side = side
        while self._reversal_steps and self._reversal_steps[0] <= k - self._window_steps:
            self._reversal_steps.popleft()
        if len(self._reversal_steps) > self._reversals:
            raise UnstableLoopTrip(
                f"unstable-loop trip at step {k} (t = {time_s(k, self._period_s):.3f} s): the master's torque "
                f"command swung between +-motor.rated_torque_Nm = {self._swing_Nm:g} Nm {len(self._reversal_steps)} "
                f"times within protection.oscillation_window_s = {self._window_steps * self._period_s:g} s "
                f"(allowed: protection.oscillation_reversals = {self._reversals})"
            )
