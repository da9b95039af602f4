"""``ckdrive bench`` section ``study``: throughput of the study runner, and where a run's time goes.

Throughput (:func:`study_throughput`): a Monte Carlo study of ``runs`` draws of the 10 s
``reversal_disturbance`` on the dual drive, the carriage mass uniform in 9.5–10.5 t (a
tolerance study, so every run is a different run), bags off, through :func:`run_study` on the
local pool of ``workers`` processes, in a fresh output folder. ``runs_per_min`` counts from the
pool's start to the last row (``run_wall_s``), ``runs_per_min_whole`` from calling
:func:`run_study` (planning, pool start, table, summary) to its return.

Breakdown (:func:`run_breakdown`): the same run, in this process, ``repeats`` times, each stage
timed in CPU seconds of this process (the least over the repeats, so a loaded machine
disturbs it least): ``prepare`` (resolve and validate, :func:`ck_drive.run_spec.prepare`),
``record`` (every step and its MCAP records, :func:`ck_drive.runner.execute`), ``read`` (the bag
back into arrays, :func:`ck_analysis.bag.read_bag`, and its live parameter changes,
:func:`ck_analysis.parameter_changes.read_changes`) and ``metrics``
(:func:`ck_analysis.analyze.analyze_data`): together what a study's worker does for a run.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from ck_analysis.study.runner import run_study
from ck_analysis.study.spec import parse_spec
from ck_analysis.study.table import read_rows
from ck_contract.errors import CkDriveError
from ck_contract.params import default_values
from ck_drive.leftovers import temporary_folder
from ck_drive.machine import describe, machine_facts

SCENARIO = "reversal_disturbance"
SPEC = """seed: 1
samples: {runs}
scenarios: [{scenario}]
drives: [dual]
parameters:
  carriage.mass_kg: {{uniform: {{low: 9500.0, high: 10500.0}}}}
"""
STAGES = ("prepare", "record", "read", "metrics")


def study_throughput(runs: int, workers: int) -> dict[str, Any]:
    """Runs per minute of a ``runs``-run study on ``workers`` local workers (module docstring)."""
    if runs < 1 or workers < 1:
        raise CkDriveError(f"study bench with {runs} runs on {workers} workers; allowed: both >= 1")
    spec = parse_spec(SPEC.format(runs=runs, scenario=SCENARIO), "bench")
    with temporary_folder("bench-study") as folder:
        start = time.monotonic()
        result = run_study(spec, Path(folder), bags=False, workers=workers, show_progress=False, plots=False)
        whole_s = time.monotonic() - start
        rows = read_rows(result.table_path)
    failed = [row for row in rows if not row.get("complete")]
    if failed:
        raise CkDriveError(f"study bench: {len(failed)} of {len(rows)} runs failed, first: {failed[0]['reason']}")
    sim_s = float(rows[0]["steps"]) * float(default_values()["control.period_s"])

    def mean(name: str) -> float:
        return statistics.fmean(float(row[name]) for row in rows)

    return {
        "runs": runs, "workers": workers, "sim_s_per_run": sim_s,
        "run_wall_s": result.run_wall_s, "whole_s": whole_s,
        "runs_per_min": 60.0 * runs / result.run_wall_s, "runs_per_min_whole": 60.0 * runs / whole_s,
        "rtf_per_worker": sim_s * runs / result.run_wall_s / workers,
        "mean_wall_s": mean("wall_s"), "mean_run_cpu_s": mean("run_cpu_s"),
        "mean_analyze_cpu_s": mean("analyze_cpu_s"),
    }


def run_breakdown(repeats: int) -> dict[str, float]:
    """CPU seconds of each stage of one run, the least over ``repeats`` (module docstring)."""
    from ck_analysis.analyze import analyze_data
    from ck_analysis.bag import read_bag
    from ck_analysis.parameter_changes import read_changes
    from ck_contract.timebase import period_ns
    from ck_drive.run_spec import prepare
    from ck_drive.runner import execute

    best = dict.fromkeys(STAGES, float("inf"))
    with temporary_folder("bench-study") as folder:
        for k in range(repeats):
            bag = Path(folder) / f"run{k}.mcap"
            t0 = time.process_time()
            spec = prepare(SCENARIO, bag_path=bag)
            t1 = time.process_time()
            execute(spec, show_progress=False)
            t2 = time.process_time()
            data = read_bag(bag)
            changes = read_changes(bag, data.metadata, period_ns(float(spec.params["control.period_s"])))
            t3 = time.process_time()
            analyze_data(data, str(bag), None, changes)
            t4 = time.process_time()
            for stage, cpu_s in zip(STAGES, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                best[stage] = min(best[stage], cpu_s)
    return best


def study_bench(runs: int, workers: int, repeats: int) -> dict[str, Any]:
    """The ``study`` section of ``ckdrive bench``: the machine, the throughput, the breakdown."""
    return {
        "machine": machine_facts(),
        "breakdown_cpu_s": run_breakdown(repeats),
        "throughput": study_throughput(runs, workers),
    }


def format_study_bench(result: dict[str, Any]) -> str:
    """The ``study`` section as text."""
    t, b = result["throughput"], result["breakdown_cpu_s"]
    total = sum(b.values())
    stages = ", ".join(f"{s} {1e3 * b[s]:.0f} ms ({100 * b[s] / total:.0f} %)" for s in STAGES)
    return "\n".join([
        f"study: {t['runs']} runs of {SCENARIO} ({t['sim_s_per_run']:g} s, bags off) on {t['workers']} workers: "
        f"{t['runs_per_min']:.0f} runs/min ({t['runs_per_min_whole']:.0f} counting planning and start-up), "
        f"{t['rtf_per_worker']:.1f}x real time per worker",
        f"  per run: {t['mean_wall_s']:.3f} s wall in the worker, {t['mean_run_cpu_s']:.3f} s CPU recording, "
        f"{t['mean_analyze_cpu_s']:.3f} s CPU analysing",
        f"  one run in-process, CPU (least of repeats): {stages}; total {1e3 * total:.0f} ms",
        f"  {describe(result['machine'])}",
    ])
