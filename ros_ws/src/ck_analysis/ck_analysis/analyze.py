"""Replay analysis of one run's bag: the metric groups its scenario asks for, a summary, plots.

:func:`analyze_bag` reads the bag, takes the signals (:mod:`ck_analysis.signals`) and computes
the groups named in the scenario's ``analysis`` entry with :mod:`ck_analysis.metrics` and
:mod:`ck_analysis.iso230_2`; the definitions are in docs/metrics.md. A truncated bag is
analysed up to its last complete step; a group or metric that the recording cannot support
is left out and the reason goes into ``notes``. Only :class:`CkDriveError` subclasses escape.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ck_analysis import drive_cost as dc
from ck_analysis import friction_id as fid
from ck_analysis import friction_report, iso230_2
from ck_analysis import metrics as m
from ck_analysis import standstill as st
from ck_analysis.bag import BagData, JointStateSeries, read_bag
from ck_analysis.metric_names import METRIC_NAMES
from ck_analysis.parameter_changes import Change, describe, read_changes
from ck_analysis.png import save_figure
from ck_analysis.signals import (
    OPTIONAL_TOPICS,
    RunSignals,
    extract_signals,
    followed_reference_m,
    plotted_signals,
    run_info,
    run_params,
    scenario_analysis,
)
from ck_contract import params as params_mod
from ck_contract import topics as t
from ck_contract.derived import derive
from ck_contract.errors import BagError, CkDriveError, ParameterError, ScenarioError
from ck_contract.pacing import status_summary
from ck_contract.params import Params
from ck_contract.scenarios import ANALYSIS_GROUPS as GROUPS
from ck_contract.scenarios import DEFAULT_ANALYSIS_GROUPS as DEFAULT_GROUPS
from ck_contract.scenarios import below_minimum
from ck_contract.timebase import period_ns
from ck_contract.topics import find_topic
from ck_plant_pkg.lumped import static_stiffness_N_per_m

PROTECTION = "protection"
"""Group computed for every run, whatever its scenario names: torque saturation and following error."""
CONTACT, HOLD, DRIVE_COST = "contact", "hold", "drive_cost"
"""Groups computed for every run: flank contact of each pinion, standstill in each dwell, what the
run costs the motors and the teeth."""
METRIC_GROUPS = (*GROUPS, PROTECTION, CONTACT, HOLD, DRIVE_COST)
"""Every group of metrics an analysis may report (``GROUP.METRIC`` in a study's rows)."""
HOLD_SETTLE_S = 0.1
"""In-position time of a dwell (s): the hold window starts this long after the reference arrives
(about seven position-loop time constants 1/Kp at the default Kp = 67/s), and not before the scale
reading is in the in-position window."""
HOLD_BOUND_M = 0.5e-6
"""Standstill acceptance: the scale stays within ±0.5 µm of its mean over the hold window."""
HOLD_MIN_SAMPLES = 10
"""A dwell whose hold window holds fewer samples is not evaluated."""
REVERSAL_WINDOW_S = 0.1
"""Window after (error) and either side of (lost motion) each reversal, s."""
SETTLING_BAND_FRACTION = 0.02
"""Settling band: ±2 % of the measured step amplitude."""
IN_POSITION_WINDOW_M = 10e-6
"""In-position window of a CNC axis ("exact stop fine", SINUMERIK MD36010 default 0.01 mm): the
step has settled when the tool stays within this distance of the commanded target."""
COMMAND_AT_TARGET_M = 1e-12
"""The commanded position is at its target once it stays this close to it (m): the end of the
interpolated move, from which settling and in-position times count."""
STEADY_STATE_TAIL_FRACTION = 0.1
"""Steady state: the last 10 % of the step window."""
RECOVERY_BAND_FLOOR_M = 1e-6
"""Smallest half-width of the recovery band (m): keeps a noise-free run's recovery defined."""
PRELOAD_ENGAGED_FRACTION = 0.9
"""The preload counts as established once the measured preload reaches 90 % of the command."""
ACCURACY_BAND_M = 15e-6
"""Full-stroke positioning accuracy of the specification (±0.015 mm), drawn in the error plot."""
THD_HARMONICS = 10
"""Harmonics 2 … 10 of the reference frequency enter the THD."""


class _UnsupportedError(Exception):
    """A group or metric the recording cannot support; its message goes into ``notes``."""


Spec = Mapping[str, Any]


def _finite_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"scenario analysis field {where!r} = {value!r}; allowed: a finite number")
    return float(value)


def _number(spec: Spec, group: str, field: str) -> float:
    """Field ``field`` of section ``group``: a finite number, at least its bound where the scenario
    format gives one (``below_minimum``; a bag's own scenario was never checked before its run)."""
    value = _finite_number(spec.get(field), f"{group}.{field}")
    refused = below_minimum(f"{group}.{field}", value)
    if refused is not None:
        raise ScenarioError(f"scenario {refused}")
    return value


def _section(analysis: Spec, name: str) -> Spec | None:
    section = analysis.get(name)
    if section is not None and not isinstance(section, Mapping):
        raise ScenarioError(f"scenario analysis field {name!r} = {section!r}; allowed: an object")
    return section


def _groups(analysis: Spec) -> tuple[str, ...]:
    groups = analysis.get("groups", DEFAULT_GROUPS)
    if isinstance(groups, str) or not isinstance(groups, (list, tuple)) or any(g not in GROUPS for g in groups):
        raise ScenarioError(f"scenario analysis 'groups' = {groups!r}; allowed: a list of {', '.join(GROUPS)}")
    return tuple(dict.fromkeys(groups))


