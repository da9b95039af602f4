"""``ckdrive bench``: real-time factors of the executors and of their messaging floors.

Every measurement times the ``reversal_disturbance`` scenario (its ``duration_s`` set by the
benchmark), recorded to MCAP, at one control rate, with the RK4 substep held near 0.1 ms
(:func:`substeps_for`). Each one runs in a fresh interpreter (``python -m ck_drive.bench
MEASUREMENT_JSON``), so imports, compiled-kernel loading, discovery and memory are those of a
real run; the executor's own run function is called there with a :class:`StepClock` as its
progress, which notes the first step that completes.

Numbers of one measurement (:func:`measure`):

- ``whole_s``: wall time from starting the interpreter to its exit (imports, start-up, steps,
  bag close, shutdown); ``rtf_whole`` = simulated s / ``whole_s``;
- ``stepping_s``: wall time from the first completed step to the last; ``rtf_stepping`` =
  simulated s of those steps / ``stepping_s``; ``us_per_step`` = ``stepping_s`` / those steps;
- ``cpu_us_per_step``: CPU time of every process of the run (launcher and node processes, all
  threads) over the same steps;
- ``startup_s``: from calling the run function to the first completed step (node construction,
  compiled kernels, discovery, start barrier);
- ``rss_launcher_MB``, ``rss_node_MB``: peak resident set of the launcher and of the largest node
  process (``processes`` only; the other executors run every node in the launcher).

The floor of an executor (:mod:`ck_drive.floor`) is measured the same way; ``floor_ratio`` is
``us_per_step`` of the run over that of its floor (minimum over the repeats of each).

Paced runs (:func:`measure_paced`): the same scenario at :data:`PACE_RATE_HZ` with ``--pace 1``,
run as ``ckdrive run`` runs it (:func:`ck_drive.runner.execute`), once with ordinary scheduling
and once with ``lockstep.realtime_priority`` set; their deadline misses and release jitter come
from the bag's ``run_status`` (:func:`ck_contract.pacing.status_summary`). The target:
``processes`` misses fewer than :data:`MISS_TARGET_PCT` % of its deadlines.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ck_contract.errors import CkDriveError
from ck_contract.text_table import text_table
from ck_drive.leftovers import temporary_folder
from ck_drive.machine import describe, machine_facts
from ck_drive.progress import Progress, bar_disabled
from ck_drive.realtime import check_priorities

SCENARIO = "reversal_disturbance"
SUBSTEP_RATE_HZ = 10_000
"""RK4 substeps per simulated second the benchmark keeps at every control rate (a 0.1 ms substep)."""
VARIANTS = ("model", "floor")
STATS = ("rtf_whole", "rtf_stepping", "us_per_step", "cpu_us_per_step", "startup_s", "rss_launcher_MB",
         "rss_node_MB")
_KIB_PER_MIB = 1024
PACE_RATE_HZ = 1000
MISS_TARGET_PCT = 1.0
"""Target: ``processes`` at ``--pace 1``, 1 kHz, misses fewer than this % of its deadlines."""


def substeps_for(rate_Hz: int) -> int:
    """RK4 substeps per control period that keep the substep near 1 / :data:`SUBSTEP_RATE_HZ`."""
    return max(1, round(SUBSTEP_RATE_HZ / rate_Hz))


class StepClock(Progress):
    """A silent progress that notes when the first step completed: ``first`` = (wall s, steps,
    CPU s of the run's processes), monotonic clock; None until a step completed."""

    def __init__(self, n_steps: int, period_s: float) -> None:
        super().__init__(n_steps, period_s, "bench", enabled=False)
        self.first: tuple[float, int, float] | None = None

    def update(self, steps_done: int) -> None:
        if self.first is None and steps_done > 0:
            self.first = (time.monotonic(), steps_done, cpu_s())


def _child_pids() -> list[int]:
    """Process ids of this process's children (every thread's)."""
    pids: list[int] = []
    for task in Path("/proc/self/task").iterdir():
        pids += [int(p) for p in (task / "children").read_text().split()]
    return pids


def _live_children_cpu_s() -> float:
    """CPU time (user + system, s) used so far by the children still running."""
    tick_s = 1.0 / os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in _child_pids():
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # exited meanwhile: counted by the rusage of children
        total += (int(fields[11]) + int(fields[12])) * tick_s  # utime, stime
    return total


def cpu_s() -> float:
    """CPU time (s) of this process (all threads) and its children, reaped or running."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    reaped = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + reaped.ru_utime + reaped.ru_stime + _live_children_cpu_s()


def _run_function(executor: str, variant: str) -> Callable[..., int]:
    """The run function of ``executor`` (``direct``, ``composed``, ``processes``) or of its floor."""
    if variant == "floor":
        from ck_drive.floor import FLOOR_RUNS

        return FLOOR_RUNS[executor]
    if executor == "direct":
        from ck_drive.direct import run_direct

        return run_direct
    from ck_drive import graph

    return graph.run_composed if executor == "composed" else graph.run_processes


def measure(executor: str, variant: str, rate_Hz: int, duration_s: float, folder: Path) -> dict[str, Any]:
    """One run in this process (see the module docstring); its bag and scenario go to ``folder``."""
    from ck_contract.scenarios import builtin_scenario
    from ck_drive.bag_writer import BagWriter
    from ck_drive.run_spec import prepare

    scenario = {**builtin_scenario(SCENARIO), "duration_s": duration_s}
    scenario_file = folder / "scenario.json"
    scenario_file.write_text(json.dumps(scenario), encoding="utf-8")
    spec = prepare(SCENARIO, executor=executor, scenario_file=str(scenario_file), bag_path=folder / "run.mcap",
                   overrides={"control.period_s": 1.0 / rate_Hz, "plant.substeps": substeps_for(rate_Hz)})
    period_s = float(spec.params["control.period_s"])
    clock = StepClock(spec.n_steps, period_s)
    writer = BagWriter(spec.bag_path, metadata=spec.metadata)
    start, start_cpu_s = time.monotonic(), cpu_s()
    steps = _run_function(executor, variant)(spec, writer, clock)
    end, end_cpu_s = time.monotonic(), cpu_s()
    writer.close({"complete": "true", "steps": str(steps)})
    if clock.first is None or steps < spec.n_steps:
        raise CkDriveError(f"{executor} {variant} run at {rate_Hz} Hz completed {steps} of {spec.n_steps} steps")
    first_s, first_steps, first_cpu_s = clock.first
    stepped = steps - first_steps
    if stepped == 0:  # every step completed before the first look: no stepping window of its own
        first_s, stepped, first_cpu_s = start, steps, start_cpu_s
    stepping_s = end - first_s
    return {
        "steps": steps,
        "sim_s": steps * period_s,
        "substeps": int(spec.params["plant.substeps"]),
        "stepping_s": stepping_s,
        "rtf_stepping": stepped * period_s / stepping_s,
        "us_per_step": stepping_s / stepped * 1e6,
        "cpu_us_per_step": (end_cpu_s - first_cpu_s) / stepped * 1e6,
        "startup_s": first_s - start,
        "rss_launcher_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / _KIB_PER_MIB,
        "rss_node_MB": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / _KIB_PER_MIB,
    }


def measure_paced(executor: str, duration_s: float, priority: int, folder: Path) -> dict[str, Any]:
    """One run at ``--pace 1``, :data:`PACE_RATE_HZ`, SCHED_FIFO ``priority`` (0: ordinary
    scheduling), as ``ckdrive run`` runs it; its pacing from the bag's ``run_status``."""
    from mcap.reader import make_reader

    from ck_contract.pacing import status_summary
    from ck_contract.scenarios import builtin_scenario
    from ck_drive.run_spec import prepare
    from ck_drive.runner import execute

    scenario_file = folder / "scenario.json"
    scenario_file.write_text(json.dumps({**builtin_scenario(SCENARIO), "duration_s": duration_s}), encoding="utf-8")
    spec = prepare(SCENARIO, executor=executor, scenario_file=str(scenario_file), bag_path=folder / "run.mcap",
                   overrides={"control.period_s": 1.0 / PACE_RATE_HZ, "plant.substeps": substeps_for(PACE_RATE_HZ),
                              "lockstep.pace": 1.0, "lockstep.realtime_priority": priority})
    outcome = execute(spec, show_progress=False)
    with open(outcome.bag_path, "rb") as f:
        status = next(m.metadata for m in make_reader(f).iter_metadata() if m.name == "run_status")
    pacing = status_summary(status)
    del pacing["held"]
    return {"executor": executor, "realtime_priority": priority, "load_average_1min": os.getloadavg()[0],
            "wall_s": outcome.wall_s, **pacing}


def _child(request: dict[str, Any]) -> dict[str, Any]:
    """The JSON a fresh interpreter running ``python -m ck_drive.bench REQUEST`` printed last."""
    done = subprocess.run([sys.executable, "-m", "ck_drive.bench", json.dumps(request)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()
        raise CkDriveError(f"bench run {request} failed: {lines[-1] if lines else f'exit code {done.returncode}'}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _measure_in_child(executor: str, variant: str, rate_Hz: int, duration_s: float) -> dict[str, Any]:
    """:func:`measure` in a fresh interpreter, plus ``whole_s`` and ``rtf_whole``."""
    request = {"executor": executor, "variant": variant, "rate_Hz": rate_Hz, "duration_s": duration_s}
    start = time.monotonic()
    result = _child(request)
    whole_s = time.monotonic() - start
    return {**request, **result, "whole_s": whole_s, "rtf_whole": result["sim_s"] / whole_s}


def _summary(runs: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Minimum, median and maximum of every :data:`STATS` number over ``runs``."""
    return {
        name: {"min": min(values), "median": statistics.median(values), "max": max(values)}
        for name, values in ((name, [r[name] for r in runs]) for name in STATS)
    }


def run_bench(rates_Hz: list[int], repeats: int, duration_s: float, executors: list[str],
              show_progress: bool = False, realtime_priorities: list[int] | None = None) -> dict[str, Any]:
    """Measure every executor at every rate ``repeats`` times, each with its floor; then, for each
    of ``realtime_priorities`` (none: no paced runs), every executor paced (:func:`measure_paced`).
    With ``show_progress``, a bar over the measurements on stderr names the one going on.

    Returns ``machine`` (CPUs, load), ``config``, every single measurement in ``runs`` and, per
    executor and rate, ``results``: the min/median/max of each number for the run (``model``) and
    for its floor (``floor``), and ``floor_ratio`` (run ``us_per_step`` over floor ``us_per_step``,
    minima).
    """
    from ck_drive.run_spec import EXECUTORS

    unknown = sorted(set(executors) - set(EXECUTORS))
    if unknown or not executors:
        raise CkDriveError(f"executors {unknown or executors!r}; allowed: {', '.join(EXECUTORS)}")
    priorities = list(realtime_priorities or [])
    if repeats < 1 or duration_s <= 0 or (rates_Hz and min(rates_Hz) <= 0) or not (rates_Hz or priorities):
        raise CkDriveError(f"repeats {repeats}, duration {duration_s} s, rates {rates_Hz} Hz; allowed: "
                           "repeats >= 1, duration > 0, rates > 0 (none only with paced runs)")
    check_priorities("real-time priorities", priorities)
    runs: list[dict[str, Any]] = []
    results: list[dict[str, Any]] = []
    bar = tqdm(total=len(executors) * len(rates_Hz) * len(VARIANTS) * repeats, unit="run", desc="ckdrive bench",
               file=sys.stderr, disable=bar_disabled(show_progress), leave=False)

    def measured(executor: str, variant: str, rate_Hz: int) -> dict[str, Any]:
        bar.set_postfix_str(f"{executor} {variant} {rate_Hz} Hz")
        result = _measure_in_child(executor, variant, rate_Hz, duration_s)
        bar.update()
        return result

    try:
        for executor in executors:
            for rate_Hz in rates_Hz:
                by_variant = {variant: [measured(executor, variant, rate_Hz) for _ in range(repeats)]
                              for variant in VARIANTS}
                runs += by_variant["model"] + by_variant["floor"]
                summary = {variant: _summary(of_variant) for variant, of_variant in by_variant.items()}
                results.append({
                    "executor": executor, "rate_Hz": rate_Hz, "substeps": substeps_for(rate_Hz), **summary,
                    "floor_ratio": summary["model"]["us_per_step"]["min"] / summary["floor"]["us_per_step"]["min"],
                })
    finally:
        bar.close()
    paced = [_child({"paced": True, "executor": executor, "duration_s": duration_s, "priority": priority})
             for priority in priorities for executor in executors]
    return {
        "paced": paced,
        "machine": machine_facts(),
        "config": {"scenario": SCENARIO, "duration_s": duration_s, "repeats": repeats, "rates_Hz": list(rates_Hz),
                   "executors": list(executors), "substep_rate_Hz": SUBSTEP_RATE_HZ},
        "runs": runs,
        "results": results,
    }


def _table_row(row: dict[str, Any]) -> dict[str, str]:
    """Cells of one executor and rate: best of the repeats (highest RTF, shortest times), median step time."""
    model, floor = row["model"], row["floor"]
    node_MB = f"{model['rss_node_MB']['max']:.0f}" if row["executor"] == "processes" else "-"
    return {
        "executor": row["executor"],
        "rate Hz": f"{row['rate_Hz']}",
        "RTF whole": f"{model['rtf_whole']['max']:.2f}",
        "RTF stepping": f"{model['rtf_stepping']['max']:.2f}",
        "us/step min": f"{model['us_per_step']['min']:.1f}",
        "us/step median": f"{model['us_per_step']['median']:.1f}",
        "CPU us/step": f"{model['cpu_us_per_step']['min']:.1f}",
        "floor us/step": f"{floor['us_per_step']['min']:.1f}",
        "run/floor": f"{row['floor_ratio']:.2f}",
        "start-up s": f"{model['startup_s']['min']:.2f}",
        "RSS MB launcher/node": f"{model['rss_launcher_MB']['max']:.0f}/{node_MB}",
    }


def _paced_lines(paced: list[dict[str, Any]]) -> list[str]:
    """The paced runs as lines, and the target check of ``processes``."""
    lines = []
    for run in paced:
        lines.append(
            f"paced {run['executor']:>9} --pace 1 at {PACE_RATE_HZ} Hz, "
            f"{'SCHED_FIFO ' + str(run['realtime_priority']) if run['realtime_priority'] else 'ordinary scheduling'}: "
            f"{run['deadline_misses']} of {run['released_steps']} deadlines missed ({run['deadline_miss_pct']:.2f} %), "
            f"worst {run['worst_lateness_ms']:.3f} ms; jitter median {run['jitter_median_ms']:.3f} / "
            f"p99 {run['jitter_p99_ms']:.3f} / max {run['jitter_max_ms']:.3f} ms (load {run['load_average_1min']:.1f})")
    for run in paced:
        if run["executor"] == "processes":
            met = "met" if run["deadline_miss_pct"] < MISS_TARGET_PCT else "NOT met"
            lines.append(f"target processes --pace 1, {PACE_RATE_HZ} Hz, misses < {MISS_TARGET_PCT:g} % "
                         f"(priority {run['realtime_priority']}): {run['deadline_miss_pct']:.2f} %, {met}")
    return lines


def format_bench(result: dict[str, Any]) -> str:
    """The results of :func:`run_bench` as a text table, with the conditions they were measured in."""
    rows = [_table_row(row) for row in result["results"]]
    titles = list(rows[0]) if rows else []
    lines = text_table(titles, [[row[title] for title in titles] for row in rows])
    machine, config = result["machine"], result["config"]
    lines.append(
        f"{config['scenario']}, {config['duration_s']:g} s simulated, MCAP on, {config['repeats']} repeats; "
        f"{describe(machine)}. RTF = simulated s / wall s "
        "(whole: interpreter start to exit; stepping: first to last step)."
    )
    lines += _paced_lines(result.get("paced", []))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """``python -m ck_drive.bench REQUEST_JSON``: one :func:`measure`, printed as JSON on stdout's last line."""
    request = json.loads((sys.argv if argv is None else argv)[1])
    with temporary_folder("bench") as folder:
        if request.pop("paced", False):
            result = measure_paced(**request, folder=Path(folder))
        else:
            result = measure(**request, folder=Path(folder))
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
