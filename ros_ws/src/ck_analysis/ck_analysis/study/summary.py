"""What a study found, per case (scenario × drive × strategy) and key metric: spread and main effects.

Only the rows of the study's plan enter, and of those only runs that completed; a key metric a
case's runs do not report is left out with a note. Statistics over the completed runs: count,
mean, sample standard deviation, min, 5th / 50th / 95th percentile (linear interpolation),
max; main effects from :func:`ck_analysis.study.effects.main_effects`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ck_analysis.metric_names import ALL_METRICS
from ck_analysis.study.effects import main_effects, same_values
from ck_analysis.study.spec import StudySpec

PERCENTILES = (5, 50, 95)


def numeric_parameters(spec: StudySpec) -> list[str]:
    """The varied parameters the effects and scatter plots can use (numbers, not strings or flags)."""
    numeric = []
    for name, variation in spec.parameters.items():
        values = getattr(variation, "values", None)
        if values is None or all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            numeric.append(name)
    return numeric


def case_of(row: dict[str, Any]) -> tuple[str, str, str]:
    """The (scenario, drive, strategy) case of a row (strategy ``""`` when the case has none)."""
    return row["scenario"], row["drive"], row.get("strategy") or ""


def case_label(case: tuple[str, str, str]) -> str:
    """``scenario / drive`` or ``scenario / drive / strategy``."""
    return " / ".join(part for part in case if part)


def cases(rows: Sequence[dict[str, Any]]) -> list[tuple[str, str, str]]:
    """The (scenario, drive, strategy) cases of ``rows``, in order of first appearance."""
    return list(dict.fromkeys(case_of(row) for row in rows))


def column(rows: Sequence[dict[str, Any]], name: str) -> np.ndarray:
    """Values of column ``name`` over ``rows`` as floats (NaN where missing)."""
    return np.array([math.nan if row.get(name) is None else float(row[name]) for row in rows], dtype=float)


def _stats(values: np.ndarray) -> dict[str, float]:
    """n, mean, std (0 for values that are one value up to floating-point noise, as the effects
    take them: :func:`same_values`; NaN for one run), min, max and the percentiles."""
    spread = math.nan if values.size < 2 else 0.0 if same_values(values) else float(values.std(ddof=1))
    out = {"n": int(values.size), "mean": float(values.mean()), "std": spread,
           "min": float(values.min()), "max": float(values.max())}
    for q in PERCENTILES:
        out[f"p{q}"] = float(np.percentile(values, q))
    return out


def summarize(spec: StudySpec, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per case: runs, completed, failed (with reasons), and per key metric its statistics and
    main effects. ``rows`` are the rows of the plan."""
    numeric = numeric_parameters(spec)
    out: dict[str, Any] = {"cases": [], "notes": []}
    for key in cases(rows):
        scenario, drive, strategy = key
        mine = [r for r in rows if case_of(r) == key]
        done = [r for r in mine if r.get("complete")]
        case: dict[str, Any] = {"scenario": scenario, "drive": drive, "strategy": strategy, "runs": len(mine),
                                "completed": len(done),
                                "failures": _failures(mine),
                                "metrics": {}}
        for metric in spec.metrics:
            y = column(done, metric)
            finite = y[np.isfinite(y)]
            if finite.size == 0:
                if spec.metrics_named:  # the defaults are those the runs report: no note for one they do not
                    out["notes"].append(f"{case_label(key)}: no completed run reports {metric}")
                continue
            fit = main_effects({name: column(done, name) for name in numeric}, y)
            varying = [name for name in numeric if np.unique(column(done, name)[np.isfinite(y)]).size > 1]
            if fit is None and varying:
                out["notes"].append(f"{case_label(key)}: {metric}: no main effects from {finite.size} runs; they "
                                    f"need at least {len(varying) + 2} (one more than the fit's unknowns)")
            case["metrics"][metric] = {
                **_stats(finite),
                "effects": None if fit is None else {
                    "centre": fit.centre, "r2": fit.r2, "n": fit.n,
                    "by_parameter": [{"parameter": e.parameter, "span": list(e.span), "low": e.low, "high": e.high,
                                      "effect": e.effect} for e in fit.effects],
                },
            }
        for name in _inert(spec, done):
            out["notes"].append(f"{case_label(key)}: {name} does not act on this case: runs that differ only in it "
                                "report the same value of every metric (a drive that does not read it?)")
        out["cases"].append(case)
    return out


def _failures(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The runs among ``rows`` that did not complete, by reason: ``reason`` and the ``runs`` (their
    ``run`` indices), reasons in order."""
    by_reason: dict[str, list[int]] = {}
    for row in rows:
        if not row.get("complete"):
            by_reason.setdefault(str(row.get("reason", "")), []).append(int(row["run"]))
    return [{"reason": reason, "runs": sorted(by_reason[reason])} for reason in sorted(by_reason)]


def _inert(spec: StudySpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """The varied parameters whose runs, among ``rows``, differ in no metric where they differ only in
    that parameter (every such pair of runs reports the same value of every ``GROUP.METRIC``, up to
    floating-point noise: :func:`ck_analysis.study.effects.same_values`)."""
    metrics = sorted({name for row in rows for name in row if name in ALL_METRICS})
    inert = []
    for name in spec.parameters:
        others = [other for other in spec.parameters if other != name]
        groups: dict[str, list[dict[str, Any]]] = {}
        for row in rows:
            groups.setdefault(repr([row.get(other) for other in others]), []).append(row)
        compared = [g for g in groups.values() if len({repr(row.get(name)) for row in g}) > 1]
        if compared and all(same_values(column(g, m)) for g in compared for m in metrics):
            inert.append(name)
    return inert


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as text: one block per case, one line per key metric, its largest effects."""
    lines = []
    for case in summary["cases"]:
        label = case_label((case["scenario"], case["drive"], case.get("strategy", "")))
        lines.append(f"{label}: {case['completed']} of {case['runs']} runs completed")
        for failure in case["failures"]:
            runs = failure["runs"]
            lines.append(f"  failed, {len(runs)} run{'s' if len(runs) > 1 else ''} "
                         f"({', '.join(map(str, runs))}): {failure['reason']}")
        for metric, s in case["metrics"].items():
            spread = f"{s['std']:9.3g}" if math.isfinite(s["std"]) else f"{'n/a':>9}"  # one run has none
            lines.append(f"  {metric:<34} mean {s['mean']:10.4g}  std {spread}  p5 {s['p5']:10.4g}  "
                         f"p95 {s['p95']:10.4g}  max {s['max']:10.4g}")
            effects = s["effects"]
            if effects:
                top = ", ".join(f"{e['parameter']} {e['effect']:+.3g}" for e in effects["by_parameter"][:3])
                r2 = effects["r2"]
                fit = "the metric is the same in every run" if r2 is None or not math.isfinite(r2) else f"R² {r2:.2f}"
                lines.append(f"    main effects (low -> high, {fit}): {top}")
    lines.extend(f"note: {note}" for note in summary["notes"])
    return "\n".join(lines)
