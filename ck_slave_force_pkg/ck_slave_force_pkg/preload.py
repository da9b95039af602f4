"""Preload scheduler: the magnitude of the opposing force the slave pinion holds on the rack.

At each control step ``k`` (period ``T``):

- target: ``slave.preload_fixed_N`` (mode ``fixed``, constant tension as FANUC/Heidenhain tandem
  drives) or ``max(slave.preload_min_N, slave.preload_ratio * |d_hat|)`` (mode ``adaptive``,
  ``d_hat`` the disturbance estimate in N);
- rate limit: ``|F_k - F_{k-1}| <= slave.preload_rate_N_per_s * T``, so the preload never kicks;
- saturation: ``F_k <= 0.9 F_lim`` (``derived.preload_cap_N``), ``F_lim =
  derived.motor_force_limit_N`` (the force one motor can hold at the rack). The 10 % left over
  is torque headroom for the slave's force-loop correction and speed coupling on top of the
  preload feedforward.

The state before step 0 is :attr:`PreloadScheduler.initial_N`, the saturated target with a zero
estimate; the plant starts with this preload, so the first step does not ramp from 0. In
single-drive mode (``control.drive == 'single'``) there is no slave and the preload is 0.
"""

from __future__ import annotations

from collections.abc import Mapping

from ck_contract.derived import initial_preload_N, preload_cap_N
from ck_contract.params import Value


class PreloadScheduler:
    """Preload magnitude (N, >= 0) from the disturbance estimate (N)."""

    def __init__(self, params: Mapping[str, Value]) -> None:
        self.retune(params)
        self.reset()

    def retune(self, params: Mapping[str, Value]) -> None:
        """Take the gains and constants from ``params``; the state (:meth:`reset`) is kept, so a
        gain set on a running drive applies from the next step on."""
        self._active = params["control.drive"] == "dual"
        self._adaptive = params["slave.preload_mode"] == "adaptive"
        self._fixed_N = float(params["slave.preload_fixed_N"])
        self._floor_N = float(params["slave.preload_min_N"])
        self._ratio = float(params["slave.preload_ratio"])
        self._max_change_N = float(params["slave.preload_rate_N_per_s"]) * float(params["control.period_s"])
        self._cap_N = preload_cap_N(params)
        self.initial_N = initial_preload_N(params)

    def reset(self) -> None:
        """Return to the state before step 0: the preload is :attr:`initial_N`."""
        self._preload_N = self.initial_N

    def _target_N(self, dob_estimate_N: float) -> float:
        if not self._active:
            return 0.0
        if self._adaptive:
            return max(self._floor_N, self._ratio * abs(dob_estimate_N))
        return self._fixed_N

    def step(self, dob_estimate_N: float) -> float:
        """Preload (N) at this step from the disturbance estimate of the previous step (N)."""
        change_N = self._target_N(dob_estimate_N) - self._preload_N
        limit = self._max_change_N
        self._preload_N = min(self._preload_N + min(max(change_N, -limit), limit), self._cap_N)
        return self._preload_N
