"""Summary figures of a study (PNG, matplotlib's Agg canvas), from its rows and summary.

- ``hist_<metric>.png``: histogram of each key metric over the completed runs, one colour per case;
- ``tornado_<scenario>_<drive>[_<strategy>]_<metric>.png``: main effects of the numeric parameters on a key
  metric (:mod:`ck_analysis.study.effects`), a bar per parameter from its fitted low to high;
- ``scatter_<metric>.png``: the key metric against each numeric varied parameter, one panel each.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ck_analysis.png import save_figure
from ck_analysis.study.effects import same_values
from ck_analysis.study.spec import StudySpec
from ck_analysis.study.summary import case_label, case_of, cases, column, numeric_parameters

HIST_BINS = 20
PANEL_IN = 3.2


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def _completed(rows: Sequence[dict[str, Any]], case: tuple[str, str, str]) -> list[dict[str, Any]]:
    return [r for r in rows if case_of(r) == case and r.get("complete")]


def _label(case_summary: dict[str, Any]) -> str:
    return case_label((case_summary["scenario"], case_summary["drive"], case_summary.get("strategy", "")))


def histogram_edges(values: np.ndarray, bins: int = HIST_BINS) -> np.ndarray:
    """Bin edges shared by every case of a histogram: ``bins`` equal bins over the values' range, or
    one bar around them when they are one value up to floating-point noise
    (:func:`ck_analysis.study.effects.same_values`: a metric a parameter does not act on)."""
    lo, hi = float(values.min()), float(values.max())
    if same_values(values):
        half = max(1e-3 * max(abs(lo), abs(hi)), 1e-12)
        return np.array([lo - half, hi + half])
    return np.linspace(lo, hi, bins + 1)


def _histogram(rows: Sequence[dict[str, Any]], metric: str, path: Path) -> Path | None:
    by_case = {case: column(_completed(rows, case), metric) for case in cases(rows)}
    by_case = {case: y[np.isfinite(y)] for case, y in by_case.items()}
    by_case = {case: y for case, y in by_case.items() if y.size}
    if not by_case:
        return None
    edges = histogram_edges(np.concatenate(list(by_case.values())))
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for case, y in by_case.items():
        ax.hist(y, bins=edges, alpha=0.6, label=f"{case_label(case)} ({y.size} runs)")
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    fig.legend(fontsize=8, loc="outside lower center")
    return save_figure(fig, path)


def _tornado(case_summary: dict[str, Any], metric: str, path: Path) -> Path | None:
    effects = case_summary["metrics"].get(metric, {}).get("effects")
    if not effects or not effects["by_parameter"] or not math.isfinite(effects["r2"]):
        return None  # no fit, or the metric is the same in every run (no bar to draw)
    bars = effects["by_parameter"][::-1]  # largest on top
    fig = Figure(figsize=(7.0, 1.2 + 0.45 * len(bars)), layout="constrained")
    ax = fig.add_subplot()
    for i, e in enumerate(bars):
        ax.barh(i, e["high"] - e["low"], left=e["low"], color="tab:red" if e["high"] > e["low"] else "tab:blue")
    ax.axvline(effects["centre"], color="k", lw=1)
    fig.legend(handles=[Patch(color="tab:red", label="the metric rises with the parameter"),
                        Patch(color="tab:blue", label="the metric falls as the parameter rises")],
               loc="outside lower center", ncols=2, fontsize=7)  # beside the bars, never over them
    ax.set_yticks(range(len(bars)), [f"{e['parameter']}\n{e['span'][0]:.4g} .. {e['span'][1]:.4g}" for e in bars],
                  fontsize=7)
    ax.set_xlabel(f"{metric}\n(fitted, each parameter from its lowest to its highest value run)", fontsize=8)
    ax.set_title(f"{_label(case_summary)}: main effects, "
                 f"R² {effects['r2']:.2f}, {effects['n']} runs", fontsize=9)
    return save_figure(fig, path)


def _scatter(rows: Sequence[dict[str, Any]], metric: str, parameters: Sequence[str], path: Path) -> Path | None:
    if not parameters:
        return None
    fig = Figure(figsize=(PANEL_IN * len(parameters), PANEL_IN), layout="constrained")
    axes = fig.subplots(1, len(parameters), squeeze=False)[0]
    drawn = False
    for ax, name in zip(axes, parameters, strict=True):
        for case in cases(rows):
            done = _completed(rows, case)
            x, y = column(done, name), column(done, metric)
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.any():
                ax.plot(x[ok], y[ok], ".", ms=4, label=case_label(case))
                drawn = True
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel(metric, fontsize=8)
    if not drawn:
        return None
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="outside lower center", ncols=min(len(labels), 3))
    for ax in axes:
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4), useOffset=False)
    return save_figure(fig, path)


FIGURE_PREFIXES = ("hist_", "scatter_", "tornado_")


def write_plots(spec: StudySpec, rows: Sequence[dict[str, Any]], summary: dict[str, Any], folder: Path) -> list[Path]:
    """Every summary figure of ``rows`` (the plan's) into ``folder``; the paths written. A summary
    figure already in ``folder`` that this plan does not draw (an earlier plan's) is removed, so
    the folder holds this summary's figures only."""
    written: list[Path | None] = []
    numeric = numeric_parameters(spec)
    for metric in spec.metrics:
        written.append(_histogram(rows, metric, folder / f"hist_{_slug(metric)}.png"))
        written.append(_scatter(rows, metric, numeric, folder / f"scatter_{_slug(metric)}.png"))
        for case_summary in summary["cases"]:
            name = f"tornado_{_slug(_label(case_summary).replace(' / ', '_'))}_{_slug(metric)}.png"
            written.append(_tornado(case_summary, metric, folder / name))
    drawn = [p for p in written if p is not None]
    for stale in set(folder.glob("*.png")) - set(drawn):
        if stale.name.startswith(FIGURE_PREFIXES):
            stale.unlink()
    return drawn

