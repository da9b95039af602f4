"""Shared fixtures: a ROS domain of its own for every test session, bag folders in tmp."""

from __future__ import annotations

import os
import time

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
