"""A bag that cannot grow (a full disk, here a file-size limit) stops the run on one line, and the
bag is still closed: readable, with its run status and every step written before."""

from __future__ import annotations

import resource
import signal
import subprocess
from pathlib import Path

import pytest
from helpers import CKDRIVE, messages_by_topic, run_env, run_status

FILE_LIMIT_BYTES = 2_000_000
RUN_TIMEOUT_S = 180.0


def _limit_file_size() -> None:
    """In the child: files may not grow past FILE_LIMIT_BYTES (a write beyond fails with EFBIG)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT_BYTES, FILE_LIMIT_BYTES))


@pytest.mark.parametrize("executor", ["direct", "processes"])
def test_a_full_disk_stops_the_run_and_the_bag_is_still_closed(tmp_path: Path, executor: str) -> None:
    bag = tmp_path / "run.mcap"
    done = subprocess.run(
        [CKDRIVE, "run", "reversal_disturbance", "--executor", executor, "--no-progress", "--bag", str(bag)],
        capture_output=True, text=True, timeout=RUN_TIMEOUT_S, env=run_env(), preexec_fn=_limit_file_size,
    )
    assert done.returncode == 1, done.stderr
    assert done.stderr.startswith("error: run failed: ") and done.stderr.count("\n") == 1, done.stderr
    assert "File too large" in done.stderr, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"], "the bag is closed, no .part is left"
    status = run_status(bag)
    assert status["complete"] == "false" and "File too large" in status["write_error"], status
    counts = [len(msgs) for msgs in messages_by_topic(bag).values()]
    assert min(counts) > 1000, "the steps written before are in the bag"
    assert status["steps"] == str(min(counts))
