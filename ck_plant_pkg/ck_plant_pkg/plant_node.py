"""Plant integrator node: publishes the drive's state at t_k, integrates once step k's inputs are in."""

from __future__ import annotations

from typing import Any

from std_msgs.msg import String

from ck_contract import cdr, messages, records, wiring
from ck_contract import topics as t
from ck_contract.derived import initial_preload_N
from ck_contract.lockstep_node import (
    PROGRESS_TOPIC,
    READY_TOPIC,
    RECORDER_WINDOW_STEPS,
    LockstepNode,
    spin_standalone,
)
from ck_contract.scenarios import initial_position_m
from ck_plant_pkg.plant import DrivePlant


class PlantNode(LockstepNode):
    """Owns the clock: step 0 is published once every other node (and the recorder) is ready.

    It runs at most :data:`RECORDER_WINDOW_STEPS` steps ahead of the recorder (its progress on
    ``recorder/progress``), so that a recorder that falls behind slows the run down instead of
    losing samples that the writers' KEEP_LAST histories no longer hold.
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
            self.publish_outputs(0)

    def publish_outputs(self, k: int) -> None:
        """Publish the plant's outputs at t_k: clock, state, mesh forces, error sources."""
        out = self.plant.outputs(k)
        self.publish_clock(k)
        self.publish_joints(t.PLANT_STATE, k, records.plant_state(out))
        self.publish_wrench(t.MASTER_MESH_FORCE, k, records.master_mesh(out))
        self.publish_wrench(t.SLAVE_MESH_FORCE, k, records.slave_mesh(out))
        self.publish_joints(t.ERROR_SOURCES_TOPIC, k, records.error_sources(out))

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Integrate [t_k, t_k+1] with step k's torque commands and cutting force, publish t_k+1."""
        self.plant.advance(
            inputs[t.MASTER_TORQUE].effort[0],
            inputs[t.SLAVE_TORQUE].effort[0],
            inputs[t.CUTTING_FORCE].force_N[0],
            k,
        )
        if k + 1 < self.n_steps:
            self.publish_outputs(k + 1)



def main(args: list[str] | None = None) -> None:
    """Entry point of the ``plant_node`` executable."""
    raise SystemExit(spin_standalone(PlantNode, args))

