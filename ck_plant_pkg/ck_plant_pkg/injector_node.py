"""Cutting-force injector node: publishes the scenario's cutting force at every /clock step."""

from __future__ import annotations

from typing import Any

from ck_contract import records
from ck_contract import topics as t
from ck_contract.lockstep_node import LockstepNode, spin_standalone
from ck_contract.timebase import time_s
from ck_plant_pkg.injector import make_profile


class InjectorNode(LockstepNode):
    """Cutting force F_cut(t_k) on the carriage along +x."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.INJECTOR_NODE, **node_kwargs)
        self.profile = make_profile(self.scenario["force"])

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Publish the force of step k."""
        force_N = self.profile.force_N(k, time_s(k, self.period_s))
        self.publish_contents(t.CUTTING_FORCE, k, records.carriage_force(force_N))


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``injector_node`` executable."""
    raise SystemExit(spin_standalone(InjectorNode, args))
