"""A node class of the user's own in place of a model node, in the composed executor (ckdrive.run(nodes=...))."""

from __future__ import annotations

import inspect
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import CKDRIVE

import ckdrive
from ck_analysis.bag import read_bag
from ck_contract import topics as t
from ck_contract.errors import ParameterError
from ck_master_ctrl_pkg.master_node import MasterNode

pytestmark = pytest.mark.usefixtures("no_user_domain")  # in-process runs lease a domain of their own


class SameMaster(MasterNode):
    """Our master under another name: the run must not change by a bit."""


class BrokenMaster(MasterNode):
    """Our master until step 20, where it divides by zero."""

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        if k == 20:
            _ = 1 / 0
        super().compute(k, inputs)


BROKEN_LINE = inspect.getsourcelines(BrokenMaster.compute)[1] + 2
"""The line of BrokenMaster's division by zero."""


class MisnamedMaster(ckdrive.LockstepNode):
    """Names itself after another role."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(t.SLAVE_NODE, **node_kwargs)


def test_a_user_class_runs_in_place_of_ours_and_the_bag_names_it(tmp_path: Path):
    direct = ckdrive.run("step", bag=tmp_path / "direct.mcap", check=True)
    user = ckdrive.run("step", executor="composed", nodes={"master": SameMaster}, bag=tmp_path / "user.mcap",
                       check=True)
    assert user.complete and user.steps == direct.steps == user.n_steps
    for name in ("carriage_m", "scale_m", "reference_m", "master_mesh_force_N", "slave_mesh_force_N"):
        assert np.array_equal(getattr(user.analysis.signals, name), getattr(direct.analysis.signals, name)), name
    recorded = read_bag(user.bag_path).metadata["ckdrive"]
    assert recorded["user_nodes"] == f"master={SameMaster.__module__}.SameMaster"
    assert "user_nodes" not in read_bag(direct.bag_path).metadata["ckdrive"]


def test_a_user_node_that_raises_stops_the_run_naming_it(tmp_path: Path):
    bag = tmp_path / "broken.mcap"
    with pytest.raises(ckdrive.RunFailed, match=r"node 'master' failed: .*BrokenMaster\.compute raised at step 20: "
                                                r"ZeroDivisionError: division by zero \(\S+/test_user_nodes\.py:"
                                                rf"{BROKEN_LINE} in compute\)") as failed:
        ckdrive.run("step", executor="composed", nodes={"master": BrokenMaster}, bag=bag, check=True)
    assert str(failed.value).count("node 'master' failed") == 1, failed.value
    assert isinstance(failed.value.__cause__.__cause__, ZeroDivisionError)  # with its traceback
    assert str(failed.value).endswith(f"(bag {str(bag)!r} marked incomplete)")
    status = read_bag(bag).metadata["run_status"]
    assert status["complete"] == "false" and "BrokenMaster" in status["reason"]
    with pytest.raises(ckdrive.RunFailed, match=r"\(its temporary bag removed\)$"):  # bag=None: no path to name
        ckdrive.run("step", executor="composed", nodes={"master": BrokenMaster}, check=True)
    result = ckdrive.run("step", executor="composed", nodes={"master": BrokenMaster})
    assert not result.complete and result.steps < result.n_steps and result.bag_path is None
    assert "ZeroDivisionError" in result.reason


def test_a_user_node_naming_another_role_stops_the_run(tmp_path: Path):
    with pytest.raises(ckdrive.RunFailed, match=r"MisnamedMaster names itself 'slave'; allowed: 'master'"):
        ckdrive.run("step", executor="composed", nodes={"master": MisnamedMaster}, check=True)


@pytest.mark.parametrize(("executor", "nodes", "message"), [
    ("direct", {"master": SameMaster}, "executor 'direct'; allowed: executor 'composed'"),
    ("composed", {"spindle": SameMaster}, "node role 'spindle'; allowed: plant, injector, dob, master, slave"),
    ("composed", {"master": object}, "node for role 'master' = <class 'object'>; allowed: a subclass"),
])
def test_bad_node_mappings_are_refused_before_anything_starts(tmp_path: Path, executor, nodes, message):
    bag = tmp_path / "never.mcap"
    with pytest.raises(ParameterError, match=message):
        ckdrive.run("step", executor=executor, nodes=nodes, bag=bag)
    assert list(tmp_path.iterdir()) == []


def test_a_rerun_from_a_bag_of_a_class_of_ones_own_is_refused(tmp_path: Path):
    """--from-bag runs the shipped nodes: it refuses the bag rather than rerun another run."""
    bag = tmp_path / "user.mcap"
    ckdrive.run("step", executor="composed", nodes={"master": SameMaster}, bag=bag, check=True)
    done = subprocess.run([CKDRIVE, "run", "--from-bag", str(bag), "--bag", str(tmp_path / "rerun.mcap"),
                           "--no-progress"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and done.stdout == "" and done.stderr.count("\n") == 1, done
    assert f"nodes of its caller's own (master={__name__}.SameMaster)" in done.stderr, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["user.mcap"]
