"""Layout of the arrays the plant kernels take: the 10 states, the flat parameter array, the RK4 work array.

Plain constants without imports: the compiled kernels (:mod:`ck_plant_pkg.dynamics`, built into
the extension ``ck_plant_pkg._kernels``) and the run-time plant (:mod:`ck_plant_pkg.plant`, which
runs without numba) index the same arrays with them.
"""

from __future__ import annotations

STATE_NAMES: tuple[str, ...] = (
    "master_angle_rad",
    "master_speed_rad_s",
    "slave_angle_rad",
    "slave_speed_rad_s",
    "carriage_position_m",
    "carriage_velocity_m_s",
    "master_torque_Nm",
    "master_torque_rate_Nm_s",
    "slave_torque_Nm",
    "slave_torque_rate_Nm_s",
)
N_STATES = len(STATE_NAMES)
(Y_THETA_M, Y_OMEGA_M, Y_THETA_S, Y_OMEGA_S, Y_X, Y_V, Y_TAU_M, Y_DTAU_M, Y_TAU_S, Y_DTAU_S) = range(N_STATES)

# Parameter array layout (values: ck_plant_pkg.parameters.parameter_array).
P_LEVER_M_PER_RAD = 0  # r / i: pitch-line travel per motor radian
P_EFFICIENCY = 1
P_MOTOR_INERTIA_KGM2 = 2
P_MOTOR_VISCOUS_NMS = 3
P_TORQUE_LIMIT_NM = 4
P_SERVO_OMEGA_RAD_S = 5
P_SERVO_ZETA = 6
P_SERIES_COMPLIANCE_M_PER_N = 7  # 1/k_red + 1/k_rack
P_HALF_GAP_M = 8
P_BRANCH_DAMPING_NS_PER_M = 9
P_PITCH_M = 10
P_SINGLE_PAIR_N_PER_M = 11
P_DOUBLE_PAIR_N_PER_M = 12
P_DOUBLE_SHARE = 13
P_MESH_MODEL = 14  # a MODEL_CODES value
P_HARMONICS = 15
P_PITCH_ERROR_AMPLITUDE_M = 16
P_CUMULATIVE_PITCH_ERROR = 17
P_SLAVE_OFFSET_M = 18
P_CARRIAGE_MASS_KG = 19
P_COULOMB_N = 20
P_BREAKAWAY_N = 21
P_BREAKAWAY_VELOCITY_M_S = 22
P_GUIDE_VISCOUS_NS_PER_M = 23
P_DUAL = 24
P_STATE_LIMIT_M = 25
P_LOSS_SPEED_RAD_S = 26
P_ANGLE_LIMIT_RAD = 27
N_PARAMETERS = 28

MODEL_CODES: dict[str, int] = {"rectangular": 0, "fourier": 1, "mean": 2}
"""Integer code of each ``gear.stiffness_model`` value, as the compiled kernels take it."""

WORK_SHAPE = (3, N_STATES)  # RK4 work array rows: stage state, stage rate, weighted rate sum
