"""Everything a run needs, resolved and validated before any node starts.

Parameter precedence (later wins): CK61250 defaults, the scenario's overrides, the user's
parameter file, ``--set NAME=VALUE`` overrides, then the run's own choices (drive, scenario).
Trajectory and force specs are built once here so a bad scenario fails before the graph.
"""

from __future__ import annotations

import datetime as dt
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ck_contract import params as params_mod
from ck_contract.errors import BagError, ParameterError, ScenarioError
from ck_contract.scenarios import Scenario, load_scenario
from ck_contract.timebase import n_steps
from ck_drive.version import __version__
from ck_master_ctrl_pkg.trajectory import MoveTrajectory, make_trajectory
from ck_plant_pkg.injector import make_profile

EXECUTORS = ("direct", "composed", "processes")
DRIVES = ("dual", "single")


@dataclass
class RunSpec:
    """A resolved run: parameters, scenario, executor and where the bag goes."""

    params: params_mod.Params
    scenario: Scenario
    executor: str
    bag_path: Path
    n_steps: int
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def parse_set(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings -> overrides (VALUE read as YAML with the ROS 2 number rules:
    1e3, true, text)."""
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ParameterError(f"--set {item!r}: allowed form is NAME=VALUE")
        name, text = item.split("=", 1)
        try:
            out[name.strip()] = params_mod.yaml_load(text)
        except (yaml.YAMLError, ValueError, RecursionError):  # a date or an int refused, or nesting too deep
            out[name.strip()] = text
    return out


def resolve_measurements(scenario: Scenario) -> None:
    """Give each ISO 230-2 measurement its time window: the last ``measure_s`` of its dwell (s).

    Measurement ``m`` refers to move ``m["move"]`` of the scenario's ``moves`` trajectory; the
    trajectory's :attr:`MoveTrajectory.dwell_windows_s` gives that move's arrival at its target
    and the end of its dwell, so the window is ``[max(arrival, end - measure_s), end)``.
    Measurements that already carry ``start_s`` and ``end_s`` are kept as they are.
    """
    iso = scenario.get("analysis", {}).get("iso230_2")
    if not iso or all("start_s" in m and "end_s" in m for m in iso["measurements"]):
        return
    traj = make_trajectory(scenario["trajectory"])
    if not isinstance(traj, MoveTrajectory):
        raise ScenarioError(
            f"scenario {scenario['name']!r}: ISO 230-2 measurements refer to moves; allowed: a 'moves' trajectory"
        )
    windows = traj.dwell_windows_s
    duration_s = float(scenario["duration_s"])
    for m in iso["measurements"]:
        move = m.get("move")
        if not isinstance(move, int) or not 0 <= move < len(windows):
            raise ScenarioError(
                f"scenario {scenario['name']!r}: ISO 230-2 measurement {m!r} needs 'move' indexing the "
                f"{len(windows)} moves, or its own 'start_s' and 'end_s'"
            )
        arrival_s, end_s = windows[move]
        if end_s > duration_s:
            raise ScenarioError(
                f"scenario {scenario['name']!r}: the dwell of move {move} ends at {end_s:.3f} s, after "
                f"duration_s = {duration_s:g} s; allowed: a duration_s that holds the whole cycle"
            )
        m["end_s"] = end_s
        m["start_s"] = max(arrival_s, end_s - float(m["measure_s"]))


def default_bag_path(scenario: str, drive: str, executor: str, root: Path | None = None) -> Path:
    """``bags/<scenario>_<drive>_<executor>_<UTC time>.mcap`` under the repository (or ``root``)."""
    base = root if root is not None else Path(os.environ.get("CKDRIVE_BAGS", "bags"))
    when = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S%f")
    return base / f"{scenario}_{drive}_{executor}_{when}.mcap"


def check_bag_path(path: Path) -> None:
    """Refuse a bag path whose folder is missing or not writable, or that already exists."""
    folder = path.parent if str(path.parent) else Path(".")
    if path.suffix != ".mcap":
        raise BagError(f"bag path {str(path)!r} must end in .mcap")
    if path.exists():
        raise BagError(f"bag path {str(path)!r} already exists; allowed: a new file")
    if not folder.is_dir():
        raise BagError(f"bag folder {str(folder)!r} does not exist; allowed: a path in an existing folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BagError(f"bag folder {str(folder)!r} is not writable; allowed: a folder this user may write to")


def prepare(
    scenario_name: str,
    *,
    drive: str = "dual",
    executor: str = "direct",
    params_file: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    scenario_file: str = "",
    bag_path: str | Path | None = None,
    bag_root: Path | None = None,
) -> RunSpec:
    """Resolve and validate a run. Raises a CkDriveError subclass naming the bad input."""
    if executor not in EXECUTORS:
        raise ParameterError(f"executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    if drive not in DRIVES:
        raise ParameterError(f"drive {drive!r}; allowed: {', '.join(DRIVES)}")
    scenario = load_scenario(scenario_name, scenario_file)
    merged: dict[str, Any] = dict(params_mod.default_values())
    merged.update(scenario.get("overrides", {}))
    if params_file is not None:
        merged.update(params_mod.read_params_file(params_file))
    merged.update(overrides or {})
    merged.update({
        "control.drive": drive,
        "run.scenario": scenario_name if not scenario_file else merged.get("run.scenario", "reversal_disturbance"),
        "run.scenario_file": str(Path(scenario_file).resolve()) if scenario_file else "",
    })
    p = params_mod.validate(merged)
    make_trajectory(scenario["trajectory"])
    make_profile(scenario["force"])
    resolve_measurements(scenario)
    path = Path(bag_path) if bag_path is not None else default_bag_path(scenario["name"], drive, executor, bag_root)
    check_bag_path(path)
    spec = RunSpec(p, scenario, executor, path, n_steps(float(scenario["duration_s"]), float(p["control.period_s"])))
    spec.metadata = {
        "ckdrive": {
            "version": __version__,
            "executor": executor,
            "drive": drive,
            "scenario": str(scenario["name"]),
            "n_steps": str(spec.n_steps),
            "period_s": repr(float(p["control.period_s"])),
            "params_yaml": params_mod.params_to_yaml(p),
        },
        "scenario": {"name": str(scenario["name"]), "json": json.dumps(scenario, sort_keys=True)},
    }
    return spec
