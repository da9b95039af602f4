"""Where a study's runs execute: a local process pool, or a Dask distributed cluster.

Both call :func:`ck_analysis.study.worker.run_case` in long-lived worker processes that import
the simulation once and run case after case (no interpreter start per run), and yield each row
as its run finishes, in whatever order that is.

- :func:`local_rows`: a :class:`concurrent.futures.ProcessPoolExecutor` of ``workers``
  processes started by a fork server that has imported the worker module already.
- :func:`dask_rows`: a ``distributed.Client`` connected to the scheduler at ``address``
  (``tcp://HOST:8786``, as ``dask scheduler`` prints it); the workers must have ckdrive
  installed. One task per run, keyed ``ckdrive-study-<hash>``.

A run that kills its worker on Dask (the scheduler gives up on the task, ``KilledWorker``) is a
row with the reason. A scheduler that has no worker left holds the runs not finished until one
joins; the study says so on stderr once per such spell (checked every
:data:`DASK_WORKER_CHECK_S`). An address where nothing listens is refused at once, before
Dask's connect timeout. A local worker that dies breaks the pool, and which run killed it is not
known: the study stops with :class:`CkDriveError`, the runs not finished get no row, and starting
the study again runs them. Any other failure of the engine stops the study the same way.
Closing the generator early (an interrupt) starts no other run: the local pool is handed a run
only when a worker is free, and Dask's tasks not yet started are cancelled.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import queue
import socket
import sys
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from ck_analysis.study.spec import Case
from ck_analysis.study.worker import identity, ignore_interrupts, ready_pid, run_case
from ck_contract.errors import CkDriveError
from ck_contract.wording import counted

if TYPE_CHECKING:
    from distributed import Client

WORKER_MODULE = "ck_analysis.study.worker"
DASK_CONNECT_TIMEOUT_S = 30.0
DASK_PROBE_TIMEOUT_S = 5.0
"""How long the TCP probe before the Dask connect waits for the scheduler's host (s); a host that
refuses, or a name that does not resolve, is refused at once, one that does not answer is left
to Dask's own connect timeout."""
DASK_WORKER_CHECK_S = 10.0
"""How often a study waiting on Dask asks the scheduler whether it still has a worker (s)."""
_RESUME = "the runs not finished have no row: start the study again to run them"


def failed_row(case: Case, reason: str) -> dict[str, Any]:
    """The row of a run that returned no row of its own (it killed its workers)."""
    return {**identity(case), "complete": False, "reason": reason, "bag": ""}


WARM_ROUNDS = 20  # rounds of ready_pid tasks before a pool counts as started whatever it shows


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[None]:
    """SIGINT held back while the local pool starts, and handed to the handler in place after.

    A Ctrl-C reaches every process of the terminal's process group. Before they are up, the fork
    server (still importing the worker module) and a worker (still reading its start-up data, which
    the study frees as it exits) would die of it with a traceback, after the study's own one-line
    message. So the fork server starts with SIGINT ignored (a disposition an exec keeps, and its
    workers inherit; a Ctrl-C in the few milliseconds of that start is lost), and until the workers
    are up a SIGINT is only noted, whichever thread receives it."""
    import signal
    import threading
    from multiprocessing import forkserver

    if threading.current_thread() is not threading.main_thread():  # only it may change signal handling
        forkserver.ensure_running()
        yield
        return
    noted: list[int] = []

    def note(signum: int, _frame: object) -> None:
        noted.append(signum)

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
        signal.signal(signal.SIGINT, note)
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if noted:  # what the handler in place does with it (the command line's raises, naming the signal)
        if callable(previous):
            previous(signal.SIGINT, None)
        elif previous is signal.SIG_DFL:
            raise KeyboardInterrupt


def _start(pool: ProcessPoolExecutor, workers: int) -> None:
    """Start every worker of ``pool`` (the pool starts one per task handed out while none is idle)
    and wait until each has run a task (:func:`ck_analysis.study.worker.ready_pid`)."""
    seen: set[int] = set()
    for _ in range(WARM_ROUNDS):
        try:
            seen |= {future.result() for future in [pool.submit(ready_pid) for _ in range(workers)]}
        except BrokenProcessPool as exc:
            raise CkDriveError(f"a worker process died at its start ({exc}); {_RESUME}") from None
        if len(seen) >= workers:
            return