class _Run:
    """One run's signals, parameters and analysis spec, the errors every group uses, and what the
    groups report besides their metrics: ``notes`` and ``tables`` (per-target ISO 230-2 rows)."""

    def __init__(self, signals: RunSignals, params: Params, analysis: Spec, notes: list[str]) -> None:
        self.s = signals
        self.params = params
        self.analysis = analysis
        self.notes = notes
        self.tables: dict[str, list[dict[str, Any]]] = {}
        self.t = signals.time_s
        self.tool_m = m.tool_position_m(signals.carriage_m, signals.elastic_m)
        self.error_m = m.positioning_error_m(self.tool_m, signals.reference_m)
        # The servo followed the programmed reference shifted by the temperature compensation, if on.
        self.followed_m = followed_reference_m(signals, params)
        self.servo_error_m = m.positioning_error_m(signals.scale_m, self.followed_m)

    @functools.cached_property
    def hold(self) -> _HoldWindows:
        """The hold windows of the run's dwells (:func:`_hold_windows`), found once for the groups that use them."""
        return _hold_windows(self)

    def required(self, signal: np.ndarray | None, what: str) -> np.ndarray:
        if signal is None:
            raise _UnsupportedError(f"the bag has no {what} topic")
        return signal

    def window(self, start_s: float, end_s: float, what: str) -> np.ndarray:
        """Mask of ``[start_s, end_s)``; a window the recording does not reach is skipped."""
        mask = m.window_mask(self.t, start_s, end_s)
        if not mask.any():
            raise _UnsupportedError(f"{what} [{start_s:g}, {end_s:g}) s holds no recorded step")
        return mask

    @property
    def end_s(self) -> float:
        """Time just after the last recorded step (s)."""
        return float(self.t[-1]) + float(self.params["control.period_s"])

    def optional(self, group: str, compute: Callable[[], dict[str, float]]) -> dict[str, float]:
        """``compute()``, or nothing (with a note) when the recording cannot support it."""
        try:
            return compute()
        except _UnsupportedError as exc:
            self.notes.append(f"{group}: {exc}")
            return {}


def _tracking(run: _Run) -> dict[str, float]:
    out = {
        "max_abs_error_um": m.max_abs_error_um(run.error_m),
        "max_abs_error_at_s": float(run.t[np.argmax(np.abs(run.error_m))]),
        "rms_error_um": m.rms_error_um(run.error_m),
        "servo_max_abs_error_um": m.max_abs_error_um(run.servo_error_m),
        "servo_rms_error_um": m.rms_error_um(run.servo_error_m),
    }
    if run.s.master_mesh_force_N is not None:
        slave = run.s.slave_mesh_force_N if run.s.slave_mesh_force_N is not None else 0.0
        out["peak_force_kN"] = m.peak_force_kN(run.s.master_mesh_force_N + slave)
    step, sine = _section(run.analysis, "step"), _section(run.analysis, "sine")
    if step is not None:
        out.update(run.optional("tracking", lambda: _step_metrics(run, step, sine)))
    if sine is not None:
        out.update(run.optional("tracking", lambda: _sine_metrics(run, sine)))
    return out


def _step_metrics(run: _Run, step: Spec, sine: Spec | None) -> dict[str, float]:
    at_s = _number(step, "step", "time_s")
    end_s = run.end_s
    if sine is not None and _number(sine, "sine", "start_s") > at_s:
        end_s = min(end_s, _number(sine, "sine", "start_s"))
    mask = run.window(at_s, end_s, "the step window")
    first = int(np.argmax(mask))
    t, y, reference = run.t[mask], run.tool_m[mask], run.s.reference_m[mask]
    initial = float(run.tool_m[first - 1] if first > 0 else run.tool_m[0])
    final = float(np.mean(m.tail(y, STEADY_STATE_TAIL_FRACTION)))
    band = SETTLING_BAND_FRACTION * abs(final - initial)
    out = {"steady_state_error_um": m.steady_state_error_um(run.error_m[mask], STEADY_STATE_TAIL_FRACTION)}
    target = float(reference[-1])
    moving = np.flatnonzero(np.abs(reference - target) > COMMAND_AT_TARGET_M)
    arrive = int(moving[-1]) + 1 if moving.size else 0  # the first sample of the command at its target
    if arrive >= t.size:
        run.notes.append("tracking: the commanded move does not end within the step window, left out: "
                         "overshoot_pct, settling_time_ms, in_position_time_ms")
        return out
    tail = m.tail(y, STEADY_STATE_TAIL_FRACTION)
    span_m = float(np.max(tail) - np.min(tail))
    if not span_m <= band:  # nan too: no step
        run.notes.append(
            f"tracking: the tool has no final value: over the last {100 * STEADY_STATE_TAIL_FRACTION:g} % of the "
            f"step window it moves {span_m * m.UM_PER_M:.3g} µm, more than the ±{100 * SETTLING_BAND_FRACTION:g} % "
            f"settling band ({band * m.UM_PER_M:.3g} µm), left out: overshoot_pct, settling_time_ms"
        )
    else:
        out["overshoot_pct"] = m.overshoot_pct(y, initial, final)
        out["settling_time_ms"] = m.time_to_band_s(t[arrive:], y[arrive:], final, band, float(t[arrive])) * m.MS_PER_S
    in_position_s = m.time_to_band_s(t[arrive:], y[arrive:], target, IN_POSITION_WINDOW_M, float(t[arrive]))
    if math.isfinite(in_position_s):
        out["in_position_time_ms"] = in_position_s * m.MS_PER_S
    else:
        run.notes.append(f"tracking: the tool is more than {IN_POSITION_WINDOW_M * m.UM_PER_M:g} µm from the "
                         "commanded target at the end of the step window, left out: in_position_time_ms")
    return out


def _sine_metrics(run: _Run, sine: Spec) -> dict[str, float]:
    freq = _number(sine, "sine", "freq_Hz")
    mask = run.window(_number(sine, "sine", "start_s"), run.end_s, "the sine window")
    fit = m.harmonic_fit(run.t[mask], run.error_m[mask], freq, THD_HARMONICS)
    return {"thd_pct": fit.thd_pct, "thd_n_pct": fit.thd_n_pct}


