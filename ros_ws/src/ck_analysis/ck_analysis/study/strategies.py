"""``ckdrive strategies``: every preload strategy on the built-in scenarios, side by side.

A study (:mod:`ck_analysis.study.runner`) whose cases are scenario × ``dual`` × strategy, with
no parameter varied: one run per case on the local pool, each row every ``analyze`` metric of
its bag. From the rows, into ``OUT``:

- ``strategies.md`` and ``strategies.csv``: one line per scenario and strategy (:data:`COLUMNS`);
- ``plots/pareto_copper_<scenario>.png`` and ``plots/pareto_wear_<scenario>.png``: the error
  (:data:`ERRORS`: the largest tracking error, or ISO 230-2 accuracy A for a scenario that reports
  no tracking) against the copper energy of both motors, and against the tooth wear of the more
  worn pinion, one point per strategy, the Pareto front (no other strategy is better on both) joined;
- what the study writes: ``results.parquet``, ``bags/`` (unless ``bags`` is False), ``summary.json``.

Every number is a column of the results table, i.e. a metric :func:`ck_analysis.analyze.analyze_bag`
computed from the recorded bag.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ck_analysis.png import save_figure
from ck_analysis.study import table
from ck_analysis.study.runner import StudyResult, run_study
from ck_analysis.study.spec import STRATEGY, StudySpec, parse_spec, plan
from ck_contract import params as params_mod
from ck_contract.errors import BagError, ParameterError
from ck_contract.scenarios import PAPER_SCENARIOS

STRATEGIES: tuple[str, ...] = params_mod.SCHEMA[STRATEGY].choices
ERROR = "tracking.max_abs_error_um"
ERRORS = ((ERROR, "max |error| (µm)"), ("iso230_2.accuracy_A_um", "ISO 230-2 accuracy A (µm)"))
"""The error axis of a scenario's Pareto plots: the first of these its runs report."""
COPPER = "drive_cost.copper_J"
WEAR = ("drive_cost.master_tooth_cycles_eq", "drive_cost.slave_tooth_cycles_eq")

COLUMNS: tuple[tuple[str, str], ...] = (
    ("max error µm", ERROR),
    ("rms error µm", "tracking.rms_error_um"),
    ("reversal error µm", "reversal.max_error_um"),
    ("ISO A µm", ERRORS[1][0]),
    ("master open ms", "contact.master_open_ms"),
    ("slave open ms", "contact.slave_open_ms"),
    ("least flank kN", ""),  # the smaller of contact.master_min_kN and contact.slave_min_kN
    ("copper J", COPPER),
    ("mean copper W", "drive_cost.copper_mean_W"),
    ("tension J", "drive_cost.tension_J"),
    ("master wear cycles", WEAR[0]),
    ("slave wear cycles", WEAR[1]),
)
"""Table columns: heading and the results-table column it shows."""


@dataclass(frozen=True)
class StrategiesResult:
    """The study that ran and the files written from it."""

    study: StudyResult
    table_md: Path
    table_csv: Path
    plots: list[Path]


def check_names(scenarios: Sequence[str], strategies: Sequence[str]) -> None:
    """Refuse an unknown scenario or strategy, naming it (before anything runs); the commissioning
    scenarios measure the axis rather than test a strategy (no errors, no reversals to compare)."""
    for flag, names, allowed in (("--scenarios", scenarios, PAPER_SCENARIOS), ("--strategies", strategies, STRATEGIES)):
        bad = [name for name in names if name not in allowed]
        if bad or not names:
            shown = repr(bad[0]) if bad else "nothing"
            raise ParameterError(f"{flag} {shown}; allowed: one or more of {', '.join(allowed)}")


def strategies_spec(scenarios: Sequence[str], strategies: Sequence[str],
                    fixed: Mapping[str, Any] | None = None) -> StudySpec:
    """The study of ``strategies`` on ``scenarios`` (dual drive; ``fixed`` overrides every run)."""
    check_names(scenarios, strategies)
    for name, how in ((STRATEGY, "the strategies are --strategies NAMES"),
                      ("control.drive", "the strategies run the dual drive"),
                      ("run.scenario", "the scenarios are --scenarios NAMES"),
                      ("run.scenario_file", "the scenarios are --scenarios NAMES")):
        if name in (fixed or {}):
            raise ParameterError(f"--set {name}={fixed[name]}: {how}, not --set; allowed: --set of any other "
                                 "parameter")
    doc: dict[str, Any] = {"scenarios": list(dict.fromkeys(scenarios)), "drives": ["dual"],
                           "strategies": list(dict.fromkeys(strategies)),
                           "metrics": [ERROR, "tracking.rms_error_um", COPPER, *WEAR]}
    if fixed:
        doc["fixed"] = dict(fixed)
    return parse_spec(yaml.safe_dump(doc, sort_keys=False), "strategies")


def _value(row: dict[str, Any], column: str) -> float:
    if not column:
        flanks = [row.get("contact.master_min_kN"), row.get("contact.slave_min_kN")]
        present = [float(v) for v in flanks if v is not None]
        return min(present) if present else math.nan
    value = row.get(column)
    return math.nan if value is None else float(value)


def _wear(row: dict[str, Any]) -> float:
    """Tooth wear of the more worn pinion (equivalent cycles)."""
    return max(_value(row, WEAR[0]), _value(row, WEAR[1]))


