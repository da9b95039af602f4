"""The paper's tables beside ours, and the report text, from a ``ckdrive paper`` results dict.

The paper's values are those of REFERENCE §1 (the paper's prose; its tables were lost).
Each row names the run and metric it is computed from (docs/metrics.md defines every metric),
puts our value next to the paper's and says in a sentence how they differ and why. Nothing here
changes a definition to meet a paper number.

``results`` layout (written by :mod:`ck_analysis.paper`): ``runs[<scenario>_<drive>]`` with
``analysis`` (:func:`ck_analysis.analyze.analyze_data`) and ``budget``
(:meth:`ck_analysis.budget.ErrorBudget.summary`); ``sensitivity``
(:func:`ck_analysis.sensitivity.evaluate`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ck_analysis.budget import SOURCES

PAPER_SHARES_PCT = {"thermal": 38.0, "control": 22.0, "geometric": 18.0, "elastic": 12.0, "vibration": 10.0}
"""Paper Table 1: error shares at 50 kN, 12 m/min, ΔT = 5 °C (%)."""
AGREEMENT_FRACTION = 0.1
"""Ours and the paper's value agree when they differ by at most 10 % of the paper's."""

Path_ = tuple[str, ...]


def lookup(results: Mapping[str, Any], path: Path_) -> float | None:
    """The finite number at ``path`` in ``results``, or ``None`` when absent or not finite."""
    node: Any = results
    for key in path:
        if not isinstance(node, Mapping) or key not in node:
            return None
        node = node[key]
    if isinstance(node, bool) or not isinstance(node, (int, float)) or not math.isfinite(node):
        return None
    return float(node)


def fmt(value: float | None) -> str:
    """A number for a table: three significant digits, no exponent below 10⁴; ``—`` for none."""
    if value is None:
        return "—"
    value += 0.0  # -0.0 reads as 0
    if abs(value) >= 1000.0:
        return f"{value:,.0f}"
    return f"{value:.3g}"


def metric(run: str, group: str, name: str) -> Path_:
    """Path of metric ``group.name`` of run ``run`` in the results dict."""
    return ("runs", run, "analysis", group, name)


@dataclass(frozen=True)
class Row:
    """One quantity: the paper's value (``bound``: the paper states an upper limit), where ours is."""

    quantity: str
    unit: str
    paper: float | None
    path: Path_
    why: str
    paper_text: str = ""
    bound: bool = False


@dataclass(frozen=True)
class Table:
    """A rendered table: title, where its definitions are, header, cells, its data as records,
    and the figures (file names in ``figures/``) that go with it."""

    title: str
    definitions: str
    header: tuple[str, ...]
    cells: list[list[str]]
    records: list[dict[str, Any]]
    figures: tuple[str, ...] = ()

    def markdown(self) -> str:
        """The table as GitHub markdown, with its title and definitions line."""
        lines = [f"### {self.title}", "", f"Definitions: {self.definitions}.", "",
                 "| " + " | ".join(self.header) + " |", "|" + "---|" * len(self.header)]
        lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in self.cells]
        return "\n".join(lines)


REPORT_TITLE = "The paper's experiments, reproduced from recorded runs"
NOT_MADE = "Not in this report: its run was not made."


def made(results: Mapping[str, Any], path: Path_) -> bool:
    """Whether the run (or the sensitivity study) that ``path`` points into is in ``results``."""
    return path[1] in results.get("runs", {}) if path[0] == "runs" else path[0] in results


def _quantity(value: float, unit: str) -> str:
    return f"{fmt(value)} {unit}".strip()


def verdict(paper: float | None, ours: float | None, unit: str, bound: bool = False) -> str:
    """How our value stands against the paper's, in one sentence."""
    if ours is None:
        return "Not computed for this recording (the run's notes say why)."
    if paper is None:
        return "The paper gives no number."
    if bound:
        within = abs(ours) <= paper
        return "Within the paper's limit." if within else f"Above the paper's limit of {_quantity(paper, unit)}."
    if abs(ours - paper) <= AGREEMENT_FRACTION * abs(paper):
        return "Agrees with the paper within 10 %."
    if ours == 0.0:
        return "Ours is zero."
    if paper != 0.0 and ours / paper > 0.0:
        return f"{fmt(ours / paper)} times the paper's value."
    return f"Differs from the paper's {_quantity(paper, unit)} in sign or from zero."