def _reversal(run: _Run) -> dict[str, float]:
    reversals = m.reversal_indices(run.t, run.s.reference_velocity_m_s, REVERSAL_WINDOW_S)
    if reversals.size == 0:
        raise _UnsupportedError(f"the reference has no reversal with {REVERSAL_WINDOW_S:g} s of recording after it")
    errors_um = m.reversal_errors_um(run.t, run.error_m, reversals, REVERSAL_WINDOW_S)
    d = derive(run.params)
    deflection = m.pitch_line_deflection_m(
        run.s.master_angle_rad, run.s.carriage_m, d.pitch_radius_m, float(run.params["reducer.ratio"])
    )
    lost = m.lost_motion_m(run.t, deflection, reversals, REVERSAL_WINDOW_S)
    return {
        "reversals": float(reversals.size),
        "max_error_um": float(errors_um.max()),
        "mean_error_um": float(errors_um.mean()),
        "three_sigma_um": m.three_sigma_um(errors_um),
        "lost_motion_max_um": float(lost.max() * m.UM_PER_M),
        "clearance_elimination_pct": m.clearance_elimination_pct(lost, d.total_backlash_m),
    }


def _disturbance(run: _Run) -> dict[str, float]:
    spec = _section(run.analysis, "disturbance")
    if spec is None:
        raise _UnsupportedError("the scenario gives no 'disturbance' window")
    start, end = _number(spec, "disturbance", "start_s"), _number(spec, "disturbance", "end_s")
    if end <= start:
        raise ScenarioError(f"scenario analysis 'disturbance' window [{start}, {end}) s is empty")
    during = run.window(start, end, "the disturbance window")
    if end > run.end_s:
        run.notes.append(f"disturbance: the window is cut at {run.end_s:g} s by the end of the recording")
    before = m.window_mask(run.t, start - (end - start), start)
    e, e_before = run.error_m[during], run.error_m[before]
    centre = float(np.mean(e_before)) if e_before.size else math.nan
    after = m.window_mask(run.t, end, end + (end - start))
    # The loop's recovery is read on the servo error: under a steady cut the tool error keeps the
    # structure's static deflection F/K_static, which the scale does not see and no loop on it removes.
    servo, servo_before = run.servo_error_m, run.servo_error_m[before]
    servo_centre = float(np.mean(servo_before)) if servo_before.size else math.nan
    band = max(3.0 * m.std_um(servo_before) / m.UM_PER_M, RECOVERY_BAND_FLOOR_M) if servo_before.size else math.nan
    force = run.required(run.s.cutting_force_N, "cutting-force")
    # ... and while the cut is on: up to its last sample at its median magnitude or more (the cut
    # coming off is a disturbance of its own, which recovery_after_removal_s reads)
    cut = np.abs(force[during])
    held = np.flatnonzero(during)[:int(np.flatnonzero(cut >= np.median(cut))[-1]) + 1] if cut.size else []
    out = {
        "max_error_um": m.max_abs_error_um(e),
        "std_error_um": m.std_um(e),
        "std_error_before_um": m.std_um(e_before),
        "recovery_time_s": m.time_to_band_s(run.t[held], servo[held], servo_centre, band, start),
        "recovery_after_removal_s": m.time_to_band_s(run.t[after], servo[after], servo_centre, band, end),
        "recovery_band_um": band * m.UM_PER_M,
    }
    for name, until in (("recovery_time_s", "while the cut is on"),
                        ("recovery_after_removal_s", "in the after window")):
        if math.isfinite(band) and not math.isfinite(out[name]):
            del out[name]
            run.notes.append(f"disturbance: the servo error does not return into ±{band * m.UM_PER_M:.3g} µm of its "
                             f"mean before the cut {until}, left out: {name}")
    k_static = static_stiffness_N_per_m(run.params)
    out["rejection_ratio"] = m.rejection_ratio(force[during], e - centre, k_static)
    dob = run.required(run.s.dob_estimate_N, "DOB-estimate")
    offset = float(np.mean(dob[before] - force[before])) if before.any() else math.nan
    out["observer_residual_pct"] = m.observer_residual_pct(force[during], dob[during], offset)
    return out


def _preload(run: _Run) -> dict[str, float]:
    if run.params["control.drive"] != "dual":
        raise _UnsupportedError("a single-motor drive has no preload")
    measured = m.measured_preload_N(run.required(run.s.slave_mesh_force_N, "slave mesh-force"))
    command = run.required(run.s.preload_command_N, "preload-command")
    first = m.preload_engaged_index(measured, command, PRELOAD_ENGAGED_FRACTION)
    out: dict[str, float] = {}
    if first is None:
        run.notes.append(
            f"preload: the measured preload never reached {100 * PRELOAD_ENGAGED_FRACTION:g} % of the command; "
            "whole run reported"
        )
        first = 0
    else:
        out["engaged_s"] = float(run.t[first])
    out["min_kN"], out["mean_kN"], out["max_kN"] = m.range_kN(measured[first:])
    out["command_min_kN"], _, out["command_max_kN"] = m.range_kN(command[first:])
    return out


def _iso_reading_m(run: _Run, start_s: float, end_s: float) -> float:
    """Tool position read for one ISO 230-2 measurement: the single last sample before ``end_s``
    when the window is empty (``start_s == end_s``, the standard's reading at rest), else the mean
    over ``[start_s, end_s)``; nan when the recording does not reach ``end_s``."""
    if end_s > run.end_s:
        return math.nan
    if start_s >= end_s:
        last = int(np.searchsorted(run.t, end_s - 1e-12)) - 1
        return float(run.tool_m[last]) if last >= 0 else math.nan
    mask = m.window_mask(run.t, start_s, end_s)
    return float(np.mean(run.tool_m[mask])) if mask.any() else math.nan


