"""The linear control-law blocks reproduce the drive's control laws step for step (small signals)."""

from __future__ import annotations

import numpy as np
import pytest

from ck_analysis.design.control_laws import baseline_law, disturbance_observer, master_law, slave_law
from ck_contract.params import load
from ck_dob_pkg.stage import DobStage
from ck_master_ctrl_pkg.baseline import BaselinePid
from ck_master_ctrl_pkg.master_law import MasterController
from ck_master_ctrl_pkg.trajectory import RefSample
from ck_slave_force_pkg.slave_law import SlaveForceController

STEPS = 200


def simulate(block, inputs: np.ndarray) -> np.ndarray:
    """Outputs of a discrete state-space block from rest for inputs (steps x n_inputs)."""
    state = np.zeros(block.nstates)
    out = []
    for u in inputs:
        out.append(block.C @ state + block.D @ u)
        state = block.A @ state + block.B @ u
    return np.array(out)[:, 0]


def deviation(make_law, call, u: np.ndarray) -> np.ndarray:
    """Output of a law for inputs ``u`` minus its output at rest (laws may start from a held torque)."""
    law, rest = make_law(), make_law()
    return np.array([call(law, row) - call(rest, np.zeros_like(row)) for row in u])


def signals(scales: list[float], seed: int = 1) -> np.ndarray:
    """Random small signals, zero at step 0 (the laws' start-up rules then agree with rest)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((STEPS, len(scales))) * np.array(scales)
    u[0] = 0.0
    return u


def test_master_block_is_the_master_law() -> None:
    p = load()
    u = signals([2e-6, 2e-6, 0.5, 200.0])  # x_ref, x (m), w_m (rad/s), d_hat (N)
    expected = deviation(lambda: MasterController(p),
                         lambda law, row: law.step(RefSample(row[0], 0.0, 0.0), row[1], row[2], row[3]), u)
    assert simulate(master_law(p), u) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_slave_block_is_the_slave_law() -> None:
    p = load()
    law = SlaveForceController(p)
    preload_N = 5000.0
    u = signals([0.0, 300.0, 0.5, 0.5])  # F_ref perturbation, F_s, w_m, w_s
    u[:, 1] -= preload_N  # measured force around the target -preload
    expected = [law.step(preload_N, row[1], row[3], row[2]) for row in u]
    block_inputs = u.copy()
    block_inputs[:, 0] = -preload_N
    assert simulate(slave_law(p), block_inputs) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("source", ["scale", "motor"])
def test_dob_block_is_the_observer(source: str) -> None:
    p = load(overrides={"dob.velocity_source": source})
    stage = DobStage(p)
    u = signals([1e-6, 0.5, 5.0, 5.0])  # x, w_m, tau_m, tau_s of step k
    expected = [stage.step(row[0], row[1], None if k == 0 else u[k - 1, 2], None if k == 0 else u[k - 1, 3])
                for k, row in enumerate(u)]
    # the block's output at step k + 1 is the estimate of step k
    assert simulate(disturbance_observer(p), u)[1:] == pytest.approx(expected[:-1], rel=1e-9, abs=1e-9)


def test_baseline_block_is_the_baseline_pid() -> None:
    p = load(overrides={"control.drive": "single"})
    u = signals([1e-6, 1e-6])  # x_ref, x
    expected = deviation(lambda: BaselinePid(p), lambda law, row: law.step(RefSample(row[0], 0.0, 0.0), row[1]), u)
    assert simulate(baseline_law(p), u) == pytest.approx(expected, rel=1e-9, abs=1e-12)
