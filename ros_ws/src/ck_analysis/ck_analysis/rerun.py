"""What a rerun of a recorded run takes from its bag: scenario, drive, parameters, live changes.

A rerun plays the run again from what the bag recorded, so it refuses what would make it another
run: nodes of the caller's own or run outside (``--external``; the rerun would run the shipped
ones), and a scenario file or
force table that is no longer the one the run played.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

from ck_analysis.bag import BagData, read_bag
from ck_analysis.parameter_changes import read_changes
from ck_analysis.signals import run_params
from ck_contract.errors import BagError, ScenarioError
from ck_contract.scenarios import FORCE_TABLE_DIGEST, Scenario, force_table_digest, load_scenario
from ck_contract.timebase import period_ns


class Rerun(NamedTuple):
    """The inputs of :func:`ck_drive.run_spec.prepare` that reproduce a recorded run."""

    scenario: str
    scenario_file: str
    drive: str
    overrides: dict[str, Any]
    changes: list[tuple[int, str, str, Any]]


def recorded_scenario(bag: BagData, path: str | Path) -> Scenario:
    """The scenario the run of ``bag`` (read from ``path``) played, as it recorded it."""
    try:
        return json.loads(bag.metadata["scenario"]["json"])
    except (KeyError, json.JSONDecodeError):
        raise BagError(f"bag {str(path)!r} has no readable 'scenario' metadata record") from None


def _check_same_scenario(bag: BagData, path: str | Path, params: dict[str, Any]) -> None:
    """BagError unless the scenario file and force table a rerun reads are the ones the run played."""
    recorded = recorded_scenario(bag, path)
    scenario_file = str(params["run.scenario_file"])
    if scenario_file:
        recover = f"the file as the run played it (ckdrive scenarios --from-bag {str(path)!r} prints it)"
        try:
            current = load_scenario(str(params["run.scenario"]), scenario_file)
        except ScenarioError as exc:
            raise BagError(f"--from-bag {str(path)!r}: {exc}; allowed: {recover}") from None
        if json.dumps(current, sort_keys=True) != json.dumps(recorded, sort_keys=True):
            raise BagError(f"--from-bag {str(path)!r}: scenario file {scenario_file!r} changed since the run; "
                           f"allowed: {recover}")
    digest = bag.metadata["scenario"].get(FORCE_TABLE_DIGEST, "")
    if digest and force_table_digest(recorded) != digest:
        raise BagError(f"--from-bag {str(path)!r}: force table {str(recorded['force']['path'])!r} changed since the "
                       "run (its SHA-256 differs); allowed: the table the run read")


def rerun_from_bag(path: str | Path) -> Rerun:
    """The run recorded in bag ``path``: its parameters (metadata) and the live changes its nodes
    recorded, to be replayed at the same steps. Raises :class:`BagError` for a bag without them,
    of nodes of the caller's own, or whose scenario file or force table changed since."""
    bag = read_bag(path)
    params = run_params(bag, strict=True)
    user_nodes = bag.metadata.get("ckdrive", {}).get("user_nodes", "")
    if user_nodes:
        raise BagError(f"--from-bag {str(path)!r}: the run had nodes of its caller's own ({user_nodes}), which a "
                       "rerun from the bag would replace with the shipped ones; allowed: a bag of the shipped "
                       "nodes (rerun yours with ckdrive.run(..., nodes=...))")
    external = bag.metadata.get("ckdrive", {}).get("external", "")
    if external:
        raise BagError(f"--from-bag {str(path)!r}: the run's {external} node ran outside ckdrive (--external "
                       f"{external}), which a rerun from the bag would replace with the shipped one; allowed: a bag "
                       f"of the shipped nodes (run yours again with --external {external} and the same parameters)")
    _check_same_scenario(bag, path, params)
    changes = read_changes(path, bag.metadata, period_ns(float(params["control.period_s"])))
    return Rerun(
        scenario=str(params["run.scenario"]),
        scenario_file=str(params["run.scenario_file"]),
        drive=str(params["control.drive"]),
        overrides={name: value for name, value in params.items() if not name.startswith("run.")},
        changes=[tuple(c) for c in changes],
    )