def _iso230_2(run: _Run) -> dict[str, float]:
    spec = _section(run.analysis, "iso230_2")
    if spec is None:
        raise _UnsupportedError("the scenario gives no 'iso230_2' targets and measurements")
    targets, measurements = spec.get("targets_m"), spec.get("measurements")
    if not isinstance(targets, list) or not isinstance(measurements, list) or not all(
        isinstance(x, Mapping) for x in measurements
    ):
        raise ScenarioError("scenario analysis 'iso230_2' needs lists 'targets_m' and 'measurements' (objects)")
    targets_m = [_finite_number(p, "iso230_2.targets_m") for p in targets]
    measured = []
    for spec_k in measurements:
        start = _number(spec_k, "iso230_2.measurements", "start_s")
        end = _number(spec_k, "iso230_2.measurements", "end_s")
        measured.append(_iso_reading_m(run, start, end))
    up, down, kept = iso230_2.deviation_arrays(targets_m, measurements, measured)
    if len(kept) < 2:
        raise _UnsupportedError(f"only {len(kept)} run(s) have every measurement window in the recording; 2 are needed")
    all_runs = {x.get("run") for x in measurements}
    if len(kept) < len(all_runs):
        run.notes.append(f"iso230_2: {len(kept)} of {len(all_runs)} runs are complete in the recording and evaluated")
    res = iso230_2.evaluate(targets_m, up, down)
    run.tables["iso230_2_targets"] = res.table_rows()
    return {
        "accuracy_A_um": res.accuracy_A_m * m.UM_PER_M,
        "repeatability_R_um": res.repeatability_R_m * m.UM_PER_M,
        "repeatability_up_um": res.repeatability_up_m * m.UM_PER_M,
        "repeatability_down_um": res.repeatability_down_m * m.UM_PER_M,
        "reversal_B_um": res.reversal_B_m * m.UM_PER_M,
        "mean_reversal_um": res.mean_reversal_m * m.UM_PER_M,
        "systematic_E_um": res.systematic_E_m * m.UM_PER_M,
        "mean_range_M_um": res.mean_range_M_m * m.UM_PER_M,
        "runs": float(res.runs),
        "targets": float(len(targets_m)),
    }


def _contact(run: _Run) -> dict[str, float]:
    """Flank contact per pinion: each on its preloaded flank (master +x, slave −x; the single
    drive's master has only its driving flank to report)."""
    period_s = float(run.params["control.period_s"])
    margin_N = float(run.params["slave.contact_margin_N"])
    out: dict[str, float] = {"margin_kN": margin_N * m.KN_PER_N}
    branches = (("master", run.s.master_mesh_force_N, 1.0), ("slave", run.s.slave_mesh_force_N, -1.0))
    for name, force, sign in branches:
        if force is None or (name == "slave" and run.params["control.drive"] != "dual"):
            continue
        flank = sign * force
        out[f"{name}_min_kN"] = float(np.min(flank)) * m.KN_PER_N
        out[f"{name}_open_ms"] = st.open_time_s(force, period_s) * m.MS_PER_S
        out[f"{name}_below_margin_ms"] = st.below_margin_time_s(flank, margin_N, period_s) * m.MS_PER_S
        out[f"{name}_flank_changes"] = float(st.flank_changes(force))
    return out


def _drive_cost(run: _Run) -> dict[str, float]:
    """Copper energy and mean loss per motor, the tension energy of the dual drive, equivalent
    tooth load cycles per pinion (:mod:`ck_analysis.drive_cost`)."""
    period_s = float(run.params["control.period_s"])
    k_T = float(run.params["motor.torque_constant_Nm_per_A"])
    r_ph = float(run.params["motor.phase_resistance_ohm"])
    duration_s = run.s.steps * period_s
    dual = run.params["control.drive"] == "dual"
    diameter_m = 2.0 * derive(run.params).pitch_radius_m
    out: dict[str, float] = {}
    motors = (("master", run.s.master_torque_Nm, run.s.master_mesh_force_N),
              ("slave", run.s.slave_torque_Nm, run.s.slave_mesh_force_N))
    total_J = 0.0
    for name, torque, force in motors if dual else motors[:1]:
        energy = dc.energy_J(dc.copper_power_W(torque, k_T, r_ph), period_s)
        total_J += energy
        out[f"{name}_copper_J"] = energy
        out[f"{name}_copper_mean_W"] = energy / duration_s
        rms_Nm = out[f"{name}_rms_torque_Nm"] = float(np.sqrt(np.mean(torque * torque)))
        rated_Nm = float(run.params["motor.rated_torque_Nm"])
        if rms_Nm > rated_Nm:
            run.notes.append(
                f"drive_cost: the {name} motor's rms torque over the run, {rms_Nm:.3g} Nm, is "
                f"{rms_Nm / rated_Nm:.2g} times its rated {rated_Nm:g} Nm "
                "(motor.rated_torque_Nm, what it holds continuously): repeated without pause, this duty would "
                "overheat it; whether one run of it does depends on the motor's thermal time constant, which the "
                "model does not hold")
        if force is not None:
            out[f"{name}_tooth_cycles_eq"] = dc.equivalent_tooth_cycles(
                force, run.s.carriage_velocity_m_s, period_s, diameter_m)
    out["copper_J"] = total_J
    out["copper_mean_W"] = total_J / duration_s
    if dual:
        out["tension_J"] = dc.energy_J(
            dc.tension_power_W(run.s.master_torque_Nm, run.s.slave_torque_Nm, k_T, r_ph), period_s)
    return out


