"""The graph's one description: the ROS 2 XML launch file ``ck_drive/launch/ckdrive.launch.xml``.

``ros2 launch ck_drive ckdrive.launch.xml`` reads it on a full ROS install; the ``processes``
executor reads the same file here (``launch`` is not on PyPI), with the part of the launch XML
frontend the file uses: ``<launch>``, ``<arg name default description>``, ``<node pkg exec name
namespace output>`` and, inside a node, ``<param from>`` and ``<param name value>``; the
substitutions ``$(var NAME)`` and ``$(find-pkg-share PACKAGE)``. Anything else is refused by
name, so the executor never starts a graph other than the one the file describes.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ck_contract.errors import CkDriveError
from ck_contract.topics import NAMESPACE

LAUNCH_FILE_NAME = "ckdrive.launch.xml"
"""The namespace of every node and topic of a run the launcher starts."""
BAG_PATH_PARAMETER = "recorder.bag_path"
"""The recorder's own parameter: where it writes the bag when it runs alone."""
SUBSTITUTION = re.compile(r"\$\((?P<kind>[a-z-]+)\s+(?P<arg>[^)\s]+)\)")
ELEMENT_ATTRIBUTES: dict[str, frozenset[str]] = {
    "launch": frozenset(),
    "arg": frozenset({"name", "default", "description"}),
    "node": frozenset({"pkg", "exec", "name", "namespace", "output"}),
    "param": frozenset({"name", "value", "from"}),
}
"""The elements and attributes of the launch XML frontend this reader understands."""


class LaunchFileError(CkDriveError):
    """The launch file cannot be read, or uses what this reader does not understand."""


@dataclass(frozen=True)
class LaunchNode:
    """One ``<node>`` of the launch file, its substitutions resolved."""

    package: str
    executable: str
    name: str
    namespace: str
    params_files: tuple[str, ...]
    params: tuple[tuple[str, str], ...]

    def ros_args(self) -> list[str]:
        """The command-line arguments ``ros2 launch`` gives this node's executable."""
        args = ["--ros-args", "-r", f"__node:={self.name}", "-r", f"__ns:={self.namespace}"]
        for path in self.params_files:
            args += ["--params-file", path]
        for name, value in self.params:
            args += ["-p", f"{name}:={value}"]
        return args


def executable_path(package: str, executable: str) -> Path:
    """Where an executable is installed: the colcon install base given by CKDRIVE_INSTALL_BASE
    (``<base>/<pkg>/lib/<pkg>/<exe>``, what ``ros2 run`` starts), else this environment's bin/."""
    base = os.environ.get("CKDRIVE_INSTALL_BASE")
    path = Path(base) / package / "lib" / package / executable if base else Path(sys.executable).parent / executable
    if not path.exists():
        raise LaunchFileError(f"executable {executable!r} of package {package!r} not found at {str(path)!r}")
    return path


def find_pkg_share(package: str) -> Path:
    """``$(find-pkg-share PACKAGE)``: the package's share folder from the ament index; for a
    package of this workspace installed from its sources (editable), its source folder."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        pass
    try:
        module = importlib.import_module(package)
    except ImportError:
        raise LaunchFileError(f"$(find-pkg-share {package}): no such package is installed") from None
    return Path(str(module.__file__)).resolve().parents[1]


def default_launch_file() -> Path:
    """``ck_drive/launch/ckdrive.launch.xml``: beside the sources, or in the install's share/ck_drive/launch."""
    source = Path(__file__).resolve().parents[1] / "launch" / LAUNCH_FILE_NAME
    return source if source.is_file() else find_pkg_share("ck_drive") / "launch" / LAUNCH_FILE_NAME


def _substitute(text: str, args: Mapping[str, str], where: str) -> str:
    def one(match: re.Match[str]) -> str:
        kind, arg = match["kind"], match["arg"]
        if kind == "var":
            if arg not in args:
                raise LaunchFileError(f"{where}: $(var {arg}) names no <arg> of the launch file")
            return args[arg]
        if kind == "find-pkg-share":
            return str(find_pkg_share(arg))
        raise LaunchFileError(f"{where}: substitution $({kind} ...) is not supported; allowed: $(var NAME), "
                              "$(find-pkg-share PACKAGE)")

    return SUBSTITUTION.sub(one, text)


def _check_element(element: ET.Element, path: Path) -> None:
    allowed = ELEMENT_ATTRIBUTES.get(element.tag)
    if allowed is None:
        raise LaunchFileError(f"launch file {str(path)!r}: element <{element.tag}> is not supported; "
                              f"allowed: {', '.join(f'<{e}>' for e in ELEMENT_ATTRIBUTES)}")
    extra = sorted(set(element.attrib) - allowed)
    if extra:
        raise LaunchFileError(f"launch file {str(path)!r}: <{element.tag}> attribute {extra[0]!r} is not supported; "
                              f"allowed: {', '.join(sorted(allowed))}")


