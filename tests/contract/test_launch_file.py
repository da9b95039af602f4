"""The launch file is the one description of the graph: it uses only the launch XML frontend's
elements and attributes, names the installed executables, and the processes executor follows it."""

from __future__ import annotations

import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ck_contract import wiring
from ck_contract.topics import RECORDER_NODE
from ck_drive.launch_file import default_launch_file, executables, read_launch_file

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "graph"))
from helpers import run_env

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")
# The launch XML frontend's names, from `launch` (launch/actions: DeclareLaunchArgument's <arg>)
# and `launch_ros` (actions/node.py: Node.parse, and its <param> and <remap> children).
FRONTEND = {
    "launch": set(),
    "arg": {"name", "default", "description"},
    "node": {"pkg", "exec", "name", "namespace", "exec_name", "output", "args", "ros_args", "respawn",
             "respawn_delay", "launch-prefix", "emulate_tty"},
    "param": {"name", "value", "from", "sep"},
    "remap": {"from", "to"},
}
SUBSTITUTIONS = {"var", "find-pkg-share"}


def test_the_launch_file_speaks_the_launch_frontend() -> None:
    root = ET.parse(default_launch_file()).getroot()
    assert root.tag == "launch"
    declared = {a.get("name") for a in root.iter("arg")}
    assert declared == {"scenario", "namespace", "params_file", "bag_path"}
    for element in root.iter():
        assert element.tag in FRONTEND, element.tag
        assert set(element.attrib) <= FRONTEND[element.tag], (element.tag, element.attrib)
        for value in element.attrib.values():
            for kind, arg in re.findall(r"\$\(([a-z-]+) ([^)]+)\)", value):
                assert kind in SUBSTITUTIONS, value
                assert kind != "var" or arg in declared, value
    for node in root.iter("node"):
        assert {"pkg", "exec", "name", "namespace"} <= set(node.attrib)
        assert [p.get("from") for p in node.iter("param") if "from" in p.attrib] == ["$(var params_file)"]


def test_the_launch_file_lists_the_graph_and_its_executables_are_installed() -> None:
    found = executables()
    assert sorted(found) == sorted([*wiring.MODEL_NODES, RECORDER_NODE])
    for package, exe in found.values():
        assert (Path(sys.executable).parent / exe).is_file(), (package, exe)
    nodes = read_launch_file(default_launch_file(), {"scenario": "step", "params_file": "p.yaml"})
    plant = next(n for n in nodes if n.name == "plant")
    assert plant.ros_args() == ["--ros-args", "-r", "__node:=plant", "-r", "__ns:=/ck", "--params-file", "p.yaml",
                                "-p", "run.scenario:=step"]


def edited_copy(tmp_path: Path, old: str, new: str) -> Path:
    text = default_launch_file().read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "edited.launch.xml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize(("old", "new", "named"), [
    ('<node pkg="ck_dob_pkg" exec="dob_node" name="dob"', '<node pkg="ck_dob_pkg" exec="dob_node" name="dob2"',
     "<node name='dob'>"),
    ('exec="master_node"', 'exec="no_such_node"', "'no_such_node'"),
    ('<param name="run.scenario" value="$(var scenario)"/>\n  </node>\n  <node pkg="ck_plant_pkg" exec="injector_node"',
     '<param name="master.position_gain_per_s" value="1.0"/>\n  </node>\n  <node pkg="ck_plant_pkg" '
     'exec="injector_node"', "master.position_gain_per_s"),
    ('<node pkg="ck_plant_pkg" exec="plant_node"', '<include file="x.launch.xml"/>\n  <node pkg="ck_plant_pkg" '
     'exec="plant_node"', "<include>"),
])
def test_the_processes_executor_follows_an_edited_copy(tmp_path: Path, old: str, new: str, named: str) -> None:
    """Each edit changes what the executor would start, and it refuses before any node starts
    (one line naming the edit, exit 1, no bag)."""
    launch = edited_copy(tmp_path, old, new)
    bag = tmp_path / "run.mcap"
    result = subprocess.run([CKDRIVE, "run", "step", "--executor", "processes", "--bag", str(bag),
                             "--launch-file", str(launch), "--no-progress"],
                            capture_output=True, text=True, timeout=120, env=run_env())
    assert result.returncode == 1, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and named in lines[0], result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["edited.launch.xml"]


def test_a_reordered_copy_runs(tmp_path: Path) -> None:
    """A copy with its nodes in reverse order is a valid description of the same graph: the run completes."""
    text = default_launch_file().read_text(encoding="utf-8")
    root = ET.fromstring(text)
    nodes = [e for e in root if e.tag == "node"]
    for e in nodes:
        root.remove(e)
    for e in reversed(nodes):
        root.append(e)
    launch = tmp_path / "reversed.launch.xml"
    ET.ElementTree(root).write(launch)
    bag = tmp_path / "run.mcap"
    result = subprocess.run([CKDRIVE, "run", "step", "--executor", "processes", "--bag", str(bag),
                             "--launch-file", str(launch), "--no-progress"],
                            capture_output=True, text=True, timeout=300, env=run_env())
    assert result.returncode == 0, result.stderr
    assert bag.is_file()
