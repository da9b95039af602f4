"""The log folder rcl needs: kept when the environment names one, a temporary one when it does not."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ck_contract.log_dir import LOCATING_ENVS, LOG_DIR_ENV, use_log_dir


def _clear(monkeypatch: pytest.MonkeyPatch) -> None:
    """Unset every locating variable; set first, so the test's end restores each as it was."""
    for name in LOCATING_ENVS:
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)


@pytest.mark.parametrize("named", LOCATING_ENVS)
def test_a_folder_the_environment_names_is_kept(monkeypatch: pytest.MonkeyPatch, named: str) -> None:
    _clear(monkeypatch)
    monkeypatch.setenv(named, "/somewhere")
    assert use_log_dir() is None
    assert os.environ.get(LOG_DIR_ENV) == ("/somewhere" if named == LOG_DIR_ENV else None)


def test_without_home_the_logs_go_to_the_temporary_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _clear(monkeypatch)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr("tempfile.tempdir", None)  # gettempdir() reads TMPDIR again
    folder = str(tmp_path / f"ros_log_{os.getuid()}")
    assert use_log_dir() == folder
    assert os.environ[LOG_DIR_ENV] == folder
