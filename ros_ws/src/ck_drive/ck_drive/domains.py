"""A ROS domain of its own for every run: concurrent runs and tests never hear each other.

A run holds an exclusive lock on ``<tmp>/ckdrive-domains/<id>.lock`` for as long as it uses
domain ``id``; discovery is limited to this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

from ck_contract.errors import CkDriveError

DOMAIN_RANGE = range(1, 102)  # 0-101: the ids that map to safe UDP ports on Linux


class DomainLease:
    """An exclusively held ROS_DOMAIN_ID; release() (or process exit) frees it."""

    def __init__(self) -> None:
        folder = Path(tempfile.gettempdir()) / "ckdrive-domains"
        folder.mkdir(exist_ok=True)
        ids = list(DOMAIN_RANGE)
        random.shuffle(ids)
        for domain_id in ids:
            fd = os.open(folder / f"{domain_id}.lock", os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self.domain_id = domain_id
            self._fd: int | None = fd
            return
        raise CkDriveError(f"no free ROS domain among {DOMAIN_RANGE.start}-{DOMAIN_RANGE.stop - 1}")

    def env(self) -> dict[str, str]:
        """Environment variables that put a process into this run's domain, host only."""
        return {"ROS_DOMAIN_ID": str(self.domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

    def release(self) -> None:
        """Free the domain."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
