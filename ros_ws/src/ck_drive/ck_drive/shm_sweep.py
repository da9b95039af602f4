"""The Fast DDS shared-memory files that node processes which did not end cleanly leave in
``/dev/shm``, and their removal.

Fast DDS's shared-memory transport keeps, per participant, a segment (``fastrtps_<id>`` and its
``_el`` lock file) and, per port, a ring (``fastrtps_port<N>``, its ``_el``/``_sl`` lock files and
the named semaphore ``sem.fastrtps_port<N>_mutex``). A participant that ends cleanly removes what
no other process still uses; one that is killed (SIGKILL, or a stop past its grace) leaves them
all, and later participants open the same port numbers again (the low ports 7000-7005 appeared
for runs in different domains alike). A segment or port is left over when no process maps any of
its files or holds one open: Fast DDS maps segments and rings while it uses them and keeps their
lock files open, so ``/proc/<pid>/maps`` and ``/proc/<pid>/fd`` show every live user (of the
processes this user may read: the files of other users are theirs, and the sweep skips them). A port's semaphore is open
only while the port is locked, so it is judged with its port, never alone.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

SHM_DIR = Path("/dev/shm")
FAST_DDS_FILE = re.compile(r"^(?:sem\.)?(fastrtps_(?:port\d+|[0-9a-z]{16}))(?:_el|_sl|_mutex)?$")
"""The names Fast DDS's shared-memory transport gives its files; group 1 is the segment or port
the file belongs to."""


def files_in_use(shm_dir: Path = SHM_DIR) -> set[str]:
    """Names of the files in ``shm_dir`` that a process this user can read maps or holds open."""
    prefix = f"{shm_dir}/"
    used: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            maps = (proc / "maps").read_text(encoding="utf-8", errors="replace")
            fds = [os.readlink(fd) for fd in (proc / "fd").iterdir()]
        except OSError:  # gone meanwhile, or not this user's to read
            continue
        used.update(line.split(prefix, 1)[1].split()[0] for line in maps.splitlines() if prefix in line)
        used.update(target[len(prefix):] for target in fds if target.startswith(prefix))
    return used


def left_over(made_from_s: float, made_before_s: float = math.inf, shm_dir: Path = SHM_DIR) -> dict[str, list[str]]:
    """The Fast DDS segments and ports of ``shm_dir`` that this user owns, that no process uses
    any more (none of their files mapped or open: a port's semaphore is opened only while it is
    locked, so it goes with its port), and whose files were made (ctime, seconds since the epoch)
    one at or after ``made_from_s`` and all before ``made_before_s``: segment or port -> the
    names of its files, sorted."""
    uid = os.getuid()
    owners: dict[str, list[str]] = {}
    made: dict[str, list[float]] = {}
    try:
        entries = list(os.scandir(shm_dir))
    except OSError:
        return {}
    for entry in entries:
        match = FAST_DDS_FILE.match(entry.name)
        try:
            stat = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if match and stat.st_uid == uid:
            owners.setdefault(match.group(1), []).append(entry.name)
            made.setdefault(match.group(1), []).append(stat.st_ctime)
    chosen = [owner for owner, times in made.items() if made_from_s <= max(times) < made_before_s]
    if not chosen:
        return {}
    used = files_in_use(shm_dir)
    return {owner: sorted(owners[owner]) for owner in sorted(chosen)
            if not any(name in used for name in owners[owner])}


def remove(groups: dict[str, list[str]], shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove the files of ``groups`` (:func:`left_over`) from ``shm_dir``; returns the names of
    those removed, sorted."""
    removed = []
    for names in groups.values():
        for name in names:
            try:
                (shm_dir / name).unlink()
            except OSError:
                continue
            removed.append(name)
    return sorted(removed)


def sweep(since_s: float, shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove the Fast DDS segments and ports of ``shm_dir`` that no process uses any more and
    one of whose files was made at or after ``since_s`` (what a run's own processes made:
    :func:`left_over`); returns the names of the files removed, sorted."""
    return remove(left_over(since_s, shm_dir=shm_dir), shm_dir)
