"""A package's manifest against its code: every import declared in package.xml by its rosdep key,
every PyPI requirement in setup.py's install_requires, every console script resolving to a function.

Each package of the workspace runs :func:`check_package` on itself in its ``test/`` folder, so
``colcon test`` checks every package; ``tests/contract/test_manifests.py`` checks them all.
"""

from __future__ import annotations

import ast
import importlib
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROSDEP_KEYS: dict[str, str] = {
    "yaml": "python3-yaml",
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba",
    "tqdm": "python3-tqdm",
    "zstandard": "python3-zstandard",
    "setuptools": "python3-setuptools",
    "mcap": "python3-mcap-pip",
    "mcap_ros2": "python3-mcap-ros2-support-pip",
    "control": "python3-control-pip",
    "markdown": "python3-markdown",
    "foxglove": "python3-foxglove-sdk-pip",
    "pyarrow": "python3-pyarrow-pip",
    "distributed": "python3-distributed-pip",
}
"""rosdep key of each third-party Python module the code imports. The ``-pip`` keys are not in
rosdistro; ``ros_ws/rosdep.yaml`` defines them (PyPI packages)."""

PYPI_NAMES: dict[str, str] = {
    "yaml": "PyYAML", "numpy": "numpy", "scipy": "scipy", "matplotlib": "matplotlib", "numba": "numba",
    "tqdm": "tqdm", "zstandard": "zstandard", "setuptools": "setuptools", "mcap": "mcap",
    "mcap_ros2": "mcap-ros2-support", "control": "control", "markdown": "markdown", "foxglove": "foxglove-sdk",
    "pyarrow": "pyarrow", "distributed": "distributed",
}
"""PyPI distribution of each third-party module; ROS packages (rclpy, message packages,
ament_index_python) come from the ROS install and are not PyPI requirements of a package."""

_DEPENDS = ("depend", "exec_depend", "build_depend", "build_export_depend", "test_depend")


def package_name(package_dir: Path) -> str:
    """The ``<name>`` of ``package_dir/package.xml``."""
    return str(ET.parse(package_dir / "package.xml").getroot().findtext("name"))


def imported_modules(package_dir: Path) -> set[str]:
    """Top-level modules the package's Python code imports, other than the standard library and itself."""
    name = package_name(package_dir)
    modules: set[str] = set()
    for path in (package_dir / name).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split(".")[0])
    return {m for m in modules if m not in sys.stdlib_module_names and m != name}


def declared_dependencies(package_dir: Path) -> set[str]:
    """Every key in a ``*depend`` element of package.xml."""
    root = ET.parse(package_dir / "package.xml").getroot()
    return {str(e.text).strip() for tag in _DEPENDS for e in root.iter(tag)}


def _setup_call(package_dir: Path) -> ast.Call:
    tree = ast.parse((package_dir / "setup.py").read_text(encoding="utf-8"))
    return next(n for n in ast.walk(tree)
                if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "setup")


def _keyword(call: ast.Call, name: str) -> object:
    keyword = next((k for k in call.keywords if k.arg == name), None)
    return ast.literal_eval(keyword.value) if keyword is not None else None


def install_requires(package_dir: Path) -> set[str]:
    """The distribution names in setup.py's ``install_requires`` (version specifiers dropped)."""
    names = _keyword(_setup_call(package_dir), "install_requires") or []
    return {str(n).split(">")[0].split("=")[0].split("<")[0].strip() for n in names}  # type: ignore[union-attr]


def console_scripts(package_dir: Path) -> dict[str, str]:
    """Executable name -> ``module:function`` of setup.py's console scripts."""
    entry_points = _keyword(_setup_call(package_dir), "entry_points") or {}
    scripts = entry_points.get("console_scripts", [])  # type: ignore[union-attr]
    return {s.split("=")[0].strip(): s.split("=")[1].strip() for s in scripts}


def check_package(package_dir: Path) -> list[str]:
    """What the manifest of the package in ``package_dir`` misses: imports without their rosdep
    key, third-party modules without a PyPI requirement, console scripts that do not resolve."""
    problems = []
    declared = declared_dependencies(package_dir)
    requires = install_requires(package_dir)
    for module in sorted(imported_modules(package_dir)):
        key = ROSDEP_KEYS.get(module, module)
        if key not in declared:
            problems.append(f"imports {module!r}: package.xml declares no {key!r}")
        if module in PYPI_NAMES and PYPI_NAMES[module] not in requires:
            problems.append(f"imports {module!r}: install_requires lacks {PYPI_NAMES[module]!r}")
    for exe, target in console_scripts(package_dir).items():
        module, _, function = target.partition(":")
        if not callable(getattr(importlib.import_module(module), function, None)):
            problems.append(f"console script {exe!r}: {target!r} is not a function")
    return problems
