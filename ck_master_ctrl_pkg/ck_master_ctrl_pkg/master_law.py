"""Master position controller: P position loop, velocity feedforward, speed PI, torque feedforwards.

At each control step ``k`` (period ``T``), with ``r`` the pitch radius and ``i`` the reducer ratio:

- position loop: ``e = x_ref - x_scale`` (m); ``v_cmd = Kp e + Kvff v_ref`` (m/s);
- speed command on the motor shaft: ``w_cmd = v_cmd i / r`` (rad/s); ``e_w = w_cmd - w_motor``;
- speed PI: ``tau_pi = Kv (e_w + I)``, ``I`` the integral state in rad/s;
- acceleration feedforward: ``tau_acc = accel_ff M_tot a_ref r / i`` (Nm);
- disturbance compensation: ``tau_dob = -d_hat r / i`` when ``master.dob_compensation`` is on;
- output: ``tau = clip(tau_pi + tau_acc + tau_dob, -T_max, T_max)``, ``T_max = motor.torque_limit_Nm``;
- after the output is formed, ``I += T e_w / Ti`` unless the output is saturated and ``e_w`` drives
  it further into saturation (conditional-integration anti-windup, :func:`may_integrate`).
"""

from __future__ import annotations

from collections.abc import Mapping

from ck_contract.derived import derive
from ck_contract.params import Value
from ck_master_ctrl_pkg.trajectory import RefSample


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

    def __init__(self, params: Mapping[str, Value]) -> None:
        self.retune(params)
        self.reset()

    def retune(self, params: Mapping[str, Value]) -> None:
        """Take the gains and constants from ``params``; the state (:meth:`reset`) is kept, so a
        gain set on a running drive applies from the next step on."""
        d = derive(params)
        r_m = d.pitch_radius_m
        ratio = float(params["reducer.ratio"])
        self._kp_per_s = float(params["master.position_gain_per_s"])
        self._kvff = float(params["master.velocity_ff"])
        self._motor_rad_per_m = ratio / r_m
        self._kv_Nms_per_rad = float(params["master.speed_gain_Nms_per_rad"])
        self._integral_step = float(params["control.period_s"]) / float(params["master.speed_integral_time_s"])
        self._accel_ff_Nm_per_m_s2 = float(params["master.accel_ff"]) * d.total_mass_kg * r_m / ratio
        self._dob_Nm_per_N = -r_m / ratio if params["master.dob_compensation"] else 0.0
        self._torque_limit_Nm = float(params["motor.torque_limit_Nm"])
        self._Nm_per_N = r_m / ratio

    def reset(self) -> None:
        """Clear the speed integral and the saturation flag (state at step 0)."""
        self._integral_rad_s = 0.0
        self.saturated = False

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
        v_cmd_m_s = self._kp_per_s * (ref.position_m - scale_position_m) + self._kvff * ref.velocity_m_s
        speed_error_rad_s = v_cmd_m_s * self._motor_rad_per_m - motor_speed_rad_s
        raw_Nm = (
            self._kv_Nms_per_rad * (speed_error_rad_s + self._integral_rad_s)
            + self._accel_ff_Nm_per_m_s2 * ref.accel_m_s2
            + self._dob_Nm_per_N * dob_estimate_N
            + self._Nm_per_N * preload_N
        )
        limit = self._torque_limit_Nm
        torque_Nm = min(max(raw_Nm, -limit), limit)
        self.saturated = torque_Nm != raw_Nm
        if may_integrate(raw_Nm, limit, speed_error_rad_s):
            self._integral_rad_s += self._integral_step * speed_error_rad_s
        return torque_Nm
