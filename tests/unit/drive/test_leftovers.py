"""ck_drive.leftovers: what a process killed outright leaves, found by the name and the age
that say it is nobody's any more."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from ck_drive import leftovers, shm_sweep

KILLED_OUTRIGHT = r"""
import os, sys
from pathlib import Path
from ck_drive.leftovers import temporary_folder
folder = temporary_folder("run", Path(sys.argv[1]))
(Path(folder.name) / "params.yaml").write_text("x: 1")
print(folder.name, os.getpid(), flush=True)
os._exit(0)  # no clean-up: as after SIGKILL
"""


def _gone_pid() -> int:
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True,
                          check=True)
    return int(done.stdout)


def test_a_folder_is_left_over_once_the_process_its_name_gives_is_gone(tmp_path: Path) -> None:
    made, pid = subprocess.run([sys.executable, "-c", KILLED_OUTRIGHT, str(tmp_path)], capture_output=True,
                               text=True, check=True).stdout.split()
    dead, mine = _gone_pid(), os.getpid()
    for name in (f"ckdrive-bench-study-{dead}-a", f"ckdrive-run-{mine}-b", "ckdrive-run-c", f"other-{dead}-d"):
        (tmp_path / name).mkdir()
    (tmp_path / f"ckdrive-run-{dead}-file").write_text("")  # a file, not a folder of ours
    assert Path(made).name.startswith(f"ckdrive-run-{pid}-") and (Path(made) / "params.yaml").exists()
    assert leftovers.left_over_folders([tmp_path]) == sorted([Path(made), tmp_path / f"ckdrive-bench-study-{dead}-a"])


def test_fast_dds_files_are_left_over_only_once_old_enough(tmp_path: Path) -> None:
    for name in ("fastrtps_port7411", "fastrtps_port7411_el", "sem.fastrtps_port7411_mutex", "unrelated"):
        (tmp_path / name).write_text("")
    now = time.time()
    port = {"fastrtps_port7411": ["fastrtps_port7411", "fastrtps_port7411_el", "sem.fastrtps_port7411_mutex"]}
    assert shm_sweep.left_over(0.0, now + 1.0, tmp_path) == port
    assert shm_sweep.left_over(0.0, now - leftovers.MIN_AGE_S, tmp_path) == {}  # made just now: kept
    assert shm_sweep.remove(port, tmp_path) == sorted(port["fastrtps_port7411"])
    assert [p.name for p in tmp_path.iterdir()] == ["unrelated"]


def test_the_summary_counts_what_was_found() -> None:
    found = leftovers.LeftOver([Path("/tmp/ckdrive-run-1-x")], {"fastrtps_port7001": ["a", "b"]})
    assert leftovers.summary(found, "removed") == "removed 1 folder and 2 Fast DDS files"
    assert found.lines("removed") == ["removed /tmp/ckdrive-run-1-x (its process 1 is gone)",
                                      "removed /dev/shm/fastrtps_port7001: 2 Fast DDS files no process uses"]
    assert leftovers.summary(leftovers.LeftOver([], {}), "removed").startswith("nothing left over")
