"""Which parameters each node reads (the only ones it declares) and which it lets be set live.

Pure data. ``tests/unit/drive/test_node_parameters.py`` builds every node's core over the drive's
configurations and fails when a list misses a parameter the core reads or holds one it never reads.
The recorder declares every parameter: it records them all in the bag.
"""

from __future__ import annotations

from ck_contract import topics as t

LOCKSTEP: tuple[str, ...] = (
    "control.period_s", "lockstep.timeout_s", "lockstep.start_timeout_s", "run.scenario", "run.scenario_file",
)
"""What every lockstep node reads: the period, its timeouts and the scenario (its step count)."""

DRIVE_TRAIN: tuple[str, ...] = (
    "control.drive", "carriage.mass_kg", "motor.inertia_kgm2", "motor.torque_limit_Nm",
    "reducer.ratio", "reducer.efficiency", "reducer.stiffness_Nm_per_rad", "reducer.damping_ratio",
    "reducer.backlash_arcmin", "gear.module_m", "gear.teeth", "gear.pressure_angle_deg", "gear.face_width_m",
    "gear.helix_angle_deg", "gear.addendum_coef", "gear.single_pair_stiffness_N_per_mm_um", "gear.backlash_m",
    "rack.mount_stiffness_N_per_m",
)
"""What the derived quantities (``ck_contract.derived.derive``: pitch radius, masses, stiffnesses,
the motor's force limit) are computed from."""

PRELOAD_START: tuple[str, ...] = ("slave.preload_strategy", "slave.preload_fixed_N", "slave.preload_min_N")
"""What the preload the run starts with is computed from (``derived.initial_preload_N``)."""

PACING: tuple[str, ...] = ("lockstep.pace", "lockstep.on_deadline_miss")
"""What the plant paces its steps by (``ck_contract.pacing``)."""

NODE_PARAMETERS: dict[str, tuple[str, ...]] = {
    t.PLANT_NODE: (
        *LOCKSTEP, *PACING, *DRIVE_TRAIN, *PRELOAD_START, "plant.substeps", "motor.viscous_Nms_per_rad",
        "servo.natural_freq_Hz", "servo.damping_ratio", "servo.setpoint_filter_Hz", "servo.setpoint_filter_damping",
        "servo.setpoint_filter_depth", "gear.stiffness_model", "gear.fourier_harmonics",
        "gear.pinion_spacing_m", "rack.pitch_error_amplitude_m", "rack.cumulative_pitch_error_m_per_m",
        "carriage.structure_stiffness_N_per_m", "friction.mu", "friction.drag_N", "friction.breakaway_ratio",
        "friction.breakaway_velocity_m_s", "friction.viscous_Ns_per_m", "thermal.expansion_per_K",
        "thermal.temperature_rise_K", "thermal.rise_time_s", "thermal.reference_position_m", "scale.resolution_m",
        "thermal.initial_temperature_C", "thermal.sensor_time_constant_s", "thermal.sensor_noise_K",
        "thermal.sensor_resolution_K", "scale.accuracy_grade_m", "scale.signal_period_m",
        "scale.interpolation_error_m", "scale.noise_m", "plant.seed",
        "protection.state_limit_m", "protection.angle_limit_rad",
    ),
    t.INJECTOR_NODE: LOCKSTEP,
    t.DOB_NODE: (*LOCKSTEP, *DRIVE_TRAIN, "dob.cutoff_Hz", "dob.nominal_mass_scale", "dob.velocity_source"),
    t.MASTER_NODE: (
        *LOCKSTEP, *DRIVE_TRAIN, *PRELOAD_START, "master.position_gain_per_s", "master.velocity_ff",
        "master.accel_ff", "master.speed_gain_Nms_per_rad", "master.speed_integral_time_s", "master.dob_compensation",
        "master.friction_ff_N", "master.friction_ff_viscous_Ns_per_m", "master.friction_ff_velocity_m_s",
        "master.friction_ff_stribeck_N", "master.friction_ff_stribeck_velocity_m_s", "master.reversal_pulse_m_s",
        "master.reversal_pulse_time_s", "master.rest_window_m", "master.rest_integral_factor", "master.rest_delay_s",
        "dob.cutoff_Hz", "single.position_gain_per_s", "single.speed_gain_Nms_per_rad",
        "single.speed_integral_time_s", "single.friction_ff_N", "single.friction_ff_viscous_Ns_per_m",
        "single.dual_feedback_time_s", "single.backlash_smoothing_time_s",
        "baseline.kp_N_per_m", "baseline.ki_N_per_m_s", "baseline.kd_Ns_per_m",
        "baseline.derivative_filter_Hz", "protection.following_error_limit_m", "protection.torque_limit_time_s",
        "protection.oscillation_window_s", "protection.oscillation_reversals", "motor.rated_torque_Nm",
        "master.thermal_compensation", "master.thermal_expansion_per_K", "master.thermal_reference_position_m",
        "master.thermal_reference_temperature_C", "master.thermal_filter_time_s",
        "master.thermal_rest_step_m",
    ),
    t.SLAVE_NODE: (
        *LOCKSTEP, *DRIVE_TRAIN, *PRELOAD_START, "slave.force_gain", "slave.force_integral_time_s",
        "slave.speed_sync_gain_Nms_per_rad", "slave.preload_ratio", "slave.preload_rate_N_per_s",
        "slave.release_torque_Nm", "slave.engage_torque_Nm",
    ),
}

LIVE_PARAMETERS: dict[str, tuple[str, ...]] = {
    t.PLANT_NODE: (),
    t.INJECTOR_NODE: (),
    t.DOB_NODE: (),
    t.MASTER_NODE: ("master.position_gain_per_s", "master.velocity_ff", "master.speed_gain_Nms_per_rad",
                    "master.speed_integral_time_s", "master.dob_compensation"),
    t.SLAVE_NODE: ("slave.force_gain", "slave.preload_ratio", "slave.preload_min_N"),
}
"""The gains one tunes on a running dual drive: each may be set while the graph runs (``ros2 param
set``), takes effect at the node's next step and is recorded on ``parameter_changes``. Every other
parameter is read-only. ``dob.cutoff_Hz`` is not live: the master holds an image of the observer's
filter (what the DOB has seen of the friction feedforward), so the bandwidth must change in both
nodes at the same step."""

PARAMETER_CHANGES_TOPIC = "parameter_changes"
"""rcl_interfaces/msg/ParameterEvent, stamped with the step a live change first applies to."""
