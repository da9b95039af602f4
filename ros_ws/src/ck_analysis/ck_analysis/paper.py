"""``ckdrive paper``: every scenario on every drive (dual, single, single_pid), the sensitivity runs, the report.

:func:`run_paper` runs each job (a scenario on one drive, with optional parameter overrides) in
a process pool on the chosen executor, longest first, with a progress bar over the runs. Each
worker records its bag, analyses it (:func:`ck_analysis.analyze.analyze_data`), computes its
error budget (:mod:`ck_analysis.budget`) and draws its figures. The main process then evaluates
the sensitivity (:mod:`ck_analysis.sensitivity`), draws the cross-run figures and writes:

- ``DIR/bags/<run>.mcap``: one bag per run (a bag of the same name from an earlier report is
  replaced);
- ``DIR/figures/*.png``: per run (up to ``FIGURE_MAX_DURATION_S``) position, error, forces,
  error budget; per such scenario dual against single; the ISO 230-2 deviations per target;
  error shares; sensitivity curves;
- ``DIR/report.md``: the paper's tables beside ours (:mod:`ck_analysis.paper_report`);
- ``DIR/report.html``: the same report as one self-contained page, figures embedded
  (:mod:`ck_analysis.html_report`);
- ``DIR/results.json``: every number, per run (scenario and drive), the sensitivity, the tables.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ck_analysis import metrics as m
from ck_analysis import sensitivity as sens
from ck_analysis.analyze import analyze_data
from ck_analysis.bag import read_bag
from ck_analysis.budget import first_mode_Hz, run_budget
from ck_analysis.figures import comparison_figure, iso230_2_figure, run_figures, sensitivity_figure, shares_figure
from ck_analysis.html_report import render_html
from ck_analysis.paper_report import PAPER_SHARES_PCT, REPORT_TITLE, build_tables, render_report
from ck_analysis.schema import versioned
from ck_analysis.signals import extract_signals, run_params
from ck_contract.errors import BagError, CkDriveError, ParameterError, ScenarioError
from ck_contract.scenarios import PAPER_SCENARIOS, SCENARIO_NAMES, builtin_scenario
from ck_drive.interrupts import RunInterrupted
from ck_drive.progress import bar_disabled
from ck_drive.run_spec import DRIVES, EXECUTORS, prepare
from ck_drive.runner import RunFailed, execute

SENSITIVITY_PREFIX = "sensitivity_"
PROGRESS_REFRESH_S = 1.0
"""How often the progress bar redraws its clock while runs go on (s)."""
FIGURE_MAX_DURATION_S = 60.0
"""Runs longer than this (s) get no time plots: unreadable at report size and slow to draw."""


@dataclass(frozen=True)
class Job:
    """One run of the report: ``scenario`` on ``drive`` with parameter ``overrides``."""

    name: str
    scenario: str
    drive: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    figures: bool = True


@dataclass(frozen=True)
class JobOutput:
    """A worker's answer: the run's JSON record and its positioning-error trace (s, m)."""

    record: dict[str, Any]
    time_s: np.ndarray
    error_m: np.ndarray


def plan_jobs(scenarios: Sequence[str], sensitivity: bool) -> list[Job]:
    """Each scenario on every drive and, with ``sensitivity``, the sensitivity runs (and their
    nominal run); longest simulated duration first, so the pool ends together."""
    def duration_s(scenario: str) -> float:
        return float(builtin_scenario(scenario)["duration_s"])

    jobs = {f"{s}_{d}": Job(f"{s}_{d}", s, d, figures=duration_s(s) <= FIGURE_MAX_DURATION_S)
            for s in scenarios for d in DRIVES}
    if sensitivity:
        nominal = f"{sens.SCENARIO}_{sens.DRIVE}"
        jobs.setdefault(nominal, Job(nominal, sens.SCENARIO, sens.DRIVE))
        for v in sens.plan(sens.nominal_params()):
            name = SENSITIVITY_PREFIX + v.name
            jobs[name] = Job(name, sens.SCENARIO, sens.DRIVE, dict(v.overrides), figures=False)
    return sorted(jobs.values(), key=lambda j: -duration_s(j.scenario))


def run_job(job: Job, executor: str, out_dir: Path) -> JobOutput:
    """Record, analyse and draw one job (runs in a worker process).

    A run that stops early is analysed up to its last complete step; an input the run refuses
    or a bag that cannot be analysed is recorded with its message under ``error``. ``wall_s``
    is the run's own wall time, ``job_wall_s`` the job's (run, analysis and figures).
    """
    start_s = time.monotonic()
    bag_path = out_dir / "bags" / f"{job.name}.mcap"
    bag_path.unlink(missing_ok=True)
    record: dict[str, Any] = {"scenario": job.scenario, "drive": job.drive, "overrides": dict(job.overrides),
                              "bag": str(bag_path.relative_to(out_dir)), "complete": False, "reason": ""}
    empty = JobOutput(record, np.zeros(0), np.zeros(0))
    try:
        spec = prepare(job.scenario, drive=job.drive, executor=executor, overrides=job.overrides, bag_path=bag_path)
        try:
            outcome = execute(spec, show_progress=False)
        except RunFailed as exc:
            if isinstance(exc.__cause__, (KeyboardInterrupt, RunInterrupted)):
                raise KeyboardInterrupt from None  # the user stopped the report, not this run
            outcome = exc.outcome
        record.update(complete=outcome.complete, reason=outcome.reason, wall_s=outcome.wall_s, sim_s=outcome.sim_s,
                      real_time_factor=outcome.real_time_factor)
        bag = read_bag(bag_path)
        record["analysis"] = analyze_data(bag, str(bag_path))
        params = run_params(bag)
        signals = extract_signals(bag, float(params["control.period_s"]))
        budget = run_budget(signals, params) if signals.steps >= 2 else None
        if budget is not None:
            record["budget"] = budget.summary()
        if job.figures and signals.steps > 0:
            paths = run_figures(bag, record["analysis"], budget, out_dir / "figures")
            record["figures"] = [str(p.relative_to(out_dir)) for p in paths]
    except CkDriveError as exc:
        record["error"] = str(exc)
        return empty
    finally:
        record["job_wall_s"] = time.monotonic() - start_s
    error_m = m.positioning_error_m(m.tool_position_m(signals.carriage_m, signals.elastic_m), signals.reference_m)
    return JobOutput(record, signals.time_s, error_m)


def _execute(
    jobs: Sequence[Job], executor: str, out_dir: Path, workers: int, show_progress: bool
) -> dict[str, JobOutput]:
    """Every job in a pool of ``workers`` processes, a progress bar over the runs (its clock ticks
    while long runs go on); outputs in job order. On any exception, or an interrupt, the jobs
    not yet started are cancelled."""
    outputs: dict[str, JobOutput] = {}
    context = multiprocessing.get_context("spawn")  # no forked copies of DDS or compiler state
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    bar = tqdm(total=len(jobs), unit="run", desc="ckdrive paper", file=sys.stderr, disable=bar_disabled(show_progress))
    try:
        pending = {pool.submit(run_job, job, executor, out_dir): job for job in jobs}
        while pending:
            done, _ = wait(pending, timeout=PROGRESS_REFRESH_S, return_when=FIRST_COMPLETED)
            for future in done:
                job = pending.pop(future)
                outputs[job.name] = future.result()
                bar.set_postfix_str(job.name)
                bar.update()
            bar.refresh()
    finally:
        bar.close()
        pool.shutdown(wait=True, cancel_futures=True)
    return {job.name: outputs[job.name] for job in jobs}


def _json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _sensitivity(outputs: Mapping[str, JobOutput]) -> dict[str, Any]:
    variants = sens.plan(sens.nominal_params())
    traces = {v.name: outputs[SENSITIVITY_PREFIX + v.name].error_m for v in variants}
    return sens.evaluate(outputs[f"{sens.SCENARIO}_{sens.DRIVE}"].error_m, traces, variants)


def _cross_run_figures(results: Mapping[str, Any], outputs: Mapping[str, JobOutput], out_dir: Path) -> list[Path]:
    paths = []
    for scenario in dict.fromkeys(o.record["scenario"] for o in outputs.values()):
        pair = {d: outputs.get(f"{scenario}_{d}") for d in DRIVES}
        if all(o is not None and o.error_m.size and "figures" in o.record for o in pair.values()):
            traces = {f"{d} drive": (o.time_s, o.error_m) for d, o in pair.items() if o is not None}
            paths.append(comparison_figure(traces, f"{scenario}: dual drive against the single-motor baseline",
                                           out_dir / "figures" / f"{scenario}_dual_vs_single.png"))
    iso_rows = {f"{d} drive": results["runs"][f"iso230_2_{d}"]["analysis"]["iso230_2_targets"]
                for d in DRIVES if "iso230_2_targets" in results["runs"].get(f"iso230_2_{d}", {}).get("analysis", {})}
    if iso_rows:
        paths.append(iso230_2_figure(iso_rows, out_dir / "figures" / "iso230_2_deviations.png"))
    if "sensitivity" in results:
        sources = results["sensitivity"]["sources"]
        budget = results["runs"].get(f"{sens.SCENARIO}_{sens.DRIVE}", {}).get("budget", {})
        shares = {
            "paper": PAPER_SHARES_PCT,
            "ours, sensitivity Δmax": {s: v["share_pct"] for s, v in sources.items()},
            "ours, sensitivity Δtrace": {s: v["trace_share_pct"] for s, v in sources.items()},
            "ours, budget": {s: budget.get(f"{s}_share_pct", math.nan) for s in sources},
        }
        paths.append(shares_figure(shares, out_dir / "figures" / "error_shares.png"))
        paths.append(sensitivity_figure(sources, out_dir / "figures" / "sensitivity.png"))
    return paths


def _check_inputs(executor: str, jobs: int, scenarios: Sequence[str]) -> None:
    if executor not in EXECUTORS:
        raise ParameterError(f"executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError(f"jobs = {jobs!r}; allowed: an integer >= 1 (parallel runs)")
    unknown = [s for s in scenarios if s not in SCENARIO_NAMES]
    if unknown or not scenarios:
        raise ScenarioError(f"scenarios {list(scenarios)!r}; allowed: a non-empty list of {', '.join(SCENARIO_NAMES)}")


def _write(path: Path, text: str) -> None:
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise BagError(f"cannot write {str(path)!r}: {exc}") from None


def run_paper(
    out_dir: Path,
    executor: str = "direct",
    jobs: int = 2,
    show_progress: bool = True,
    *,
    scenarios: Sequence[str] = PAPER_SCENARIOS,
    sensitivity: bool = True,
) -> dict[str, Any]:
    """Run ``scenarios`` on every drive (and the sensitivity runs), write the report; the results.

    ``jobs`` runs go in parallel, each on ``executor``. Raises :class:`ParameterError` for an
    unknown executor or a bad ``jobs``, :class:`ScenarioError` for an unknown scenario and
    :class:`BagError` when ``out_dir`` cannot be written.
    """
    _check_inputs(executor, jobs, scenarios)
    start_s = time.monotonic()
    out_dir = Path(out_dir)
    try:
        for folder in (out_dir / "bags", out_dir / "figures"):
            folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BagError(f"cannot create the report folder {str(out_dir)!r}: {exc}") from None
    plan = plan_jobs(scenarios, sensitivity)
    outputs = _execute(plan, executor, out_dir, jobs, show_progress)
    results: dict[str, Any] = {
        "executor": executor, "jobs": jobs, "first_mode_Hz": first_mode_Hz(sens.nominal_params()),
        "runs": {name: out.record for name, out in outputs.items()},
    }
    if sensitivity:
        results["sensitivity"] = _sensitivity(outputs)
    figures = [str(p.relative_to(out_dir)) for p in _cross_run_figures(results, outputs, out_dir)]
    figures += [f for out in outputs.values() for f in out.record.get("figures", [])]
    results["figures"] = figures
    tables = build_tables(results)
    results["tables"] = [{"title": t.title, "records": t.records} for t in tables]
    results["wall_s"] = time.monotonic() - start_s
    results = _json_safe(results)
    report = render_report(results, tables, figures)
    _write(out_dir / "report.md", report)
    _write(out_dir / "report.html", render_html(report, out_dir, REPORT_TITLE))
    _write(out_dir / "results.json", json.dumps(versioned(results), indent=2, allow_nan=False))
    return results