def local_rows(cases: Sequence[Case], bag_folder: str | None, workers: int) -> Iterator[dict[str, Any]]:
    """Rows of ``cases`` run in a pool of ``workers`` warm processes on this machine."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([WORKER_MODULE])
    pool: ProcessPoolExecutor | None = None
    waiting = iter(cases)
    running: set[Future[dict[str, Any]]] = set()

    def hand_out() -> None:
        """Give each idle worker its next run: only ``workers`` runs are ever handed out, since the
        pool starts every run in its call queue, whatever happens to the study meanwhile."""
        assert pool is not None
        for case in itertools.islice(waiting, workers - len(running)):
            running.add(pool.submit(run_case, case, bag_folder))

    try:
        with _interrupts_deferred():  # a SIGINT held back meanwhile is raised on leaving: the pool is shut down
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=ignore_interrupts)
            _start(pool, workers)
        hand_out()
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                running.discard(future)
                try:
                    row = future.result()
                except BrokenProcessPool as exc:
                    raise CkDriveError(f"a worker process died ({exc}); {_RESUME}") from None
                yield row
            hand_out()
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def connect(address: str) -> Client:
    """A Dask client of the scheduler at ``address``; :class:`CkDriveError` naming it when it cannot connect."""
    from distributed import Client
    from distributed.comm import parse_address, parse_host_port

    allowed = "allowed: the address of a running Dask scheduler, e.g. tcp://HOST:8786"
    try:
        if "://" not in address:
            raise ValueError(address)  # Dask would take it as tcp://, the docs ask for the scheme
        scheme, location = parse_address(address)
        endpoint = parse_host_port(location) if scheme in ("tcp", "tls") else None  # the port too: no default
    except ValueError:
        raise CkDriveError(f"scheduler {address!r}: not an address (SCHEME://HOST:PORT, the port a number); "
                           f"{allowed}") from None
    if not location:
        raise CkDriveError(f"scheduler {address!r}: not an address; {allowed}")
    if endpoint is not None:
        try:
            socket.create_connection(endpoint, timeout=DASK_PROBE_TIMEOUT_S).close()
        except (ConnectionRefusedError, socket.gaierror) as exc:
            why = "nothing listens there (connection refused)" if isinstance(exc, ConnectionRefusedError) else \
                f"the host name does not resolve ({exc.strerror})"
            raise CkDriveError(f"scheduler {address!r}: cannot connect: {why}; {allowed}") from None
        except OSError:
            pass  # no answer in time, or no route: Dask's own connect says what it finds
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise CkDriveError(f"scheduler {address!r}: cannot connect: {exc}; {allowed}") from None


def worker_count(client: Client) -> int:
    """How many workers the scheduler of ``client`` has now."""
    return len(client.scheduler_info().get("workers") or {})


def _say_workers(client: Client, left: int, said: bool) -> bool:
    """Say on stderr that the scheduler of ``client`` has no worker for the ``left`` runs not
    finished, or, once ``said``, that workers joined; returns whether it has none now."""
    workers = worker_count(client)
    if not workers and not said:
        runs = "run not finished waits" if left == 1 else "runs not finished wait"
        print(f"study: the Dask scheduler {client.scheduler.address} has no worker; the {left} {runs} "
              "for one (Ctrl-C stops the study, the finished runs keep their rows)", file=sys.stderr, flush=True)
    elif workers and said:
        print(f"study: {counted(workers, 'worker')} joined the Dask scheduler {client.scheduler.address}; "
              "the study goes on", file=sys.stderr, flush=True)
    return not workers


def dask_rows(cases: Sequence[Case], bag_folder: str | None, client: Client) -> Iterator[dict[str, Any]]:
    """Rows of ``cases`` run on the Dask cluster of ``client`` (:func:`connect`)."""
    from distributed import KilledWorker

    futures = []
    finished: queue.SimpleQueue[Any] = queue.SimpleQueue()
    try:
        futures = client.map(run_case, list(cases), bag_folder=bag_folder,
                             key=[f"ckdrive-study-{case.hash}" for case in cases])
        by_key = {future.key: case for future, case in zip(futures, cases, strict=True)}
        for future in futures:
            future.add_done_callback(finished.put)
        said = False  # that the scheduler has no worker
        for left in range(len(futures), 0, -1):
            future = None
            while future is None:
                with contextlib.suppress(queue.Empty):
                    future = finished.get(timeout=DASK_WORKER_CHECK_S)
                if future is None or said:
                    said = _say_workers(client, left, said)
            try:
                row = future.result()
            except KilledWorker as exc:  # the run killed every worker that took it
                row = failed_row(by_key[future.key], f"the run killed its Dask workers: {exc}")
            except Exception as exc:
                raise CkDriveError(f"Dask task {future.key}: {type(exc).__name__}: {exc}; {_RESUME}") from None
            yield row
    finally:
        if futures:
            client.cancel(futures)
