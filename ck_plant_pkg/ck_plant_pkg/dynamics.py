"""Right-hand side and fixed-step RK4 integrator of the 10-state drive model (compiled kernels).

State ``y`` (docs/architecture.md): master motor angle and speed, slave motor angle and speed,
carriage position and velocity, master and slave air-gap torque with their rates. Equations:

- servo: ``tau'' = w_n^2 (sat(tau_cmd) - tau) - 2 zeta w_n tau'``;
- branch ``b`` deflection at the pitch line: ``delta_b = (r/i) theta_b - x - e_pitch(x + s_b)``,
  stiffness ``k_b = 1 / (1/k_red + 1/k_mesh(x + s_b) + 1/k_rack)``, force ``F_b`` by the
  ElastoBacklash law with damping ``c_b`` on ``d(delta_b)/dt``;
- motor: ``J omega_b' = tau_b - c_m omega_b - load_b``, ``load_b = F_b (r/i) / eta`` when the motor
  drives (``F_b omega_b >= 0``), ``F_b (r/i) eta`` when it is driven (see
  :func:`motor_load_torque_Nm` for the regularisation at standstill);
- carriage: ``M v' = sum_b F_b (1 + e_pitch'(x + s_b)) + F_friction(v) + F_cut``;
- single drive (``control.drive: single``): the slave branch is absent and its states stay 0.

The factor ``1 + e_pitch'`` is the local transmission ratio of a rack whose flanks are displaced
by ``e_pitch(x)``: it is the virtual-work partner of the ``-e_pitch(x)`` term in ``delta_b``, so
with damping, friction and losses off the model conserves energy exactly.

All parameters travel in one flat float64 array built once by
:func:`ck_plant_pkg.parameters.parameter_array`; the ``P_*`` constants of :mod:`ck_plant_pkg.layout`
index it and its ``Y_*`` constants index the state. Kernels run with ``fastmath`` off, so results
are bit-for-bit deterministic, and with ``error_model="numpy"`` (a division by zero gives inf/nan,
caught by :func:`first_invalid_state`, instead of raising). The small helpers that take the
parameter array are inlined (``inline="always"``) so that the array is not reference-counted at
every call of the right-hand side.

The kernels the plant calls at run time (:func:`rk4_advance`, :func:`output_forces`,
:func:`rest_state`, :func:`branch_spring_energy_J`) are compiled ahead of time from these
functions into the extension module ``ck_plant_pkg._kernels`` when the package is installed
(:mod:`ck_plant_pkg.aot`), so a running plant does not import numba; the JIT dispatchers here
serve that build and the tests. The JIT code is cached (``cache=True``); numba keys each cache
entry on its own source file only, so after editing a helper module (backlash, friction,
mesh_stiffness, pitch_error) delete the package's ``__pycache__/*.nbi`` and ``*.nbc`` files, or
the JIT kernels here keep the old helper (the extension build compiles from the sources).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ck_plant_pkg.backlash import contact_force_N, spring_energy_J
from ck_plant_pkg.friction import friction_force_N
from ck_plant_pkg.layout import (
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
    Y_DTAU_M,
    Y_DTAU_S,
    Y_OMEGA_M,
    Y_OMEGA_S,
    Y_TAU_M,
    Y_TAU_S,
    Y_THETA_M,
    Y_THETA_S,
    Y_V,
    Y_X,
)
from ck_plant_pkg.mesh_stiffness import mesh_stiffness_N_per_m
from ck_plant_pkg.pitch_error import pitch_error_m


@njit(cache=True, error_model="numpy", inline="always")
def branch_stiffness_N_per_m(x_m: float, offset_m: float, p: np.ndarray) -> float:
    """Series stiffness (N/m) of a branch whose pinion sits at ``x_m + offset_m`` on the rack."""
    k_mesh = mesh_stiffness_N_per_m(
        x_m + offset_m, p[P_PITCH_M], p[P_SINGLE_PAIR_N_PER_M], p[P_DOUBLE_PAIR_N_PER_M], p[P_DOUBLE_SHARE],
        int(p[P_MESH_MODEL]), int(p[P_HARMONICS]),
    )
    return 1.0 / (p[P_SERIES_COMPLIANCE_M_PER_N] + 1.0 / k_mesh)


@njit(cache=True, error_model="numpy", inline="always")
def rack_offset_m(x_m: float, offset_m: float, p: np.ndarray) -> tuple[float, float]:
    """Rack pitch error (m) under a pinion at ``x_m + offset_m`` and the transmission ``1 + e_pitch'`` (-)."""
    error_m, slope = pitch_error_m(
        x_m + offset_m, p[P_PITCH_M], p[P_PITCH_ERROR_AMPLITUDE_M], p[P_CUMULATIVE_PITCH_ERROR]
    )
    return error_m, 1.0 + slope


