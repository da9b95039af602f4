"""Every package's manifest against its code (ck_contract.manifest), and the check itself."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ck_contract.manifest import check_package, imported_modules

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = [ROOT / "ros_ws" / "src" / p for p in ("ck_contract", "ck_drive", "ck_analysis")] + [
    ROOT / p for p in ("ck_plant_pkg", "ck_master_ctrl_pkg", "ck_slave_force_pkg", "ck_dob_pkg")]


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_the_manifest_declares_every_import(package: Path) -> None:
    assert check_package(package) == []


def test_the_check_finds_an_undeclared_import_and_a_broken_entry_point(tmp_path: Path) -> None:
    package = tmp_path / "ck_drive"
    shutil.copytree(ROOT / "ros_ws" / "src" / "ck_drive", package)
    (package / "ck_drive" / "extra.py").write_text("import matplotlib\n", encoding="utf-8")
    setup = package / "setup.py"
    setup.write_text(setup.read_text().replace("ck_drive.recorder_node:main", "ck_drive.recorder_node:nomain"))
    assert "matplotlib" in imported_modules(package)
    problems = check_package(package)
    assert "imports 'matplotlib': package.xml declares no 'python3-matplotlib'" in problems
    assert "imports 'matplotlib': install_requires lacks 'matplotlib'" in problems
    assert "console script 'recorder_node': 'ck_drive.recorder_node:nomain' is not a function" in problems
