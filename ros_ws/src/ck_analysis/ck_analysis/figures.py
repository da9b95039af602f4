"""Figures of the paper report (PNG, matplotlib's Agg canvas), in the spirit of the paper's Figs. 6-9.

Per run, :func:`run_figures` writes the three plots of :func:`ck_analysis.analyze.write_plots`
(position against reference, error with the ±15 µm band, forces) and the error budget's parts
over time. Across runs: :func:`comparison_figure` (dual against single drive, same scenario),
:func:`iso230_2_figure` (mean deviation per target and direction with ±2 s),
:func:`shares_figure` (error shares beside the paper's Table 1) and :func:`sensitivity_figure`
(max error against each source's level).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ck_analysis import metrics as m
from ck_analysis.analyze import ACCURACY_BAND_M, write_plots
from ck_analysis.bag import BagData
from ck_analysis.budget import PARTS, SOURCES, ErrorBudget
from ck_analysis.friction_id import FrictionFit
from ck_analysis.png import save_figure

FIGURE_SIZE_IN = (9.0, 4.0)
LIMIT_MARGIN_FRACTION = 0.1
"""Space left above and below the data of a fitted axis, as a fraction of the data's range."""


def fit_limits(values: np.ndarray, margin_fraction: float = LIMIT_MARGIN_FRACTION) -> tuple[float, float] | None:
    """Axis limits around the finite ``values``: their range widened by ``margin_fraction`` of it
    on each side (by 1 when the range is zero); None when no value is finite."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return None
    low, high = float(finite.min()), float(finite.max())
    pad = (high - low) * margin_fraction if high > low else max(abs(high), 1.0) * margin_fraction
    return low - pad, high + pad


def draw_accuracy_band(ax: Any) -> None:
    """Dotted lines at ±15 µm (the specification's accuracy) on an axis in µm."""
    band_um = ACCURACY_BAND_M * m.UM_PER_M
    for level in (-band_um, band_um):
        ax.axhline(level, color="k", ls=":", lw=1)


def budget_figure(budget: ErrorBudget, title: str, path: Path) -> Path:
    """The positioning error and each part of its budget over time (µm), ±15 µm band."""
    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(budget.time_s, budget.error_m * m.UM_PER_M, color="k", lw=1.2, label="positioning error")
    for name in PARTS:
        ax.plot(budget.time_s, budget.parts_m[name] * m.UM_PER_M, lw=0.8, label=name)
    draw_accuracy_band(ax)
    ax.set(xlabel="time (s)", ylabel="error (µm)", title=f"Error budget, {title}")
    ax.legend(ncols=4, fontsize="small")
    return save_figure(fig, path)


def run_figures(bag: BagData, result: Mapping[str, Any], budget: ErrorBudget | None, out_dir: Path) -> list[Path]:
    """Position, error and force plots of one run, and its error budget when there is one."""
    paths = write_plots(bag, result, out_dir)
    if budget is not None:
        stem = Path(str(result.get("bag") or "run")).stem
        title = f"{result.get('scenario', '')} ({result.get('drive', '')} drive)"
        paths.append(budget_figure(budget, title, out_dir / f"{stem}_budget.png"))
    return paths


def comparison_figure(traces: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str, path: Path) -> Path:
    """Positioning error traces (label -> (time s, error m)) on one axis, ±15 µm band."""
    fig = Figure(figsize=FIGURE_SIZE_IN, layout="constrained")
    ax = fig.add_subplot()
    for label, (time_s, error_m) in traces.items():
        ax.plot(time_s, np.asarray(error_m) * m.UM_PER_M, lw=0.9,
                label=f"{label} (max {m.max_abs_error_um(error_m):.1f} µm)")
    draw_accuracy_band(ax)
    ax.set(xlabel="time (s)", ylabel="positioning error (µm)", title=title)
    ax.legend()
    return save_figure(fig, path)


def shares_figure(shares_pct: Mapping[str, Mapping[str, float]], path: Path) -> Path:
    """Grouped bars: for each of the five sources, the share (%) of every series (label -> shares)."""
    fig = Figure(figsize=FIGURE_SIZE_IN, layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(SOURCES))
    width = 0.8 / max(len(shares_pct), 1)
    for n, (label, shares) in enumerate(shares_pct.items()):
        values = [shares.get(source, np.nan) for source in SOURCES]
        ax.bar(x + (n - (len(shares_pct) - 1) / 2) * width, values, width, label=label)
    ax.set_xticks(x, SOURCES)
    ax.set(ylabel="share of the positioning error (%)", title="Error shares (paper Table 1)")
    ax.legend()
    return save_figure(fig, path)


def sensitivity_figure(sources: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """Max positioning error (µm) against the level of each source (0 absent, 1 nominal)."""
    fig = Figure(figsize=FIGURE_SIZE_IN, layout="constrained")
    ax = fig.add_subplot()
    for source, curve in sources.items():
        ax.plot(curve["levels"], curve["max_error_um"], "o-", label=source)
    ax.set(xlabel="level of the source (0 absent, 1 nominal)", ylabel="max positioning error (µm)",
           title="Sensitivity: one source at a time, accuracy_10s, dual drive")
    ax.legend()
    return save_figure(fig, path)


def iso230_2_figure(tables: Mapping[str, Sequence[Mapping[str, float]]], path: Path) -> Path:
    """:func:`iso230_2_deviations` written as PNG at ``path``."""
    return save_figure(iso230_2_deviations(tables), path)


def iso230_2_deviations(tables: Mapping[str, Sequence[Mapping[str, float]]]) -> Figure:
    """ISO 230-2 per target: mean deviation ↑ and ↓ with ±2 s bars (µm), one panel per drive, each
    on its own scale (one drive's deviations can be a hundred times another's).

    ``tables`` maps a label to its per-target rows (``iso230_2_targets`` of the analysis, m).
    """
    fig = Figure(figsize=(FIGURE_SIZE_IN[0], 0.8 + 2.4 * max(len(tables), 1)), layout="constrained")
    axes = fig.subplots(max(len(tables), 1), 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle("ISO 230-2 positioning deviations per target (dotted: ±15 µm)")
    for ax, (label, rows) in zip(axes, tables.items(), strict=False):
        target_m = np.array([row["target_m"] for row in rows])
        ends_um: list[np.ndarray] = []
        for direction, marker in (("up", "^"), ("down", "v")):
            mean = np.array([row[f"mean_{direction}_m"] for row in rows]) * m.UM_PER_M
            spread = 2.0 * np.array([row[f"std_{direction}_m"] for row in rows]) * m.UM_PER_M
            ax.errorbar(target_m, mean, yerr=spread, marker=marker, capsize=3, lw=0.9, label=direction)
            ends_um += [mean - spread, mean + spread]
        draw_accuracy_band(ax)
        limits = fit_limits(np.concatenate(ends_um)) if ends_um else None
        if limits is not None:
            ax.set_ylim(*limits)  # the data's extent: the ±15 µm band shows only where the data reaches it
        ax.set(ylabel="x̄ (µm), ±2 s", title=label)
        ax.legend(fontsize="small", loc="upper right")
    axes[-1].set_xlabel("target position (m)")
    return fig


def friction_characteristic(rows: Sequence[Mapping[str, float]], fitted: FrictionFit, feedforward_N: Any,
                            title: str) -> Figure:
    """The friction characteristic: the force resisting the motion at each point against the
    carriage speed (log axis), +x and −x apart, with the ``fitted`` curve and ``feedforward_N``
    (speed in m/s -> the drive's feedforward force in N, or None for a drive without one).

    ``rows`` are the analysis's ``friction_points``."""
    fig = Figure(figsize=FIGURE_SIZE_IN, layout="constrained")
    ax = fig.add_subplot()
    speed = np.array([row["velocity_m_s"] for row in rows])
    grid = np.logspace(np.log10(np.min(np.abs(speed))), np.log10(np.max(np.abs(speed))), 200)
    for sign, marker, label in ((1.0, "^", "+x"), (-1.0, "v", "−x")):
        chosen = [row for row in rows if np.sign(row["velocity_m_s"]) == sign]
        ax.plot([abs(row["velocity_m_s"]) * 1e3 for row in chosen], [sign * row["force_N"] for row in chosen],
                marker, label=f"measured, moving {label}")
    ax.plot(grid * 1e3, fitted.force_N(grid), "-", lw=1.0, label="fit (both directions)")
    if feedforward_N is not None:
        ax.plot(grid * 1e3, [feedforward_N(v) for v in grid], "k:", lw=1.0, label="the drive's feedforward")
    ax.set_xscale("log")
    ax.set(xlabel="carriage speed (mm/s)", ylabel="force resisting the motion (N)",
           title=f"Friction characteristic, {title}")
    fig.legend(loc="outside lower center", ncols=2, fontsize="small")
    return fig
