"""The design check of one parameter set: strength, stiffness and modes, loops, tuner, cross-check.

:func:`run_design` assembles every result as a JSON-ready dict (SI units as the keys say; ``None``
where a value is infinite or undefined, e.g. a gain margin of a loop that never reaches -180°)
and writes the Bode plots; :func:`format_design` prints it for the terminal.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ck_analysis.design import plots
from ck_analysis.design.disturbance import rejection_table
from ck_analysis.design.gear_strength import strength_check
from ck_analysis.design.identify import cross_check
from ck_analysis.design.loops import LOOP_BREAKS, closed_loop, loop_transfer, spectral_radius
from ck_analysis.design.margins import (
    Margins,
    bandwidth_Hz,
    complementary,
    gain_crossings_Hz,
    grid_Hz,
    margins_control,
    margins_grid,
    peak_dB,
    response,
    sensitivity_peak,
)
from ck_analysis.design.preload_check import preload_rules
from ck_analysis.design.setpoint_filter import (
    BAND_STOP_DAMPING,
    BAND_STOP_DEPTH,
    BAND_STOP_HZ,
    band_stop,
    filtered_torque_break,
    response_at,
)
from ck_analysis.design.stiffness_modes import PAPER_FIRST_MODE_HZ, modes, paper_mode_comparison, stiffness_report
from ck_analysis.design.tuning import (
    BOUND_TOLERANCE_DB,
    HALF_POWER_DB,
    TuningTargets,
    check_targets,
    speed_crossover_fraction_of,
    tune,
)
from ck_analysis.schema import versioned
from ck_contract.derived import derive
from ck_contract.errors import ParameterError
from ck_contract.params import changed_from_defaults
from ck_contract.scenarios import ACCEL_M_S2, DESIGN_THRUST_N

Params = Mapping[str, float | int | str | bool]
TUNED_DIGITS = 3  # significant digits of the gains in the parameter file
TARGETS = TuningTargets()
BINDING_TOLERANCE = 0.01  # relative distance of a margin from its target that counts as reaching it
PAPER = {"phase_margin_deg": 62.0, "gain_margin_dB": 12.0, "force_loop_bandwidth_Hz": 50.0,
         "first_mode_Hz": PAPER_FIRST_MODE_HZ, "baseline_phase_margin_deg": 50.0}
DEFINITIONS = {
    "margins": "upper gain margin = smallest 1/|L| above 0 dB at a -180° crossing; phase margin = "
               "180° + ∠L at the |L| = 1 crossing with the smallest |PM|; discrete loops at control.period_s",
    "bandwidth": "first frequency where the closed loop L/(1+L) falls 3 dB below its low-frequency value",
    "sensitivity_peak": "Ms = largest 1/|1+L| in dB, and where: 1/Ms is the Nyquist curve's shortest distance "
                        "from -1, whichever gain crossing the phase margin is read at",
    "gain_crossings": "every frequency where |L| crosses 1 (the phase margin is read at one of them)",
    "force_loop_bandwidth": "of the force feedback loop L/(1+L) broken at the slave mesh-force measurement; "
                            "the command response with the preload feedforward is listed apart",
    "force_loop_peak_above_target": "largest |T|/|T(0)| of that loop at and above the tuner's force bandwidth "
                                    "target, and where: the tuner holds it at -3 dB, so a peak at a mode above "
                                    "the -3 dB bandwidth shows the mode lifting |T| back to the -3 dB level",
    "speed_crossover_fraction": "speed PI gain over the rigid inertia M_tot (r/i)^2 (its crossover on the rigid "
                                "drive, rad/s) over 2π times the first mode",
    "rejection_ratio": "compliance |e/F| of a carriage force without the DOB compensation over the compliance "
                       "with it, at one frequency",
}


def _json(value: Any) -> Any:
    """JSON-ready copy: dataclasses and arrays to lists/dicts, non-finite floats to None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_json(v) for v in value]
    if isinstance(value, complex | np.complexfloating):
        return {"magnitude": _json(abs(value)), "phase_deg": _json(math.degrees(np.angle(value)))}
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def round_sig(x: float, digits: int = TUNED_DIGITS) -> float:
    """``x`` rounded to ``digits`` significant digits."""
    return float(f"{x:.{digits - 1}e}")


