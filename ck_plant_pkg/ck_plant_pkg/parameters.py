"""The flat float64 parameter array of the plant kernels from a validated parameter set.

Layout: :mod:`ck_plant_pkg.layout`. Built once per plant in plain Python (numpy and the derived
quantities of :mod:`ck_contract.derived`), so the run-time plant builds it without numba.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ck_contract.derived import derive
from ck_plant_pkg.friction_levels import COULOMB_VELOCITY_SHARE, breakaway_force_N, coulomb_force_N
from ck_plant_pkg.layout import (
    MODEL_CODES,
    N_PARAMETERS,
    P_ANGLE_LIMIT_RAD,
    P_BRANCH_DAMPING_NS_PER_M,
    P_BREAKAWAY_N,
    P_BREAKAWAY_VELOCITY_M_S,
    P_CARRIAGE_MASS_KG,
    P_COULOMB_N,
    P_CUMULATIVE_PITCH_ERROR,
    P_DOUBLE_PAIR_N_PER_M,
    P_DOUBLE_SHARE,
    P_DUAL,
    P_EFFICIENCY,
    P_GUIDE_VISCOUS_NS_PER_M,
    P_HALF_GAP_M,
    P_HARMONICS,
    P_LEVER_M_PER_RAD,
    P_LOSS_SPEED_RAD_S,
    P_MESH_MODEL,
    P_MOTOR_INERTIA_KGM2,
    P_MOTOR_VISCOUS_NMS,
    P_PITCH_ERROR_AMPLITUDE_M,
    P_PITCH_M,
    P_SERIES_COMPLIANCE_M_PER_N,
    P_SERVO_OMEGA_RAD_S,
    P_SERVO_ZETA,
    P_SINGLE_PAIR_N_PER_M,
    P_SLAVE_OFFSET_M,
    P_STATE_LIMIT_M,
    P_TORQUE_LIMIT_NM,
)


def parameter_array(params: Mapping[str, float | int | str | bool]) -> np.ndarray:
    """Flat float64 parameter array of the kernels from a validated parameter set."""
    d = derive(params)
    ratio = float(params["reducer.ratio"])
    p = np.zeros(N_PARAMETERS)
    p[P_LEVER_M_PER_RAD] = d.pitch_radius_m / ratio
    p[P_EFFICIENCY] = float(params["reducer.efficiency"])
    p[P_MOTOR_INERTIA_KGM2] = float(params["motor.inertia_kgm2"])
    p[P_MOTOR_VISCOUS_NMS] = float(params["motor.viscous_Nms_per_rad"])
    p[P_TORQUE_LIMIT_NM] = float(params["motor.torque_limit_Nm"])
    p[P_SERVO_OMEGA_RAD_S] = 2.0 * math.pi * float(params["servo.natural_freq_Hz"])
    p[P_SERVO_ZETA] = float(params["servo.damping_ratio"])
    rack_N_per_m = float(params["rack.mount_stiffness_N_per_m"])
    p[P_SERIES_COMPLIANCE_M_PER_N] = 1.0 / d.reducer_stiffness_N_per_m + 1.0 / rack_N_per_m
    p[P_HALF_GAP_M] = 0.5 * d.total_backlash_m
    p[P_BRANCH_DAMPING_NS_PER_M] = d.branch_damping_Ns_per_m
    p[P_PITCH_M] = d.pitch_m
    p[P_SINGLE_PAIR_N_PER_M] = d.single_pair_stiffness_N_per_m
    p[P_DOUBLE_PAIR_N_PER_M] = d.double_pair_stiffness_N_per_m
    p[P_DOUBLE_SHARE] = d.contact_ratio - 1.0
    p[P_MESH_MODEL] = MODEL_CODES[str(params["gear.stiffness_model"])]
    p[P_HARMONICS] = int(params["gear.fourier_harmonics"])
    p[P_PITCH_ERROR_AMPLITUDE_M] = float(params["rack.pitch_error_amplitude_m"])
    p[P_CUMULATIVE_PITCH_ERROR] = float(params["rack.cumulative_pitch_error_m_per_m"])
    p[P_SLAVE_OFFSET_M] = float(params["gear.pinion_spacing_m"])
    p[P_CARRIAGE_MASS_KG] = float(params["carriage.mass_kg"])
    p[P_COULOMB_N] = coulomb_force_N(params)
    p[P_BREAKAWAY_N] = breakaway_force_N(params)
    p[P_BREAKAWAY_VELOCITY_M_S] = float(params["friction.breakaway_velocity_m_s"])
    p[P_GUIDE_VISCOUS_NS_PER_M] = float(params["friction.viscous_Ns_per_m"])
    p[P_DUAL] = 1.0 if params["control.drive"] == "dual" else 0.0
    p[P_STATE_LIMIT_M] = float(params["protection.state_limit_m"])
    p[P_ANGLE_LIMIT_RAD] = float(params["protection.angle_limit_rad"])
    loss_speed_m_s = COULOMB_VELOCITY_SHARE * float(params["friction.breakaway_velocity_m_s"])
    p[P_LOSS_SPEED_RAD_S] = loss_speed_m_s / p[P_LEVER_M_PER_RAD]
    return p
