"""Master position controller node: torque command and reference of every step."""

from __future__ import annotations

from typing import Any

from ck_contract import records
from ck_contract import topics as t
from ck_contract.lockstep_node import LockstepNode, spin_standalone
from ck_contract.records import PLANT_INDEX
from ck_master_ctrl_pkg.stage import MasterStage


class MasterNode(LockstepNode):
    """Publishes τ_m,k and x_ref(t_k) from the plant state and the bed temperature at k, d̂_{k-1} and F_p,{k-1}."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.MASTER_NODE, **node_kwargs)
        self.stage = MasterStage(self.params, self.scenario["trajectory"])

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Publish the reference and the torque command of step k."""
        state = inputs[t.PLANT_STATE]
        dob = inputs[t.DOB_ESTIMATE]
        preload = inputs[t.PRELOAD_COMMAND]
        torque_Nm, ref = self.stage.step(
            k,
            state.position[PLANT_INDEX[t.CARRIAGE_SCALE]],
            state.velocity[PLANT_INDEX[t.MASTER_MOTOR]],
            None if dob is None else dob.force_N[0],
            None if preload is None else preload.force_N[0],
            inputs[t.BED_TEMPERATURE].temperature_C,
        )
        self.publish_contents(t.MASTER_REFERENCE, k, records.reference(ref))
        self.publish_contents(t.MASTER_TORQUE, k, records.torque_command(t.MASTER_MOTOR, torque_Nm))


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``master_node`` executable."""
    raise SystemExit(spin_standalone(MasterNode, args))