def read_launch_file(path: Path, given: Mapping[str, str]) -> list[LaunchNode]:
    """The nodes of launch file ``path`` with the launch arguments ``given`` (others take their
    defaults, evaluated only when used). Raises :class:`LaunchFileError` naming what is wrong."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise LaunchFileError(f"launch file {str(path)!r} cannot be read: {exc}") from None
    if root.tag != "launch":
        raise LaunchFileError(f"launch file {str(path)!r}: the root element is <{root.tag}>; allowed: <launch>")
    unknown = sorted(set(given) - {a.get("name", "") for a in root.iter("arg")})
    if unknown:
        raise LaunchFileError(f"launch file {str(path)!r} declares no <arg name={unknown[0]!r}>")
    args: dict[str, str] = {}
    nodes: list[LaunchNode] = []
    for element in root:
        _check_element(element, path)
        if element.tag == "arg":
            name = element.get("name", "")
            if name in given:
                args[name] = given[name]
            elif "default" in element.attrib:
                args[name] = _substitute(element.attrib["default"], args, f"<arg name={name!r}> default")
            else:
                raise LaunchFileError(
                    f"launch file {str(path)!r}: <arg name={name!r}> has no default and none was given")
        elif element.tag == "node":
            nodes.append(_node(element, args, path))
        else:
            raise LaunchFileError(f"launch file {str(path)!r}: <{element.tag}> is only allowed inside <node>")
    return nodes


def _node(element: ET.Element, args: Mapping[str, str], path: Path) -> LaunchNode:
    where = f"launch file {str(path)!r}, <node name={element.get('name')!r}>"
    for attribute in ("pkg", "exec", "name", "namespace"):
        if attribute not in element.attrib:
            raise LaunchFileError(f"{where}: attribute {attribute!r} is missing")
    files: list[str] = []
    params: list[tuple[str, str]] = []
    for child in element:
        _check_element(child, path)
        if child.tag != "param":
            raise LaunchFileError(f"{where}: <{child.tag}> is not supported inside <node>; allowed: <param>")
        if "from" in child.attrib:
            files.append(_substitute(child.attrib["from"], args, where))
        elif "name" in child.attrib and "value" in child.attrib:
            params.append((child.attrib["name"], _substitute(child.attrib["value"], args, where)))
        else:
            raise LaunchFileError(f"{where}: <param> needs 'from', or 'name' and 'value'")
    namespace = _substitute(element.attrib["namespace"], args, where)
    return LaunchNode(
        package=_substitute(element.attrib["pkg"], args, where),
        executable=_substitute(element.attrib["exec"], args, where),
        name=_substitute(element.attrib["name"], args, where),
        namespace=namespace if namespace.startswith("/") else "/" + namespace,
        params_files=tuple(files),
        params=tuple(params),
    )


def executables(path: Path | None = None) -> dict[str, tuple[str, str]]:
    """Node name -> ``(package, executable)`` of every ``<node>`` of the launch file (the default one
    unless ``path``), as ``ros2 run PACKAGE EXECUTABLE`` names them."""
    nodes = read_launch_file(path or default_launch_file(), {"params_file": "", "bag_path": ""})
    return {n.name: (n.package, n.executable) for n in nodes}


def launch_plan(params: Mapping[str, Any], external: Sequence[str], path: Path | None, params_path: Path,
                bag_path: Path) -> list[LaunchNode]:
    """The node processes of a ``processes`` run, from launch file ``path`` (None: the default):
    every ``<node>`` but the recorder (hosted by the launcher, which owns the bag) and the outside
    nodes ``external``, with the arguments scenario, namespace, params_file and bag_path of the run.

    Raises :class:`LaunchFileError` when the file lacks a node of the graph, puts one in another
    namespace, or sets a parameter to a value other than the run's (the bag would not say so).
    """
    from ck_contract import params as params_mod
    from ck_contract import topics as t
    from ck_contract import wiring

    path = path or default_launch_file()
    nodes = read_launch_file(path, {"scenario": str(params["run.scenario"]), "namespace": NAMESPACE.strip("/"),
                                    "params_file": str(params_path), "bag_path": str(bag_path)})
    where = f"launch file {str(path)!r}"
    names = [n.name for n in nodes]
    for role in (*wiring.MODEL_NODES, t.RECORDER_NODE):
        if role not in external and names.count(role) != 1:
            hint = f" (or none with --external {role})" if role != t.RECORDER_NODE else ""
            raise LaunchFileError(f"{where} has {names.count(role)} <node name={role!r}>; allowed: exactly one{hint}")
    for node in nodes:
        if node.namespace != NAMESPACE:
            raise LaunchFileError(f"{where}: node {node.name!r} is in namespace {node.namespace!r}; "
                                  f"allowed: {NAMESPACE!r}, the run's")
        for name, text in node.params:
            if name == BAG_PATH_PARAMETER and node.name == t.RECORDER_NODE:
                continue
            value = params_mod.check_value(name, params_mod.yaml_load(text))
            if value != params[name]:
                raise LaunchFileError(f"{where} sets {name} = {text!r} for node {node.name!r}, but the run has "
                                      f"{params[name]!r}; allowed: the run's value (set it with --set or --params, "
                                      "so the bag records it)")
    plan = [n for n in nodes if n.name != t.RECORDER_NODE and n.name not in external]
    for node in plan:
        executable_path(node.package, node.executable)
    return plan
