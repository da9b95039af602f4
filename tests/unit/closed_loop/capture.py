"""Run the step schedule in-process and keep every topic's values as arrays (test helper)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ck_contract import params as params_mod
from ck_contract import topics as t
from ck_contract.records import JointFields, WrenchFields
from ck_contract.scenarios import Scenario, builtin_scenario
from ck_drive.schedule import StepSchedule


@dataclass
class Capture:
    """Per-step arrays of one run (SI units)."""

    params: params_mod.Params
    x_m: np.ndarray
    scale_m: np.ndarray
    ref_m: np.ndarray
    master_mesh_N: np.ndarray
    slave_mesh_N: np.ndarray
    preload_cmd_N: np.ndarray
    cutting_N: np.ndarray

    @property
    def error_m(self) -> np.ndarray:
        """True carriage position minus reference."""
        return self.x_m - self.ref_m


def run(scenario: str | Scenario, overrides: Mapping[str, Any] | None = None, drive: str = "dual") -> Capture:
    """Run a scenario (built-in name or dict) with the direct schedule and capture it."""
    scn = builtin_scenario(scenario) if isinstance(scenario, str) else scenario
    p = params_mod.load(overrides={**scn.get("overrides", {}), **(overrides or {}), "control.drive": drive})
    schedule = StepSchedule(p, scn)
    rows: dict[str, list[float]] = {k: [] for k in ("x", "xs", "ref", "fm", "fs", "fp", "fc")}

    def sink(_k: int, topic: str, fields: JointFields | WrenchFields | None) -> None:
        if topic == t.PLANT_STATE:
            rows["x"].append(fields.position[2])
            rows["xs"].append(fields.position[3])
        elif topic == t.MASTER_REFERENCE:
            rows["ref"].append(fields.position[0])
        elif topic == t.MASTER_MESH_FORCE:
            rows["fm"].append(fields.force_x_N)
        elif topic == t.SLAVE_MESH_FORCE:
            rows["fs"].append(fields.force_x_N)
        elif topic == t.PRELOAD_COMMAND:
            rows["fp"].append(fields.force_x_N)
        elif topic == t.CUTTING_FORCE:
            rows["fc"].append(fields.force_x_N)

    for k in range(schedule.n_steps):
        schedule.step(k, sink)
    a = {k: np.asarray(v) for k, v in rows.items()}
    return Capture(p, a["x"], a["xs"], a["ref"], a["fm"], a["fs"], a["fp"], a["fc"])