def _loops(p: Params) -> dict[str, dict[str, Any]]:
    single = {**p, "control.drive": "single_pid"}
    out: dict[str, dict[str, Any]] = {}
    for name in LOOP_BREAKS:
        loop = loop_transfer(single if name == "baseline" else p, name)
        margins = margins_grid(loop)
        ms_dB, ms_Hz = sensitivity_peak(loop)
        no_feedback = bool(np.max(np.abs(response(loop, grid_Hz(loop)))) == 0.0)
        out[name] = {**dataclasses.asdict(margins), "no_feedback": no_feedback,
                     "bandwidth_Hz": bandwidth_Hz(complementary(loop)),
                     "sensitivity_peak_dB": ms_dB, "sensitivity_peak_Hz": ms_Hz,
                     "gain_crossings_Hz": gain_crossings_Hz(loop),
                     "python_control": dataclasses.asdict(margins_control(loop))}
    return out


BREAK_CHECKS = (
    ("torque", "master torque command into the drive"),
    ("scale", "linear-scale signal into every law that reads it (master, DOB)"),
    ("force", "slave mesh-force measurement into the force loop"),
)
"""The breaks whose margins the acceptance names, with what each cuts."""


INTEGRAL_STRETCH = 4.0  # the filter check also tries the speed PI with this many times its integral time


def _setpoint_filter_check(p: Params) -> dict[str, Any]:
    """What a current-setpoint band-stop (:mod:`ck_analysis.design.setpoint_filter`) does to the
    torque-command break: the filter's closed-form checks and the break's margins with it, also with a
    speed integral :data:`INTEGRAL_STRETCH` times longer."""
    p = {**p, "servo.setpoint_filter_Hz": 0.0}  # the drive without a filter of its own, and this band-stop
    notch = band_stop(p)
    slow_integral = {**p, "master.speed_integral_time_s": INTEGRAL_STRETCH * float(p["master.speed_integral_time_s"])}
    d = derive(p)
    return {"band_stop_Hz": BAND_STOP_HZ, "damping": BAND_STOP_DAMPING, "depth": BAND_STOP_DEPTH,
            "motor_inertia_share": d.motor_mass_kg / d.total_mass_kg, "modes_Hz": [m.frequency_Hz for m in modes(p)],
            "current_loop_Hz": float(p["servo.natural_freq_Hz"]),
            "dc_gain": abs(response_at(notch, 1e-6)), "centre_gain": abs(response_at(notch, BAND_STOP_HZ)),
            "torque_break": dataclasses.asdict(filtered_torque_break(p, notch)),
            "torque_break_slow_integral": dataclasses.asdict(filtered_torque_break(slow_integral, notch))}


BREAK_GM_TOLERANCE_DB = 0.1  # a break this close under its gain floor counts as meeting it: 3-digit gains
BREAK_PM_TOLERANCE_DEG = 0.5  # the same for the phase floor


def _modes_text(check: Mapping[str, Any]) -> str:
    return "/".join(f"{f:.0f}" for f in check["modes_Hz"])


