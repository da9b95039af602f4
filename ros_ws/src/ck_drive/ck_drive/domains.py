"""The ROS domain of a run: the user's ``ROS_DOMAIN_ID`` when set, else one leased for the run.

A run holds an exclusive lock on ``/tmp/ckdrive-domains/<id>.lock`` for as long as it uses
domain ``id``, whether it chose the domain or the user did, so concurrent runs never hear each
other. The folder is fixed, not ``TMPDIR``: every run on the host, whatever its environment,
sees every lease (the DDS ports of a domain are the host's, not a user's). Discovery is limited
to this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the user set the range.
"""

from __future__ import annotations

import fcntl
import os
import random
import stat
from collections.abc import Mapping
from pathlib import Path

from ck_contract.errors import CkDriveError

DOMAIN_RANGE = range(1, 102)
"""Domains a run leases: 1-101, the ids that map to safe UDP ports on Linux (0 is left to the user)."""
USER_DOMAIN_RANGE = range(0, 233)
"""Domains the user may ask for with ROS_DOMAIN_ID: 0-232, the range ROS 2 allows."""
LOCK_DIR = Path("/tmp/ckdrive-domains")
"""Where the leases live: one place for every run on the host, whatever its TMPDIR."""


class DomainBusy(CkDriveError):
    """The domain the user asked for is held by another run."""


def _lock_folder(folder: Path) -> Path:
    """``folder``, created world-writable and sticky (like /tmp) so every user's runs share it."""
    try:
        folder.mkdir(mode=0o1777, exist_ok=True)
        if folder.stat().st_uid == os.geteuid():
            folder.chmod(0o1777)  # mkdir's mode is reduced by the umask
    except OSError as exc:
        raise CkDriveError(f"ROS domain lock folder {str(folder)!r}: {exc.strerror or exc}") from None
    return folder


def _try_lock(folder: Path, domain_id: int) -> int | None:
    """An fd holding the exclusive lock of ``domain_id``, or None when another process holds it.

    The lock file is created readable and writable by all (a lock needs only an open fd, so a
    file made by another user is opened read-only); it holds the pid of its last holder.
    """
    path = folder / f"{domain_id}.lock"
    try:
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        if os.fstat(fd).st_uid == os.geteuid():
            os.fchmod(fd, 0o666)
    except PermissionError:
        fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    if os.fstat(fd).st_mode & stat.S_IWUSR and os.access(path, os.W_OK):
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _holder(folder: Path, domain_id: int) -> str:
    """' (pid N)' of the process that last took the lock of ``domain_id``, when it says so."""
    try:
        pid = (folder / f"{domain_id}.lock").read_text(encoding="utf-8").strip()
    except OSError:
        return ""
    return f" (pid {pid})" if pid.isdigit() else ""


def requested_domain(environ: Mapping[str, str]) -> int | None:
    """The domain the user set in ``ROS_DOMAIN_ID``; None when it is unset or empty.

    Raises CkDriveError naming the variable when it is not an integer in 0-232.
    """
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return None
    if not text.isdigit() or int(text) not in USER_DOMAIN_RANGE:
        raise CkDriveError(
            f"ROS_DOMAIN_ID={text!r}; allowed: an integer {USER_DOMAIN_RANGE.start}-{USER_DOMAIN_RANGE.stop - 1}, "
            "or unset (the run leases a free domain)"
        )
    return int(text)


class DomainLease:
    """An exclusively held ROS domain; release() (or process exit) frees it.

    ``domain_id`` given: that domain, or :class:`DomainBusy` when another run holds it; else a
    free one of :data:`DOMAIN_RANGE`. ``user_chosen`` says which.
    """

    def __init__(self, domain_id: int | None = None, folder: Path = LOCK_DIR,
                 environ: Mapping[str, str] | None = None) -> None:
        folder = _lock_folder(folder)
        env = os.environ if environ is None else environ
        self._range = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "") if domain_id is not None else ""
        self.user_chosen = domain_id is not None
        if domain_id is not None:
            fd = _try_lock(folder, domain_id)
            if fd is None:
                raise DomainBusy(
                    f"ROS_DOMAIN_ID={domain_id}: domain {domain_id} is held by another ckdrive run"
                    f"{_holder(folder, domain_id)}; allowed: a domain no run holds, or ROS_DOMAIN_ID unset "
                    "(the run leases a free one)"
                )
            self.domain_id, self._fd = domain_id, fd
            return
        ids = list(DOMAIN_RANGE)
        random.shuffle(ids)
        for candidate in ids:
            fd = _try_lock(folder, candidate)
            if fd is not None:
                self.domain_id, self._fd = candidate, fd
                return
        raise CkDriveError(f"no free ROS domain among {DOMAIN_RANGE.start}-{DOMAIN_RANGE.stop - 1}")

    @classmethod
    def for_environment(cls, environ: Mapping[str, str] | None = None) -> DomainLease:
        """The lease of a run started with ``environ`` (default: this process's environment):
        its ``ROS_DOMAIN_ID`` when set, else a free domain."""
        env = os.environ if environ is None else environ
        return cls(requested_domain(env), environ=env)

    def env(self) -> dict[str, str]:
        """Environment variables that put a process into this run's domain (host only, unless the
        user chose the domain and a discovery range)."""
        return {"ROS_DOMAIN_ID": str(self.domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": self._range or "LOCALHOST"}

    def release(self) -> None:
        """Free the domain."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
