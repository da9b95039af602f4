"""Every metric an analysis may report, by group: the names a study's ``metrics`` list and a
results table's ``GROUP.METRIC`` columns are checked against (docs/metrics.md defines each).

:func:`ck_analysis.analyze.analyze_data` refuses to report a metric that is not listed here, so
the list cannot fall behind the analysis.
"""

from __future__ import annotations

import difflib

METRIC_NAMES: dict[str, tuple[str, ...]] = {
    "tracking": ("max_abs_error_um", "max_abs_error_at_s", "rms_error_um", "servo_max_abs_error_um",
                 "servo_rms_error_um", "peak_force_kN",
                 "steady_state_error_um", "overshoot_pct", "settling_time_ms", "in_position_time_ms", "thd_pct",
                 "thd_n_pct"),
    "reversal": ("reversals", "max_error_um", "mean_error_um", "three_sigma_um", "lost_motion_max_um",
                 "clearance_elimination_pct"),
    "disturbance": ("max_error_um", "std_error_um", "std_error_before_um", "recovery_time_s",
                    "recovery_after_removal_s", "recovery_band_um", "rejection_ratio", "observer_residual_pct"),
    "preload": ("engaged_s", "min_kN", "mean_kN", "max_kN", "command_min_kN", "command_max_kN"),
    "iso230_2": ("accuracy_A_um", "repeatability_R_um", "repeatability_up_um", "repeatability_down_um",
                 "reversal_B_um", "mean_reversal_um", "systematic_E_um", "mean_range_M_um", "runs", "targets"),
    "positioning": ("at_rest_max_um", "stops", "cut_max_um", "cut_rms_um", "traverse_following_max_um"),
    "friction": ("points", "coulomb_N", "stribeck_N", "stribeck_velocity_m_s", "viscous_Ns_per_m", "coulomb_se_N",
                 "stribeck_se_N", "viscous_se_Ns_per_m", "fit_rms_N", "up_mean_N", "down_mean_N"),
    "protection": ("master_torque_limit_steps", "slave_torque_limit_steps", "following_error_peak_um",
                   "following_error_limit_um"),
    "contact": ("margin_kN", "master_min_kN", "master_open_ms", "master_below_margin_ms", "master_flank_changes",
                "slave_min_kN", "slave_open_ms", "slave_below_margin_ms", "slave_flank_changes"),
    "hold": ("dwells", "max_deviation_um", "max_span_um", "worst_window_start_s", "dwells_beyond_bound", "bound_um",
             "tool_max_deviation_um"),
    "drive_cost": ("master_copper_J", "master_copper_mean_W", "master_rms_torque_Nm", "master_tooth_cycles_eq",
                   "slave_copper_J", "slave_copper_mean_W", "slave_rms_torque_Nm", "slave_tooth_cycles_eq",
                   "copper_J", "copper_mean_W", "tension_J"),
}
"""Group -> the names of its metrics (``GROUP.METRIC`` is a metric's full name)."""

ALL_METRICS: tuple[str, ...] = tuple(f"{group}.{name}" for group, names in METRIC_NAMES.items() for name in names)
"""Every metric's full name, ``GROUP.METRIC``."""


def unknown_metric(full_name: str) -> str | None:
    """Why ``full_name`` names no metric (with the closest names), or None when it names one."""
    if full_name in ALL_METRICS:
        return None
    close = difflib.get_close_matches(full_name, ALL_METRICS, n=3, cutoff=0.6)
    return f"no metric {full_name!r}" + (f"; closest: {', '.join(close)}" if close else "")
