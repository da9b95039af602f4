"""Every script in examples/ runs as a user runs it, exits 0 and leaves what it says it writes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
WRITES = {
    "gain_sweep.py": ["gain_sweep.png", "gain_sweep.csv"],
    "dual_vs_baseline.py": ["step_dual.mcap", "step_single.mcap", "step_dual.csv",
                            "dual_vs_baseline/compare_error.png", "dual_vs_baseline/compare_forces.png",
                            "dual_vs_baseline/compare_preload.png"],
    "custom_master.py": ["custom_master_ours.mcap", "custom_master_user.mcap"],
}


def test_every_example_is_checked():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(WRITES)


def run_example(script: str, out: Path) -> subprocess.CompletedProcess[str]:
    """Run ``examples/<script> --out <out>``; assert it exits 0 and leaves every file it writes."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}  # the run leases a domain of its own
    done = subprocess.run([sys.executable, str(EXAMPLES / script), "--out", str(out)], env=env, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    for name in WRITES[script]:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert not list(out.rglob("*.part"))
    return done


@pytest.mark.parametrize("script", sorted(set(WRITES) - {"custom_master.py"}))
def test_example_runs_and_writes_its_files(script: str, tmp_path: Path):
    run_example(script, tmp_path)


def test_the_custom_master_runs_and_its_bag_names_it(tmp_path: Path):
    from ck_analysis.bag import read_bag

    done = run_example("custom_master.py", tmp_path)
    user = read_bag(tmp_path / "custom_master_user.mcap").metadata["ckdrive"]
    assert user["user_nodes"] == "master=__main__.PiCascadeMaster"
    assert "user_nodes" not in read_bag(tmp_path / "custom_master_ours.mcap").metadata["ckdrive"]
    lines = {line.split()[0]: line for line in done.stdout.splitlines() if "overshoot" in line}
    assert set(lines) == {"ours", "PiCascadeMaster"} and lines["ours"] != lines["PiCascadeMaster"]