def _torque_reason(m: Mapping[str, Any], check: Mapping[str, Any], p: Params) -> str:
    """Why the torque-command break misses its floor, from where its margins are read (above or
    below the first mode), and what a band-stop does (``check``: :func:`_setpoint_filter_check`)."""
    first_mode = min(check["modes_Hz"])
    above, below = [], []
    gm, pm = m["gain_margin_dB"], m["phase_margin_deg"]
    if gm < TARGETS.break_gain_margin_dB - BREAK_GM_TOLERANCE_DB:
        f180 = m["phase_crossover_Hz"]
        (above if f180 > first_mode else below).append(f"GM {gm:.1f} dB at the -180° crossing ({f180:.0f} Hz)")
    if pm < TARGETS.break_phase_margin_deg - BREAK_PM_TOLERANCE_DEG:
        fc = m["crossover_Hz"]
        (above if fc > first_mode else below).append(f"PM {pm:.1f}° at the {fc:.0f} Hz crossover")
    parts = []
    if above:
        parts.append(f"{' and '.join(above)} above the modes ({_modes_text(check)} Hz), where the master motor turns "
                     f"on its own inertia ({check['motor_inertia_share']:.2f} of the drive's) and the sample hold and "
                     f"the {check['current_loop_Hz']:g} Hz current loop take the phase")
    if below:
        parts.append(f"{' and '.join(below)} below the first mode ({first_mode:.0f} Hz), in the speed loop's band, "
                     "where the speed PI, the position P and the slave coupling take the phase")
    notch, slow = check["torque_break"], check["torque_break_slow_integral"]
    text = f"not met: {'; '.join(parts)}"
    centre_Hz = float(p["servo.setpoint_filter_Hz"])
    if centre_Hz > 0.0:
        text += f"; these margins hold the drive's {centre_Hz:g} Hz current-setpoint band-stop (servo.setpoint_*)"
    else:
        text += (f"; a current-setpoint band-stop at {check['band_stop_Hz']:g} Hz (SINAMICS filter type, depth "
                 f"{check['depth']:g}) would leave GM {_f(notch['gain_margin_dB'], '.1f')} dB, PM "
                 f"{_f(notch['phase_margin_deg'], '.0f')}° at {_f(notch['crossover_Hz'], '.0f')} Hz "
                 f"({_f(slow['phase_margin_deg'], '.0f')}° with a {INTEGRAL_STRETCH:g} times longer speed integral "
                 f"time), so the defaults set none (try one: --set servo.setpoint_filter_Hz={check['band_stop_Hz']:g})")
    fraction = speed_crossover_fraction_of(p)
    if math.isclose(fraction, TARGETS.speed_crossover_fraction or math.nan, rel_tol=BINDING_TOLERANCE):
        text += (f"; the speed crossover is fixed at {TARGETS.speed_crossover_fraction} x first mode because the "
                 "±0.5 µm standstill needs it: the tuning that meets this break too (MARGINS_FIRST, "
                 "docs/margins_first.yaml) takes it and Kp to under half, and the axis then "
                 "hunts at rest (ckdrive run step --params docs/margins_first.yaml)")
    return text + _given_note(p)


def _given_note(p: Params) -> str:
    """Which parameters the verdict follows from, when they are not the CK61250 defaults."""
    changed = changed_from_defaults(p)
    return f" (with the parameters given; they differ from the CK61250 defaults in {', '.join(changed)})" \
        if changed else " (at the CK61250 defaults)"


def _break_margins(loops: Mapping[str, Mapping[str, Any]], filter_check: Mapping[str, Any],
                   p: Params) -> list[dict[str, Any]]:
    """GM/PM at each break of :data:`BREAK_CHECKS` against the acceptance floor (12 dB, 45°, each
    less its tolerance: :data:`BREAK_GM_TOLERANCE_DB`, :data:`BREAK_PM_TOLERANCE_DEG`), and why a
    floor is not met where it is not (``filter_check``: :func:`_setpoint_filter_check`)."""
    rows = []
    for name, what in BREAK_CHECKS:
        m = loops[name]
        gm_ok = m["gain_margin_dB"] >= TARGETS.break_gain_margin_dB - BREAK_GM_TOLERANCE_DB
        pm_ok = m["phase_margin_deg"] >= TARGETS.break_phase_margin_deg - BREAK_PM_TOLERANCE_DEG
        reason = ""
        if not (gm_ok and pm_ok):
            reason = _torque_reason(m, filter_check, p) if name == "torque" else "not met" + _given_note(p)
        rows.append({"break": name, "cuts": what, "gain_margin_dB": m["gain_margin_dB"],
                     "phase_margin_deg": m["phase_margin_deg"], "crossover_Hz": m["crossover_Hz"],
                     "lower_gain_margin_dB": m["lower_gain_margin_dB"],
                     "gain_margin_floor_dB": TARGETS.break_gain_margin_dB,
                     "phase_margin_floor_deg": TARGETS.break_phase_margin_deg,
                     "gain_margin_tolerance_dB": BREAK_GM_TOLERANCE_DB,
                     "phase_margin_tolerance_deg": BREAK_PM_TOLERANCE_DEG, "met": gm_ok and pm_ok,
                     "reason": reason})
    return rows


