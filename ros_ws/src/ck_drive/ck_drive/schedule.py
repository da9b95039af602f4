"""The step schedule: every component advanced by one control period, in lockstep order.

This is the one written-down schedule (docs/architecture.md). The ``direct`` executor is a
loop over :meth:`StepSchedule.step`; the nodes compute the same stages from messages with the
same stamps, so all executors produce the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ck_contract import records
from ck_contract import topics as t
from ck_contract.derived import initial_preload_N
from ck_contract.records import JointFields, WrenchFields
from ck_contract.scenarios import Scenario, initial_position_m
from ck_contract.timebase import n_steps, time_s
from ck_dob_pkg.stage import DobStage
from ck_master_ctrl_pkg.stage import MasterStage
from ck_plant_pkg.injector import make_profile
from ck_plant_pkg.plant import DrivePlant
from ck_slave_force_pkg.stage import SlaveStage

# Called with (step k, topic, contents) for every message the graph publishes at t_k, in the
# order the plant, injector, DOB, master and slave publish them.
Sink = Callable[[int, str, JointFields | WrenchFields | None], None]


class StepSchedule:
    """All components of one run and the order they run in."""

    def __init__(self, params: Mapping[str, Any], scenario: Scenario) -> None:
        self.params = params
        self.scenario = scenario
        self.period_s = float(params["control.period_s"])
        self.n_steps = n_steps(float(scenario["duration_s"]), self.period_s)
        self.plant = DrivePlant(params)
        self.plant.reset(initial_position_m(scenario), initial_preload_N(params))
        self.injector = make_profile(scenario["force"])
        self.dob = DobStage(params)
        self.master = MasterStage(params, scenario["trajectory"])
        self.slave = SlaveStage(params)
        self._dob_prev_N: float | None = None
        self._master_prev_Nm: float | None = None
        self._slave_prev_Nm: float | None = None
        self._preload_prev_N: float | None = None

    def step(self, k: int, sink: Sink) -> None:
        """Run step ``k``: publish the plant's t_k outputs, run the peers, integrate to t_k+1."""
        out = self.plant.outputs(k)
        sink(k, t.CLOCK, None)
        sink(k, t.PLANT_STATE, records.plant_state(out))
        sink(k, t.MASTER_MESH_FORCE, records.master_mesh(out))
        sink(k, t.SLAVE_MESH_FORCE, records.slave_mesh(out))
        sink(k, t.ERROR_SOURCES_TOPIC, records.error_sources(out))

        force_N = self.injector.force_N(k, time_s(k, self.period_s))
        sink(k, t.CUTTING_FORCE, records.carriage_force(force_N))

        dob_N = self.dob.step(out.scale_position_m, out.master_speed_rad_s, self._master_prev_Nm, self._slave_prev_Nm)
        sink(k, t.DOB_ESTIMATE, records.carriage_force(dob_N))

        master_Nm, ref = self.master.step(
            k, out.scale_position_m, out.master_speed_rad_s, self._dob_prev_N, self._preload_prev_N
        )
        sink(k, t.MASTER_REFERENCE, records.reference(ref))
        sink(k, t.MASTER_TORQUE, records.torque_command(t.MASTER_MOTOR, master_Nm))

        slave_Nm, preload_N = self.slave.step(
            out.slave_mesh_force_N, out.slave_speed_rad_s, out.master_speed_rad_s, self._dob_prev_N
        )
        sink(k, t.PRELOAD_COMMAND, records.preload(preload_N))
        sink(k, t.SLAVE_TORQUE, records.torque_command(t.SLAVE_MOTOR, slave_Nm))

        self.plant.advance(master_Nm, slave_Nm, force_N, k)
        self._dob_prev_N, self._master_prev_Nm, self._slave_prev_Nm = dob_N, master_Nm, slave_Nm
        self._preload_prev_N = preload_N