def _cell(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{value + 0.0:.4g}"  # + 0.0: no "-0"


def table_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per run in plan order: scenario, strategy, complete, reason, every column."""
    out = []
    for row in sorted(rows, key=lambda r: r["run"]):
        entry: dict[str, Any] = {"scenario": row["scenario"], "strategy": row["strategy"],
                                 "complete": bool(row.get("complete")), "reason": str(row.get("reason") or "")}
        entry.update({heading: _value(row, column) for heading, column in COLUMNS})
        out.append(entry)
    return out


def write_tables(entries: Sequence[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """``strategies.md`` and ``strategies.csv`` of the table entries."""
    headings = ["scenario", "strategy", *(h for h, _ in COLUMNS), "complete"]
    md = ["| " + " | ".join(headings) + " |", "|" + "---|" * len(headings)]
    for e in entries:
        cells = [e["scenario"], e["strategy"], *(_cell(e[h]) for h, _ in COLUMNS),
                 "yes" if e["complete"] else f"no: {e['reason']}"]
        md.append("| " + " | ".join(cells) + " |")
    md_path, csv_path = out_dir / "strategies.md", out_dir / "strategies.csv"
    try:
        md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
        with csv_path.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=[*headings, "reason"])
            writer.writeheader()
            for e in entries:
                writer.writerow({**{k: e[k] for k in ("scenario", "strategy", "reason")},
                                 **{h: e[h] for h, _ in COLUMNS}, "complete": e["complete"]})
    except OSError as exc:
        raise BagError(f"cannot write the strategies table in {str(out_dir)!r}: {exc}") from None
    return md_path, csv_path


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point is at least as good as on both axes and better on
    one (smaller is better on both), sorted by the first axis."""
    front = []
    for i, (x, y) in enumerate(points):
        dominated = any(xo <= x and yo <= y and (xo < x or yo < y) for j, (xo, yo) in enumerate(points) if j != i)
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: points[i])


LOG_AXIS_SPAN = 10.0
"""The wear axis is logarithmic when its values span more than this factor: then a labelled decade
lies inside it."""


def _pareto_plot(rows: Sequence[dict[str, Any]], scenario: str, cost: str, path: Path) -> Path | None:
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    done = [r for r in rows if r["scenario"] == scenario and r.get("complete")]
    x = [_value(r, COPPER) if cost == "copper" else _wear(r) for r in done]
    error, error_label = next(((c, label) for c, label in ERRORS if any(math.isfinite(_value(r, c)) for r in done)),
                              ERRORS[0])
    y = [_value(r, error) for r in done]
    ok = [i for i in range(len(done)) if math.isfinite(x[i]) and math.isfinite(y[i])]
    if not ok:
        return None
    points = [(x[i], y[i]) for i in ok]
    names: dict[tuple[float, float], list[str]] = {}
    for point, i in zip(points, ok, strict=True):
        names.setdefault(point, []).append(done[i]["strategy"])  # strategies that ran alike share a point
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for n, ((px, py), strategies) in enumerate(names.items()):  # named in the legend: labels beside points collide
        # a marker of its own, each smaller than the one before: points that nearly coincide all show
        ax.plot(px, py, "osD^v<>"[n % 7], ms=max(10.0 - 1.5 * n, 4.0), label=", ".join(strategies))
    front = pareto_front(points)
    ax.plot([points[i][0] for i in front], [points[i][1] for i in front], "k--o", lw=1, ms=12, mfc="none",
            label="Pareto front")
    low, high = min(p[0] for p in points), max(p[0] for p in points)
    if cost == "wear" and low > 0.0 and high / low > LOG_AXIS_SPAN:
        ax.set_xscale("log")  # the F^6.6 of the damage sum spreads the strategies over decades
        ax.xaxis.set_minor_formatter(NullFormatter())  # labelled decades only: minor labels overprint
    ax.set_xlabel("copper energy of both motors (J)" if cost == "copper"
                  else "tooth wear of the more worn pinion (equivalent cycles at 25 kN)")
    ax.set_ylabel(error_label)
    ax.set_title(f"{scenario}: preload strategies", fontsize=10)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def write_plots(rows: Sequence[dict[str, Any]], folder: Path) -> list[Path]:
    """The Pareto plots of every scenario in ``rows``."""
    written = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        for cost in ("copper", "wear"):
            written.append(_pareto_plot(rows, scenario, cost, folder / f"pareto_{cost}_{scenario}.png"))
    return [p for p in written if p is not None]


def run_strategies(out_dir: Path, scenarios: Sequence[str] = PAPER_SCENARIOS,
                   strategies: Sequence[str] = STRATEGIES, *, fixed: Mapping[str, Any] | None = None,
                   bags: bool = True, workers: int | None = None, show_progress: bool = True) -> StrategiesResult:
    """Run every strategy on ``scenarios`` (``fixed``: parameter overrides of every run) into
    ``out_dir`` and write the table and plots."""
    spec = strategies_spec(scenarios, strategies, fixed)
    study = run_study(spec, out_dir, bags=bags, workers=workers, show_progress=show_progress, plots=False)
    planned = {case.hash for case in plan(spec)}
    rows = [row for row in table.read_rows(study.table_path) if row["hash"] in planned]
    md, csv_path = write_tables(table_rows(rows), out_dir)
    return StrategiesResult(study, md, csv_path, write_plots(rows, out_dir / "plots"))
