"""Friction feedforward of the master: guide friction from the reference velocity, and a reversal pulse.

A CNC's friction (quadrant) compensation, as SINUMERIK's friction compensation, FANUC's backlash
acceleration or Rexroth's friction torque feedforward apply it (docs/reference.md §5). At each
control step ``k`` (period ``T``), from the reference velocity ``v_ref`` (m/s):

- friction force feedforward (N, along +x, what the drive adds to push through the friction):
  ``F_ff = F_C tanh(v_ref / v_s) + sqrt(2e) F_S exp(-(v_ref / v_St)²) v_ref / v_St + f v_ref``
  (the Stribeck curve of the guide friction, Simscape form, as ISG/Beckhoff's friction table
  holds it), ``F_C = master.friction_ff_N`` (the commissioned Coulomb level), ``F_S =
  master.friction_ff_stribeck_N`` (breakaway less Coulomb), ``v_St = sqrt(2)
  master.friction_ff_stribeck_velocity_m_s``, ``f = master.friction_ff_viscous_Ns_per_m``, ``v_s =
  master.friction_ff_velocity_m_s`` (the smoothing that keeps the feedforward continuous through
  zero);
- reversal pulse: when the sign of ``v_ref`` changes (a standstill in between carries the last
  direction over), a speed-setpoint pulse ``dv = s V_p exp(-(t - t_r) / tau_p)`` (m/s) in the new
  direction ``s``, ``V_p = master.reversal_pulse_m_s``, ``tau_p = master.reversal_pulse_time_s``,
  ``t_r`` the reversal step. It crosses the breakaway peak and the observer's lag at the reversal,
  where the Coulomb feedforward alone is late.

The feedforward depends on the reference only, so it adds nothing to the feedback loops.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ck_contract.params import Value

SQRT_2E = math.sqrt(2.0 * math.e)
MOVING_M_S = 1e-6
"""Reference speed (m/s) above which the reference counts as moving, for the direction of motion."""


class FrictionFeedforward:
    """Friction force feedforward (N) and reversal speed pulse (m/s) from the reference velocity."""

    def __init__(self, params: Mapping[str, Value]) -> None:
        self._coulomb_N = float(params["master.friction_ff_N"])
        self._viscous_Ns_per_m = float(params["master.friction_ff_viscous_Ns_per_m"])
        self._smoothing_m_s = float(params["master.friction_ff_velocity_m_s"])
        self._stribeck_N = float(params["master.friction_ff_stribeck_N"])
        self._stribeck_m_s = math.sqrt(2.0) * float(params["master.friction_ff_stribeck_velocity_m_s"])
        self._pulse_m_s = float(params["master.reversal_pulse_m_s"])
        self._pulse_decay = math.exp(-float(params["control.period_s"]) / float(params["master.reversal_pulse_time_s"]))
        self.reset()

    def reset(self) -> None:
        """No direction of motion yet and no pulse (state before step 0)."""
        self._direction = 0.0
        self._pulse_now_m_s = 0.0

    def force_N(self, velocity_ref_m_s: float) -> float:
        """Friction feedforward force (N, along +x) at reference velocity ``velocity_ref_m_s`` (m/s)."""
        stribeck = velocity_ref_m_s / self._stribeck_m_s
        return (self._coulomb_N * math.tanh(velocity_ref_m_s / self._smoothing_m_s)
                + SQRT_2E * self._stribeck_N * math.exp(-stribeck * stribeck) * stribeck
                + self._viscous_Ns_per_m * velocity_ref_m_s)

    def pulse_m_s(self, velocity_ref_m_s: float) -> float:
        """Reversal speed pulse (m/s, along +x) of this step; advances the pulse's decay."""
        self._pulse_now_m_s *= self._pulse_decay
        if abs(velocity_ref_m_s) > MOVING_M_S:
            direction = math.copysign(1.0, velocity_ref_m_s)
            if self._direction != 0.0 and direction != self._direction:
                self._pulse_now_m_s = direction * self._pulse_m_s
            self._direction = direction
        return self._pulse_now_m_s
