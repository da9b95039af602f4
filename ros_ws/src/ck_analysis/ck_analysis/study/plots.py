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

from ck_analysis.png import save_figure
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


def _histogram(rows: Sequence[dict[str, Any]], metric: str, path: Path) -> Path | None:
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    drawn = False
    for case in cases(rows):
        y = column(_completed(rows, case), metric)
        y = y[np.isfinite(y)]
        if y.size:
            ax.hist(y, bins=HIST_BINS, alpha=0.6, label=f"{case_label(case)} ({y.size} runs)")
            drawn = True
    if not drawn:
        return None
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    ax.legend(fontsize=8, loc="upper right")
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
    axes[0].legend(fontsize=7, loc="upper right")
    return save_figure(fig, path)


def write_plots(spec: StudySpec, rows: Sequence[dict[str, Any]], summary: dict[str, Any], folder: Path) -> list[Path]:
    """Every summary figure of ``rows`` (the plan's) into ``folder``; the paths written."""
    written: list[Path | None] = []
    numeric = numeric_parameters(spec)
    for metric in spec.metrics:
        written.append(_histogram(rows, metric, folder / f"hist_{_slug(metric)}.png"))
        written.append(_scatter(rows, metric, numeric, folder / f"scatter_{_slug(metric)}.png"))
        for case_summary in summary["cases"]:
            name = f"tornado_{_slug(_label(case_summary).replace(' / ', '_'))}_{_slug(metric)}.png"
            written.append(_tornado(case_summary, metric, folder / name))
    return [p for p in written if p is not None]

