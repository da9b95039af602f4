"""What ckdrive processes killed outright (SIGKILL, a crash) leave behind, and its removal
(``ckdrive clean``).

A process that ends, even on SIGINT or SIGTERM, removes its temporary folders and its run's
Fast DDS files itself; one killed with SIGKILL cannot. It leaves:

- its temporary folders, ``<TMPDIR>/ckdrive-<kind>-<pid>-<random>`` (:func:`temporary_folder`
  names them after the process that made them): a launcher's run folder, with the run's
  parameter file and its node processes' logs, a benchmark's or an API call's;
- a study worker's run folder in memory, ``/dev/shm/ckdrive-study-<pid>-<random>``;
- the Fast DDS segments and ports of its node processes in ``/dev/shm`` (:mod:`ck_drive.shm_sweep`).

A folder is left over once the process its name gives is gone; a Fast DDS segment or port once
no process uses it (of any program: Fast DDS's own ``fastdds shm clean`` removes the same) and
its files are older than :data:`MIN_AGE_S`, so that a participant starting this moment, whose
files are made before it maps them, keeps them. Only this user's files are touched. A bag being
written, ``<bag>.part``, is the data of a run up to its crash (``ckdrive analyze`` reads what is
complete in it): it is never removed.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ck_contract.wording import counted
from ck_drive import shm_sweep

MIN_AGE_S = 10.0
"""Fast DDS files made less than this long ago are kept (s)."""
FOLDER = re.compile(r"^ckdrive-[a-z]+(?:-[a-z]+)*-(\d+)-")
"""A ckdrive temporary folder's name; group 1 is the id of the process that made it."""


def temporary_folder(kind: str, folder: Path | None = None) -> tempfile.TemporaryDirectory[str]:
    """A temporary folder named after this process, ``ckdrive-<kind>-<pid>-<random>`` in
    ``folder`` (default: the system's temporary folder), removed when it is closed."""
    return tempfile.TemporaryDirectory(prefix=f"ckdrive-{kind}-{os.getpid()}-", dir=folder)


def alive(pid: int) -> bool:
    """True while process ``pid`` exists (or exists and is another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def left_over_folders(roots: list[Path]) -> list[Path]:
    """The ckdrive temporary folders in ``roots`` that this user owns and whose process is gone, sorted."""
    found = []
    for root in roots:
        try:
            entries = list(os.scandir(root))
        except OSError:
            continue
        for entry in entries:
            match = FOLDER.match(entry.name)
            try:
                mine = entry.is_dir(follow_symlinks=False) and entry.stat(follow_symlinks=False).st_uid == os.getuid()
            except OSError:
                continue
            if match and mine and not alive(int(match.group(1))):
                found.append(Path(entry.path))
    return sorted(found)


def folder_roots() -> list[Path]:
    """Where ckdrive makes temporary folders: the system's temporary folder and ``/dev/shm``."""
    return sorted({Path(tempfile.gettempdir()), shm_sweep.SHM_DIR})


@dataclass(frozen=True)
class LeftOver:
    """What :func:`find` found: folders, and Fast DDS segment or port -> its file names."""

    folders: list[Path]
    fast_dds: dict[str, list[str]]

    def lines(self, verb: str) -> list[str]:
        """One line per folder and per Fast DDS segment or port, each starting with ``verb``."""
        out = [f"{verb} {folder} (its process {FOLDER.match(folder.name).group(1)} is gone)"  # type: ignore[union-attr]
               for folder in self.folders]
        out += [f"{verb} {shm_sweep.SHM_DIR / owner}: {counted(len(names), 'Fast DDS file')} no process uses"
                for owner, names in self.fast_dds.items()]
        return out

    def without(self, gone: LeftOver) -> LeftOver:
        """What of this is not in ``gone``."""
        return LeftOver([folder for folder in self.folders if folder not in gone.folders],
                        {owner: names for owner, names in self.fast_dds.items() if owner not in gone.fast_dds})


def find(now_s: float | None = None) -> LeftOver:
    """What killed ckdrive processes (and killed Fast DDS participants) left, as of ``now_s``
    (seconds since the epoch; default: now)."""
    now_s = time.time() if now_s is None else now_s
    return LeftOver(left_over_folders(folder_roots()), shm_sweep.left_over(0.0, now_s - MIN_AGE_S))


def remove(found: LeftOver) -> LeftOver:
    """Remove what :func:`find` found; returns what is gone (all of it, unless a file could not
    be removed)."""
    for folder in found.folders:
        shutil.rmtree(folder, ignore_errors=True)
    removed = set(shm_sweep.remove(found.fast_dds))
    return LeftOver([folder for folder in found.folders if not folder.exists()],
                    {owner: names for owner, names in found.fast_dds.items() if set(names) <= removed})


def summary(found: LeftOver, verb: str) -> str:
    """One line: how many folders and Fast DDS files ``verb`` (``removed``, ``would remove``)."""
    files = sum(len(names) for names in found.fast_dds.values())
    if not found.folders and not files:
        return f"nothing left over (Fast DDS files made in the last {MIN_AGE_S:g} s are kept)"
    return f"{verb} {counted(len(found.folders), 'folder')} and {counted(files, 'Fast DDS file')}"
