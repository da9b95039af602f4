"""Linear state-space model of the drive plant (mechanics + servo torque lags), and its ZOH sample.

Linearised about a steady feed with the preload on: backlash closed (``lumped.lumped_model``,
mean mesh stiffness), Coulomb/Stribeck friction a constant force (|v| ≫ breakaway velocity) so
only the viscous guide term stays, servo drive ``τ̈ = ω_n² (τ_cmd − τ) − 2 ζ ω_n τ̇``, torque
saturation inactive. Reducer efficiency: ``feed_sign = 0`` neglects it (η = 1, the model used for
tuning, as the sign of the loss flips with every reversal); ``±1`` applies it for a steady feed in
±x, where the branch whose mesh force pushes along the motion drives (load F r/(i η)) and the other
is driven (load F r η / i); the preload sets the signs (master F > 0 > slave F).

Signals (SI): inputs ``tau_m_cmd``, ``tau_s_cmd`` (Nm, dual only), ``f_dist`` (N on the carriage);
outputs ``x`` (m), ``w_m``, ``w_s`` (rad/s, motor shaft), ``F_m``, ``F_s`` (N, mesh force on the
carriage including the branch damping). Coordinates are pitch-line translations q = r θ / i.
"""

from __future__ import annotations

from collections.abc import Mapping

import control
import numpy as np

from ck_contract.derived import derive
from ck_plant_pkg.lumped import lumped_model

MOTOR_SIGNALS = (("tau_m_cmd", "w_m", "F_m"), ("tau_s_cmd", "w_s", "F_s"))


def plant_ss(p: Mapping[str, float | int | str | bool], feed_sign: int = 0) -> control.StateSpace:
    """Continuous-time plant from torque commands and carriage force to position, speeds, mesh forces."""
    d = derive(p)
    model = lumped_model(p)
    n = len(model.dof_names)  # motors first, carriage last
    n_mot = n - 1
    ratio_per_m = float(p["reducer.ratio"]) / d.pitch_radius_m  # i / r, rad/m
    eta = float(p["reducer.efficiency"])
    reaction = [1.0] * n_mot
    if feed_sign:
        # the master's mesh force is positive, the slave's negative (preload)
        reaction = [1.0 / eta if feed_sign > 0 else eta, eta if feed_sign > 0 else 1.0 / eta][:n_mot]
    # the reducer passes each branch force to its motor scaled by the efficiency factor
    scale = np.diag([*reaction, 1.0])
    viscous = [float(p["motor.viscous_Nms_per_rad"]) * ratio_per_m**2] * n_mot + [float(p["friction.viscous_Ns_per_m"])]
    k = scale @ model.stiffness_N_per_m
    c = scale @ model.damping_Ns_per_m + np.diag(viscous)
    m_inv = np.linalg.inv(model.mass_kg)
    wn = 2.0 * np.pi * float(p["servo.natural_freq_Hz"])
    zeta = float(p["servo.damping_ratio"])
    n_x = 2 * n + 2 * n_mot
    a = np.zeros((n_x, n_x))
    b = np.zeros((n_x, n_mot + 1))
    a[:n, n:2 * n] = np.eye(n)
    a[n:2 * n, :n] = -m_inv @ k
    a[n:2 * n, n:2 * n] = -m_inv @ c
    b[2 * n - 1, n_mot] = 1.0 / model.mass_kg[-1, -1]
    for j in range(n_mot):
        s = 2 * n + 2 * j  # servo states: torque, torque rate
        a[s, s + 1] = 1.0
        a[s + 1, s] = -wn**2
        a[s + 1, s + 1] = -2.0 * zeta * wn
        b[s + 1, j] = wn**2
        a[n + j, s] = ratio_per_m / model.mass_kg[j, j]  # torque -> pitch-line force i / r
    outputs = ["x"]
    rows = [np.eye(n_x)[n - 1]]
    for j in range(n_mot):
        rows.append(ratio_per_m * np.eye(n_x)[n + j])
        outputs.append(MOTOR_SIGNALS[j][1])
    for j in range(n_mot):
        branch = np.zeros(n_x)
        branch[j], branch[n - 1] = model.branch_stiffness_N_per_m, -model.branch_stiffness_N_per_m
        branch[n + j], branch[2 * n - 1] = d.branch_damping_Ns_per_m, -d.branch_damping_Ns_per_m
        rows.append(branch)
        outputs.append(MOTOR_SIGNALS[j][2])
    inputs = [MOTOR_SIGNALS[j][0] for j in range(n_mot)] + ["f_dist"]
    return control.ss(a, b, np.array(rows), np.zeros((len(rows), n_mot + 1)),
                      inputs=inputs, outputs=outputs, name="plant")


def sampled_plant(p: Mapping[str, float | int | str | bool], feed_sign: int = 0) -> control.StateSpace:
    """The plant sampled at ``control.period_s`` with its inputs held (exact ZOH discretisation)."""
    sys = plant_ss(p, feed_sign)
    return control.sample_system(sys, float(p["control.period_s"]), "zoh", name="plant_d",
                                 inputs=sys.input_labels, outputs=sys.output_labels)