def value_table(title: str, definitions: str, rows: Sequence[Row], results: Mapping[str, Any],
                figures: tuple[str, ...] = ()) -> Table:
    """Quantity, paper, ours, unit, source of ours, and the difference explained."""
    cells, records = [], []
    for row in rows:
        ours = lookup(results, row.path)
        said = verdict(row.paper, ours, row.unit, row.bound) if made(results, row.path) else NOT_MADE
        difference = f"{said} {row.why}"
        paper_text = row.paper_text or fmt(row.paper)
        source = ".".join(row.path[1:2] + row.path[3:]) if row.path[0] == "runs" else ".".join(row.path)
        cells.append([row.quantity, paper_text, fmt(ours), row.unit, f"`{source}`", difference])
        records.append({"quantity": row.quantity, "unit": row.unit, "paper": row.paper, "paper_text": paper_text,
                        "ours": ours, "source": source, "difference": difference})
    header = ("quantity", "paper", "ours", "unit", "ours from", "difference")
    return Table(title, definitions, header, cells, records, figures)


@dataclass(frozen=True)
class Comparison:
    """One quantity measured on both drives in the same scenario (paper Table 7)."""

    quantity: str
    unit: str
    paper_single: float | None
    paper_dual: float | None
    scenario: str
    group: str
    name: str
    why: str


def comparison_table(title: str, definitions: str, rows: Sequence[Comparison], results: Mapping[str, Any],
                     figures: tuple[str, ...] = (), baseline: str = "single") -> Table:
    """Baseline (the ``baseline`` drive) and proposed (dual) drive, the paper's values beside ours, and the ratios."""
    cells, records = [], []
    for row in rows:
        paths = [metric(f"{row.scenario}_{drive}", row.group, row.name) for drive in (baseline, "dual")]
        single, dual = (lookup(results, path) for path in paths)
        ratio = single / dual if single is not None and dual not in (None, 0.0) else None
        paper_ratio = (row.paper_single / row.paper_dual
                       if row.paper_single is not None and row.paper_dual not in (None, 0.0) else None)
        if not all(made(results, path) for path in paths):
            said = NOT_MADE
        elif single is None or dual is None:
            said = "Not computed for one of the drives (the runs' notes say why)."
        elif ratio is None:
            said = "Our dual drive's value is 0: there is no ratio."
        elif single == 0.0:
            said = f"Our baseline's value is 0, the dual drive's {_quantity(dual, row.unit)}: there is no ratio."
        elif paper_ratio is None:
            said = f"The paper gives no pair of numbers; our baseline is {fmt(ratio)} times the dual drive."
        else:
            said = f"The paper's baseline is {fmt(paper_ratio)} times its dual drive, ours {fmt(ratio)} times."
        difference = f"{said} {row.why}"
        source = f"{row.scenario}_{{{baseline},dual}}.{row.group}.{row.name}"
        cells.append([row.quantity, fmt(row.paper_single), fmt(single), fmt(row.paper_dual), fmt(dual), row.unit,
                      f"`{source}`", difference])
        records.append({"quantity": row.quantity, "unit": row.unit, "paper_single": row.paper_single,
                        "paper_dual": row.paper_dual, "ours_single": single, "ours_dual": dual,
                        "ours_ratio": ratio, "paper_ratio": paper_ratio, "source": source, "difference": difference})
    header = ("quantity", "paper baseline", "ours single", "paper dual", "ours dual", "unit", "ours from", "difference")
    return Table(title, definitions, header, cells, records, figures)


SHARE_WHY = {
    "thermal": "The linear scale grows with the bed, so α·(x − x0)·ΔT reaches the tool one to one; its size is "
               "set by the distance from the scale zero x0 and the rise ΔT, not by the drive.",
    "control": "In the sensitivity this is the whole error of the drive with ideal mechanics (the control error "
               "cannot be switched off), so it also holds what the loop makes of friction and the cut.",
    "geometric": "The rack's pitch errors and the scale's own error (its grade and interpolation error), in the "
                 "sensitivity run and the budget alike. The position loop follows the scale, so the scale's error "
                 "reaches the tool one to one, while the rack's pitch error only disturbs the force path and the "
                 "loop rejects it (a loop closed on the motor encoder would carry it one to one).",
    "elastic": "Measured as the change when the structure is made rigid. The scale does not see the tool-side "
               "deflection −F_cut / k_structure, so it enters the positioning error one to one while the cut "
               "lasts; Δmax misses it when the largest error falls outside the cut.",
    "vibration": "The time-varying mesh stiffness against its mean; its ripple is at the mesh frequency "
                 "(7.96 Hz at the 12 m/min rapid, less at a feed), inside the position loop's band.",
}


