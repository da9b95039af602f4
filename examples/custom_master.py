"""A master position controller of your own, in place of ours, in the ROS 2 graph.

``PiCascadeMaster`` is a complete master node written against the public contract: it reads the
plant state of step k, samples the scenario's trajectory, and publishes the reference and the
master torque command of step k. Its law is a P position loop with velocity feedforward and a
speed PI, without our master's disturbance-observer compensation and preload decoupling, so the
speed integrator alone has to hold the slave's preload. The example runs the ``step`` scenario
in the ``composed`` executor (every node in this process) once with it and once with ours, and
prints both results; the bag records which class ran (metadata ``ckdrive.user_nodes``).

    .venv/bin/python examples/custom_master.py --out out/examples
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import ckdrive
from ck_contract import records
from ck_contract import topics as t
from ck_contract.derived import derive
from ck_contract.records import PLANT_INDEX
from ck_contract.timebase import time_s
from ck_master_ctrl_pkg.trajectory import make_trajectory


class PiCascadeMaster(ckdrive.LockstepNode):
    """Master node: ``tau = Kv (w_cmd - w + I)``, ``w_cmd = (Kp e + Kvff v_ref) i / r``, clipped
    to the motor's torque limit; ``I += T (w_cmd - w) / Ti`` while the output is not clipped."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.MASTER_NODE, **node_kwargs)  # the role it replaces
        p = self.params  # the run's validated parameters, as every node gets them
        self.reference = make_trajectory(self.scenario["trajectory"]).sample
        self.kp_per_s = float(p["master.position_gain_per_s"])
        self.kvff = float(p["master.velocity_ff"])
        self.kv_Nms_per_rad = float(p["master.speed_gain_Nms_per_rad"])
        self.integral_step = self.period_s / float(p["master.speed_integral_time_s"])
        self.motor_rad_per_m = float(p["reducer.ratio"]) / derive(p).pitch_radius_m
        self.limit_Nm = float(p["motor.torque_limit_Nm"])
        self.integral_rad_s = 0.0

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Step k: the plant state of step k in, reference and torque command of step k out."""
        state = inputs[t.PLANT_STATE]
        scale_m = state.position[PLANT_INDEX[t.CARRIAGE_SCALE]]
        motor_rad_s = state.velocity[PLANT_INDEX[t.MASTER_MOTOR]]
        ref = self.reference(time_s(k, self.period_s))
        speed_error = (self.kp_per_s * (ref.position_m - scale_m) + self.kvff * ref.velocity_m_s) \
            * self.motor_rad_per_m - motor_rad_s
        raw_Nm = self.kv_Nms_per_rad * (speed_error + self.integral_rad_s)
        torque_Nm = min(max(raw_Nm, -self.limit_Nm), self.limit_Nm)
        if torque_Nm == raw_Nm:
            self.integral_rad_s += self.integral_step * speed_error
        self.publish_contents(t.MASTER_REFERENCE, k, records.reference(ref))
        self.publish_contents(t.MASTER_TORQUE, k, records.master_torque(torque_Nm))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/examples", help="output folder (default: out/examples)")
    out = Path(ap.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)

    runs = {}
    for label, nodes in (("ours", None), ("PiCascadeMaster", {"master": PiCascadeMaster})):
        bag = out / f"custom_master_{'ours' if nodes is None else 'user'}.mcap"
        bag.unlink(missing_ok=True)
        runs[label] = ckdrive.run("step", executor="composed", nodes=nodes, bag=bag, check=True)
    for label, result in runs.items():
        a = result.analysis
        print(f"{label:16s} overshoot {a.metric('tracking.overshoot_pct'):6.2f} %, in position after "
              f"{a.metric('tracking.in_position_time_ms'):6.1f} ms, steady-state error "
              f"{a.metric('tracking.steady_state_error_um'):5.2f} µm, "
              f"mean preload {a.metric('preload.mean_kN'):.2f} kN")
    print(f"bags: {', '.join(str(r.bag_path) for r in runs.values())}")


if __name__ == "__main__":
    main()