@njit(cache=True, error_model="numpy", inline="always")
def branch_deflection_m(
    theta_rad: float, omega_rad_s: float, x_m: float, v_m_s: float, offset_m: float, p: np.ndarray
) -> tuple[float, float, float]:
    """Branch deflection (m), its rate (m/s) and the transmission ``1 + e_pitch'`` (-)."""
    error_m, transmission = rack_offset_m(x_m, offset_m, p)
    lever = p[P_LEVER_M_PER_RAD]
    return lever * theta_rad - x_m - error_m, lever * omega_rad_s - v_m_s * transmission, transmission


@njit(cache=True, error_model="numpy", inline="always")
def branch_force_N(
    theta_rad: float, omega_rad_s: float, x_m: float, v_m_s: float, offset_m: float, p: np.ndarray
) -> tuple[float, float]:
    """Mesh force of a branch on the carriage along +x (N) and the transmission ``1 + e_pitch'`` (-)."""
    deflection_m, rate_m_s, transmission = branch_deflection_m(theta_rad, omega_rad_s, x_m, v_m_s, offset_m, p)
    stiffness = branch_stiffness_N_per_m(x_m, offset_m, p)
    force_N = contact_force_N(deflection_m, rate_m_s, p[P_HALF_GAP_M], stiffness, p[P_BRANCH_DAMPING_NS_PER_M])
    return force_N, transmission


@njit(cache=True, error_model="numpy")
def branch_spring_energy_J(theta_rad: float, x_m: float, offset_m: float, p: np.ndarray) -> float:
    """Elastic energy (J) stored in a branch: zero while its deflection is inside the gap."""
    deflection_m, _, _ = branch_deflection_m(theta_rad, 0.0, x_m, 0.0, offset_m, p)
    return spring_energy_J(deflection_m, p[P_HALF_GAP_M], branch_stiffness_N_per_m(x_m, offset_m, p))


@njit(cache=True, error_model="numpy", inline="always")
def motor_load_torque_Nm(force_N: float, omega_rad_s: float, p: np.ndarray) -> float:
    """Load torque (Nm) of a branch force on its motor, with the reducer's meshing loss.

    Written as the ideal torque ``F (r/i)`` plus a loss torque that always opposes the motor speed:

        load = F (r/i) + |F (r/i)| * c * tanh(omega / omega_loss),
        c = 1/eta - 1 when the motor drives (F omega >= 0),  c = 1 - eta when it is driven.

    For ``|omega| >> omega_loss`` this is ``F (r/i) / eta`` driving and ``F (r/i) eta`` driven. The
    ``tanh`` replaces the sign of the speed like the Coulomb term of the guide friction (``omega_loss``
    is ``v_Coul`` at the pitch line): the law is continuous and passive, a standstill holds with the
    ideal torque ``F (r/i)``, and an explicit integrator does not chatter (ratchet) at zero speed.
    """
    torque_Nm = force_N * p[P_LEVER_M_PER_RAD]
    efficiency = p[P_EFFICIENCY]
    loss_share = 1.0 / efficiency - 1.0 if force_N * omega_rad_s >= 0.0 else 1.0 - efficiency
    return torque_Nm + abs(torque_Nm) * loss_share * math.tanh(omega_rad_s / p[P_LOSS_SPEED_RAD_S])


@njit(cache=True, error_model="numpy", inline="always")
def servo_torque_accel_Nm_s2(torque_Nm: float, rate_Nm_s: float, command_Nm: float, p: np.ndarray) -> float:
    """Second derivative (Nm/s^2) of the air-gap torque: second-order lag to the saturated command."""
    limit_Nm = p[P_TORQUE_LIMIT_NM]
    target_Nm = command_Nm
    if target_Nm > limit_Nm:
        target_Nm = limit_Nm
    elif target_Nm < -limit_Nm:
        target_Nm = -limit_Nm
    omega_n = p[P_SERVO_OMEGA_RAD_S]
    return omega_n * omega_n * (target_Nm - torque_Nm) - 2.0 * p[P_SERVO_ZETA] * omega_n * rate_Nm_s


