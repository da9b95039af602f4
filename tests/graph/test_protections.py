"""The drive's protections stop a run through the CLI, name why, and the bag keeps the reason:
a state that leaves protection.state_limit_m, and the following-error trip of an overload."""

from __future__ import annotations

import io
import json
import re
from contextlib import redirect_stdout
from pathlib import Path
from typing import Any

import pytest
from helpers import launched, run_status

from ck_analysis.bag import read_bag
from ck_analysis.cli import main

EXECUTORS = ["direct", "processes"]
RUN_TIMEOUT_S = 80.0
DIVERGING_STEP = 200
TRIP = re.compile(r"following-error trip at step (\d+): ")


def scenario_file(folder: Path, name: str, force: dict[str, Any]) -> Path:
    """A 0.3 s scenario holding the carriage at 0 against the cutting force ``force``."""
    doc = {"name": name, "duration_s": 0.3, "force": force,
           "trajectory": {"kind": "step", "at_s": 0.25, "from_m": 0.0, "to_m": 0.0}}
    path = folder / f"{name}.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def run_failing(bag: Path, scenario: Path, executor: str) -> str:
    """Run ``scenario`` through the CLI; it must fail on one ``error:`` line, which is returned."""
    with launched(bag, extra=("--scenario-file", str(scenario)), executor=executor) as launcher:
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
    assert launcher.returncode == 1, out + err
    assert err.startswith("error: run failed: ") and err.count("\n") == 1, err
    return err


def recorded_steps(bag: Path) -> int:
    """Steps every topic of the (closed, intact) bag holds."""
    data = read_bag(bag)
    assert not data.truncated, data.problem
    return min(len(series.stamp_ns) for series in data.topics.values())


@pytest.mark.parametrize("executor", EXECUTORS)
def test_a_diverging_state_stops_the_run_naming_the_state_and_the_step(tmp_path: Path, executor: str) -> None:
    # 1e12 N on the 10 t carriage throws it far beyond the 10 m state limit within one period.
    force = {"kind": "step", "time_s": DIVERGING_STEP * 1e-3, "force_N": -1e12}
    bag = tmp_path / "diverge.mcap"
    err = run_failing(bag, scenario_file(tmp_path, "diverge", force), executor)
    assert "'carriage_position_m'" in err and f"step k = {DIVERGING_STEP}" in err, err
    assert "protection.state_limit_m" in err, err
    status = run_status(bag)
    assert status["complete"] == "false" and "'carriage_position_m'" in status["reason"], status
    assert recorded_steps(bag) >= DIVERGING_STEP, "every step before the divergence is in the bag"


@pytest.mark.parametrize("executor", EXECUTORS)
def test_an_overload_saturates_the_torque_and_trips_the_following_error(tmp_path: Path, executor: str) -> None:
    # 300 kN against the carriage: more than both motors can hold at their torque limit.
    force = {"kind": "step", "time_s": 0.05, "force_N": -3e5}
    bag = tmp_path / "overload.mcap"
    err = run_failing(bag, scenario_file(tmp_path, "overload", force), executor)
    trip = TRIP.search(err)
    assert trip is not None, err
    assert TRIP.search(run_status(bag)["reason"]) is not None

    report = tmp_path / "overload.json"
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["analyze", str(bag), "--json", str(report)]) == 0
    assert "STOPPED: " in out.getvalue() and "following-error trip" in out.getvalue(), out.getvalue()
    result = json.loads(report.read_text(encoding="utf-8"))
    protection = result["protection"]
    assert protection["master_torque_limit_steps"] > 0, "the master's torque command sits at its limit"
    assert 0.9 * protection["following_error_limit_um"] < protection["following_error_peak_um"]
    assert protection["following_error_peak_um"] <= protection["following_error_limit_um"]
    assert "following-error trip" in result["stop_reason"]
    assert result["steps"] == int(trip.group(1)), "every step before the trip is in the bag"