class _HoldWindows(NamedTuple):
    """Sample ranges ``[begin, end)`` of the hold windows, and how many dwells of the reference
    were long enough to judge (those without a window never came into position)."""

    windows: list[tuple[int, int]]
    dwells: int

    def why_none(self) -> str:
        """Why there is no hold window (when :attr:`windows` is empty)."""
        if self.dwells:
            which = "the one dwell" if self.dwells == 1 else f"any of the {self.dwells} dwells"
            return (f"the scale never comes and stays within {IN_POSITION_WINDOW_M * m.UM_PER_M:g} µm of the "
                    f"target for {HOLD_MIN_SAMPLES} samples in {which} of the reference (never in position)")
        return (f"the reference never rests longer than the {HOLD_SETTLE_S:g} s in-position time plus "
                f"{HOLD_MIN_SAMPLES} samples (no dwell to judge)")


def _hold_windows(run: _Run) -> _HoldWindows:
    """The hold windows: each dwell of the reference from its in-position time on (docs/metrics.md, hold)."""
    windows, dwells = [], 0
    for dwell in st.dwells(run.t, run.s.reference_m, run.s.reference_velocity_m_s):
        # in position as the CNC judges it: on its measuring system, the scale, against the reference
        # it follows (the programmed one, shifted by the temperature compensation if on)
        target = run.followed_m[dwell.first:dwell.end]
        away = np.flatnonzero(np.abs(run.s.scale_m[dwell.first:dwell.end] - target) > IN_POSITION_WINDOW_M)
        in_position = dwell.first + (int(away[-1]) + 1 if away.size else 0)
        settled = max(dwell.first, int(np.searchsorted(run.t, dwell.arrival_s + HOLD_SETTLE_S - 1e-9)))
        if dwell.end - settled < HOLD_MIN_SAMPLES:
            continue  # too short a rest to judge
        dwells += 1
        begin = max(in_position, settled)
        if dwell.end - begin >= HOLD_MIN_SAMPLES:
            windows.append((begin, dwell.end))
    return _HoldWindows(windows, dwells)


def _positioning(run: _Run) -> dict[str, float]:
    """Positioning error at rest, contouring error in the cut, following error in traverses."""
    out: dict[str, float] = {}
    hold = run.hold
    if hold.windows:
        at_rest = np.concatenate([run.error_m[a:b] for a, b in hold.windows])
        out["at_rest_max_um"] = m.max_abs_error_um(at_rest)
        out["stops"] = float(len(hold.windows))
    else:
        run.notes.append(f"positioning: {hold.why_none()}, left out: at_rest_max_um, stops")
    force = run.s.cutting_force_N
    moving = np.abs(run.s.reference_velocity_m_s) > m.MOVING_SPEED_M_S
    cutting = (force != 0.0) if force is not None else np.zeros_like(moving)
    if np.any(cutting & moving):
        out["cut_max_um"] = m.max_abs_error_um(run.error_m[cutting & moving])
        out["cut_rms_um"] = m.rms_error_um(run.error_m[cutting & moving])
    if np.any(moving & ~cutting):
        out["traverse_following_max_um"] = m.max_abs_error_um(run.servo_error_m[moving & ~cutting])
    if not out:
        raise _UnsupportedError("the run has no stop, no cut and no traverse")
    return out


def _hold(run: _Run) -> dict[str, float]:
    """Standstill of the scale in every dwell of the reference, after its in-position time."""
    deviations, spans, starts, tool = [], [], [], []
    hold = run.hold
    for begin, end in hold.windows:
        scale = run.s.scale_m[begin:end]
        deviations.append(st.hold_deviation_m(scale))
        spans.append(float(np.ptp(scale)))
        tool.append(st.hold_deviation_m(run.tool_m[begin:end]))
        starts.append(float(run.t[begin]))
    if not deviations:
        raise _UnsupportedError(hold.why_none())
    worst = int(np.argmax(deviations))
    return {
        "dwells": float(len(deviations)),
        "max_deviation_um": deviations[worst] * m.UM_PER_M,
        "max_span_um": max(spans) * m.UM_PER_M,
        "worst_window_start_s": starts[worst],
        "dwells_beyond_bound": float(sum(d > HOLD_BOUND_M for d in deviations)),
        "bound_um": HOLD_BOUND_M * m.UM_PER_M,
        "tool_max_deviation_um": max(tool) * m.UM_PER_M,
    }


def _friction(run: _Run) -> dict[str, float]:
    """The friction characteristic from the constant-speed phases (:mod:`ck_analysis.friction_report`)."""
    spec = _section(run.analysis, "friction")
    if spec is None:
        raise _UnsupportedError("the scenario gives no 'friction' section (its settle_s)")
    settle_s = _number(spec, "friction", "settle_s")
    d = derive(run.params)
    force_N = (run.s.master_torque_Nm + run.s.slave_torque_Nm) * float(run.params["reducer.ratio"]) / d.pitch_radius_m
    meshes = tuple(f for f in (run.s.master_mesh_force_N, run.s.slave_mesh_force_N) if f is not None)
    recording = fid.Recording(run.t, run.s.reference_velocity_m_s, run.s.reference_accel_m_s2,
                              run.s.carriage_velocity_m_s, force_N, meshes, d.total_mass_kg)
    try:
        report = friction_report.identify(recording, settle_s, run.params)
    except friction_report.NotIdentified as exc:
        run.tables["friction_points"] = exc.rows
        run.notes.extend(exc.notes)
        raise _UnsupportedError(str(exc)) from None
    run.tables["friction_points"] = report.rows
    run.notes.extend(report.notes)
    return report.metrics


_COMPUTE: dict[str, Callable[[_Run], dict[str, float]]] = {
    "tracking": _tracking,
    "reversal": _reversal,
    "disturbance": _disturbance,
    "preload": _preload,
    "iso230_2": _iso230_2,
    "positioning": _positioning,
    "friction": _friction,
}


