"""Run a resolved scenario on one executor and close its bag with an honest status."""

from __future__ import annotations

import datetime as dt
import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ck_contract.errors import CkDriveError
from ck_drive.bag_writer import BagWriter
from ck_drive.domains import DomainLease
from ck_drive.interrupts import interrupts_raise
from ck_drive.progress import Progress
from ck_drive.realtime import fifo_scheduling
from ck_drive.run_spec import RunSpec
from ck_drive.taps import Tap, TappedWriter
from ck_drive.user_nodes import NodeClasses, check_node_classes, describe, node_factory

WALL_CLOCK = "wall_clock"
"""Metadata record with the wall-clock start of the run (the bag's log times are sim time)."""


@dataclass(frozen=True)
class RunOutcome:
    """What a run did: its bag, whether it completed, why not, and how fast it ran."""

    bag_path: Path
    complete: bool
    reason: str
    steps: int
    n_steps: int
    wall_s: float
    sim_s: float
    before_first_step_s: float
    """Of ``wall_s``, the time (s) before the first step was recorded: a ROS graph's discovery and
    start barrier, outside nodes included (to about 0.05 s); 0 for ``direct``."""

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def stepping_real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second from the first step on (start-up left out)."""
        stepping_s = self.wall_s - self.before_first_step_s
        return self.sim_s / stepping_s if stepping_s > 0 else float("inf")


class RunFailed(CkDriveError):
    """A run stopped before its last step; ``outcome`` describes the (closed, incomplete) bag, which
    the message names unless it was not kept (``bag_kept`` False: a temporary bag, removed)."""

    def __init__(self, outcome: RunOutcome, bag_kept: bool = True) -> None:
        where = f"bag {str(outcome.bag_path)!r} marked incomplete" if bag_kept else "its temporary bag removed"
        super().__init__(f"run failed: {outcome.reason} ({where})")
        self.outcome = outcome


def _executor(name: str, nodes: NodeClasses | None):
    if name == "direct":
        from ck_drive.direct import run_direct

        return run_direct
    from ck_drive import graph

    if nodes:
        return functools.partial(graph.run_composed, make_nodes=node_factory(nodes))
    return graph.run_composed if name == "composed" else graph.run_processes


def wall_clock_record(now_ns: int) -> dict[str, str]:
    """The :data:`WALL_CLOCK` metadata of a run started at ``now_ns`` (ns since the Unix epoch)."""
    when = dt.datetime.fromtimestamp(now_ns / 1e9, dt.UTC)
    return {"run_start_utc": when.isoformat(timespec="microseconds"), "run_start_unix_ns": str(now_ns)}


def _quiet(_line: str) -> None:
    """Announce nothing."""


def execute(spec: RunSpec, show_progress: bool = True, nodes: NodeClasses | None = None,
            taps: Sequence[Tap] = (), announce: Callable[[str], None] = _quiet) -> RunOutcome:
    """Run ``spec``; the bag is closed (summary, footer, ``run_status`` metadata) in every case.

    A ROS executor first takes the run's domain (:meth:`DomainLease.for_environment`), says
    ``domain N`` through ``announce`` and writes it into the bag's ``ckdrive`` record as
    ``ros_domain_id``; ``direct`` uses no ROS and records an empty one.
    ``nodes`` (role -> class, ``composed`` only: :mod:`ck_drive.user_nodes`) puts classes of
    the caller's own in place of model nodes; the bag's metadata ``ckdrive.user_nodes`` names them.
    Every message written to the bag is also handed to ``taps`` (a live viewer); a paced run's
    ``run_status`` carries its pacing (``pacing_*``: :func:`ck_contract.pacing.status_fields`).

    A failure (node fault, timeout, divergence, trip, SIGINT, SIGTERM) ends the run; the bag keeps
    every step recorded before it, says why it is incomplete and how many complete steps it holds,
    and :class:`RunFailed` is raised after the bag is closed, so the caller reports it and exits
    non-zero. Any other exception also closes the bag as incomplete, and is raised as it is.
    """
    check_node_classes(nodes or {}, spec.executor)
    run = _executor(spec.executor, nodes)
    metadata = spec.metadata
    if nodes:
        metadata = {**metadata, "ckdrive": {**metadata.get("ckdrive", {}), "user_nodes": describe(nodes)}}
    paced = float(spec.params["lockstep.pace"]) > 0
    with interrupts_raise():
        lease = None if spec.executor == "direct" else DomainLease.for_environment()
        try:
            spec.lease = lease
            metadata.setdefault("ckdrive", {})["ros_domain_id"] = "" if lease is None else str(lease.domain_id)
            announce(f"domain {lease.domain_id}" + (" (ROS_DOMAIN_ID)" if lease.user_chosen else " (leased)")
                     if lease is not None else "domain none (executor direct runs no ROS graph)")
            with fifo_scheduling(int(spec.params["lockstep.realtime_priority"]) if paced else 0):
                return _execute(spec, metadata, run, paced, taps, show_progress)
        finally:
            spec.lease = None
            if lease is not None:
                lease.release()


def _execute(
    spec: RunSpec, metadata: dict[str, dict[str, str]], run: Callable[..., int], paced: bool, taps: Sequence[Tap],
    show_progress: bool,
) -> RunOutcome:
    """:func:`execute` once the run's domain and scheduling are set."""
    period_s = float(spec.params["control.period_s"])
    progress = Progress(spec.n_steps, period_s, f"{spec.scenario['name']} [{spec.executor}]", show_progress)
    bag = BagWriter(spec.bag_path, metadata={**metadata, WALL_CLOCK: wall_clock_record(time.time_ns())})
    writer = TappedWriter(bag, taps) if (taps or paced) else bag
    start = time.monotonic()
    failure: BaseException | None = None
    try:
        run(spec, writer, progress)
    except BaseException as exc:
        failure = exc
    finally:
        progress.close()
        wall_s = time.monotonic() - start
        reason = "" if failure is None else (str(failure) or type(failure).__name__)
        steps = writer.complete_steps()
        writer.close({
            "complete": "true" if failure is None else "false",
            "reason": reason,
            "steps": str(steps),
            "n_steps": str(spec.n_steps),
            "wall_s": f"{wall_s:.3f}",
            **(writer.status() if isinstance(writer, TappedWriter) else {}),
        })
    waited_s = wall_s if progress.first_step_at is None else progress.first_step_at - start
    if spec.executor == "direct":
        waited_s = 0.0  # no graph to start: its first step is its first block's work
    outcome = RunOutcome(spec.bag_path, failure is None, reason, steps, spec.n_steps, wall_s, steps * period_s,
                         waited_s)
    if isinstance(failure, (CkDriveError, KeyboardInterrupt)):
        raise RunFailed(outcome) from failure
    if failure is not None:
        raise failure
    return outcome
