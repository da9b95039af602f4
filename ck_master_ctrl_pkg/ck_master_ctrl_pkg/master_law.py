"""Master position controller: P position loop, velocity feedforward, speed PI, torque feedforwards.

At each control step ``k`` (period ``T``), with ``r`` the pitch radius and ``i`` the reducer ratio:

- position loop: ``e = x_ref - x_scale`` (m); ``v_cmd = Kp e + Kvff v_ref`` (m/s); on the one-motor
  axis ``x_scale`` is replaced by its dual position feedback (:mod:`ck_master_ctrl_pkg.dual_feedback`);
- speed command on the motor shaft: ``w_cmd = v_cmd i / r`` (rad/s); ``e_w = w_cmd - w_motor``;
- speed PI: ``tau_pi = Kv (e_w + I)``, ``I`` the integral state in rad/s;
- acceleration feedforward: ``tau_acc = accel_ff (M_c + m_rotor) a_ref r / i`` (Nm): the carriage and
  the master's own reflected rotor ``J i² / r²``; the slave rotor is accelerated by the slave's force loop;
- friction feedforward (:mod:`ck_master_ctrl_pkg.friction_ff`): ``tau_fr = F_ff(v_ref) r / i``, and
  the reversal pulse ``dv`` added to ``v_cmd``;
- disturbance compensation, when ``master.dob_compensation`` is on: ``tau_dob = -(d_hat - d_ff) r / i``,
  ``d_ff`` the friction feedforward as the observer sees it (``-F_ff`` through the observer's own
  filter ``Q`` and delay), so the observer compensates what the feedforward does not;
- standstill: while the reference rests (``v_ref = a_ref = 0``, ``x_ref`` unchanged from the last
  step) and ``|e| <= master.rest_window_m``, the compensation is held at its value when the rest
  began and the integral runs at ``master.rest_integral_factor`` of its rate. The rest begins
  ``master.rest_delay_s`` after the reference arrived (default 0: the next step, so the value held is
  the one of the motion; later, it would hold part of the feedforward's fall at the stop, which the
  observer's image ``d_ff`` follows only through ``Q``). Against the guide
  friction's steep low-speed branch a live observer and a full integrator hunt (a stick-slip limit
  cycle, Armstrong-Hélouvry & Amin 1996); holding both is the standstill rule of industrial drives;
- output: ``tau = clip(tau_pi + tau_acc + tau_fr + tau_dob, -T_max, T_max)``, ``T_max = motor.torque_limit_Nm``;
- after the output is formed, ``I += T e_w / Ti`` (times the standstill factor) unless the output is
  saturated and ``e_w`` drives it further into saturation (conditional-integration anti-windup,
  :func:`may_integrate`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ck_contract.derived import derive
from ck_contract.params import Value
from ck_master_ctrl_pkg.dual_feedback import DualPositionFeedback
from ck_master_ctrl_pkg.friction_ff import FrictionFeedforward
from ck_master_ctrl_pkg.trajectory import RefSample, rests


def single_cascade_params(params: Mapping[str, Value]) -> dict[str, Value]:
    """The parameter set a :class:`MasterController` runs with on the one-motor drive (``control.drive
    = single``): the ``single.*`` gains and friction feedforward in place of the master's, no observer
    compensation, no reversal pulse: the backlash compensation is in its dual position feedback
    (:mod:`ck_master_ctrl_pkg.dual_feedback`), which :class:`MasterController` takes as its
    ``feedback``."""
    mapped = {f"master.{name}": params[f"single.{name}"] for name in (
        "position_gain_per_s", "speed_gain_Nms_per_rad", "speed_integral_time_s", "friction_ff_N",
        "friction_ff_viscous_Ns_per_m")}
    return {**params, **mapped, "master.dob_compensation": False, "master.reversal_pulse_m_s": 0.0}


def may_integrate(raw_output: float, limit: float, error: float) -> bool:
    """Conditional-integration rule for a PI(D) law whose integral adds to the output with a positive gain.

    The integral may take ``error`` when the unclipped output ``raw_output`` lies within
    ``[-limit, limit]``, or when ``error`` has the opposite sign to the saturated output and so
    drives it back out of saturation.
    """
    return -limit <= raw_output <= limit or raw_output * error < 0.0


class MasterController:
    """Cascade position/speed controller of the master motor (torque command in Nm).

    Parameters used: ``master.*``, ``reducer.ratio``, ``motor.torque_limit_Nm``,
    ``control.period_s`` and the derived pitch radius and total mass (``ck_contract.derived``).
    """

    def __init__(self, params: Mapping[str, Value], feedback: DualPositionFeedback | None = None) -> None:
        self._friction = FrictionFeedforward(params)
        self._feedback = feedback
        self.retune(params)
        self.reset()

    def retune(self, params: Mapping[str, Value]) -> None:
        """Take the gains and constants from ``params``; the state (:meth:`reset`) is kept, so a
        gain set on a running drive applies from the next step on (the friction feedforward's
        levels are not live: they stay those of the start)."""
        d = derive(params)
        r_m = d.pitch_radius_m
        ratio = float(params["reducer.ratio"])
        self._kp_per_s = float(params["master.position_gain_per_s"])
        self._kvff = float(params["master.velocity_ff"])
        self._motor_rad_per_m = ratio / r_m
        self._kv_Nms_per_rad = float(params["master.speed_gain_Nms_per_rad"])
        self._integral_step = float(params["control.period_s"]) / float(params["master.speed_integral_time_s"])
        # The master accelerates the carriage and its own rotor; the slave's rotor follows its own force loop.
        driven_kg = float(params["carriage.mass_kg"]) + d.motor_mass_kg
        self._accel_ff_N_per_m_s2 = float(params["master.accel_ff"]) * driven_kg
        self._accel_ff_Nm_per_m_s2 = self._accel_ff_N_per_m_s2 * r_m / ratio
        self._dob_on = bool(params["master.dob_compensation"])
        self._torque_limit_Nm = float(params["motor.torque_limit_Nm"])
        self._Nm_per_N = r_m / ratio
        period_s = float(params["control.period_s"])
        self._observer_pole = math.exp(-2.0 * math.pi * float(params["dob.cutoff_Hz"]) * period_s)
        self._rest_window_m = float(params["master.rest_window_m"])
        self._rest_integral_factor = float(params["master.rest_integral_factor"])
        self._rest_delay_steps = round(float(params["master.rest_delay_s"]) / period_s)

    def reset(self) -> None:
        """Clear the speed integral, the feedforward's observer image, the standstill hold and the
        saturation flag (state at step 0)."""
        self._integral_rad_s = 0.0
        self._friction.reset()
        if self._feedback is not None:
            self._feedback.reset()
        self._ff_seen_N = 0.0  # -F_ff through Q, as d_hat of the previous step holds it
        self._ff_pending_N = (0.0, 0.0)  # -F_ff of the last two steps: d_hat_{k-1} saw the force of step k-2
        self._held_N: float | None = None
        self._last_ref_m: float | None = None
        self._rest_steps = 0
        self.saturated = False

    def _at_rest(self, ref: RefSample, error_m: float) -> bool:
        """The reference has rested (no motion, same position as the last step) for
        ``master.rest_delay_s`` and the axis is within the standstill window."""
        still = rests(ref, self._last_ref_m)
        self._last_ref_m = ref.position_m
        self._rest_steps = self._rest_steps + 1 if still else 0
        return self._rest_steps > self._rest_delay_steps and abs(error_m) <= self._rest_window_m

    def _compensation_N(self, dob_estimate_N: float, friction_ff_N: float, at_rest: bool) -> float:
        """Observer compensation force (N, along +x): the estimate less the feedforward it contains,
        held while at rest."""
        older, last = self._ff_pending_N
        a = self._observer_pole
        self._ff_seen_N = a * self._ff_seen_N + (1.0 - a) * older
        self._ff_pending_N = (last, -friction_ff_N)
        live_N = self._ff_seen_N - dob_estimate_N
        if not at_rest:
            self._held_N = None
            return live_N
        if self._held_N is None:
            self._held_N = live_N
        return self._held_N

    def step(
        self, ref: RefSample, scale_position_m: float, motor_speed_rad_s: float, dob_estimate_N: float,
        preload_N: float = 0.0,
    ) -> float:
        """Torque command (Nm) from the reference, the scale position (m), the master motor speed
        (rad/s), the disturbance estimate (N, external force on the carriage along +x) and the
        slave's preload command (N).

        Force-position decoupling: the master adds the holding torque ``F_p r / i`` of the preload
        the slave pulls with, so a preload change is not a load its position loop must reject.
        """
        friction_ff_N = self._friction.force_N(ref.velocity_m_s)
        if self._feedback is not None:
            scale_position_m = self._feedback.position_m(
                scale_position_m, motor_speed_rad_s, self._accel_ff_N_per_m_s2 * ref.accel_m_s2 + friction_ff_N)
        error_m = ref.position_m - scale_position_m
        at_rest = self._at_rest(ref, error_m)
        v_cmd_m_s = (self._kp_per_s * error_m + self._kvff * ref.velocity_m_s
                     + self._friction.pulse_m_s(ref.velocity_m_s))
        speed_error_rad_s = v_cmd_m_s * self._motor_rad_per_m - motor_speed_rad_s
        compensation_N = self._compensation_N(dob_estimate_N, friction_ff_N, at_rest) if self._dob_on else 0.0
        raw_Nm = (
            self._kv_Nms_per_rad * (speed_error_rad_s + self._integral_rad_s)
            + self._accel_ff_Nm_per_m_s2 * ref.accel_m_s2
            + self._Nm_per_N * (friction_ff_N + compensation_N + preload_N)
        )
        limit = self._torque_limit_Nm
        torque_Nm = min(max(raw_Nm, -limit), limit)
        self.saturated = torque_Nm != raw_Nm
        if may_integrate(raw_Nm, limit, speed_error_rad_s):
            step = self._integral_step * (self._rest_integral_factor if at_rest else 1.0)
            self._integral_rad_s += step * speed_error_rad_s
        return torque_Nm
