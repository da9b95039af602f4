"""What every node executable does around its spin: start rclpy from its command line, and end on
SIGINT or SIGTERM with the code a shell gives a process those signals end (130, 143).

rclpy handles SIGINT (``KeyboardInterrupt`` or ``ExternalShutdownException``); SIGTERM raises
:class:`Terminated` in the main thread, so the node closes what it holds (the recorder its bag)
before it exits. The shutdown itself is bounded (:func:`bounded_shutdown`): a process whose ROS
teardown hangs ends itself, and its threads share one CPU meanwhile (:mod:`ck_contract.teardown`).
"""

from __future__ import annotations

import faulthandler
import re
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ck_contract.teardown import one_cpu

SIGINT_CODE, SIGTERM_CODE = 128 + signal.SIGINT, 128 + signal.SIGTERM
SHUTDOWN_LIMIT_S = 10.0
"""Longest a node executable's shutdown (executor, node, rclpy) may take before it ends itself (s)."""


class Terminated(Exception):
    """SIGTERM reached the executable."""


def _raise_terminated(_signum: int, _frame: Any) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one does not cut the shutdown short
    raise Terminated


def init_error(args: list[str] | None) -> str | None:
    """Start rclpy from ``args`` (the executable's command line, ``--ros-args`` …), rclpy handling
    SIGINT only; the reason it cannot (rcl's message without its source locations, e.g. a
    parameter file that does not open), or None when it started."""
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.SIGINT)
    except RCLError as exc:
        return re.sub(r", at [^,]*:\d+", "", str(exc)).removeprefix("failed to initialize rcl: ")
    return None


def raise_if_interrupted(node: Node) -> None:
    """Raise ``ExternalShutdownException`` once rclpy's SIGINT handler has shut ``node``'s context
    down: alone it acts so in a process started with SIGINT ignored (``exe &`` in a script), where
    no ``KeyboardInterrupt`` comes, and the next graph call would fail."""
    if not node.context.ok():
        raise ExternalShutdownException()


def raise_on_sigterm() -> None:
    """From now on SIGTERM raises :class:`Terminated` (once: later ones are ignored, so they do not
    cut short the shutdown it starts)."""
    signal.signal(signal.SIGTERM, _raise_terminated)


@contextmanager
def bounded_shutdown(limit_s: float = SHUTDOWN_LIMIT_S) -> Iterator[None]:
    """Within the block, the process's threads share one CPU (:func:`ck_contract.teardown.one_cpu`),
    and a process still there after ``limit_s`` writes "Timeout" and every thread's stack to
    stderr and exits 1 (``faulthandler``: a C watchdog thread, which runs even while the main
    thread is stuck in C code holding the GIL, where no signal handler runs)."""
    faulthandler.dump_traceback_later(limit_s, exit=True)
    try:
        with one_cpu():
            yield
    finally:
        faulthandler.cancel_dump_traceback_later()