def _fraction_note(result: Mapping[str, Any]) -> str:
    """Which margin set the speed-crossover fraction (the tuner's bounds the gains reach)."""
    loops = result["loops"]
    gm, pm = TARGETS.position_gain_margin_dB, TARGETS.speed_phase_margin_deg
    reached = []
    if math.isclose(result["gain_margin_dB"], gm, rel_tol=BINDING_TOLERANCE):
        reached.append(f"this {gm:g} dB")
    if math.isclose(loops["speed"]["phase_margin_deg"], pm, rel_tol=BINDING_TOLERANCE):
        reached.append(f"the speed loop's {pm:g}° phase margin")
    fraction = result["speed_crossover_fraction"]
    sp = loops["speed"]
    speed = (f"speed loop PM {sp['phase_margin_deg']:.1f}° at its {sp['crossover_Hz']:.1f} Hz crossover, GM "
             f"{sp['gain_margin_dB']:.1f} dB at {sp['phase_crossover_Hz']:.1f} Hz; the speed crossover fraction is "
             "the rigid-body design value K_v / J over the first mode, not that crossover; the position loop's "
             f"-180° at {loops['position']['phase_crossover_Hz']:.1f} Hz")
    if reached:
        return (f"a bound of the tuner: the speed crossover ({fraction:.3f} x first mode) is the largest that keeps "
                f"GM ≥ {gm:g} dB and the speed loop's PM ≥ {pm:g}°; set by {' and '.join(reached)} ({speed})")
    if math.isclose(fraction, TARGETS.speed_crossover_fraction or math.nan, rel_tol=BINDING_TOLERANCE):
        return (f"the speed crossover ({fraction:.3f} x first mode) is fixed by the standstill requirement "
                f"(TuningTargets.speed_crossover_fraction), not by this margin or the speed loop's {pm:g}° ({speed})")
    return (f"the speed crossover ({fraction:.3f} x first mode) is the parameters' own; no margin here binds it "
            f"({speed})")


def _position_margin_note(phase_margin_deg: float, p: Params) -> str:
    """Whether the position loop's phase margin is the tuner's target, or the parameters' Kp moved it."""
    target = TARGETS.position_phase_margin_deg
    if abs(phase_margin_deg - target) <= BINDING_TOLERANCE * target:
        return "the tuner's target: Kp is solved for it on this plant"
    return (f"off the tuner's {target:g}° target: master.position_gain_per_s = "
            f"{float(p['master.position_gain_per_s']):g} is not the Kp solved for it")


def _force_note(result: Mapping[str, Any]) -> str:
    force = result["loops"]["force"]
    bandwidth, target = result["force_loop_bandwidth_Hz"], TARGETS.force_bandwidth_Hz
    peak, peak_Hz = result["force_loop_peak_above_target_dB"], result["force_loop_peak_above_target_Hz"]
    f1 = result["first_mode_Hz"]
    margins = f"force loop PM {force['phase_margin_deg']:.0f}°, GM {force['gain_margin_dB']:.1f} dB"
    if bandwidth > f1:
        return (f"not a bandwidth: |T| stays above -3 dB past our first mode ({f1:.1f} Hz), held up by the modes "
                f"(|T| above the tuner's {target:g} Hz target peaks at {peak:+.1f} dB at {peak_Hz:.0f} Hz), so the "
                f"-3 dB frequency is where that resonance ends; the force gain is above the tuner's ({margins})")
    if bandwidth > (1.0 + BINDING_TOLERANCE) * target:
        return (f"above the tuner's {target:g} Hz target: the force gain is above the tuner's; {f1 / bandwidth:.2f}x "
                f"below our first mode ({margins})")
    if bandwidth >= (1.0 - BINDING_TOLERANCE) * target:
        return f"the tuner's target, {f1 / bandwidth:.2f}x below our first mode ({margins})"
    if peak < HALF_POWER_DB - BOUND_TOLERANCE_DB:
        return f"below the tuner's force gain: |T| above the {target:g} Hz target peaks at {peak:.1f} dB ({margins})"
    return (f"the tuner holds |T| at or below -3 dB from its {target:g} Hz target up; the {f1:.1f} Hz "
            f"anti-phase mode lifts |T| to {peak:.1f} dB at {peak_Hz:.0f} Hz, so |T| falls through -3 dB before the "
            f"target (the paper's ratio, 50 Hz under 120 Hz, puts {f1 * 50.0 / PAPER_FIRST_MODE_HZ:.0f} Hz under our "
            f"first mode; {margins})")


