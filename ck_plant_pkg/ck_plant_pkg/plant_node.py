"""Plant integrator node: publishes the drive's state at t_k, integrates once step k's inputs are in."""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import String

from ck_contract import cdr, messages, records, wiring
from ck_contract import topics as t
from ck_contract.derived import initial_preload_N
from ck_contract.errors import CkDriveError
from ck_contract.lockstep_node import (
    PROGRESS_TOPIC,
    READY_TOPIC,
    RECORDER_WINDOW_STEPS,
    LockstepNode,
    NodeFailure,
    spin_standalone,
)
from ck_contract.pacing import PACING_TOPIC, REPORT_EVERY_STEPS, Pacer
from ck_contract.scenarios import initial_position_m
from ck_plant_pkg.plant import DrivePlant


class PlantNode(LockstepNode):
    """Owns the clock: step 0 is published once every other node (and the recorder) is ready.

    It runs at most :data:`RECORDER_WINDOW_STEPS` steps ahead of the recorder (its progress on
    ``recorder/progress``), so that a recorder that falls behind slows the run down instead of
    losing samples that the writers' KEEP_LAST histories no longer hold.

    With ``lockstep.pace`` > 0 it releases step ``k`` (publishes its ``t_k`` outputs) no earlier
    than its wall-clock deadline (:class:`ck_contract.pacing.Pacer`) and reports its pacing on
    :data:`ck_contract.pacing.PACING_TOPIC`; with ``lockstep.on_deadline_miss: hold`` a step whose
    commands are not in by its deadline is integrated with the last ones each late node sent.
    """

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.PLANT_NODE, **node_kwargs)
        self.plant = DrivePlant(self.params)
        self.plant.reset(initial_position_m(self.scenario), initial_preload_N(self.params))
        self._ready: set[str] = set()
        self._started = False
        self.create_subscription(String, READY_TOPIC, lambda m: self._ready.add(m.data), messages.READY_QOS)
        self._recorded_steps = 0
        self._progress_sub = self.create_subscription(
            messages.TOPIC_CLASSES[t.CLOCK], PROGRESS_TOPIC, self._on_progress, messages.LOCKSTEP_QOS, raw=True)
        pace = float(self.params["lockstep.pace"])
        self.pacer = Pacer(self.period_ns, pace, str(self.params["lockstep.on_deadline_miss"])) if pace > 0 else None
        if self.pacer is not None:
            # Among the outputs: the start barrier waits for the recorder to read it, flush() for its acks.
            self._pubs[PACING_TOPIC] = self.create_publisher(DiagnosticArray, PACING_TOPIC, messages.LOCKSTEP_QOS)
            if self.pacer.policy == "hold":
                self._last_inputs: dict[str, Any] = {}
                self._hold_timer = self.create_timer(self.pacer.wall_step_s, self._on_deadline)

    def _on_progress(self, data: bytes) -> None:
        """The recorder holds every step before the stamp in ``data``: let the held-back steps run."""
        self._recorded_steps = max(self._recorded_steps, cdr.decode_clock(data) // self.period_ns)
        if self.failure is None:
            self._run_ready_steps()

    def may_compute(self, k: int) -> bool:
        """Step ``k`` runs once the recorder holds every step up to ``k - RECORDER_WINDOW_STEPS``."""
        return k - self._recorded_steps < RECORDER_WINDOW_STEPS

    def guarded_subscriptions(self) -> list[tuple[Any, str]]:
        """The lockstep inputs, and the recorder's progress (only the recorder may report it)."""
        return [*super().guarded_subscriptions(), (self._progress_sub, t.RECORDER_NODE)]

    def waiting_for(self, k: int) -> list[tuple[str, str]]:
        """The inputs of step ``k`` still missing, and the recorder's progress if it holds ``k`` back."""
        progress = [] if self.may_compute(k) else [(PROGRESS_TOPIC, t.RECORDER_NODE)]
        return super().waiting_for(k) + progress

    def not_ready(self) -> list[str]:
        """The nodes (model nodes and recorder) that have not announced they are ready."""
        expected = [*(n for n in wiring.MODEL_NODES if n != t.PLANT_NODE), t.RECORDER_NODE]
        return [n for n in expected if n not in self._ready]

    def waiting_at_start(self) -> str:
        """Before step 0 the plant waits for every other node to announce it is ready."""
        if self._started:
            return ""
        return f"the ready announcement on {self.resolve_topic_name(READY_TOPIC)!r} of: {', '.join(self.not_ready())}"

    def on_idle(self) -> None:
        """Start the run (publish step 0) when the start barrier is passed."""
        if not self._started and self._announced and not self.not_ready():
            self._started = True
            if self.pacer is not None:
                self.pacer.release(0)
                if self.pacer.policy == "hold":
                    self._hold_timer.reset()
            self.publish_outputs(0)

    def publish_outputs(self, k: int) -> None:
        """Publish the plant's outputs at t_k: clock, state, mesh forces, error sources, bed temperature."""
        out = self.plant.outputs(k)
        for topic, contents in records.PLANT_OUTPUTS.topics:
            self.publish_contents(topic, k, None if contents is None else contents(out))

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Integrate [t_k, t_k+1] with step k's torque commands and cutting force, publish t_k+1."""
        if self.pacer is not None and self.pacer.policy == "hold":
            self._last_inputs.update((name, value) for name, value in inputs.items() if value is not None)
        self.plant.advance(
            inputs[t.MASTER_TORQUE].effort[0],
            inputs[t.SLAVE_TORQUE].effort[0],
            inputs[t.CUTTING_FORCE].force_N[0],
            k,
        )
        if self.pacer is None:  # unpaced: nothing else to do
            if k + 1 < self.n_steps:
                self.publish_outputs(k + 1)
            return
        if (k + 1) % REPORT_EVERY_STEPS == 0 or k + 1 == self.n_steps:  # steps 0 .. k released, as in direct
            report = self.pacer.report(k, self.stamp_ns(k), final=k + 1 == self.n_steps)
            self._pubs[PACING_TOPIC].publish(cdr.encode_diagnostic(report))
        if k + 1 < self.n_steps:
            self.pacer.release(k + 1)
            self.publish_outputs(k + 1)
            if self.pacer.policy == "hold":
                self._hold_timer.reset()  # fires one paced period after this release: the next deadline

    def _on_deadline(self) -> None:
        """Under ``hold``: at the deadline of step ``k + 1`` integrate step ``k`` with what is in,
        each missing command replaced by the last one its node sent."""
        assert self.pacer is not None
        k = self.step
        if not self._started or self.done or self.failure is not None or self._gate.ready(k):
            return
        if not self.may_compute(k):
            return  # the recorder holds the run back: no command is late for that
        self.pacer.sleep_until(k + 1)  # the timer may fire a little early
        missing = tuple(self._gate.missing(k))
        held = {name: self._gate.newest(name, k) or self._last_inputs.get(name) for name in missing}
        if any(value is None for value in held.values()):
            return  # a node has sent no command yet: there is none to hold
        inputs = {**self._gate.take(k), **held}
        self.pacer.note_held(k, missing)
        try:
            self.compute(k, inputs)
        except CkDriveError as exc:
            self.failure = NodeFailure(self.role, str(exc))
            return
        self.step += 1
        self._waiting_since = time.monotonic()
        self._run_ready_steps()



def main(args: list[str] | None = None) -> None:
    """Entry point of the ``plant_node`` executable."""
    raise SystemExit(spin_standalone(PlantNode, args))