def _torque_limit_steps(bag: BagData, topic: str, joint: str, limit_Nm: float) -> float:
    """How many recorded torque commands of ``joint`` sit at ±``limit_Nm`` (NaN without the topic)."""
    key = find_topic(bag.topics, topic)
    series = bag.topics[key] if key is not None else None
    if not isinstance(series, JointStateSeries) or joint not in series.names:
        return math.nan
    return float(np.count_nonzero(np.abs(series.joint(joint)[2]) >= limit_Nm))


def _protection(run: _Run, bag: BagData) -> dict[str, float]:
    """Torque commands at the motor limit per motor, and the peak following error against its trip limit."""
    limit_Nm = float(run.params["motor.torque_limit_Nm"])
    return {
        "master_torque_limit_steps": _torque_limit_steps(bag, t.MASTER_TORQUE, t.MASTER_MOTOR, limit_Nm),
        "slave_torque_limit_steps": _torque_limit_steps(bag, t.SLAVE_TORQUE, t.SLAVE_MOTOR, limit_Nm),
        "following_error_peak_um": m.max_abs_error_um(run.servo_error_m),
        "following_error_limit_um": float(run.params["protection.following_error_limit_m"]) * m.UM_PER_M,
    }


def _finite(group: str, values: dict[str, float], notes: list[str]) -> dict[str, float]:
    unlisted = [name for name in values if name not in METRIC_NAMES[group]]
    if unlisted:  # a defect of this package, not of the recording
        raise RuntimeError(f"metric {group}.{unlisted[0]} is not in ck_analysis.metric_names.METRIC_NAMES")
    undefined = sorted(k for k, v in values.items() if not math.isfinite(v))
    if undefined:
        notes.append(f"{group}: undefined for this recording, left out: {', '.join(undefined)}")
    return {k: float(v) for k, v in values.items() if math.isfinite(v)}


def _foreign_run(params_file: str | None) -> tuple[dict[str, str], Params, dict[str, Any], str]:
    """Identity, parameters and analysis of a bag of the contract's topics recorded without
    ckdrive's metadata (``ros2 bag record``, say): the parameters from ``params_file`` or the
    CK61250 defaults, the scenario their ``run.scenario`` (or ``run.scenario_file``) names."""
    from ck_contract.scenarios import load_scenario
    from ck_drive.run_spec import resolve_measurements

    params = params_mod.load(params_file)
    scenario = load_scenario(str(params["run.scenario"]), str(params["run.scenario_file"]))
    resolve_measurements(scenario)
    source = f"parameter file {params_file!r}" if params_file else "the CK61250 defaults"
    note = (f"the bag has no ckdrive metadata: parameters from {source}, scenario {scenario['name']!r} "
            "from their run.scenario")
    info = {"scenario": str(scenario["name"]), "drive": str(params["control.drive"]), "executor": ""}
    return info, params, scenario.get("analysis", {}), note


def analyze_data(bag: BagData, path: str, params_file: str | None = None,
                 changes: Sequence[Change] = ()) -> dict[str, Any]:
    """Analyse a bag already read, with the live parameter ``changes`` it recorded (see :func:`analyze_bag`)."""
    notes: list[str] = []
    if "params_yaml" in bag.metadata.get("ckdrive", {}):
        if params_file is not None:
            raise ParameterError(f"--params {params_file!r}: this bag records its own parameters; allowed: "
                                 "--params only for a bag without ckdrive metadata")
        info, params, analysis = run_info(bag), run_params(bag, notes), scenario_analysis(bag)
    else:
        info, params, analysis, note = _foreign_run(params_file)
        notes.append(note)
    status = bag.metadata.get("run_status", {})
    result: dict[str, Any] = {
        "bag": path,
        "truncated": bool(bag.truncated),
        "problem": bag.problem,
        **info,
        "drive": info["drive"] or str(params["control.drive"]),
        "complete": status.get("complete") == "true",
        "stop_reason": status.get("reason", ""),
        "steps": 0,
        "parameter_changes": describe(list(changes), params, float(params["control.period_s"])),
    }
    absent = [name for name in OPTIONAL_TOPICS if find_topic(bag.topics, name) is None]
    if absent:
        notes.append(f"the bag has no topic {', '.join(repr(a) for a in absent)}: what needs it is left out")
    if "pacing_pace" in status:
        try:
            result["pacing"] = status_summary(status)
        except ValueError as exc:
            notes.append(f"pacing: the run_status entries do not read: {exc}")
    if "groups" not in analysis:
        notes.append(f"the scenario names no analysis groups; computed: {', '.join(DEFAULT_GROUPS)}")
    groups = _groups(analysis)
    signals = extract_signals(bag, float(params["control.period_s"]))
    result["steps"] = signals.steps
    released = result.get("pacing", {}).get("released_steps", 0)
    if released > signals.steps:
        notes.append(f"pacing: the plant released {released} steps, the bag holds {signals.steps} complete ones "
                     "(it went on after the run failed, or the recording lagged): the pacing numbers count all "
                     f"{released}")
    if signals.steps == 0:
        notes.append("the recording holds no complete control step")
        result["notes"] = notes
        return result
    if bag.truncated or not result["complete"]:
        notes.append(f"the run is incomplete: analysed {signals.steps} steps up to {signals.time_s[-1]:g} s")
    run = _Run(signals, params, analysis, notes)
    for group in groups:
        try:
            result[group] = _finite(group, _COMPUTE[group](run), notes)
        except _UnsupportedError as exc:
            notes.append(f"{group}: not computed: {exc}")
    result[PROTECTION] = _finite(PROTECTION, _protection(run, bag), notes)
    for group, compute in ((CONTACT, _contact), (HOLD, _hold), (DRIVE_COST, _drive_cost)):
        try:
            result[group] = _finite(group, compute(run), notes)
        except _UnsupportedError as exc:
            notes.append(f"{group}: not computed: {exc}")
    result.update(run.tables)
    result["notes"] = notes
    return result


