"""The drive plant: state, equilibrium reset, one control period of integration, published outputs.

:class:`DrivePlant` wraps the kernels of :mod:`ck_plant_pkg.dynamics`, compiled ahead of time
into the extension ``ck_plant_pkg._kernels`` (:mod:`ck_plant_pkg.kernels`): a plant runs without
numba. The state is at ``t_k = k * control.period_s``; :meth:`DrivePlant.advance` integrates
``[t_k, t_{k+1}]`` with the torque commands and the cutting force of step ``k`` held, and checks
the result.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from ck_contract.errors import SimulationDiverged
from ck_contract.timebase import time_s
from ck_plant_pkg import kernels, layout
from ck_plant_pkg.error_sources import elastic_error_m, quantise_m, temperature_rise_K, thermal_error_m
from ck_plant_pkg.layout import STATE_NAMES
from ck_plant_pkg.parameters import parameter_array
from ck_plant_pkg.sensors import BedThermometer, ScaleError
from ck_plant_pkg.setpoint_filter import SetpointFilter

__all__ = ["STATE_NAMES", "DrivePlant", "PlantOutputs"]

_kernels = kernels.load()


class PlantOutputs(NamedTuple):
    """Everything the plant publishes at step ``k`` (SI; forces on the carriage along +x).

    A named tuple: built once per step, it costs a fifth of a frozen dataclass.
    """

    t_s: float
    master_angle_rad: float
    master_speed_rad_s: float
    master_torque_Nm: float
    slave_angle_rad: float
    slave_speed_rad_s: float
    slave_torque_Nm: float
    carriage_position_m: float
    carriage_velocity_m_s: float
    scale_position_m: float
    master_mesh_force_N: float
    slave_mesh_force_N: float
    friction_force_N: float
    thermal_error_m: float
    geometric_error_m: float
    elastic_error_m: float
    scale_quantisation_m: float
    scale_grade_m: float
    scale_interpolation_m: float
    scale_noise_m: float
    bed_temperature_C: float
    bed_temperature_variance_K2: float


class DrivePlant:
    """Dual-motor (or single-motor baseline) rack-and-pinion feed drive.

    Parameters
    ----------
    params : validated flat parameter set (``ck_contract.params.load``).

    Attributes
    ----------
    state : the 10 states (:data:`STATE_NAMES`), at step :attr:`step`.
    step : index ``k`` of the step the state belongs to.
    """

    def __init__(self, params: Mapping[str, float | int | str | bool]) -> None:
        self._p = parameter_array(params)
        self._period_s = float(params["control.period_s"])
        self._substeps = int(params["plant.substeps"])
        self._dual = params["control.drive"] == "dual"
        self._thermal = (
            float(params["thermal.expansion_per_K"]),
            float(params["thermal.reference_position_m"]),
            float(params["thermal.temperature_rise_K"]),
            float(params["thermal.rise_time_s"]),
        )
        self._structure_N_per_m = float(params["carriage.structure_stiffness_N_per_m"])
        self._resolution_m = float(params["scale.resolution_m"])
        seed = int(params["plant.seed"])
        self._scale_error = ScaleError(
            float(params["scale.accuracy_grade_m"]), float(params["scale.signal_period_m"]),
            float(params["scale.interpolation_error_m"]), float(params["scale.noise_m"]), seed,
            float(params["thermal.reference_position_m"]),
        )
        self._initial_C = float(params["thermal.initial_temperature_C"])
        self._thermometer = BedThermometer(
            float(params["thermal.sensor_time_constant_s"]), float(params["thermal.sensor_noise_K"]),
            float(params["thermal.sensor_resolution_K"]), seed, self._period_s,
        )
        self._setpoint_filter = SetpointFilter.from_params(params)  # None: off
        self._work = np.zeros(layout.WORK_SHAPE)
        self.state = np.zeros(layout.N_STATES)
        self.step = 0
        self._cutting_force_N = 0.0
        self.reset()

    @property
    def parameters(self) -> np.ndarray:
        """A copy of the flat kernel parameter array (layout ``ck_plant_pkg.layout.P_*``)."""
        return self._p.copy()

    def reset(self, x0_m: float = 0.0, master_preload_N: float = 0.0) -> None:
        """Static equilibrium at carriage position ``x0_m`` (m), step 0, no cutting force.

        The master branch pushes the carriage with ``+master_preload_N`` and the slave branch with
        ``-master_preload_N (1 + e'_m) / (1 + e'_s)`` (the pitch-error transmissions, equal to 1
        without pitch error), so the carriage forces balance exactly; each contact is closed beyond
        half the gap by ``F / k_b``. The air-gap torques are the matching holding torques
        ``F (r/i)`` (no meshing loss at standstill, :func:`dynamics.motor_load_torque_Nm`), so
        constant commands equal to them keep the plant at rest (the state is computed by
        :func:`dynamics.rest_state`).
        """
        x0_m = float(x0_m)
        master_preload_N = float(master_preload_N)
        if not master_preload_N >= 0.0:
            raise ValueError(f"master_preload_N = {master_preload_N!r}; allowed: >= 0 N")
        if not self._dual and master_preload_N != 0.0:
            raise ValueError(
                f"master_preload_N = {master_preload_N!r} with control.drive = 'single'; allowed: 0 "
                "(a single drive has no slave to preload against)"
            )
        p = self._p
        limit_N = p[layout.P_TORQUE_LIMIT_NM] / p[layout.P_LEVER_M_PER_RAD]
        if master_preload_N > limit_N:
            raise ValueError(
                f"master_preload_N = {master_preload_N!r} needs more than motor.torque_limit_Nm to hold; "
                f"allowed: <= {limit_N:.0f} N"
            )
        _kernels.rest_state(self.state, x0_m, master_preload_N, p)
        if self._setpoint_filter is not None:  # at rest on the holding torque the command then equals
            self._setpoint_filter.reset(float(self.state[layout.Y_TAU_M]))
        self.step = 0
        self._cutting_force_N = 0.0
        self._thermometer.reset(self.bed_temperature_C(0.0))

    def bed_temperature_C(self, t_s: float) -> float:
        """The bed's (and the scale's) temperature (°C) at ``t_s``: the initial one plus the thermal rise."""
        return self._initial_C + temperature_rise_K(t_s, self._thermal[2], self._thermal[3])

    def _check_step(self, k: int) -> None:
        if k != self.step:
            raise ValueError(f"step k = {k!r} but the plant state is at step {self.step}; allowed: k = {self.step}")

    def advance(self, master_torque_cmd_Nm: float, slave_torque_cmd_Nm: float, cutting_force_N: float, k: int) -> None:
        """Integrate ``[t_k, t_{k+1}]`` with the torque commands (Nm) and cutting force (N) held,
        the master's through the drive's current-setpoint filter when one is set
        (:mod:`ck_plant_pkg.setpoint_filter`).

        The slave command is ignored by a single drive. Raises :class:`SimulationDiverged`
        when a state becomes NaN/Inf or a position leaves ``protection.state_limit_m``.
        """
        self._check_step(k)
        master_Nm = float(master_torque_cmd_Nm)
        if self._setpoint_filter is not None:  # the drive's current-setpoint filter
            master_Nm = self._setpoint_filter.step(master_Nm)
        bad = _kernels.rk4_advance(
            self.state, master_Nm, float(slave_torque_cmd_Nm), float(cutting_force_N),
            self._p, self._period_s, self._substeps, self._work,
        )
        self._thermometer.advance(self.bed_temperature_C(time_s(k, self._period_s)))
        self.step = k + 1
        self._cutting_force_N = float(cutting_force_N)
        if bad >= 0:
            raise SimulationDiverged(
                f"plant state {STATE_NAMES[bad]!r} = {float(self.state[bad])!r} after step k = {k} "
                f"(t = {time_s(k + 1, self._period_s):.6g} s): {self._limit_text(bad)}; inputs were master "
                f"{master_torque_cmd_Nm!r} Nm, slave {slave_torque_cmd_Nm!r} Nm, cutting force {cutting_force_N!r} N"
            )

    def _limit_text(self, index: int) -> str:
        """What state ``index`` is held to, with the limit's name and unit."""
        if index == layout.Y_X:
            return f"not finite or beyond protection.state_limit_m = {self._p[layout.P_STATE_LIMIT_M]:g} m"
        if index in (layout.Y_THETA_M, layout.Y_THETA_S):
            return f"not finite or beyond protection.angle_limit_rad = {self._p[layout.P_ANGLE_LIMIT_RAD]:g} rad"
        return "not finite"

    def outputs(self, k: int) -> PlantOutputs:
        """Outputs at step ``k`` (the current state), with the elastic error of the last cutting force."""
        self._check_step(k)
        y = self.state.tolist()
        t_s = time_s(k, self._period_s)
        x_m = y[layout.Y_X]
        master_N, slave_N, friction_N, geometric_m = _kernels.output_forces(self.state, self._p)
        thermal_m = thermal_error_m(x_m, t_s, *self._thermal)
        elastic_m = elastic_error_m(self._cutting_force_N, self._structure_N_per_m)
        scale_error = self._scale_error
        grade_m = scale_error.grade_m(x_m)
        interpolation_m = scale_error.interpolation_m(x_m)
        noise_m = scale_error.noise_m(k)
        # The scale grows with the bed and adds its own error; the tool-side deflection it does not see.
        unquantised_m = x_m - thermal_m + grade_m + interpolation_m + noise_m
        scale_m = quantise_m(unquantised_m, self._resolution_m)
        return PlantOutputs(  # positional, in field order: keywords would double the cost of the call
            t_s,
            y[layout.Y_THETA_M],  # master_angle_rad
            y[layout.Y_OMEGA_M],  # master_speed_rad_s
            y[layout.Y_TAU_M],  # master_torque_Nm
            y[layout.Y_THETA_S],  # slave_angle_rad
            y[layout.Y_OMEGA_S],  # slave_speed_rad_s
            y[layout.Y_TAU_S],  # slave_torque_Nm
            x_m,  # carriage_position_m
            y[layout.Y_V],  # carriage_velocity_m_s
            scale_m,  # scale_position_m
            master_N,  # master_mesh_force_N
            slave_N,  # slave_mesh_force_N
            friction_N,  # friction_force_N
            thermal_m,  # thermal_error_m
            geometric_m,  # geometric_error_m
            elastic_m,  # elastic_error_m
            scale_m - unquantised_m,  # scale_quantisation_m
            grade_m,  # scale_grade_m
            interpolation_m,  # scale_interpolation_m
            noise_m,  # scale_noise_m
            self._thermometer.reading_C(k),  # bed_temperature_C
            self._thermometer.variance_K2,  # bed_temperature_variance_K2
        )

    def energy_J(self) -> dict[str, float]:
        """Mechanical energy (J): ``kinetic`` (motors + carriage), ``spring`` (branch contacts), ``total``."""
        y = self.state
        p = self._p
        inertia = p[layout.P_MOTOR_INERTIA_KGM2]
        kinetic = 0.5 * (
            inertia * (y[layout.Y_OMEGA_M] ** 2 + y[layout.Y_OMEGA_S] ** 2)
            + p[layout.P_CARRIAGE_MASS_KG] * y[layout.Y_V] ** 2
        )
        spring = _kernels.branch_spring_energy_J(y[layout.Y_THETA_M], y[layout.Y_X], 0.0, p)
        if self._dual:
            spring += _kernels.branch_spring_energy_J(y[layout.Y_THETA_S], y[layout.Y_X], p[layout.P_SLAVE_OFFSET_M], p)
        return {"kinetic": float(kinetic), "spring": float(spring), "total": float(kinetic + spring)}
