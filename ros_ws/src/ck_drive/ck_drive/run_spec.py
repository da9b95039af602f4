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
from ck_contract.scenarios import DEFAULT_SCENARIO, FORCE_TABLE_DIGEST, Scenario, force_table_digest, load_scenario
from ck_contract.timebase import n_steps
from ck_contract.wiring import MODEL_NODES
from ck_drive.domains import DomainLease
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
    lease: DomainLease | None = None
    """The ROS domain held while the run executes (set by :func:`ck_drive.runner.execute`)."""


def parse_set(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings (their form checked by the command line's parser) -> overrides
    (VALUE read as YAML with the ROS 2 number rules: 1e3, true, text)."""
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        name, text = item.split("=", 1)
        name = name.strip()
        try:
            value = params_mod.yaml_load(text)
        except (yaml.YAMLError, ValueError, RecursionError):  # a date or an int refused, or nesting too deep
            value = text
        if name in out and out[name] != value:
            raise ParameterError(f"--set {name}={out[name]!r} and --set {name}={value!r}; allowed: one value, "
                                 "given once")
        out[name] = value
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
    """Refuse a bag path whose folder is missing or not writable, that already exists (or its
    ``.part``: another run is writing it), or that the file system cannot hold."""
    try:
        _check_bag_path(path)
    except OSError as exc:  # a name too long, say
        raise BagError(f"bag path {_shortened(str(path))!r}: {exc.strerror or exc}; allowed: a path the file "
                       "system can hold") from None


def _shortened(text: str, keep: int = 60) -> str:
    """``text``, its middle elided when it is longer than ``2 * keep`` characters."""
    return text if len(text) <= 2 * keep else f"{text[:keep]}...{text[-keep:]}"


def _check_bag_path(path: Path) -> None:
    folder = path.parent if str(path.parent) else Path(".")
    if path.suffix != ".mcap":
        raise BagError(f"bag path {_shortened(str(path))!r} must end in .mcap")
    if path.exists():
        raise BagError(f"bag path {str(path)!r} already exists; allowed: a new file")
    part = path.with_name(path.name + ".part")
    if part.exists():
        raise BagError(f"bag path {str(path)!r}: {str(part)!r} exists (another run writes this bag, or one "
                       "was killed); allowed: a new path")
    if not folder.is_dir():
        raise BagError(f"bag folder {str(folder)!r} does not exist; allowed: a path in an existing folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BagError(f"bag folder {str(folder)!r} is not writable; allowed: a folder this user may write to")


MAX_STEPS = 1_000_000
"""Most steps a run takes unless the caller allows more: 1000 s at 1 kHz, about 20 s in
``direct`` and a quarter of an hour in ``processes`` at the real-time factors of docs/benchmarks.md."""

RUN_CHOICES = {"control.drive": "--drive", "run.scenario": "the scenario argument",
               "run.scenario_file": "--scenario-file"}
"""Parameters the run chooses from its own arguments, and the argument that sets each."""


def _run_choice(name: str, argument: str | None, sources: Mapping[str, Mapping[str, Any]], default: str) -> str:
    """The value of run choice ``name``: from its argument, a parameter file or ``--set``.

    ``sources`` maps a source's description to the parameters it gives. Two sources that give
    different values are a conflict: ParameterError naming both.
    """
    given: list[tuple[str, Any]] = [] if argument is None else [(f"{RUN_CHOICES[name]} {argument!r}", argument)]
    given += [(f"{source} {name}={values[name]!r}", values[name]) for source, values in sources.items()
              if name in values]
    for _source, value in given:
        params_mod.check_value(name, value)
    if name == "run.scenario_file":
        given = [(source, str(Path(value).resolve()) if value else "") for source, value in given]
    for source, value in given[1:]:
        if value != given[0][1]:
            raise ParameterError(f"{name}: {given[0][0]} contradicts {source}; allowed: one value, given once")
    return str(given[0][1]) if given else default


def check_one_scenario(scenario: str | None, scenario_file: str | os.PathLike[str] | None) -> None:
    """Refuse a scenario that is not a name, and a scenario name given with a scenario file (which
    names its scenario itself)."""
    if scenario is not None and not isinstance(scenario, str):
        from ck_contract.scenarios import SCENARIO_NAMES

        raise ParameterError(f"scenario {scenario!r}; allowed: a built-in scenario's name "
                             f"({', '.join(SCENARIO_NAMES)}) or None (the default, or the scenario file's)")
    if scenario is not None and scenario_file:
        raise ParameterError(f"scenario {scenario!r} with scenario file {str(scenario_file)!r}; allowed: one of the "
                             "two (the file names its scenario)")


def check_step_count(n: int, duration_s: float, period_s: float, max_steps: int) -> None:
    """Refuse a limit ``max_steps`` below 1, and a run of more than ``max_steps`` steps, saying how
    many it would take."""
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise ParameterError(f"--max-steps {max_steps!r}; allowed: an integer >= 1")
    if n > max_steps:
        raise ParameterError(
            f"the run takes {n} steps ({duration_s:g} s at control.period_s = {period_s:g} s), more than the "
            f"limit of {max_steps}; allowed: fewer steps, or --max-steps {n} to run it anyway"
        )


def prepare(
    scenario_name: str | None = None,
    *,
    drive: str | None = None,
    executor: str = "direct",
    params_file: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    scenario_file: str | None = None,
    bag_path: str | Path | None = None,
    bag_root: Path | None = None,
    external: Sequence[str] = (),
    launch_file: str | Path | None = None,
    changes: Sequence[tuple[int, str, str, Any]] = (),
    max_steps: int = MAX_STEPS,
) -> RunSpec:
    """Resolve and validate a run. Raises a CkDriveError subclass naming the bad input.

    The drive, the scenario and the scenario file are given as arguments (None: not given) or as
    parameters (``control.drive``, ``run.scenario``, ``run.scenario_file``) in ``params_file`` or
    ``overrides``; one given twice with different values is refused.
    """
    if executor not in EXECUTORS:
        raise ParameterError(f"executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    for role in external:
        if role not in MODEL_NODES:
            raise ParameterError(f"--external {role!r}; allowed: one of {', '.join(MODEL_NODES)}")
        if executor == "direct":
            raise ParameterError(f"--external {role!r} with executor {executor!r}; allowed: executor 'composed' "
                                 "or 'processes'")
    if launch_file is not None and not Path(launch_file).is_file():
        raise ParameterError(f"launch file {str(launch_file)!r} is no file; allowed: an existing launch file")
    if launch_file is not None and executor != "processes":
        raise ParameterError(f"launch file {str(launch_file)!r} with executor {executor!r}; allowed: executor "
                             "'processes'")
    if drive is not None and drive not in DRIVES:
        raise ParameterError(f"drive {drive!r}; allowed: {', '.join(DRIVES)}")
    from_file = dict(params_mod.read_params_file(params_file)) if params_file is not None else {}
    sources = {f"--params {params_file}:": from_file, "--set": dict(overrides or {})}
    drive = _run_choice("control.drive", drive, sources, DRIVES[0])
    scenario_file = _run_choice("run.scenario_file", scenario_file or None, sources, "")
    # A scenario file names its scenario itself: the name argument then only labels the run.
    scenario_name = _run_choice("run.scenario", None if scenario_file else scenario_name, sources, DEFAULT_SCENARIO)
    scenario = load_scenario(scenario_name, scenario_file)
    for name, value in scenario.get("overrides", {}).items():
        try:
            params_mod.check_value(name, value)
        except ParameterError as exc:
            raise ParameterError(f"scenario {scenario_file or scenario_name!r} overrides: {exc}") from None
    merged: dict[str, Any] = dict(params_mod.default_values())
    merged.update(scenario.get("overrides", {}))
    merged.update(from_file)
    merged.update(overrides or {})
    merged.update({"control.drive": drive, "run.scenario": scenario_name, "run.scenario_file": scenario_file})
    p = params_mod.validate(merged)
    try:
        make_trajectory(scenario["trajectory"])
        make_profile(scenario["force"])
        resolve_measurements(scenario)
    except ScenarioError as exc:
        if not scenario_file:
            raise
        raise ScenarioError(f"scenario {scenario_file!r}: {exc}") from None
    duration_s, period_s = float(scenario["duration_s"]), float(p["control.period_s"])
    check_step_count(n_steps(duration_s, period_s), duration_s, period_s, max_steps)
    path = Path(bag_path) if bag_path is not None else default_bag_path(scenario["name"], drive, executor, bag_root)
    check_bag_path(path)
    spec = RunSpec(p, scenario, executor, path, n_steps(duration_s, period_s))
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
        "scenario": {"name": str(scenario["name"]), "json": json.dumps(scenario, sort_keys=True),
                     **({FORCE_TABLE_DIGEST: digest} if (digest := force_table_digest(scenario)) else {})},
    }