def _paper_rows(result: Mapping[str, Any], p: Params) -> list[dict[str, Any]]:
    loops = result["loops"]
    base = loops["baseline"]
    return [
        {"quantity": "position loop phase margin", "unit": "deg", "ours": result["phase_margin_deg"],
         "paper": PAPER["phase_margin_deg"], "note": _position_margin_note(result["phase_margin_deg"], p)},
        {"quantity": "position loop gain margin", "unit": "dB", "ours": result["gain_margin_dB"],
         "paper": PAPER["gain_margin_dB"], "note": _fraction_note(result)},
        {"quantity": "force loop closed-loop bandwidth", "unit": "Hz", "ours": result["force_loop_bandwidth_Hz"],
         "paper": PAPER["force_loop_bandwidth_Hz"], "note": _force_note(result)},
        {"quantity": "first structural resonance", "unit": "Hz", "ours": result["first_mode_Hz"],
         "paper": PAPER["first_mode_Hz"], "note": paper_mode_comparison(p)},
        {"quantity": "baseline PID phase margin", "unit": "deg", "ours": base["phase_margin_deg"],
         "paper": PAPER["baseline_phase_margin_deg"],
         "note": f"reached at a {base['crossover_Hz']:.1f} Hz crossover: the single drive's resonance at "
                 f"{base['phase_crossover_Hz']:.0f} Hz leaves {base['gain_margin_dB']:.1f} dB of gain margin"},
    ]


def _tuning(p: Params) -> dict[str, Any]:
    gains = tune(p, TARGETS)
    return {
        "targets": dataclasses.asdict(TARGETS),
        "gains": gains,
        "speed_crossover_fraction": speed_crossover_fraction_of({**p, **gains}),
        "gains_rounded": {k: round_sig(v) for k, v in gains.items()},
        "parameter_file_matches": {k: math.isclose(float(p[k]), round_sig(v), rel_tol=1e-9) for k, v in gains.items()},
    }


