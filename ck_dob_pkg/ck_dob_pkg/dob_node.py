"""Disturbance observer node: external force estimate from motor speed and torque commands."""

from __future__ import annotations

from typing import Any

from ck_contract import records
from ck_contract import topics as t
from ck_contract.lockstep_node import LockstepNode, spin_standalone
from ck_contract.records import PLANT_INDEX
from ck_dob_pkg.stage import DobStage


def _effort(msg: Any) -> float | None:
    return None if msg is None else msg.effort[0]


class DobNode(LockstepNode):
    """Publishes d̂_k from the plant state at k and the torque commands of k-1."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.DOB_NODE, **node_kwargs)
        self.stage = DobStage(self.params)

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Publish the estimate of step k."""
        state = inputs[t.PLANT_STATE]
        estimate_N = self.stage.step(
            state.position[PLANT_INDEX[t.CARRIAGE_SCALE]],
            state.velocity[PLANT_INDEX[t.MASTER_MOTOR]],
            _effort(inputs[t.MASTER_TORQUE]),
            _effort(inputs[t.SLAVE_TORQUE]),
        )
        self.publish_contents(t.DOB_ESTIMATE, k, records.carriage_force(estimate_N))


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``dob_node`` executable."""
    raise SystemExit(spin_standalone(DobNode, args))