def shares_table(results: Mapping[str, Any]) -> Table:
    """Paper Table 1: each source's share, by sensitivity (Δmax, Δtrace) and by the budget."""
    cells, records = [], []
    for source in SOURCES:
        paper = PAPER_SHARES_PCT[source]
        sens = ("sensitivity", "sources", source)
        share = lookup(results, (*sens, "share_pct"))
        trace_share = lookup(results, (*sens, "trace_share_pct"))
        budget_share = lookup(results, ("runs", "accuracy_10s_dual", "budget", f"{source}_share_pct"))
        delta = lookup(results, (*sens, "delta_max_um"))
        said = verdict(paper, share, "%") if made(results, sens) else NOT_MADE
        difference = f"{said} {SHARE_WHY[source]}"
        cells.append([source, fmt(paper), fmt(share), fmt(trace_share), fmt(budget_share), fmt(delta), difference])
        records.append({"source": source, "paper_pct": paper, "share_pct": share, "trace_share_pct": trace_share,
                        "budget_share_pct": budget_share, "delta_max_um": delta, "difference": difference})
    header = ("source", "paper (%)", "ours, Δmax (%)", "ours, Δtrace (%)", "ours, budget (%)", "Δmax (µm)",
              "difference")
    return Table("Table 1: error shares (accuracy_10s, dual drive)", "docs/metrics.md § error budget and sensitivity",
                 header, cells, records, ("error_shares", "sensitivity", "accuracy_10s_dual_budget"))