def run_design(params: Params, json_path: str | Path | None = None, plots_dir: str | Path | None = None,
               tune_gains: bool = True, identification: bool = True) -> dict[str, Any]:
    """Design check of ``params``; optional JSON file and PNG plots. ``tune_gains`` adds the tuner's
    gains (about 20 s), ``identification`` the nonlinear-plant cross-check (about 2 s). The report
    is of the dual drive (``control.drive`` = ``dual``; it holds the baseline PID's loop and the
    one-motor cascade's tuned gains): another drive raises :class:`ParameterError`."""
    if params["control.drive"] != "dual":
        raise ParameterError(f"design of control.drive {params['control.drive']!r}; allowed: 'dual' (the report "
                             "designs the dual drive, with the baseline PID's loop and the one-motor cascade's gains)")
    p = dict(params)
    stiff = stiffness_report(p)
    strength = strength_check(p)
    worst = max(strength.cases, key=lambda c: c.sigma_F_MPa)
    loops = _loops(p)
    filter_check = _setpoint_filter_check(p)
    position = loops["position"]
    force_command = closed_loop(p, ["F_ref"], ["F_s"])
    force_peak_dB, force_peak_Hz = peak_dB(complementary(loop_transfer(p, "force")), TARGETS.force_bandwidth_Hz)
    result: dict[str, Any] = {
        "phase_margin_deg": position["phase_margin_deg"],
        "gain_margin_dB": position["gain_margin_dB"],
        "crossover_Hz": position["crossover_Hz"],
        "force_loop_bandwidth_Hz": loops["force"]["bandwidth_Hz"],
        "force_loop_peak_above_target_dB": force_peak_dB,
        "force_loop_peak_above_target_Hz": force_peak_Hz,
        "speed_crossover_fraction": speed_crossover_fraction_of(p),
        "first_mode_Hz": stiff.modes[0].frequency_Hz,
        "modes_Hz": [m.frequency_Hz for m in stiff.modes],
        "static_stiffness_N_per_um": stiff.static_N_per_um,
        "contact_ratio": strength.contact_ratio,
        "sigma_F_MPa": worst.sigma_F_MPa,
        "sigma_H_MPa": worst.sigma_H_MPa,
        "safety_factor_F": worst.safety_factor_F,
        "safety_factor_H": worst.safety_factor_H,
        "strength_case": worst.name,
        "overlap_ratio": strength.overlap_ratio,
        "position_loop_bandwidth_Hz": position["bandwidth_Hz"],
        "force_command_bandwidth_Hz": bandwidth_Hz(force_command),
        "baseline_phase_margin_deg": loops["baseline"]["phase_margin_deg"],
        "baseline_gain_margin_dB": loops["baseline"]["gain_margin_dB"],
        "loops": loops,
        "torque_setpoint_filter": filter_check,
        "break_margins": _break_margins(loops, filter_check, p),
        "position_margins_by_feed": {
            label: dataclasses.asdict(margins_grid(loop_transfer(p, "position", sign)))
            for label, sign in (("+x feed", 1), ("-x feed", -1))
        },
        "stability": {
            "dual_spectral_radius": spectral_radius(p),
            "baseline_spectral_radius": spectral_radius({**p, "control.drive": "single_pid"}),
        },
        "stiffness": stiff,
        "strength": strength,
        "preload_rules": [{**dataclasses.asdict(rule), "met": rule.met} for rule in preload_rules(p)],
        "disturbance_rejection": rejection_table(p),
        "dob_compensation": bool(p["master.dob_compensation"]),
        "tuning_warnings": check_targets(p),
        "definitions": DEFINITIONS,
    }
    result["stability"]["stable"] = max(result["stability"].values()) < 1.0
    result["paper_comparison"] = _paper_rows(result, p)
    ident = cross_check(p) if identification else {}
    result["identification"] = ident
    if tune_gains:
        result["tuning"] = _tuning(p)
    if plots_dir is not None:
        result["plots"] = _write_plots(p, loops, ident, Path(plots_dir))
    out = versioned(_json(result))
    if json_path is not None:
        Path(json_path).write_text(json.dumps(out, indent=2), encoding="utf-8")
    return out


def _write_plots(p: Params, loops: Mapping[str, Mapping[str, Any]], ident: Mapping[str, Any],
                 folder: Path) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in plots.LOOP_TITLES:
        path = folder / f"bode_{name}.png"
        q = {**p, "control.drive": "single_pid"} if name == "baseline" else p
        fields = {f.name: loops[name][f.name] for f in dataclasses.fields(Margins)}
        plots.loop_bode(q, name, Margins(**fields), path)
        written.append(str(path))
    path = folder / "disturbance.png"
    plots.disturbance_bode(p, path)
    written.append(str(path))
    for key, run in ident.items():
        path = folder / f"identification_{key}.png"
        plots.identification_bode(run, path)
        written.append(str(path))
    return written