def analyze_bag(path: str | Path, params_file: str | None = None) -> dict[str, Any]:
    """Analyse the run recorded in the MCAP file ``path``; a JSON-serialisable dict.

    Keys: ``bag``, ``truncated``, ``problem``, ``scenario``, ``drive``, ``executor``,
    ``complete``, ``stop_reason`` (why the run stopped early, from its ``run_status``), ``steps``,
    one dict of floats per computed group (``tracking``, ``reversal``, ``disturbance``,
    ``preload``, ``iso230_2``, and ``protection`` always), ``iso230_2_targets`` (per-target table, m)
    with ISO 230-2, and ``notes`` (what was left out and why). Raises only
    :class:`CkDriveError` subclasses (:class:`BagError`, :class:`ParameterError`,
    :class:`ScenarioError`). A bag without ckdrive's metadata is analysed with the parameters of
    ``params_file`` (or the CK61250 defaults), which a note says; ``parameter_changes`` lists
    the live changes the run recorded (step, time_s, node, name, old, new).
    """
    bag = read_bag(path)
    recorded = bag.metadata.get("ckdrive", {}).get("period_s", 0.0)
    try:
        period_s = float(recorded) or float(params_mod.load(params_file)["control.period_s"])
    except ValueError:  # a damaged metadata record
        raise BagError(f"bag {str(path)!r}: its metadata period_s {recorded!r} is not a number") from None
    return analyze_data(bag, str(path), params_file, read_changes(path, bag.metadata, period_ns(period_s)))


_UNITS = {"_m_s": "m/s", "_Ns_per_m": "N s/m", "_N": "N", "_um": "µm", "_ms": "ms", "_s": "s", "_pct": "%",
          "_kN": "kN", "_J": "J", "_W": "W", "_Nm": "Nm"}


def _unit(name: str) -> str:
    return next((unit for suffix, unit in _UNITS.items() if name.endswith(suffix)), "")


def _iso_target_lines(rows: Sequence[Mapping[str, float]]) -> list[str]:
    """The ISO 230-2 per-target table (µm), as the standard reports it: mean deviations ↑ and ↓,
    their ±2 s, the reversal value B_i and the repeatability R_i at each target."""
    if not rows:
        return []
    um = m.UM_PER_M
    lines = ["iso230_2 per target (µm): target m, mean up, mean down, 2s up, 2s down, B_i, R_i"]
    lines += [f"  {r['target_m']:8.4f} {r['mean_up_m'] * um:8.3f} {r['mean_down_m'] * um:8.3f} "
              f"{2 * r['std_up_m'] * um:7.3f} {2 * r['std_down_m'] * um:7.3f} {r['reversal_m'] * um:7.3f} "
              f"{r['repeatability_m'] * um:7.3f}" for r in rows]
    return lines


def _friction_point_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The friction characteristic's points: speed, measured force, fitted force, the inertial force
    taken off, samples averaged, and why a point was left out of the fit."""
    if not rows:
        return []
    lines = ["friction points: speed mm/s, force N (measured), force N (fit), inertial force N (taken off), "
             "steps averaged, left out because"]
    lines += [f"  {r['velocity_m_s'] * 1e3:9.2f} {r['force_N']:9.1f} {r.get('fit_N', math.nan):9.1f} "
              f"{r['inertial_N']:9.1f} {r['samples']:6.0f}  {r['left_out']}".rstrip() for r in rows]
    return lines


def format_summary(result: Mapping[str, Any]) -> str:
    """A short table of every computed metric, the run's identity and the notes."""
    lines = [
        f"bag      {result.get('bag', '')}",
        f"scenario {result.get('scenario', '')}   drive {result.get('drive', '')}   "
        f"executor {result.get('executor', '')}   steps {result.get('steps', 0)}",
    ]
    if result.get("truncated"):
        lines.append(f"TRUNCATED: {result.get('problem') or 'the bag ends early'}")
    if result.get("stop_reason"):
        lines.append(f"STOPPED: {result['stop_reason']}")
    pacing = result.get("pacing")
    if pacing:
        lines.append(
            f"pacing   x{pacing['pace']:g} real time, on a miss {pacing['on_deadline_miss']}: "
            f"{pacing['deadline_misses']} of {pacing['released_steps']} deadlines missed "
            f"({pacing['deadline_miss_pct']:.2f} %), worst {pacing['worst_lateness_ms']:.3f} ms late; "
            f"release jitter median {pacing.get('jitter_median_ms', math.nan):.3f} / "
            f"p99 {pacing.get('jitter_p99_ms', math.nan):.3f} / max {pacing.get('jitter_max_ms', math.nan):.3f} ms; "
            f"{pacing['held_steps']} steps held"
        )
    preload = result.get("preload")
    if preload and "min_kN" in preload:
        lines.append(
            f"preload  {preload['min_kN']:.2f} .. {preload['max_kN']:.2f} kN measured"
            + (f", {preload['command_min_kN']:.2f} .. {preload['command_max_kN']:.2f} kN commanded"
               if "command_min_kN" in preload else "")
        )
    lines.append(f"{'group':<12} {'metric':<28} {'value':>12}  unit")
    for group in METRIC_GROUPS:
        for name, value in result.get(group, {}).items():
            whole = float(value).is_integer() and abs(value) < 1e12  # a count, or a round value
            shown = f"{value + 0.0:.0f}" if whole else f"{value:.4g}"
            lines.append(f"{group:<12} {name:<28} {shown:>12}  {_unit(name)}")
    lines.extend(_iso_target_lines(result.get("iso230_2_targets", ())))
    lines.extend(_friction_point_lines(result.get("friction_points", ())))
    lines.extend(f"change   step {c['step']} ({c['time_s']:g} s): {c['node']} {c['name']} {c['old']!r} -> {c['new']!r}"
                 for c in result.get("parameter_changes", ()))
    lines.extend(f"note: {note}" for note in result.get("notes", ()))
    return "\n".join(lines)


