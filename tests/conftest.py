"""Shared fixtures: a ROS domain of its own for every test session, bag folders in tmp."""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import termios
import time
from collections.abc import Iterator

import pytest

from ck_drive import shm_sweep
from ck_drive.domains import DomainLease


@pytest.fixture(scope="session", autouse=True)
def own_ros_domain():
    """Every test run talks in a domain nobody else holds, on this host only."""
    lease = DomainLease()
    old = {k: os.environ.get(k) for k in lease.env()}
    os.environ.update(lease.env())
    yield lease.domain_id
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    lease.release()


@pytest.fixture(autouse=True)
def no_shared_memory_left():
    """Node processes a test kills on purpose (started by hand, not by the launcher, which sweeps
    after its own) leave Fast DDS files in /dev/shm; the next tests would open their ports."""
    since_s = time.time() - 1.0
    yield
    shm_sweep.sweep(since_s)


@pytest.fixture
def no_user_domain(monkeypatch: pytest.MonkeyPatch) -> None:
    """No ROS_DOMAIN_ID in the environment: a run in this process leases a free domain of its own
    (the session's domain is held by this process, and a run honours ROS_DOMAIN_ID)."""
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)


class Terminal:
    """A pseudo-terminal 80 columns wide, as a user's: a process writes to :attr:`writer` (its
    stderr, say), the test reads what it shows."""

    def __init__(self) -> None:
        self.reader, self.writer = pty.openpty()
        fcntl.ioctl(self.writer, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))

    def hand_over(self) -> None:
        """Close this process's copy of the writing end, once the process writing to it started:
        reading then ends when that process has closed it too."""
        if self.writer >= 0:
            os.close(self.writer)
            self.writer = -1

    def read(self) -> bytes:
        """What the terminal shows next (blocks); b"" once every writer is gone."""
        try:
            return os.read(self.reader, 4096)
        except OSError:  # EIO: no process holds the writing end any more
            return b""

    def read_all(self) -> bytes:
        """Everything it shows until every writer is gone."""
        shown = b""
        while chunk := self.read():
            shown += chunk
        return shown

    def close(self) -> None:
        self.hand_over()
        os.close(self.reader)


@pytest.fixture
def terminal() -> Iterator[Terminal]:
    """A :class:`Terminal`, closed after the test."""
    shown = Terminal()
    yield shown
    shown.close()
