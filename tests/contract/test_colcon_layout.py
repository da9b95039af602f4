"""`colcon build` in ros_ws/ builds every package into the layout `ros2 run` expects, and each
installed node executable starts and joins the ROS graph."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context

from ck_contract.params import default_params_path
from ck_drive.domains import DomainLease
from ck_drive.graph import EXECUTABLES, install_env

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("ck_contract", "ck_plant_pkg", "ck_master_ctrl_pkg", "ck_slave_force_pkg", "ck_dob_pkg", "ck_drive",
            "ck_analysis")


@pytest.fixture(scope="module")
def install_base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("colcon")
    ws = work / "ws"
    ws.mkdir()
    # Build a copy of the workspace so the build leaves the repository's ros_ws/ untouched.
    shutil.copytree(ROOT / "ros_ws" / "src", ws / "src", symlinks=False)
    colcon = Path(sys.executable).parent / "colcon"
    result = subprocess.run(
        [str(colcon), "build", "--build-base", str(work / "build"), "--install-base", str(work / "install")],
        cwd=ws, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return work / "install"


def test_every_package_is_built(install_base: Path) -> None:
    for pkg in PACKAGES:
        assert (install_base / pkg / "share" / pkg / "package.xml").is_file(), pkg
        marker = install_base / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg
        assert marker.is_file(), pkg
    assert (install_base / "ck_contract" / "share" / "ck_contract" / "config" / "ck61250.yaml").is_file()
    for pkg, exe in [*EXECUTABLES.values(), ("ck_drive", "recorder_node"), ("ck_analysis", "ckdrive")]:
        path = install_base / pkg / "lib" / pkg / exe
        assert path.is_file() and os.access(path, os.X_OK), path


def test_installed_nodes_start_and_join_the_graph(install_base: Path) -> None:
    lease = DomainLease()
    env = {**os.environ, **lease.env(), **install_env(install_base)}
    procs = []
    try:
        for pkg, exe in EXECUTABLES.values():
            procs.append(subprocess.Popen(
                [str(install_base / pkg / "lib" / pkg / exe), "--ros-args", "--params-file",
                 str(default_params_path()), "-r", "__ns:=/ck"],
                env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            ))
        context = Context()
        rclpy.init(context=context, domain_id=lease.domain_id)
        try:
            probe = rclpy.create_node("probe", context=context)
            expected = {role for role in EXECUTABLES}
            seen: set[str] = set()
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline and not expected <= seen:
                seen = {name for name, ns in probe.get_node_names_and_namespaces() if ns == "/ck"}
                time.sleep(0.2)
            assert expected <= seen, f"nodes in the graph: {sorted(seen)}"
            for p in procs:
                assert p.poll() is None, p.stdout.read().decode() if p.stdout else ""
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        lease.release()