def figures(bag: BagData, result: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """The run's figures (matplotlib ``Figure``), each with its name: ``position`` (reference and
    tool position), ``error`` (positioning and servo error with the ±15 µm band, the disturbance
    window shaded) and ``forces`` (mesh forces, measured and commanded preload of a dual drive,
    cutting force and DOB estimate, kN). ``result`` is the bag's analysis (its metrics label the
    error trace)."""
    from matplotlib.figure import Figure  # heavy; only plotting needs it

    s = plotted_signals(bag)
    if s.steps == 0:
        raise CkDriveError("the recording holds no complete control step to plot")
    title = f"{result.get('scenario', '')} ({result.get('drive', '')} drive)"
    tool_m = m.tool_position_m(s.carriage_m, s.elastic_m)
    drawn: list[tuple[str, Figure]] = []

    def figure() -> tuple[Figure, Any]:
        fig = Figure(figsize=(9, 4.6), layout="constrained")
        return fig, fig.add_subplot()

    fig, ax = figure()
    ax.plot(s.time_s, s.reference_m * 1e3, label="reference")
    ax.plot(s.time_s, tool_m * 1e3, "--", label="tool position")
    ax.set(xlabel="time (s)", ylabel="position (mm)", title=f"Position, {title}")
    fig.legend(loc="outside lower center", ncols=2, fontsize="small")  # beside the data, never over it
    drawn.append(("position", fig))

    fig, ax = figure()
    tracking = result.get("tracking", {})
    measured = ("max_abs_error_um", "rms_error_um")
    tool_label = "tool error (tool - programmed reference)"
    if all(isinstance(tracking.get(name), float | int) for name in measured):
        tool_label += f": max {tracking['max_abs_error_um']:.1f} µm, RMS {tracking['rms_error_um']:.1f} µm"
    ax.plot(s.time_s, m.positioning_error_m(tool_m, s.reference_m) * m.UM_PER_M, label=tool_label)
    params = run_params(bag)
    compensated = bool(params.get("master.thermal_compensation", False))
    # As the metrics read it: against the reference the servo followed (thermal compensation included).
    ax.plot(s.time_s, m.positioning_error_m(s.scale_m, followed_reference_m(s, params)) * m.UM_PER_M, lw=0.8,
            label="servo error (scale - followed reference: programmed + thermal compensation)" if compensated
            else "servo error (scale - reference)")
    band_um = ACCURACY_BAND_M * m.UM_PER_M
    for level in (-band_um, band_um):
        ax.axhline(level, color="k", ls=":", lw=1)
    disturbance = _section(scenario_analysis(bag), "disturbance")
    if disturbance is not None:
        ax.axvspan(_number(disturbance, "disturbance", "start_s"), _number(disturbance, "disturbance", "end_s"),
                   color="r", alpha=0.1, label="disturbance")
    ax.set(xlabel="time (s)", ylabel="error (µm)",
           title=f"Positioning error, {title}\n(dotted: ±{band_um:g} µm, the paper's accuracy specification)")
    fig.legend(loc="outside lower center", ncols=2, fontsize="small")  # beside the data, never over it
    drawn.append(("error", fig))

    fig, ax = figure()
    forces = (
        ("master mesh force", s.master_mesh_force_N),
        ("slave mesh force", s.slave_mesh_force_N),
        ("measured preload (magnitude)",
         None if s.slave_mesh_force_N is None else m.measured_preload_N(s.slave_mesh_force_N)),
        ("commanded preload (magnitude)", s.preload_command_N),
        ("cutting force", s.cutting_force_N),
        ("DOB estimate", s.dob_estimate_N),
    )
    for label, force in forces:
        if force is not None:
            ax.plot(s.time_s, force * m.KN_PER_N, label=label)
    ax.set(xlabel="time (s)", ylabel="force on the carriage, +x (kN)", title=f"Forces, {title}")
    fig.legend(loc="outside lower center", ncols=2, fontsize="small")  # beside the data, never over it
    drawn.append(("forces", fig))
    if result.get("iso230_2_targets"):
        from ck_analysis.figures import iso230_2_deviations  # it draws on this module's band

        drawn.append(("iso230_2", iso230_2_deviations({f"{result.get('drive', '')} drive":
                                                       result["iso230_2_targets"]})))
    if result.get("friction_points"):
        from ck_analysis.figures import friction_characteristic

        found = result.get("friction", {})
        fitted = fid.FrictionFit(found.get("coulomb_N", math.nan), found.get("stribeck_N", 0.0),
                                 found.get("stribeck_velocity_m_s", math.nan), found.get("viscous_Ns_per_m", math.nan),
                                 found.get("fit_rms_N", math.nan))
        feedforward = friction_report.feedforward_of(params)
        drawn.append(("friction", friction_characteristic(result["friction_points"], fitted, feedforward, title)))
    return drawn


def write_plots(path_or_bagdata: str | Path | BagData, result: Mapping[str, Any], plots_dir: str | Path) -> list[Path]:
    """Write the run's :func:`figures` into ``plots_dir`` as ``<bag>_<name>.png``; returns their paths."""
    bag = read_bag(path_or_bagdata) if isinstance(path_or_bagdata, (str, Path)) else path_or_bagdata
    drawn = figures(bag, result)
    stem = Path(Path(str(result.get("bag") or "run")).name.removesuffix(".part")).stem  # x.mcap.part: x
    return [save_figure(fig, Path(plots_dir) / f"{stem}_{name}.png") for name, fig in drawn]