def _f(value: float | None, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def _verdict(row: Mapping[str, Any]) -> str:
    """A break's verdict; "met" under a floor says by how much its tolerance allows."""
    if not row["met"]:
        return row["reason"]
    short = []
    if row["gain_margin_dB"] is not None and row["gain_margin_dB"] < row["gain_margin_floor_dB"]:
        short.append(f"GM {row['gain_margin_floor_dB'] - row['gain_margin_dB']:.2f} dB")
    if row["phase_margin_deg"] is not None and row["phase_margin_deg"] < row["phase_margin_floor_deg"]:
        short.append(f"PM {row['phase_margin_floor_deg'] - row['phase_margin_deg']:.2f}°")
    if not short:
        return "met"
    return (f"met within tolerance ({' and '.join(short)} under the floor; allowed {row['gain_margin_tolerance_dB']:g} "
            f"dB / {row['phase_margin_tolerance_deg']:g}°, what the parameter file's 3-digit gains move a margin)")


def _lower_gm_text(row: Mapping[str, Any]) -> str:
    """The lower gain margin of a conditionally stable break (|L| > 1 at a -180° crossing), if any."""
    lower = row["lower_gain_margin_dB"]
    return "" if lower is None else f" (lower GM {lower:.1f} dB: a gain {-lower:.1f} dB lower destabilises it)"


def format_design(result: Mapping[str, Any]) -> str:
    """Terminal summary of a :func:`run_design` result."""
    lines = ["CK61250 design check", "", "Gear pair (pinion on rack)"]
    st = result["strength"]
    lines.append(f"  contact ratio {result['contact_ratio']:.3f}, overlap ratio {result['overlap_ratio']:.3f}, "
                 f"Lewis Y {st['lewis_Y']:.3f}, Y_F {st['form']['Y_F']:.3f}, Y_S {st['form']['Y_S']:.3f}")
    for case in st["cases"]:
        lines.append(
            f"  {case['name']:<6} F_t {case['tangential_force_N'] / 1e3:5.1f} kN: "
            f"Lewis {case['sigma_lewis_MPa']:5.0f} MPa, σ_F {case['sigma_F_MPa']:5.0f} MPa "
            f"(S_F {case['safety_factor_F']:.2f}), σ_H {case['sigma_H_MPa']:5.0f} MPa "
            f"(S_H {case['safety_factor_H']:.2f}), motor {case['motor_torque_Nm']:.0f} Nm")
    sf = result["stiffness"]
    lines += ["", f"Preload (vendor rules, REFERENCE §5; duty: {ACCEL_M_S2:g} m/s² and the "
                  f"{DESIGN_THRUST_N / 1e3:g} kN cut)"]
    for rule in result["preload_rules"]:
        relation = ">=" if rule["at_least"] else "<="
        lines.append(f"  {'met    ' if rule['met'] else 'NOT MET'} {rule['value_N'] / 1e3:7.2f} kN {relation} "
                     f"{rule['bound_N'] / 1e3:7.2f} kN  {rule['rule']}")
    lines += ["", "Stiffness and modes",
              f"  {sf['formula']}: {result['static_stiffness_N_per_um']:.0f} N/µm "
              f"(branch {sf['branch_N_per_m'] / 1e6:.0f} N/µm)"]
    for mode in sf["modes"]:
        lines.append(f"  {mode['frequency_Hz']:6.1f} Hz  {mode['description']}")
    lo, hi = sf["mode_range_Hz"]
    lines.append(f"  first mode over the mesh cycle: {lo:.1f}-{hi:.1f} Hz; mesh frequency at 12 m/min "
                 f"{sf['mesh_frequency_Hz']:.2f} Hz")
    for row in sf["mesh_table"]:
        lines.append(f"    {row['harmonic']} x f_m = {row['frequency_Hz']:6.2f} Hz, nearest mode "
                     f"{row['nearest_mode_Hz']:.1f} Hz (x{row['ratio']:.1f})")
    lines += ["", "Loops (margins: GM dB / PM deg at crossover Hz; closed-loop bandwidth Hz; sensitivity peak Ms "
                  "dB at Hz; how many times |L| crosses 0 dB)"]
    for name, m in result["loops"].items():
        if m["no_feedback"]:
            lines.append(f"  {name:<9} no loop: |L| = 0 at every frequency (no law reads this signal with these "
                         "parameters)")
            continue
        lines.append(f"  {name:<9} GM {_f(m['gain_margin_dB'], '6.1f')}  PM {_f(m['phase_margin_deg'], '6.1f')} at "
                     f"{_f(m['crossover_Hz'], '6.1f')} Hz  bandwidth {_f(m['bandwidth_Hz'], '6.1f')}  "
                     f"Ms {_f(m['sensitivity_peak_dB'], '5.1f')} at {_f(m['sensitivity_peak_Hz'], '6.1f')} Hz  "
                     f"{len(m['gain_crossings_Hz'])} x 0 dB")
    where = "; ".join(f"{name}: {title}" for name, title in plots.LOOP_TITLES.items())
    lines.append(f"  where each is broken: {where}")
    lines.append("  PM is read at the 0 dB crossing with the smallest |PM|; a negative PM there in a drive whose "
                 "spectral radius is below 1 is a crossing the Nyquist curve passes on the stable side of -1 "
                 "(Ms says how close)")
    peak, peak_Hz = result["force_loop_peak_above_target_dB"], result["force_loop_peak_above_target_Hz"]
    lines.append(f"  force loop |T| at and above {TARGETS.force_bandwidth_Hz:g} Hz peaks at {peak:.2f} dB "
                 f"({peak_Hz:.1f} Hz); speed crossover {result['speed_crossover_fraction']:.3f} x first mode")
    lines.append(f"  at every break (floor GM {TARGETS.break_gain_margin_dB:g} dB, "
                 f"PM {TARGETS.break_phase_margin_deg:g}°; the position loop's PM "
                 f"{TARGETS.position_phase_margin_deg:g}° is the paper's):")
    for row in result["break_margins"]:
        lines.append(f"    {row['break']:<7} GM {_f(row['gain_margin_dB'], '5.1f')} dB  "
                     f"PM {_f(row['phase_margin_deg'], '5.1f')}°{_lower_gm_text(row)}  {_verdict(row)}  "
                     f"({row['cuts']})")
    stab = result["stability"]
    lines.append(f"  closed-loop spectral radius: dual {stab['dual_spectral_radius']:.4f}, baseline "
                 f"{stab['baseline_spectral_radius']:.4f} ({'stable' if stab['stable'] else 'UNSTABLE'})")
    lines += ["", "Carriage force -> position error (µm/kN), with / without DOB, rejection ratio"
              + ("" if result["dob_compensation"] else " (these parameters run without it: master.dob_compensation "
                 "false, so the drive is the 'without' column)")]
    for row in result["disturbance_rejection"]:
        lines.append(f"  {row['freq_Hz']:5.1f} Hz: {row['with_dob_um_per_kN']:7.3f} / "
                     f"{row['without_dob_um_per_kN']:7.3f}  ratio {row['rejection_ratio']:5.2f} "
                     f"(ideal DOB {row['ideal_ratio']:.2f})")
    if result["identification"]:
        lines += ["", "Cross-check: scale loop identified on the nonlinear plant vs the linear model of the same "
                      "steady +x feed (its reducer efficiency applied, where the loops above take η = 1, the tuning "
                      "model), at the identification's 1 Hz lines: so the model's margins here are not the scale "
                      "row's"]
        for key, run in result["identification"].items():
            mm, mo = run["measured_margins"], run["model_margins"]
            lines.append(f"  {key}: PM {_f(mm['phase_margin_deg'], '.1f')} vs {_f(mo['phase_margin_deg'], '.1f')} deg, "
                         f"GM {_f(mm['gain_margin_dB'], '.1f')} vs {_f(mo['gain_margin_dB'], '.1f')} dB, "
                         f"max line error {run['max_phase_error_deg']:.1f} deg / {run['max_gain_error_dB']:.2f} dB")
    if "tuning" in result:
        lines += ["", "Tuner gains for these parameters with the default targets (3 significant digits; [differs]: "
                      "the parameters in use hold another value), "
                      f"speed crossover {result['tuning']['speed_crossover_fraction']:.3f} x first mode"]
        for name, value in result["tuning"]["gains_rounded"].items():
            same = result["tuning"]["parameter_file_matches"][name]
            lines.append(f"  {name} = {value:.3g}" + ("" if same else "  [differs]"))
    for warning in result["tuning_warnings"]:
        lines.append(f"  warning: {warning}")
    lines += ["", "Against the paper"]
    for row in result["paper_comparison"]:
        lines.append(f"  {row['quantity']}: ours {_f(row['ours'], '.1f')} {row['unit']}, paper {row['paper']:g} "
                     f"{row['unit']}. {row['note']}")
    return "\n".join(lines)
