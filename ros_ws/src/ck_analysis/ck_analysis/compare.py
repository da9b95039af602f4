"""``ckdrive compare``: the metrics of several recorded runs side by side, and their traces overlaid.

Every metric of :func:`ck_analysis.analyze.analyze_bag` is taken as it comes: each entry of the
analysis that is a group of numbers (``tracking``, ``protection``, ``pacing`` …) gives one row per
numeric metric, named ``group.metric``, so a group the analysis gains later is compared with no
change here.
A row's ``differences`` are each run's value minus the first run's (``None`` where either lacks
the metric). The parameters whose values differ between the runs are listed beside them (every
other parameter is the same in all). The figures overlay, for every run, the positioning error,
the mesh forces and the measured and commanded preload against time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ck_analysis import metrics as m
from ck_analysis.analyze import analyze_data
from ck_analysis.bag import read_bag
from ck_analysis.schema import versioned
from ck_analysis.signals import RunSignals, plotted_signals, run_params
from ck_contract.errors import BagError, ParameterError
from ck_contract.text_table import text_table

IDENTITY = ("bag", "scenario", "drive", "executor", "complete", "steps")


def metric_rows(result: Mapping[str, Any]) -> dict[str, float]:
    """``group.metric`` -> value of every numeric metric in one analysis result (of a group that
    also holds other values, such as ``pacing``'s policy and held steps, its numbers)."""
    rows: dict[str, float] = {}
    for group, values in result.items():
        if isinstance(values, Mapping):
            rows.update({f"{group}.{name}": float(v) for name, v in values.items()
                         if isinstance(v, (int, float)) and not isinstance(v, bool)})
    return rows


LABEL_CHARS = 20
"""Longest label (characters) before it is cut to a prefix that still tells the runs apart."""


def labels_of(paths: Sequence[str | Path]) -> list[str]:
    """A short label per bag, its file stem made short: the ``_``-separated parts every stem has at
    the same place are left out (``step_dual_direct_<time>`` against ``step_single_direct_<time>``:
    ``dual_<time>``, ``single_<time>``), a label still longer than :data:`LABEL_CHARS` is cut to the
    fewest leading parts that no other label starts with (``dual…``, ``single…``), else to the
    shortest prefix of 8 characters or more that none starts with (a study's 64-digit hashes: 8
    digits), ``…`` marking the cut; the position is added where labels repeat. The
    comparison's ``run N: label = bag`` lines give each bag in full."""
    stems = [Path(p).stem for p in paths]
    parts = [stem.split("_") for stem in stems]
    if len(parts) > 1 and len({len(p) for p in parts}) == 1:
        keep = [i for i in range(len(parts[0])) if len({p[i] for p in parts}) > 1]
        short = ["_".join(p[i] for i in keep) or stem for p, stem in zip(parts, stems, strict=True)]
    else:
        short = stems
    labels = [_cut(label, [other for other in short if other != label]) for label in short]
    return [s if labels.count(s) == 1 else f"{s} ({n + 1})" for n, s in enumerate(labels)]


def _cut(label: str, others: Sequence[str]) -> str:
    """``label`` cut as :func:`labels_of` says: at a ``_`` where that tells it apart, else at a character."""
    if len(label) <= LABEL_CHARS:
        return label
    parts = label.split("_")
    for n in range(1, len(parts)):
        head = "_".join(parts[:n])
        if len(head) <= LABEL_CHARS and not any(other.startswith(head) for other in others):
            return head + "…"
    for n in range(8, len(label)):
        if not any(other.startswith(label[:n]) for other in others):
            return label[:n] + "…"
    return label


def _difference(value: float | None, first: float | None) -> float | None:
    return None if value is None or first is None else value - first


def differing_parameters(parameters: Sequence[Mapping[str, Any]]) -> dict[str, list[Any]]:
    """Name -> each run's value, of every parameter whose value is not the same in all runs
    (``None`` where a run has no such parameter), names sorted."""
    names = sorted({name for values in parameters for name in values})
    return {name: [values.get(name) for values in parameters] for name in names
            if len({repr(values.get(name)) for values in parameters}) > 1}


def compare_results(results: Sequence[Mapping[str, Any]], labels: Sequence[str],
                    parameters: Sequence[Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The comparison of analysis ``results`` (first = reference): runs, per metric the values and
    the differences from the first run (metrics in the order they first appear), and, given each
    run's ``parameters``, those that differ (:func:`differing_parameters`)."""
    per_run = [metric_rows(r) for r in results]
    names = list(dict.fromkeys(name for rows in per_run for name in rows))
    metrics: dict[str, dict[str, list[float | None]]] = {}
    for name in names:
        values = [rows.get(name) for rows in per_run]
        metrics[name] = {"values": values, "differences": [_difference(v, values[0]) for v in values]}
    scenarios = list(dict.fromkeys(str(r.get("scenario")) for r in results))
    notes = [f"the runs play different scenarios ({', '.join(scenarios)}): their differences are not of one "
             "motion"] if len(scenarios) > 1 else []
    return versioned({
        "runs": [{"label": label, **{key: r.get(key) for key in IDENTITY}, "notes": list(r.get("notes", []))}
                 for label, r in zip(labels, results, strict=True)],
        "parameters": differing_parameters(parameters) if parameters is not None else {},
        "metrics": metrics,
        "notes": notes,
    })


def _cell(value: float | None) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value + 0.0:.4g}"  # + 0.0: no "-0"


def format_comparison(comparison: Mapping[str, Any]) -> str:
    """A text table: one row per metric, each run's value, then each later run's difference (Δ);
    after it, each run's own notes (what its analysis left out and why, a friction fit's
    suggestions), then the comparison's."""
    labels = [run["label"] for run in comparison["runs"]]
    header = ["metric", *labels, *(f"Δ {label}" for label in labels[1:])]
    rows = [[name, *map(_cell, row["values"]), *map(_cell, row["differences"][1:])]
            for name, row in comparison["metrics"].items()]
    lines = [f"run {n + 1}: {run['label']} = {run['bag']} ({run['scenario']}, {run['drive']} drive, "
             f"{run['steps']} steps{'' if run['complete'] else ', INCOMPLETE'})"
             for n, run in enumerate(comparison["runs"])]
    differing = comparison.get("parameters", {})
    if differing:
        lines.append("parameters that differ (every other is the same in all runs):")
        lines += text_table(["parameter", *labels], [[name, *map(str, values)] for name, values in differing.items()],
                            left_columns=1)
    elif "parameters" in comparison:
        lines.append("parameters: the same in all runs")
    lines.append("Δ: the run's value minus run 1's.")
    lines += text_table(header, rows, left_columns=1)
    lines += [f"note, run {n + 1} ({run['label']}): {note}" for n, run in enumerate(comparison["runs"])
              for note in run.get("notes", [])]
    lines += [f"note: {note}" for note in comparison.get("notes", [])]
    return "\n".join(lines)


def comparison_figures(signals: Mapping[str, RunSignals], plots_dir: Path) -> list[Path]:
    """``compare_error.png`` (positioning error, µm), ``compare_forces.png`` (master and slave mesh
    force, kN) and ``compare_preload.png`` (measured and commanded preload, kN), every run overlaid."""
    from matplotlib.figure import Figure

    from ck_analysis.figures import FIGURE_SIZE_IN, draw_accuracy_band
    from ck_analysis.png import save_figure

    def axis(title: str, ylabel: str) -> tuple[Figure, Any]:
        fig = Figure(figsize=FIGURE_SIZE_IN, layout="constrained")
        ax = fig.add_subplot()
        ax.set(xlabel="time (s)", ylabel=ylabel, title=title)
        return fig, ax

    error_fig, error_ax = axis("Positioning error x_tool − x_ref (dotted: ±15 µm, the paper's accuracy specification)",
                                 "error (µm)")
    force_fig, force_ax = axis("Rack contact forces on the carriage (+x)", "force (kN)")
    preload_fig, preload_ax = axis("Preload: measured (solid) and commanded (dashed)", "preload (kN)")
    for label, s in signals.items():
        error_m = m.positioning_error_m(m.tool_position_m(s.carriage_m, s.elastic_m), s.reference_m)
        line, = error_ax.plot(s.time_s, error_m * m.UM_PER_M, lw=0.9, label=label)
        colour = line.get_color()
        for name, force, style in (("master", s.master_mesh_force_N, "-"), ("slave", s.slave_mesh_force_N, "--")):
            if force is not None:
                force_ax.plot(s.time_s, force * m.KN_PER_N, style, color=colour, lw=0.9, label=f"{label}, {name}")
        if s.slave_mesh_force_N is not None:
            preload_ax.plot(s.time_s, m.measured_preload_N(s.slave_mesh_force_N) * m.KN_PER_N, color=colour,
                            lw=0.9, label=f"{label}, measured")
        if s.preload_command_N is not None:
            preload_ax.plot(s.time_s, s.preload_command_N * m.KN_PER_N, "--", color=colour, lw=1.6, zorder=3,
                            label=f"{label}, commanded")  # on top, wider: where they agree it still shows
    draw_accuracy_band(error_ax)
    paths = []
    for name, fig, ax in (("error", error_fig, error_ax), ("forces", force_fig, force_ax),
                          ("preload", preload_fig, preload_ax)):
        if ax.lines:
            fig.legend(fontsize="small", loc="outside lower center", ncols=2)  # beside the data, never over it
        paths.append(save_figure(fig, plots_dir / f"compare_{name}.png"))
    return paths


def compare_bags(paths: Sequence[str | Path], plots_dir: str | Path | None = None) -> dict[str, Any]:
    """Analyse every bag of ``paths`` (two or more) and compare them (:func:`compare_results`);
    with ``plots_dir``, also write the overlay figures there (their paths under ``figures``).
    Raises :class:`ParameterError` for fewer than two bags, :class:`BagError` for a bag that
    cannot be read."""
    if len(paths) < 2:
        raise ParameterError(f"compare needs two or more bags; got {len(paths)}")
    labels = labels_of(paths)
    bags = [read_bag(p) for p in paths]
    comparison = compare_results([analyze_data(bag, str(p)) for bag, p in zip(bags, paths, strict=True)], labels,
                                 [run_params(bag) for bag in bags])
    if plots_dir is not None:
        signals = {label: plotted_signals(bag) for label, bag in zip(labels, bags, strict=True)}
        empty = [label for label, s in signals.items() if s.steps == 0]
        if empty:
            raise BagError(f"bag {empty[0]!r} holds no complete control step to plot")
        comparison["figures"] = [str(p) for p in comparison_figures(signals, Path(plots_dir))]
    return comparison