def _tables_3_to_6() -> list[tuple[str, str, list[Row], tuple[str, ...]]]:
    r = metric
    band = "The ±15 µm accuracy band of the specification."
    return [
        ("Table 3: dynamic response (step, sine)", "docs/metrics.md § tracking", [
            Row("steady-state error, step", "µm", None, r("step_dual", "tracking", "steady_state_error_um"),
                "Mean error over the last 10 % of the step window; the paper says only 'in the µm range'.",
                paper_text="µm range"),
            Row("max tracking error, sine", "µm", 15.0, r("sine_dual", "tracking", "max_abs_error_um"),
                f"max |x_tool − x_ref| over the whole 2 mm, 1 Hz sine; the paper's trajectory is not given. {band}",
                paper_text="≤ 15", bound=True),
            Row("RMS error, sine", "µm", None, r("sine_dual", "tracking", "rms_error_um"),
                "Mean not removed; the paper's number is lost with its table."),
            Row("overshoot, ideal step (step_ideal)", "%", 57.0, r("step_ideal_dual", "tracking", "overshoot_pct"),
                "The paper's step is an ideal one, as step_ideal is; the paper credits its 57 % to a deliberately "
                "high gain, ours is the tuned loop's, on the tool position."),
            Row("settling time, ideal step (step_ideal)", "ms", 5.0, r("step_ideal_dual", "tracking",
                "settling_time_ms"), "Into ±2 % of the step (2 µm) for good, from the step; the paper states "
                "no band."),
            Row("overshoot, step through the interpolator", "%", None, r("step_dual", "tracking", "overshoot_pct"),
                "The same 0.1 mm step as a CNC commands it, through the jerk-limited interpolator (86 ms) with "
                "feed-forward; the paper has no such run, so no number of its stands beside it."),
            Row("settling time, step through the interpolator", "ms", None, r("step_dual", "tracking",
                "settling_time_ms"), "Into ±2 % of the step for good, counted from the end of the commanded move, "
                "as a drive's positioning-completion time is: 0 means the tool is inside the band from the "
                "command's arrival on."),
            Row("in-position time, step through the interpolator", "ms", None, r("step_dual", "tracking",
                "in_position_time_ms"), "From the end of the commanded move until the tool stays within the 10 µm "
                "CNC in-position window of the target (docs/metrics.md)."),
            Row("THD of the error, sine", "%", 88.0, r("sine_dual", "tracking", "thd_pct"),
                "Harmonics 2-10 of the reference frequency only; mesh-frequency ripple, the paper's stated cause, "
                "is not a harmonic of the reference and is counted in THD+N (next row)."),
            Row("THD+N of the error, sine", "%", None, r("sine_dual", "tracking", "thd_n_pct"),
                "Everything but DC and the fundamental, against the fundamental."),
            Row("peak drive force, sine", "kN", None, r("sine_dual", "tracking", "peak_force_kN"),
                "Net mesh force on the carriage."),
        ], tuple(f"{s}_dual_{kind}" for s in ("step", "sine") for kind in ("position", "error", "forces"))),
        ("Table 4: cutting-force disturbance (reversal_disturbance, 50 kN during 5-7 s)",
         "docs/metrics.md § disturbance", [
            Row("max error during the disturbance", "µm", 12.5, r("reversal_disturbance_dual", "disturbance",
                "max_error_um"), f"max |e| during 5-7 s. {band}"),
            Row("error std during", "µm", 3.2, r("reversal_disturbance_dual", "disturbance", "std_error_um"),
                "Population standard deviation of e during the window."),
            Row("error std before", "µm", 2.8, r("reversal_disturbance_dual", "disturbance", "std_error_before_um"),
                "Over the 2 s before the force: what the drive makes, plus the scale's reading noise "
                "(`scale.noise_m`)."),
            Row("recovery time", "s", 0.15, r("reversal_disturbance_dual", "disturbance", "recovery_time_s"),
                "Until the servo error stays within its before-band ± max(3σ, 1 µm) while the cut is on; read on "
                "the scale because the tool error keeps the static deflection F_cut / K_static the scale does not "
                "see; the paper defines no band."),
            Row("disturbance rejection ratio", "", 1.2, r("reversal_disturbance_dual", "disturbance",
                "rejection_ratio"), "Project definition (the paper gives none): static deflection of the bare "
                "mechanics over the error deviation; not comparable one to one."),
            Row("observer residual", "%", None, r("reversal_disturbance_dual", "disturbance",
                "observer_residual_pct"), "RMS of the DOB's estimation error against the cutting force."),
        ], ("reversal_disturbance_dual_error",)),
        ("Table 5: reversals (reversal_disturbance)", "docs/metrics.md § reversal", [
            Row("max reversal error", "µm", 8.7, r("reversal_disturbance_dual", "reversal", "max_error_um"),
                "max |e| over 0.1 s after each reversal."),
            Row("mean reversal error", "µm", 5.2, r("reversal_disturbance_dual", "reversal", "mean_error_um"),
                "Mean over the reversals of the reversal error."),
            Row("3σ of the reversal error", "µm", 4.8, r("reversal_disturbance_dual", "reversal", "three_sigma_um"),
                "Sample standard deviation over only the few reversals of a 10 s run."),
            Row("clearance elimination ratio", "%", 92.0, r("reversal_disturbance_dual", "reversal",
                "clearance_elimination_pct"), "Project definition (the paper gives none): 1 − lost motion of the "
                "master flank over the backlash gap; not comparable one to one."),
            Row("max lost motion", "µm", None, r("reversal_disturbance_dual", "reversal", "lost_motion_max_um"),
                "Change of the master branch deflection across a reversal."),
        ], ("reversal_disturbance_dual_position", "reversal_disturbance_dual_forces")),
        ("Table 6: accuracy prediction (accuracy_10s; iso230_2)", "docs/metrics.md § tracking, § iso230_2", [
            Row("max positioning error, 10 s cycle", "µm", 17.0, r("accuracy_10s_dual", "tracking",
                "max_abs_error_um"), "The largest |x_tool − x_ref| anywhere in the cycle (when: "
                "tracking.max_abs_error_at_s): the thermal growth there, which the scale carries one to one, plus "
                "the control error of that instant; the tool-side elastic deflection adds only while the cut is "
                "on. The paper's Table 7 gives 15 µm for its dual drive's max positioning error."),
            Row("RMS positioning error, 10 s cycle", "µm", 6.0, r("accuracy_10s_dual", "tracking", "rms_error_um"),
                "Mean not removed, so a thermal offset counts in full; the paper's limit is 8 µm."),
            Row("positioning error at rest, 10 s cycle", "µm", 15.0, r("accuracy_10s_dual", "positioning",
                "at_rest_max_um"), "At each programmed stop after the in-position time (docs/metrics.md § "
                "positioning), against the specification's full-stroke accuracy (better than ±15 µm), an "
                "error of this kind.", paper_text="≤ 15 (spec)", bound=True),
            Row("contouring error during the cut, 10 s cycle", "µm", None, r("accuracy_10s_dual", "positioning",
                "cut_max_um"), "max |e| while feeding under the 50 kN cut."),
            Row("following error in the rapid, 10 s cycle", "µm", None, r("accuracy_10s_dual", "positioning",
                "traverse_following_max_um"), "max |x_ref − x_scale| in the 12 m/min traverse: a lag, not an "
                "error of position."),
            Row("ISO 230-2 accuracy A", "µm", 16.0, r("iso230_2_dual", "iso230_2", "accuracy_A_um"),
                "The ISO 230-2 linear cycle over 2 m, 5 runs each way, without thermal rise or cut; each "
                "deviation is a single reading of the tool position at the end of a 1 s dwell, as the "
                "standard reads it."),
            Row("ISO 230-2 repeatability R", "µm", 4.0, r("iso230_2_dual", "iso230_2", "repeatability_R_um"),
                "Bidirectional R; runs that repeat exactly have s → 0 and R → |B|, the reversal value."),
            Row("ISO 230-2 unidirectional repeatability R↑", "µm", None, r("iso230_2_dual", "iso230_2",
                "repeatability_up_um"), "4 s↑ at the worst target."),
            Row("ISO 230-2 reversal value B", "µm", None, r("iso230_2_dual", "iso230_2", "reversal_B_um"),
                "max |x̄↑ − x̄↓| over the targets."),
            Row("thermal share", "%", 38.0, ("sensitivity", "sources", "thermal", "share_pct"),
                "From the sensitivity runs (Table 1)."),
            Row("control share", "%", 22.0, ("sensitivity", "sources", "control", "share_pct"),
                "From the sensitivity runs (Table 1)."),
        ], ("accuracy_10s_dual_error", "accuracy_10s_dual_budget", "iso230_2_deviations")),
    ]


