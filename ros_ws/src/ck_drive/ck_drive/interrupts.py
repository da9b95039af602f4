"""SIGINT and SIGTERM end a run the way a failure does: the bag is closed and says why."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ck_contract.errors import CkDriveError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(CkDriveError):
    """The launcher received SIGINT or SIGTERM (``signum``; None where a thread was told to stop
    because the launcher was)."""

    def __init__(self, message: str, signum: int | None = None) -> None:
        super().__init__(message)
        self.signum = signum


def signal_exit_code(exc: BaseException | None) -> int | None:
    """128 + the signal that interrupted ``exc`` (it, or an exception it was raised from), the code
    a shell reports for a process a signal ended; None when no signal did."""
    while exc is not None:
        if isinstance(exc, RunInterrupted) and exc.signum is not None:
            return 128 + exc.signum
        exc = exc.__cause__
    return None


@contextmanager
def interrupts_raise() -> Iterator[None]:
    """Turn SIGINT/SIGTERM into :class:`RunInterrupted` while the block runs.

    The first signal raises; later ones are ignored until the block exits, so closing the bag
    and stopping node processes is not itself interrupted. A signal the process ignores when the
    block starts stays ignored (a study's worker leaves Ctrl-C to the study, as ``nohup`` leaves
    SIGHUP). Outside the main thread (where Python cannot install handlers) the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, _frame: Any) -> None:
        for s in old:
            signal.signal(s, signal.SIG_IGN)
        raise RunInterrupted(f"interrupted by {signal.Signals(signum).name}", signum)

    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
