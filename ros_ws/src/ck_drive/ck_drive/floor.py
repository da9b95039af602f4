"""Messaging floor of the lockstep graph: the same message pattern with no model work.

A floor run has the nodes, topics, gating, start barrier and recording of a real run, and
publishes on every topic the payloads of the same size, every value zero: its speed is the
fastest the messaging of an executor allows, and ``run time / floor time`` is what the models
add. One floor per executor:

- ``direct``: the direct executor's step loop and recorder (:func:`ck_drive.direct.record_steps`),
  each step's values zero, no model;
- ``composed``: floor nodes of the five roles and the recorder in one process, one executor;
- ``processes``: one OS process per floor node, each started as ``python -m ck_drive.floor ROLE
  --ros-args ...`` by wrapper executables in a temporary install base (:func:`floor_install_base`,
  the ``CKDRIVE_INSTALL_BASE`` that :func:`ck_drive.graph.run_processes` starts from).
"""

from __future__ import annotations

import os
import stat
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any
from unittest import mock

from ck_contract import topics as t
from ck_contract import wiring
from ck_contract.lockstep_node import LockstepNode, spin_standalone
from ck_contract.records import ZERO_CONTENTS
from ck_drive.leftovers import temporary_folder
from ck_plant_pkg.plant_node import PlantNode

if TYPE_CHECKING:  # the executor side is imported by the run functions: a floor node process needs none of it
    from ck_drive.bag_writer import BagWriter
    from ck_drive.progress import Progress
    from ck_drive.run_spec import RunSpec

RunFunction = Callable[["RunSpec", "BagWriter", "Progress"], int]


def publish_zeros(node: LockstepNode, k: int) -> None:
    """Publish the zero contents of every output of ``node``'s role, stamped ``t_k``."""
    for topic in wiring.OUTPUTS[node.role]:
        node.publish_contents(topic, k, ZERO_CONTENTS[topic])


class FloorNode(LockstepNode):
    """A model node's role without its model: gates on the role's inputs, publishes zeros."""

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Publish the zero contents of step ``k``."""
        publish_zeros(self, k)


class FloorPlantNode(PlantNode):
    """The plant's role without integration: its start barrier, then zeros for ``t_0 .. t_N-1``."""

    def publish_outputs(self, k: int) -> None:
        """Publish the zero contents of the plant's outputs at ``t_k``."""
        publish_zeros(self, k)

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Step ``k``'s inputs are in: publish ``t_k+1``, as the plant does after integrating."""
        if k + 1 < self.n_steps:
            self.publish_outputs(k + 1)


def floor_node(role: str, **node_kwargs: Any) -> LockstepNode:
    """The floor node of ``role`` (one of :data:`ck_contract.wiring.MODEL_NODES`)."""
    if role == t.PLANT_NODE:
        return FloorPlantNode(**node_kwargs)
    return FloorNode(role, **node_kwargs)


def run_direct_floor(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """The direct executor's step loop and recorder, every step's values zero; returns the steps written."""
    from ck_drive.direct import StepRecorder, record_steps

    recorder = StepRecorder(writer, float(spec.params["control.period_s"]))
    extend, zeros = recorder.values.extend, (0.0,) * recorder.n_values

    def step(_k: int) -> None:
        extend(zeros)

    record_steps(recorder, spec.n_steps, step, progress)
    return spec.n_steps


def run_composed_floor(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """The five floor nodes and the recorder in this process on one EventsExecutor, as
    :func:`ck_drive.graph.run_composed` runs the model nodes; returns the steps completed."""
    from ck_drive.graph import run_composed

    return run_composed(
        spec, writer, progress,
        lambda external=(), **kw: [floor_node(role, **kw) for role in wiring.MODEL_NODES if role not in external]
    )


def floor_install_base(folder: Path) -> Path:
    """Write, under ``folder``, an install base whose node executables start floor nodes.

    ``<folder>/<package>/lib/<package>/<executable>`` execs ``python -m ck_drive.floor ROLE``
    with this interpreter and the executable's arguments; returns ``folder``.
    """
    from ck_drive.launch_file import executables

    for role, (package, executable) in executables().items():
        if role not in wiring.MODEL_NODES:
            continue
        path = folder / package / "lib" / package / executable
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m ck_drive.floor {role} "$@"\n', encoding="utf-8")
        path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return folder


def run_processes_floor(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """:func:`ck_drive.graph.run_processes` starting the floor nodes; returns the steps completed."""
    from ck_drive.graph import run_processes

    with temporary_folder("floor") as folder:
        base = floor_install_base(Path(folder))
        with mock.patch.dict(os.environ, {"CKDRIVE_INSTALL_BASE": str(base)}):
            return run_processes(spec, writer, progress)


FLOOR_RUNS: dict[str, RunFunction] = {
    "direct": run_direct_floor, "composed": run_composed_floor, "processes": run_processes_floor,
}
"""The floor run of each executor."""


def main(argv: list[str] | None = None) -> None:
    """``python -m ck_drive.floor ROLE --ros-args ...``: one floor node, run as a node executable is."""
    args = sys.argv if argv is None else argv
    role = args[1]
    if role not in wiring.MODEL_NODES:
        raise SystemExit(f"error: role {role!r}; allowed: {', '.join(wiring.MODEL_NODES)}")
    raise SystemExit(spin_standalone(lambda: floor_node(role), args))


if __name__ == "__main__":
    main()