TABLE7 = (
    Comparison("max positioning error, 10 s cycle", "µm", 45.0, 15.0, "accuracy_10s", "tracking", "max_abs_error_um",
               "Both drives carry the same thermal growth (the scale grows with the bed) and the same tool-side "
               "elastic deflection, which add to both. The paper's Table 6 gives 17 µm for its dual drive's max "
               "error of the same cycle."),
    Comparison("positioning error at rest, 10 s cycle", "µm", None, None, "accuracy_10s", "positioning",
               "at_rest_max_um", "At the programmed stops after the in-position time; the paper's 45 / 15 µm are "
               "its max positioning error (first row), it gives none at rest."),
    Comparison("contouring error during the cut, 10 s cycle", "µm", None, None, "accuracy_10s", "positioning",
               "cut_max_um", "max |e| while feeding under the 50 kN cut; the paper gives none."),
    Comparison("settling time, ideal step (step_ideal)", "ms", 25.0, 5.0, "step_ideal", "tracking",
               "settling_time_ms", "Into ±2 % (2 µm) of the 0.1 mm ideal step, as the paper applies it, measured "
               "the same way on both drives; left out where the tool has not come to rest (it moves more than the "
               "band over the window's last 10 %). The paper states no band."),
    Comparison("settling time, step through the interpolator", "ms", None, None, "step", "tracking",
               "settling_time_ms", "From the end of the jerk-limited interpolator's 86 ms move, as a drive's "
               "positioning-completion time; the paper has no such run."),
    Comparison("in-position time, step through the interpolator", "ms", None, None, "step", "tracking",
               "in_position_time_ms", "From the end of the commanded move until the tool stays within the 10 µm "
               "in-position window of the target."),
    Comparison("overshoot, ideal step (step_ideal)", "%", None, None, "step_ideal", "tracking", "overshoot_pct",
               "The paper reports overshoot and limit cycles for the baseline without numbers."),
    Comparison("max error during the cut", "µm", None, None, "reversal_disturbance", "disturbance", "max_error_um",
               "50 kN during 5-7 s; the single drive has neither preload nor disturbance observer."),
    Comparison("max reversal error", "µm", None, None, "reversal_disturbance", "reversal", "max_error_um",
               "The single drive crosses its backlash at every reversal."),
)


def build_tables(results: Mapping[str, Any]) -> list[Table]:
    """Tables 1, 3, 4, 5, 6 and 7 of the paper with our values."""
    tables = [shares_table(results)]
    tables += [value_table(title, definitions, rows, results, figures)
               for title, definitions, rows, figures in _tables_3_to_6()]
    tables.append(comparison_table(
        "Table 7: baseline (single motor, commissioned cascade with backlash compensation) against the dual drive",
        "docs/metrics.md § tracking, § disturbance, § reversal, § positioning", TABLE7, results,
        tuple(f"{s}_dual_vs_single" for s in ("accuracy_10s", "step", "reversal_disturbance")),
    ))
    tables.append(comparison_table(
        "Table 7b: the paper's baseline (single motor, PID on the scale) against the dual drive",
        "docs/metrics.md § tracking, § disturbance, § reversal, § positioning", TABLE7, results,
        baseline="single_pid",
    ))
    return tables


