"""Paced release of the lockstep (pure: the clock and the sleep are arguments).

With a pace factor of 0 the steps run as fast as the graph goes. With a factor ``F > 0`` step
``k`` is *released* (its ``t_k`` outputs published) no earlier than its deadline
``t0 + k·T/F`` on the monotonic clock, ``t0`` the release of step 0 and ``T`` the control
period: ``F = 1`` is real time. A step that is ready (its inputs in, integrated) only after its
deadline is a *deadline miss*; its lateness is how much after. The release jitter of a step is
its release time minus its deadline (sleep overshoot for a step ready in time, the lateness for
a missed one).

What a late step does is the policy ``lockstep.on_deadline_miss``: ``wait`` releases it once its
inputs are in (the lockstep stays exact), ``hold`` integrates it at its deadline with the last
command each late node sent (:meth:`Pacer.note_held` records it) and never waits.

The plant reports its pacing on :data:`PACING_TOPIC` every :data:`REPORT_EVERY_STEPS` steps and
once more, ``final``, after its last step (:meth:`Pacer.report`); the recorder writes the reports
into the bag and the run's ``run_status`` carries the final one (:func:`status_fields`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

from ck_contract.cdr import DiagnosticValues

PACING_TOPIC = "lockstep/pacing"
PACING_MSG = "diagnostic_msgs/msg/DiagnosticArray"
POLICIES = ("wait", "hold")
REPORT_EVERY_STEPS = 1000
REPORT_NAME = "ckdrive/pacing"
_OK, _WARN = 0, 1
_NS_PER_S = 1e9


class Pacer:
    """Releases steps at ``t0 + k·period_ns/factor`` (ns, monotonic) and keeps what it measured.

    ``clock_ns`` reads the monotonic clock (ns), ``sleep_s`` sleeps (s). ``factor`` must be > 0.
    """

    def __init__(
        self,
        period_ns: int,
        factor: float,
        policy: str = "wait",
        clock_ns: Callable[[], int] = time.monotonic_ns,
        sleep_s: Callable[[float], None] = time.sleep,
    ) -> None:
        if not factor > 0 or not math.isfinite(factor):
            raise ValueError(f"pace factor {factor!r}; allowed: a finite number > 0")
        if policy not in POLICIES:
            raise ValueError(f"deadline-miss policy {policy!r}; allowed: {', '.join(POLICIES)}")
        self.period_ns = period_ns
        self.factor = factor
        self.policy = policy
        self._clock_ns = clock_ns
        self._sleep_s = sleep_s
        self._step_ns = period_ns / factor
        self.t0_ns: int | None = None
        self.jitter_ns: list[int] = []
        """Release time minus deadline (ns) of every released step, in step order."""
        self.misses = 0
        self.worst_lateness_ns = 0
        self.held: list[tuple[int, tuple[str, ...]]] = []
        """``(step, topics held)`` of every step integrated with held commands."""
        self._reported_held = 0

    @property
    def wall_step_s(self) -> float:
        """Wall-clock time between two deadlines (s): ``T / factor``."""
        return self._step_ns / _NS_PER_S

    def deadline_ns(self, k: int) -> int:
        """Deadline of step ``k`` on the monotonic clock (ns); the pacer must have started."""
        if self.t0_ns is None:
            raise RuntimeError("the pacer has not released step 0 yet")
        return self.t0_ns + round(k * self._step_ns)

    def overdue(self, k: int) -> bool:
        """True once the deadline of step ``k`` has passed."""
        return self._clock_ns() >= self.deadline_ns(k)

    def release(self, k: int) -> int:
        """Return at the deadline of step ``k`` (sleeping until then), or at once when it has
        passed (a miss); step 0 starts the clock. Records and returns the release jitter (ns)."""
        now = self._clock_ns()
        if self.t0_ns is None:
            self.t0_ns = now - round(k * self._step_ns)
        deadline = self.deadline_ns(k)
        if now > deadline:
            self.misses += 1
            self.worst_lateness_ns = max(self.worst_lateness_ns, now - deadline)
        now = self._sleep_to(deadline, now)
        jitter = now - deadline
        self.jitter_ns.append(jitter)
        return jitter

    def sleep_until(self, k: int) -> None:
        """Return at the deadline of step ``k`` (at once when it has passed); nothing recorded."""
        self._sleep_to(self.deadline_ns(k), self._clock_ns())

    def _sleep_to(self, deadline_ns: int, now_ns: int) -> int:
        """Sleep from ``now_ns`` until ``deadline_ns``; the time (ns) it returns at."""
        while now_ns < deadline_ns:
            self._sleep_s((deadline_ns - now_ns) / _NS_PER_S)
            now_ns = self._clock_ns()
        return now_ns

    def note_held(self, k: int, topics: tuple[str, ...]) -> None:
        """Record that step ``k`` was integrated with held commands on ``topics``."""
        self.held.append((k, topics))

    def report(self, k: int, stamp_ns: int, final: bool) -> DiagnosticValues:
        """The pacing report after step ``k`` (stamped ``stamp_ns``, sim time): counts so far,
        the held steps since the previous report, and with ``final`` the jitter statistics."""
        values = [
            ("pace", repr(self.factor)),
            ("on_deadline_miss", self.policy),
            ("step", str(k)),
            ("released_steps", str(len(self.jitter_ns))),
            ("deadline_misses", str(self.misses)),
            ("worst_lateness_ns", str(self.worst_lateness_ns)),
            ("held_steps", str(len(self.held))),
            ("held", format_held(self.held[self._reported_held:])),
            ("final", "true" if final else "false"),
        ]
        self._reported_held = len(self.held)
        if final:
            values += [(f"jitter_{name}_ns", str(value)) for name, value in jitter_statistics(self.jitter_ns).items()]
        message = (f"{self.misses} of {len(self.jitter_ns)} steps missed their deadline, "
                   f"worst {self.worst_lateness_ns / 1e6:.3f} ms late; {len(self.held)} held")
        return DiagnosticValues(stamp_ns, _WARN if self.misses else _OK, REPORT_NAME, message, "", tuple(values))


def format_held(held: list[tuple[int, tuple[str, ...]]]) -> str:
    """``step:topic,topic;step:topic`` of held steps ('' for none)."""
    return ";".join(f"{k}:{','.join(topics)}" for k, topics in held)


def parse_held(text: str) -> list[tuple[int, tuple[str, ...]]]:
    """The held steps of :func:`format_held` text."""
    out = []
    for item in filter(None, text.split(";")):
        step, _, topics = item.partition(":")
        out.append((int(step), tuple(filter(None, topics.split(",")))))
    return out


def percentile(sorted_values: list[int], q: float) -> int:
    """The ``q`` quantile (0..1) of ascending ``sorted_values``: the nearest-rank value."""
    rank = max(1, math.ceil(q * len(sorted_values)))
    return sorted_values[rank - 1]


def jitter_statistics(jitter_ns: list[int]) -> dict[str, int]:
    """Median, 99th percentile (nearest rank) and maximum of release jitter (ns); empty for none."""
    if not jitter_ns:
        return {}
    ordered = sorted(jitter_ns)
    return {"median": percentile(ordered, 0.5), "p99": percentile(ordered, 0.99), "max": ordered[-1]}


def report_fields(report: DiagnosticValues) -> dict[str, str]:
    """The key/value pairs of a pacing report."""
    return dict(report.values)


def is_final(report: DiagnosticValues) -> bool:
    """True for the report the plant sends after its last step."""
    return report_fields(report).get("final") == "true"


def status_fields(reports: list[Mapping[str, str]]) -> dict[str, str]:
    """``run_status`` entries (``pacing_*``) from the reports of a run, in order: the counts and
    jitter of the last one, every held step of all of them. Empty for an unpaced run."""
    if not reports:
        return {}
    last = reports[-1]
    held = ";".join(filter(None, (r.get("held", "") for r in reports)))
    out = {f"pacing_{key}": value for key, value in last.items() if key not in ("held", "step", "final")}
    out["pacing_held"] = held
    return out


def status_summary(status: Mapping[str, str]) -> dict[str, Any]:
    """The pacing of a paced run from its ``run_status`` (:func:`status_fields`): factor, policy,
    steps released, deadline misses (count, and % of the released steps), worst lateness and
    release jitter median / p99 / max (ms), held steps and the list of them. ValueError when an
    entry does not read."""
    released = int(status.get("pacing_released_steps", "0"))
    misses = int(status.get("pacing_deadline_misses", "0"))
    out: dict[str, Any] = {
        "pace": float(status["pacing_pace"]),
        "on_deadline_miss": status.get("pacing_on_deadline_miss", ""),
        "released_steps": released,
        "deadline_misses": misses,
        "deadline_miss_pct": 100.0 * misses / released if released else math.nan,
        "worst_lateness_ms": int(status.get("pacing_worst_lateness_ns", "0")) / 1e6,
        "held_steps": int(status.get("pacing_held_steps", "0")),
        "held": [[k, list(topics)] for k, topics in parse_held(status.get("pacing_held", ""))],
    }
    for name in ("median", "p99", "max"):
        value = status.get(f"pacing_jitter_{name}_ns")
        if value is not None:
            out[f"jitter_{name}_ms"] = int(value) / 1e6
    return out
