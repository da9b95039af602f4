"""``ckdrive study``: plan a study, run what the results table lacks, summarise it.

:func:`run_study` resolves every run of the spec first (:func:`ck_analysis.study.spec.plan`:
a bad spec or a run that does not resolve stops the study before any run), reads the results
table of ``OUT`` (``OUT/results.parquet``) and skips every run whose content hash is in it, so
a study interrupted (Ctrl-C, a killed machine) resumes where it stopped. The remaining runs go
to the engine (:mod:`ck_analysis.study.engines`); each finished row joins the table, which is
rewritten at most every :data:`FLUSH_S` and when the study ends or is interrupted. A progress
bar counts runs with an ETA. Outputs:

- ``OUT/results.parquet``: one row per run (:mod:`ck_analysis.study.table`);
- ``OUT/bags/<hash>.mcap``: each run's bag, unless ``bags`` is False;
- ``OUT/summary.json`` and ``OUT/plots/*.png``: statistics, main effects, figures of the rows of
  this plan (rows of another plan in the same table are kept and left out, with a note).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ck_analysis.paper import _json_safe
from ck_analysis.schema import versioned
from ck_analysis.study import engines, table
from ck_analysis.study.plots import write_plots
from ck_analysis.study.spec import Case, StudySpec, plan
from ck_analysis.study.summary import summarize
from ck_contract.errors import BagError, ParameterError
from ck_contract.wording import counted

if TYPE_CHECKING:
    from distributed import Client

TABLE_NAME = "results.parquet"
FLUSH_S = 5.0
"""Longest time (s) a finished row waits before the table on disk holds it."""


@dataclass(frozen=True)
class StudyResult:
    """What a call of :func:`run_study` did: runs planned, skipped (in the table already), run
    now, failed among those; wall time of the runs; the table, summary and figures."""

    planned: int
    skipped: int
    ran: int
    failed: int
    run_wall_s: float
    table_path: Path
    summary: dict[str, Any]
    plots: list[Path]
    engine: str = ""
    """Where the runs ran: ``local pool of N workers`` or ``Dask scheduler ADDRESS (N workers)``."""

    @property
    def runs_per_min(self) -> float:
        """Runs done now per wall-clock minute (NaN when none ran)."""
        return 60.0 * self.ran / self.run_wall_s if self.ran and self.run_wall_s > 0 else math.nan


def default_workers() -> int:
    """Worker processes of the local pool: the CPUs this process may run on."""
    return len(os.sched_getaffinity(0))


def _rows(todo: list[Case], bag_folder: Path | None, client: Client | None, workers: int) -> Iterator[dict[str, Any]]:
    folder = None if bag_folder is None else str(bag_folder.resolve())
    if client is not None:
        return engines.dask_rows(todo, folder, client)
    return engines.local_rows(todo, folder, min(workers, len(todo)))


def run_study(
    spec: StudySpec,
    out_dir: Path,
    *,
    bags: bool = True,
    scheduler: str | None = None,
    workers: int | None = None,
    show_progress: bool = True,
    plots: bool = True,
) -> StudyResult:
    """Run ``spec`` into ``out_dir`` (see the module docstring) on the local pool of ``workers``
    processes (default: :func:`default_workers`) or, with ``scheduler``, on that Dask cluster."""
    if scheduler is not None and workers is not None:
        raise ParameterError(f"workers = {workers!r} with scheduler {scheduler!r}: the scheduler's workers run the "
                             "study; allowed: one of the two")
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers = {workers!r}; allowed: an integer >= 1")
    cases = plan(spec, show_progress)
    client = engines.connect(scheduler) if scheduler is not None else None  # before anything is written
    try:
        result = _run_planned(spec, cases, out_dir, bags, client, workers, show_progress, plots)
        if client is None:
            engine = f"local pool of {counted(workers, 'worker')}"
        else:
            engine = f"Dask scheduler {scheduler} ({counted(engines.worker_count(client), 'worker')})"
        return replace(result, engine=engine)
    finally:
        if client is not None:
            client.close()


def _run_planned(spec: StudySpec, cases: list[Case], out_dir: Path, bags: bool, client: Client | None,
                 workers: int, show_progress: bool, plots: bool) -> StudyResult:
    from tqdm import tqdm

    from ck_drive.progress import bar_disabled

    if out_dir.exists() and not out_dir.is_dir():
        raise BagError(f"study folder {str(out_dir)!r} is a file; allowed: a folder, or a path that does not exist")
    table_path = out_dir / TABLE_NAME
    rows = table.read_rows(table_path)  # a table of another kind is refused before anything is made
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        bag_folder = out_dir / "bags" if bags else None
        if bag_folder is not None:
            bag_folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise BagError(f"cannot create the study folder {str(out_dir)!r}: {exc}") from None
    kept = {row["hash"] for row in rows}
    todo = list({case.hash: case for case in cases if case.hash not in kept}.values())
    names = list(spec.parameters)
    bar = tqdm(total=len(cases), initial=len(cases) - len(todo), unit="run", desc="study", file=sys.stderr,
               disable=bar_disabled(show_progress), smoothing=0.1)
    failed = 0
    start = time.monotonic()
    flushed = start
    try:
        if todo:
            stream = _rows(todo, bag_folder, client, workers)
            try:
                for row in stream:
                    rows.append(row)
                    failed += not row.get("complete")
                    bar.update(1)
                    bar.set_postfix_str(f"{failed} failed", refresh=False)
                    if time.monotonic() - flushed > FLUSH_S:
                        table.write_rows(table_path, rows, names, spec.text)
                        flushed = time.monotonic()
            finally:
                stream.close()
    finally:
        run_wall_s = time.monotonic() - start
        bar.close()
        if todo or not table_path.exists():
            table.write_rows(table_path, rows, names, spec.text)
    planned = {case.hash for case in cases}
    mine = [row for row in rows if row["hash"] in planned]
    summary = summarize(spec, mine)
    bagless = sum(1 for row in mine if not row.get("bag")) if bags else 0
    if bagless:
        summary["notes"].append(f"{bagless} rows of this plan have no bag (run with --no-bags, or failed before "
                                "recording): kept as they are; a new --out folder records every run's bag")
    if len(mine) < len(rows):
        summary["notes"].append(f"{len(rows) - len(mine)} rows of the table belong to another plan: kept, "
                                "left out of this summary")
    figures = write_plots(spec, mine, summary, out_dir / "plots") if plots else []
    text = json.dumps(versioned(_json_safe(summary)), indent=2, allow_nan=False)
    try:
        (out_dir / "summary.json").write_text(text, encoding="utf-8")
    except OSError as exc:
        raise BagError(f"cannot write {str(out_dir / 'summary.json')!r}: {exc}") from None
    return StudyResult(len(cases), len(cases) - len(todo), len(todo), failed, run_wall_s, table_path, summary,
                       figures)