@njit(cache=True, error_model="numpy", inline="always")
def carriage_friction_N(v_m_s: float, p: np.ndarray) -> float:
    """Guide friction force on the carriage along +x (N)."""
    return friction_force_N(
        v_m_s, p[P_COULOMB_N], p[P_BREAKAWAY_N], p[P_BREAKAWAY_VELOCITY_M_S], p[P_GUIDE_VISCOUS_NS_PER_M]
    )


@njit(cache=True, error_model="numpy")
def mesh_forces_N(y: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Master and slave mesh forces on the carriage along +x (N); the slave's is 0 in a single drive."""
    master_N, _ = branch_force_N(y[Y_THETA_M], y[Y_OMEGA_M], y[Y_X], y[Y_V], 0.0, p)
    if p[P_DUAL] == 0.0:
        return master_N, 0.0
    slave_N, _ = branch_force_N(y[Y_THETA_S], y[Y_OMEGA_S], y[Y_X], y[Y_V], p[P_SLAVE_OFFSET_M], p)
    return master_N, slave_N


@njit(cache=True, error_model="numpy")
def output_forces(y: np.ndarray, p: np.ndarray) -> tuple[float, float, float, float]:
    """What the plant publishes of state ``y`` besides the states: master and slave mesh forces (N,
    :func:`mesh_forces_N`), guide friction (N, :func:`carriage_friction_N`) and the rack pitch
    error under the master pinion (m, :func:`rack_offset_m`), in one call from Python."""
    master_N, slave_N = mesh_forces_N(y, p)
    return master_N, slave_N, carriage_friction_N(y[Y_V], p), rack_offset_m(y[Y_X], 0.0, p)[0]


@njit(cache=True, error_model="numpy")
def derivatives(
    y: np.ndarray, master_cmd_Nm: float, slave_cmd_Nm: float, cutting_force_N: float, p: np.ndarray, dydt: np.ndarray
) -> None:
    """Write ``dy/dt`` of the 10-state model into ``dydt`` for held inputs (torque commands in Nm, force in N)."""
    inertia = p[P_MOTOR_INERTIA_KGM2]
    viscous = p[P_MOTOR_VISCOUS_NMS]
    x_m = y[Y_X]
    v_m_s = y[Y_V]

    master_N, master_gain = branch_force_N(y[Y_THETA_M], y[Y_OMEGA_M], x_m, v_m_s, 0.0, p)
    load_Nm = motor_load_torque_Nm(master_N, y[Y_OMEGA_M], p)
    dydt[Y_THETA_M] = y[Y_OMEGA_M]
    dydt[Y_OMEGA_M] = (y[Y_TAU_M] - viscous * y[Y_OMEGA_M] - load_Nm) / inertia
    dydt[Y_TAU_M] = y[Y_DTAU_M]
    dydt[Y_DTAU_M] = servo_torque_accel_Nm_s2(y[Y_TAU_M], y[Y_DTAU_M], master_cmd_Nm, p)
    carriage_N = master_N * master_gain + carriage_friction_N(v_m_s, p) + cutting_force_N

    if p[P_DUAL] != 0.0:
        slave_N, slave_gain = branch_force_N(y[Y_THETA_S], y[Y_OMEGA_S], x_m, v_m_s, p[P_SLAVE_OFFSET_M], p)
        load_Nm = motor_load_torque_Nm(slave_N, y[Y_OMEGA_S], p)
        dydt[Y_THETA_S] = y[Y_OMEGA_S]
        dydt[Y_OMEGA_S] = (y[Y_TAU_S] - viscous * y[Y_OMEGA_S] - load_Nm) / inertia
        dydt[Y_TAU_S] = y[Y_DTAU_S]
        dydt[Y_DTAU_S] = servo_torque_accel_Nm_s2(y[Y_TAU_S], y[Y_DTAU_S], slave_cmd_Nm, p)
        carriage_N += slave_N * slave_gain
    else:
        dydt[Y_THETA_S] = 0.0
        dydt[Y_OMEGA_S] = 0.0
        dydt[Y_TAU_S] = 0.0
        dydt[Y_DTAU_S] = 0.0

    dydt[Y_X] = v_m_s
    dydt[Y_V] = carriage_N / p[P_CARRIAGE_MASS_KG]


@njit(cache=True, error_model="numpy", inline="always")
def branch_at_rest(x_m: float, offset_m: float, force_N: float, side: float, p: np.ndarray) -> tuple[float, float]:
    """Motor angle (rad) giving the branch force ``force_N`` (N) at rest, and its holding torque (Nm).

    The pinion sits at ``x_m + offset_m`` (m); ``side`` (+1 or -1) is the flank in contact: the
    deflection is ``side b/2 + F / k_b``. The holding torque is ``F (r/i)``: no meshing loss at
    standstill (:func:`motor_load_torque_Nm`).
    """
    error_m, _ = rack_offset_m(x_m, offset_m, p)
    stiffness = branch_stiffness_N_per_m(x_m, offset_m, p)
    deflection_m = side * p[P_HALF_GAP_M] + force_N / stiffness
    angle_rad = (x_m + error_m + deflection_m) / p[P_LEVER_M_PER_RAD]
    return angle_rad, motor_load_torque_Nm(force_N, 0.0, p)


@njit(cache=True, error_model="numpy")
def rest_state(y: np.ndarray, x0_m: float, master_preload_N: float, p: np.ndarray) -> None:
    """Write into ``y`` the static equilibrium at carriage position ``x0_m`` (m) with a preload (N).

    The master branch pushes the carriage with ``+master_preload_N`` on its + flank and, in a dual
    drive, the slave branch with ``-master_preload_N (1 + e'_m) / (1 + e'_s)`` on its - flank (the
    pitch-error transmissions), so the carriage forces balance exactly; the air-gap torques are
    the holding torques (:func:`branch_at_rest`), every speed and torque rate is 0.
    """
    y[:] = 0.0
    y[Y_X] = x0_m
    y[Y_THETA_M], y[Y_TAU_M] = branch_at_rest(x0_m, 0.0, master_preload_N, 1.0, p)
    if p[P_DUAL] != 0.0:
        _, master_gain = rack_offset_m(x0_m, 0.0, p)
        _, slave_gain = rack_offset_m(x0_m, p[P_SLAVE_OFFSET_M], p)
        slave_N = -master_preload_N * master_gain / slave_gain
        y[Y_THETA_S], y[Y_TAU_S] = branch_at_rest(x0_m, p[P_SLAVE_OFFSET_M], slave_N, -1.0, p)


@njit(cache=True, error_model="numpy")
def first_invalid_state(y: np.ndarray, p: np.ndarray) -> int:
    """Index of the first state that is not finite, or beyond its limit; -1 if none.

    The carriage position (m) is held to the state limit, the motor angles (rad) to the angle limit.
    """
    for index in range(y.shape[0]):
        if not math.isfinite(y[index]):
            return index
    if abs(y[Y_X]) >= p[P_STATE_LIMIT_M]:
        return Y_X
    angle_limit_rad = p[P_ANGLE_LIMIT_RAD]
    if abs(y[Y_THETA_M]) >= angle_limit_rad:
        return Y_THETA_M
    if abs(y[Y_THETA_S]) >= angle_limit_rad:
        return Y_THETA_S
    return -1


RK4_STAGE_STEP = (0.5, 0.5, 1.0, 0.0)  # stage s + 1 starts at y + RK4_STAGE_STEP[s] dt k_s
RK4_WEIGHT = (1.0, 2.0, 2.0, 1.0)  # y_next = y + dt / 6 sum_s RK4_WEIGHT[s] k_s


@njit(cache=True, error_model="numpy")
def rk4_advance(
    y: np.ndarray,
    master_cmd_Nm: float,
    slave_cmd_Nm: float,
    cutting_force_N: float,
    p: np.ndarray,
    period_s: float,
    substeps: int,
    work: np.ndarray,
) -> int:
    """Integrate ``y`` in place over one control period with inputs held, by ``substeps`` classic RK4 steps.

    ``work`` is a preallocated :data:`~ck_plant_pkg.layout.WORK_SHAPE` array. The four stages run in one loop around a
    single call of :func:`derivatives`. Returns :func:`first_invalid_state` of the result.
    """
    dt_s = period_s / substeps
    n = y.shape[0]
    stage = work[0]
    rate = work[1]
    total = work[2]
    for _ in range(substeps):
        for i in range(n):
            stage[i] = y[i]
            total[i] = 0.0
        for s in range(4):
            derivatives(stage, master_cmd_Nm, slave_cmd_Nm, cutting_force_N, p, rate)
            step_s = RK4_STAGE_STEP[s] * dt_s
            weight = RK4_WEIGHT[s]
            for i in range(n):
                total[i] += weight * rate[i]
                stage[i] = y[i] + step_s * rate[i]
        for i in range(n):
            y[i] += dt_s / 6.0 * total[i]
    return first_invalid_state(y, p)
