"""One run of a study, as a worker does it: record, analyse the recording, return the row.

Every metric of a row comes from the run's MCAP bag, read back by :func:`ck_analysis.analyze.analyze_bag`,
with or without bags: without, the bag is written to a folder in memory (``/dev/shm`` where
there is one) and deleted once analysed; that folder carries its worker's process id, and a
worker removes the folders of workers that are gone (killed mid-run, they cannot) before it
writes one of its own. A run that stops early (a trip, a divergence) is
analysed up to where it stopped and its row says why (``reason``); an error that leaves no
usable recording is a row with the reason and no metrics. Nothing but a row leaves this module.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import time
from pathlib import Path
from typing import Any

from ck_analysis.analyze import analyze_bag
from ck_analysis.study.spec import Case, metric_groups
from ck_contract.errors import CkDriveError
from ck_drive.leftovers import left_over_folders, temporary_folder
from ck_drive.runner import RunFailed, execute

MEMORY_FOLDER = Path("/dev/shm")
"""Where a run without a bag kept records, when it exists and is writable (memory, not disk)."""
MEMORY_PREFIX = "ckdrive-study-"
"""A run's folder in memory is ``<MEMORY_PREFIX><worker pid>-<random>``."""
TIMING_COLUMNS = ("wall_s", "run_s", "analyze_s", "run_cpu_s", "analyze_cpu_s")
"""Columns that time a run (s): wall time of the whole run, of recording and of analysing it, and
the worker's CPU time of the last two; what differs between two engines running the same study."""


def ignore_interrupts() -> None:
    """Worker start-up: leave Ctrl-C to the study's process, which stops the study; a run is
    never cut short by it (its row would say interrupted, and be kept)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


READY_HOLD_S = 0.05
"""How long :func:`ready_pid` keeps its worker busy, so that each worker of a pool takes one."""


def ready_pid() -> int:
    """A task that proves its worker is up: it holds the worker :data:`READY_HOLD_S` and returns its pid."""
    time.sleep(READY_HOLD_S)
    return os.getpid()


def metric_columns(result: dict[str, Any]) -> dict[str, float]:
    """``GROUP.METRIC`` -> value of every metric :func:`analyze_bag` computed."""
    return {f"{group}.{name}": value
            for group in metric_groups()
            for name, value in result.get(group, {}).items()}


def identity(case: Case) -> dict[str, Any]:
    """The columns that say which run a row is: plan index, hash, case, draw, parameter values."""
    return {"run": case.run, "hash": case.hash, "scenario": case.scenario, "drive": case.drive,
            "strategy": case.strategy, "sample": case.sample, **case.values}


def _record_and_analyze(case: Case, bag_path: Path) -> dict[str, Any]:
    start, start_cpu = time.monotonic(), time.process_time()
    row: dict[str, Any] = {}
    try:
        outcome = execute(case.with_bag(bag_path), show_progress=False)
    except RunFailed as exc:
        outcome = exc.outcome
    except CkDriveError as exc:  # the bag could not be written: nothing to analyse
        return {"complete": False, "reason": str(exc), "run_s": time.monotonic() - start}
    analysed, analysed_cpu = time.monotonic(), time.process_time()
    result = analyze_bag(bag_path)
    row.update({
        "complete": bool(result["complete"]) and not result["truncated"],
        "reason": result["stop_reason"] or outcome.reason or (result["problem"] or ""),
        "steps": int(result["steps"]),
        "run_s": analysed - start,
        "analyze_s": time.monotonic() - analysed,
        "run_cpu_s": analysed_cpu - start_cpu,
        "analyze_cpu_s": time.process_time() - analysed_cpu,
        **metric_columns(result),
        "notes": "; ".join(result.get("notes", ())),
    })
    return row


def remove_folders_of_gone_workers(memory: Path) -> list[Path]:
    """Remove the run folders in ``memory`` whose worker process no longer exists (a worker
    killed mid-run leaves its bag there, in memory); returns them."""
    gone = [folder for folder in left_over_folders([memory]) if folder.name.startswith(MEMORY_PREFIX)]
    for folder in gone:
        shutil.rmtree(folder, ignore_errors=True)
    return gone


def run_case(case: Case, bag_folder: str | None) -> dict[str, Any]:
    """Run ``case`` and analyse its bag; the row of the results table.

    The bag goes to ``bag_folder/<hash>.mcap`` (replacing one a run interrupted before its row
    was kept left there) or, with ``bag_folder`` None, to a folder in memory that is removed.
    Columns: the case's identity and parameter values, ``complete``, ``reason`` (why the run
    stopped early or failed; empty when it completed), ``steps``, every metric as
    ``GROUP.METRIC``, ``notes``, ``bag`` (path or empty) and :data:`TIMING_COLUMNS`.
    """
    start = time.monotonic()
    row = identity(case)
    bag_path = None if bag_folder is None else Path(bag_folder) / f"{case.hash}.mcap"
    try:
        if bag_path is None:
            memory = MEMORY_FOLDER if os.access(MEMORY_FOLDER, os.W_OK | os.X_OK) else Path(tempfile.gettempdir())
            remove_folders_of_gone_workers(memory)
            with temporary_folder("study", memory) as folder:
                row.update(_record_and_analyze(case, Path(folder) / "run.mcap"))
            row["bag"] = ""
        else:
            for stale in (bag_path, bag_path.with_name(bag_path.name + ".part")):
                stale.unlink(missing_ok=True)
            row.update(_record_and_analyze(case, bag_path))
            row["bag"] = str(bag_path) if bag_path.exists() else ""
    except Exception as exc:
        row.update({"complete": False, "reason": f"{type(exc).__name__}: {exc}", "bag": ""})
        if bag_path is not None:  # its status cannot be trusted: no bag rather than a misleading one
            bag_path.unlink(missing_ok=True)
    row["wall_s"] = time.monotonic() - start
    return row