def _runs_section(results: Mapping[str, Any]) -> list[str]:
    lines = ["## Runs", "",
             "Wall times: the run alone, and the whole job (run, reading the bag, analysis, figures).", "",
             "| run | scenario | drive | complete | simulated (s) | run wall (s) | job wall (s) | notes |",
             "|---|---|---|---|---|---|---|---|"]
    for name, run in results.get("runs", {}).items():
        said = [run[key] for key in ("reason", "error") if run.get(key)]
        notes = "; ".join([*said, *run.get("analysis", {}).get("notes", [])])
        lines.append(f"| {name} | {run.get('scenario', '')} | {run.get('drive', '')} | "
                     f"{'yes' if run.get('complete') else 'no'} | {fmt(lookup(run, ('sim_s',)))} | "
                     f"{fmt(lookup(run, ('wall_s',)))} | {fmt(lookup(run, ('job_wall_s',)))} | "
                     f"{notes.replace('|', '/') or '—'} |")
    return lines


def differences(results: Mapping[str, Any]) -> list[str]:
    """The differences from the paper that hold for every table."""
    first_mode = lookup(results, ("first_mode_Hz",))
    return [
        "Definitions are this project's (docs/metrics.md) and were fixed before any run; none is changed to meet "
        "a paper number. The disturbance rejection ratio and the clearance elimination ratio are not defined by "
        "the paper, so their rows compare different quantities.",
        "The position loop closes on a linear scale that grows with the bed: thermal growth goes to the tool "
        "uncorrected, the rack pitch error is rejected by the loop instead of entering the position, and the "
        "tool-side elastic deflection under the cut, which the scale does not see, enters the error one to one.",
        f"The first flexible mode follows from the chosen motors, reducer and mesh ({fmt(first_mode)} Hz for the "
        "dual drive, `ckdrive design`), not the paper's 120 Hz.",
        "The paper's trajectories, cutting-force curve and 10 s cycle are described only in words; the scenarios "
        "here (`ckdrive scenarios`) are this project's reading of them.",
    ]


def render_report(results: Mapping[str, Any], tables: Sequence[Table], figures: Sequence[str]) -> str:
    """The whole report.md: how it was made, each table, where we differ, the figures, the runs."""
    lines = [
        f"# {REPORT_TITLE}",
        "",
        f"Made by `ckdrive paper` (executor `{results.get('executor', '')}`, {results.get('jobs', '')} jobs) in "
        f"{fmt(lookup(results, ('wall_s',)))} s: every scenario on the dual drive and on both single-motor "
        "baselines (the commissioned cascade and the paper's PID), "
        "and the sensitivity runs. Every number comes from a bag in `bags/`; all of them are in `results.json`. "
        "Metric definitions: docs/metrics.md. Paper values: the paper's prose (its tables were lost).",
        "",
        "Sensitivity: one source at a time on accuracy_10s (dual drive), "
        "`share_i = 100 · max(Δ_i, 0) / Σ_j max(Δ_j, 0)`, with `Δmax_i = max|e_nominal| − max|e_i absent|` "
        "(control: `max|e|` of the drive with ideal mechanics) and `Δtrace_i = max_t |e_nominal − e_i absent|`; "
        "Δmax counts a source only by how much it moves the largest error, wherever that is, Δtrace by the "
        "largest change it makes anywhere in the run. "
        "Budget: the nominal run's error split into its parts, `share_i = peak_i / Σ peak` "
        "(docs/metrics.md § error budget and sensitivity).",
        "",
    ]
    shown = []
    for table in tables:
        lines += [table.markdown(), ""]
        here = [f"figures/{stem}.png" for stem in table.figures if f"figures/{stem}.png" in figures]
        lines += [f"![{name}]({name})" for name in here] + ([""] if here else [])
        shown += here
    lines += ["## Where we differ, and why", ""] + [f"- {text}" for text in differences(results)] + [""]
    others = [name for name in figures if name not in shown]
    if others:
        lines += ["## All other figures", ""] + [f"![{name}]({name})" for name in others] + [""]
    lines += _runs_section(results)
    return "\n".join(lines) + "\n"
