"""Velocity-fed disturbance observer with a first-order Q filter.

The carriage is taken as a rigid nominal mass ``M_n`` driven by the drive force ``u`` and the
external force ``d`` (both on the carriage along +x): ``M_n dv/dt = u + d``. The estimate is
``d`` low-passed by ``Q(s) = g / (s + g)``, ``g = 2 pi dob.cutoff_Hz``, discretised with the exact
exponential ``a = exp(-g T)``:

    d_k = a d_{k-1} + (1 - a) [M_n (v_k - v_{k-1}) / T - u_k]

``u_k`` is the drive force applied over ``[t_{k-1}, t_k]`` (the torque commands of step ``k - 1``
of both motors, times ``i / r``), ``v_k`` the carriage velocity from the master motor speed,
``M_n = dob.nominal_mass_scale * M_tot``. Start: ``v_{-1}`` is the first velocity seen and
``d_{-1} = 0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ck_contract.derived import derive
from ck_contract.params import Value


class DisturbanceObserver:
    """Estimate (N) of the external force on the carriage along +x."""

    def __init__(self, params: Mapping[str, Value]) -> None:
        self.retune(params)
        self.reset()

    def retune(self, params: Mapping[str, Value]) -> None:
        """Take the gains and constants from ``params``; the state (:meth:`reset`) is kept, so a
        gain set on a running drive applies from the next step on."""
        period_s = float(params["control.period_s"])
        d = derive(params)
        self._pole = math.exp(-2.0 * math.pi * float(params["dob.cutoff_Hz"]) * period_s)
        self._mass_per_period_kg_per_s = float(params["dob.nominal_mass_scale"]) * d.total_mass_kg / period_s
        self._m_per_rad = d.pitch_radius_m / float(params["reducer.ratio"])
        self._N_per_Nm = 1.0 / self._m_per_rad

    def reset(self) -> None:
        """Forget the estimate and the previous velocity (state before step 0)."""
        self._estimate_N = 0.0
        self._previous_velocity_m_s: float | None = None

    def drive_force_N(self, master_torque_Nm: float, slave_torque_Nm: float) -> float:
        """Drive force on the carriage (N, along +x) of the two motor torques (Nm): ``(tm + ts) i / r``."""
        return (master_torque_Nm + slave_torque_Nm) * self._N_per_Nm

    def velocity_m_s(self, master_speed_rad_s: float) -> float:
        """Carriage velocity (m/s) of the master motor speed (rad/s): ``w r / i``."""
        return master_speed_rad_s * self._m_per_rad

    def step(self, drive_force_N: float, velocity_m_s: float) -> float:
        """Advance to step ``k``: ``drive_force_N`` applied over ``[t_{k-1}, t_k]``, ``velocity_m_s`` at ``t_k``."""
        previous = velocity_m_s if self._previous_velocity_m_s is None else self._previous_velocity_m_s
        self._previous_velocity_m_s = velocity_m_s
        a = self._pole
        self._estimate_N = a * self._estimate_N + (1.0 - a) * (
            self._mass_per_period_kg_per_s * (velocity_m_s - previous) - drive_force_N
        )
        return self._estimate_N
