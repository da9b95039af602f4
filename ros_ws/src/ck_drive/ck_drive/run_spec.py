"""Everything a run needs, resolved and validated before any node starts.

Parameter precedence (later wins): CK61250 defaults, the scenario's overrides, the user's
parameter file, ``--set NAME=VALUE`` overrides, then the run's own choices (drive, scenario).
Trajectory and force specs are built once here so a bad scenario fails before the graph.
"""

from __future__ import annotations

import datetime as dt
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ck_contract import params as params_mod
from ck_contract.errors import BagError, ParameterError, ScenarioError
from ck_contract.scenarios import Scenario, load_scenario
from ck_contract.timebase import n_steps
from ck_contract.wiring import MODEL_NODES
from ck_drive.launch_file import launch_plan
from ck_drive.version import __version__
from ck_master_ctrl_pkg.trajectory import MoveTrajectory, make_trajectory
from ck_plant_pkg.injector import make_profile

EXECUTORS = ("direct", "composed", "processes")
DRIVES = ("dual", "single", "single_pid")


@dataclass
class RunSpec:
    """A resolved run: parameters, scenario, executor and where the bag goes."""

    params: params_mod.Params
    scenario: Scenario
    executor: str
    bag_path: Path
    n_steps: int
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    external: tuple[str, ...] = ()
    """Model nodes the ``processes`` executor does not start: outside nodes take their place."""
    launch_file: Path | None = None
    """The launch file ``processes`` starts its nodes from (None: ck_drive's ckdrive.launch.xml)."""
    changes: tuple[tuple[int, str, str, Any], ...] = ()
    """Live parameter changes to replay, ``(step, node, name, value)`` (the ``direct`` executor)."""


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
    external: Sequence[str] = (),
    launch_file: str | Path | None = None,
    changes: Sequence[tuple[int, str, str, Any]] = (),
) -> RunSpec:
    """Resolve and validate a run. Raises a CkDriveError subclass naming the bad input."""
    if executor not in EXECUTORS:
        raise ParameterError(f"executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    for role in external:
        if role not in MODEL_NODES:
            raise ParameterError(f"--external {role!r}; allowed: one of {', '.join(MODEL_NODES)}")
        if executor != "processes":
            raise ParameterError(f"--external {role!r} with executor {executor!r}; allowed: executor 'processes'")
    if launch_file is not None and (executor != "processes" or not Path(launch_file).is_file()):
        raise ParameterError(f"launch file {str(launch_file)!r}; allowed: an existing file, with executor 'processes'")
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
    spec.metadata = run_metadata(p, scenario, executor)
    spec.external = tuple(dict.fromkeys(external))
    spec.launch_file = Path(launch_file) if launch_file is not None else None
    if spec.external:
        spec.metadata["ckdrive"]["external"] = ",".join(spec.external)
    spec.changes = checked_changes(changes, executor, spec.n_steps)
    if spec.changes:
        spec.metadata["ckdrive"]["parameter_changes"] = json.dumps([list(c) for c in spec.changes])
    if executor == "processes":  # the launch file is read before any node starts
        launch_plan(p, spec.external, spec.launch_file, Path("params.yaml"), path)
    return spec


def checked_changes(changes: Sequence[tuple[int, str, str, Any]], executor: str,
                    steps: int) -> tuple[tuple[int, str, str, Any], ...]:
    """Live changes to replay, each a live parameter of its node, in step order; only ``direct``
    replays them (a ROS run takes its changes from ``ros2 param set``)."""
    from ck_contract.node_params import LIVE_PARAMETERS

    out = []
    for step, node, name, value in sorted(changes, key=lambda c: c[0]):
        if name not in LIVE_PARAMETERS.get(node, ()):
            raise ParameterError(f"parameter change {name!r} of node {node!r}; allowed: the live parameters of "
                                 "ck_contract.node_params.LIVE_PARAMETERS")
        if not 0 <= step < steps:
            raise ParameterError(f"parameter change of {name!r} at step {step}; allowed: a step in [0, {steps - 1}]")
        out.append((int(step), node, name, params_mod.check_value(name, value)))
    if out and executor != "direct":
        raise ParameterError(f"replaying recorded parameter changes with executor {executor!r}; allowed: executor "
                             "'direct' (set them live with ros2 param set in a ROS run)")
    return tuple(out)


def run_metadata(params: params_mod.Params, scenario: Scenario, executor: str) -> dict[str, dict[str, str]]:
    """The ``ckdrive`` and ``scenario`` metadata records of a run: what analysis reads back."""
    period_s = float(params["control.period_s"])
    return {
        "ckdrive": {
            "version": __version__,
            "executor": executor,
            "drive": str(params["control.drive"]),
            "scenario": str(scenario["name"]),
            "n_steps": str(n_steps(float(scenario["duration_s"]), period_s)),
            "period_s": repr(period_s),
            "params_yaml": params_mod.params_to_yaml(params),
        },
        "scenario": {"name": str(scenario["name"]), "json": json.dumps(scenario, sort_keys=True)},
    }
