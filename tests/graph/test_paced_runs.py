"""Paced runs: ``wait`` keeps the lockstep exact, ``hold`` integrates late steps with the last commands.

A master that answers some steps late on purpose (its outputs published a while after it
computed them, from a timer, so the executor keeps running) stands for a slow outside node.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from helpers import messages_by_topic, run_status

from ck_contract import cdr, pacing
from ck_contract import topics as t
from ck_drive import runner
from ck_drive.graph import model_nodes, run_composed
from ck_drive.run_spec import prepare
from ck_drive.runner import execute
from ck_master_ctrl_pkg.master_node import MasterNode

pytestmark = pytest.mark.usefixtures("no_user_domain")  # in-process runs lease a domain of their own

LATE_STEPS = (100, 101, 300)
LATE_BY_S = 0.005  # a few steps held per late answer: the loop stays stable on stale commands
N_STEPS = 600  # the step scenario: 0.6 s at 1 kHz


class LateMaster(MasterNode):
    """The master, its outputs of :data:`LATE_STEPS` published :data:`LATE_BY_S` late; what it
    computes meanwhile waits behind them, so it publishes in step order as a slow node does."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self._timers: list[Any] = []
        self._queued: list[tuple[str, int, Any]] = []

    def publish_contents(self, topic: str, k: int, fields: Any) -> None:
        if k not in LATE_STEPS and not self._queued:
            super().publish_contents(topic, k, fields)
            return
        self._queued.append((topic, k, fields))
        if len(self._queued) == 1:  # the first late output: publish the queue LATE_BY_S from now
            timer = self.create_timer(LATE_BY_S, lambda: self._release(timer))
            self._timers.append(timer)

    def _release(self, timer: Any) -> None:
        timer.cancel()
        queued, self._queued = self._queued, []
        for topic, k, fields in queued:
            super().publish_contents(topic, k, fields)


def nodes_with_late_master(external: tuple[str, ...] = (), **kw: Any) -> list[Any]:
    nodes = model_nodes(external, **kw)
    for n in nodes:
        if n.role == t.MASTER_NODE:
            n.destroy_node()
    return [LateMaster(**kw) if n.role == t.MASTER_NODE else n for n in nodes]


def run_late(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, policy: str) -> Path:
    """A composed run of ``step`` at --pace 1 with the late master, ``policy`` on a miss."""
    # Under hold a loaded machine may hold many steps beyond the late ones, and the stale commands
    # can trip the drive's protections; they are not what this checks, so they are set wide here.
    wide = {"protection.following_error_limit_m": 1.0, "protection.oscillation_reversals": 100000}
    spec = prepare("step", executor="composed", bag_path=tmp_path / f"{policy}.mcap",
                   overrides={"lockstep.pace": 1.0, "lockstep.on_deadline_miss": policy,
                              **(wide if policy == "hold" else {})})
    monkeypatch.setattr(runner, "_executor", lambda _name, _nodes=None: (
        lambda s, w, p: run_composed(s, w, p, nodes_with_late_master)))
    outcome = execute(spec, show_progress=False)
    assert outcome.complete, outcome.reason
    return outcome.bag_path


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[tuple[int, bytes]]]:
    spec = prepare("step", executor="direct", bag_path=tmp_path_factory.mktemp("pacing") / "direct.mcap")
    return messages_by_topic(execute(spec, show_progress=False).bag_path)


def pacing_reports(messages: dict[str, list[tuple[int, bytes]]]) -> list[dict[str, str]]:
    return [pacing.report_fields(cdr.decode_diagnostic(data)) for _, data in messages["/ck/" + pacing.PACING_TOPIC]]


def test_wait_waits_for_a_late_node_and_stays_bit_identical(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, reference: dict
) -> None:
    bag = run_late(tmp_path, monkeypatch, "wait")
    recorded = messages_by_topic(bag)
    reports = pacing_reports(recorded)
    for topic, msgs in reference.items():
        assert recorded[topic] == msgs, topic
    assert sorted(recorded) == sorted([*reference, "/ck/" + pacing.PACING_TOPIC])
    status = run_status(bag)
    assert reports[-1]["final"] == "true" and reports[-1]["step"] == str(N_STEPS - 1)
    assert all(int(r["released_steps"]) == int(r["step"]) + 1 for r in reports)  # steps 0 .. step released
    # The late steps were released at least LATE_BY_S after their deadlines.
    assert int(status["pacing_deadline_misses"]) >= 2
    assert int(status["pacing_worst_lateness_ns"]) >= LATE_BY_S * 1e9 * 0.9
    assert status["pacing_held_steps"] == "0"
    assert int(status["pacing_released_steps"]) == N_STEPS


def test_hold_integrates_late_steps_with_the_last_command_and_records_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, reference: dict
) -> None:
    bag = run_late(tmp_path, monkeypatch, "hold")
    recorded = messages_by_topic(bag)
    status = run_status(bag)
    held = dict(pacing.parse_held(status["pacing_held"]))
    assert int(status["pacing_held_steps"]) == len(held) > 0
    for k in LATE_STEPS:
        assert t.MASTER_TORQUE in held[k], (k, held.get(k))
    # Every node still answered every step: the bag is complete; the plant's state departs
    # from the exact lockstep at the first held step and not before.
    first_held = min(held)
    for topic in (t.MASTER_TORQUE, t.DOB_ESTIMATE, t.PLANT_STATE):
        assert len(recorded["/ck/" + topic]) == N_STEPS
    state, exact = recorded["/ck/" + t.PLANT_STATE], reference["/ck/" + t.PLANT_STATE]
    assert state[:first_held + 1] == exact[:first_held + 1]
    assert state[first_held + 1] != exact[first_held + 1]
