"""The drive's protections stop a run through the CLI, name why, and the bag keeps the reason:
a state that leaves protection.state_limit_m, and the following-error trip of an overload."""

from __future__ import annotations

import io
import json
import re
from contextlib import redirect_stderr, redirect_stdout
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
    with launched(bag, None, extra=("--scenario-file", str(scenario)), executor=executor) as launcher:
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


def run_cli_failing(tmp_path: Path, argv: list[str]) -> tuple[str, dict[str, str]]:
    """``ckdrive run ARGV`` in this process (direct executor): its one error line and run status."""
    bag = tmp_path / "run.mcap"
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        assert main(["run", *argv, "--no-progress", "--bag", str(bag)]) == 1
    assert err.getvalue().startswith("error: run failed: ") and err.getvalue().count("\n") == 1, err.getvalue()
    return err.getvalue(), run_status(bag)


STIFF = ["--set", "master.position_gain_per_s=10000", "--set", "master.speed_gain_Nms_per_rad=10000"]


@pytest.mark.parametrize("raised", [False, True], ids=["at-the-torque-limit", "limits-raised"])
def test_a_loop_tuned_unstable_trips(tmp_path: Path, raised: bool) -> None:
    # Gains far above the commissioned ones: the loop swings at full torque (and grows without bound
    # once the torque and following-error limits are raised); the drive trips within a few swings.
    limits = ["--set", "motor.torque_limit_Nm=10000", "--set", "protection.following_error_limit_m=1.0"]
    extra = limits if raised else []
    err, status = run_cli_failing(tmp_path, ["step", *STIFF, *extra])
    assert "unstable-loop trip at step" in err, err
    assert "unstable-loop trip" in status["reason"] and int(status["steps"]) > 0, status


def test_a_torque_held_at_its_limit_trips(tmp_path: Path) -> None:
    # 300 kN against the carriage with the following-error limit out of the way: the master holds its
    # torque limit until the sustained-torque protection trips.
    scenario = scenario_file(tmp_path, "overload", {"kind": "step", "time_s": 0.05, "force_N": -3e5})
    err, status = run_cli_failing(tmp_path, ["--scenario-file", str(scenario),
                                             "--set", "protection.following_error_limit_m=1.0",
                                             "--set", "protection.torque_limit_time_s=0.1"])
    assert "torque-limit trip at step" in err and "protection.torque_limit_time_s = 0.1 s" in err, err
    assert "torque-limit trip" in status["reason"]


def test_a_motor_angle_is_held_to_its_own_limit_in_radians(tmp_path: Path) -> None:
    # The 0.1 mm step turns the motors by 1e-4 m / (0.08 m / 50) = 0.0625 rad.
    err, status = run_cli_failing(tmp_path, ["step", "--set", "protection.angle_limit_rad=0.01"])
    assert "_angle_rad'" in err and "beyond protection.angle_limit_rad = 0.01 rad" in err, err
    assert "protection.state_limit_m" not in err
    assert status["complete"] == "false"
