"""Slave preload force-loop node: preload command and slave torque of every step."""

from __future__ import annotations

from typing import Any

from ck_contract import records
from ck_contract import topics as t
from ck_contract.lockstep_node import LockstepNode, spin_standalone
from ck_contract.records import PLANT_INDEX
from ck_slave_force_pkg.stage import SlaveStage


class SlaveNode(LockstepNode):
    """Publishes F_p,k and τ_s,k from the plant state and slave mesh force at k, d̂_{k-1} and a_ref,{k-1}."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.SLAVE_NODE, **node_kwargs)
        self.stage = SlaveStage(self.params)

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Publish the preload command and the torque command of step k."""
        state = inputs[t.PLANT_STATE]
        dob = inputs[t.DOB_ESTIMATE]
        ref = inputs[t.MASTER_REFERENCE]
        torque_Nm, preload_N = self.stage.step(
            inputs[t.SLAVE_MESH_FORCE].force_N[0],
            state.velocity[PLANT_INDEX[t.SLAVE_MOTOR]],
            state.velocity[PLANT_INDEX[t.MASTER_MOTOR]],
            None if dob is None else dob.force_N[0],
            None if ref is None else ref.effort[0],
        )
        self.publish_contents(t.PRELOAD_COMMAND, k, records.preload(preload_N))
        self.publish_contents(t.SLAVE_TORQUE, k, records.torque_command(t.SLAVE_MOTOR, torque_Nm))


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``slave_node`` executable."""
    raise SystemExit(spin_standalone(SlaveNode, args))
