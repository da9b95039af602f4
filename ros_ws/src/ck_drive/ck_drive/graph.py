"""The two ROS executors: ``composed`` (every node in this process, one executor) and
``processes`` (one OS process per model node, started from the installed executables).

Both host the recorder node in this process, run the start barrier and the lockstep, and stop
the whole run at the first failure, naming the node and the topics that went quiet.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from ck_contract import params as params_mod
from ck_contract import topics as t
from ck_contract import transport, wiring
from ck_contract.errors import CkDriveError
from ck_contract.lockstep_node import READY_TOPIC, LockstepNode, NodeFailure, failed_waiting
from ck_contract.log_dir import use_log_dir
from ck_contract.teardown import one_cpu
from ck_contract.topics import NAMESPACE, resolved
from ck_drive import shm_sweep
from ck_drive.bag_writer import BagWriter
from ck_drive.domains import DomainLease
from ck_drive.interrupts import RunInterrupted
from ck_drive.launch_file import executable_path, launch_plan
from ck_drive.leftovers import temporary_folder
from ck_drive.progress import Progress
from ck_drive.recorder_node import RecorderNode
from ck_drive.run_spec import RunSpec

CHECK_EVERY_S = 0.05
STOP_GRACE_S = 3.0
RECORDER_NICE = 10
"""Nice levels the recorder's threads run below the launcher in ``processes``: it is off the
lockstep's critical path, and the plant's window (``RECORDER_WINDOW_STEPS``) bounds its lag."""



@contextmanager
def ros_context(lease: DomainLease, params_path: Path) -> Iterator[Context]:
    """An rclpy context in the run's domain with the run's parameter file for every node; the
    process environment is as before once it is shut down."""
    saved = {name: os.environ.get(name) for name in lease.env()}
    os.environ.update(lease.env())
    transport.use_graph_profiles()
    use_log_dir()
    context = Context()
    rclpy.init(context=context, domain_id=lease.domain_id, signal_handler_options=SignalHandlerOptions.NO,
               args=["--ros-args", "--params-file", str(params_path)])
    try:
        yield context
    finally:
        with one_cpu():  # a node not destroyed yet takes the DDS participant with it here
            rclpy.try_shutdown(context=context)
            context.destroy()  # the DDS participant goes now, not at interpreter exit
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


WAITING_REPORT_S = 10.0
"""While a run with outside nodes has not started, the launcher says what it waits for this often (s)."""


class GraphRun:
    """State shared by both ROS executors: lease, parameter file, recorder, progress."""

    def __init__(self, spec: RunSpec, writer: BagWriter, progress: Progress) -> None:
        self.spec = spec
        self.writer = writer
        self.progress = progress
        self._own_lease = spec.lease is None
        self.lease = DomainLease.for_environment() if spec.lease is None else spec.lease
        self.tmp = temporary_folder("run")
        self.params_path = Path(self.tmp.name) / "params.yaml"
        self.params_path.write_text(params_mod.params_to_yaml(spec.params), encoding="utf-8")
        self.timeout_s = float(spec.params["lockstep.timeout_s"])
        self.start_timeout_s = float(spec.params["lockstep.start_timeout_s"])
        self.started = time.monotonic()
        """The start timeout counts from here, before any node process starts (theirs count from their
        own start), so the launcher is the first to name what never appeared."""
        self.stop = threading.Event()

    def ask_for_outside_nodes(self) -> None:
        """Tell on stderr what each outside node (``--external``) must do to join the run."""
        for role in self.spec.external:
            print(outside_node_instructions(role, self.lease.env(), self.start_timeout_s, self.params_path),
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        """Free the domain (unless the caller holds it) and the temporary files."""
        if self._own_lease:
            self.lease.release()
        self.tmp.cleanup()

    def spin(self, executor: EventsExecutor, recorder: RecorderNode, nodes: list[LockstepNode],
             check: Callable[[], None]) -> int:
        """Spin until the recorder holds every step; returns the number of complete steps.

        On a failure the recorder first takes in what is still in flight (:func:`drain`), so
        the bag holds every step completed before it.
        """
        try:
            return self._spin(executor, recorder, nodes, check)
        except (CkDriveError, KeyboardInterrupt):
            drain(executor, recorder)
            raise

    def _spin(self, executor: EventsExecutor, recorder: RecorderNode, nodes: list[LockstepNode],
              check: Callable[[], None]) -> int:
        last_check = 0.0
        last_count = -1
        last_progress = time.monotonic()
        last_waiting_report = self.started
        while not recorder.done:
            executor.spin_once(timeout_sec=CHECK_EVERY_S)
            now = time.monotonic()
            if now - last_check < CHECK_EVERY_S:
                continue
            last_check = now
            if self.stop.is_set():
                raise RunInterrupted("the launcher was interrupted")
            recorder.announce_when_matched()
            recorder.check()
            for node in nodes:
                node.housekeeping()
            check()
            done = recorder.steps_complete()
            self.progress.update(done)
            if done != last_count:
                last_count, last_progress = done, now
            elif not done and now - self.started > self.start_timeout_s:
                raise CkDriveError(never_started(recorder, self.spec.external, self.start_timeout_s))
            elif not done and self.spec.external and now - last_waiting_report >= WAITING_REPORT_S:
                last_waiting_report = now
                print(f"still waiting, {now - self.started:.0f} s of lockstep.start_timeout_s = "
                      f"{self.start_timeout_s:g} s: {still_waiting(recorder, self.spec.external)}",
                      file=sys.stderr, flush=True)
            elif done and now - last_progress > self.timeout_s + 2.0:
                raise CkDriveError(f"the run stalled: no step completed for {now - last_progress:.1f} s; "
                                   f"quiet topics: {recorder.quiet_topics()}")
        return recorder.steps_complete()


def _absent_and_unmatched(recorder: RecorderNode, external: tuple[str, ...]) -> tuple[list[str], list[str], str]:
    """The outside nodes not in the graph, the other nodes not in it, and the topics without a
    matched writer (``''`` when every topic has one)."""
    present = {name for name, ns in recorder.get_node_names_and_namespaces() if ns == recorder.get_namespace()}
    roles = (*external, *(r for r in wiring.MODEL_NODES if r not in external))
    absent = [role for role in roles if role not in present]
    missing = recorder.unmatched_topics()
    detail = f"topics without a writer: {', '.join(missing)}" if missing else ""
    return [r for r in absent if r in external], [r for r in absent if r not in external], detail


def still_waiting(recorder: RecorderNode, external: tuple[str, ...]) -> str:
    """What the start of a run with outside nodes still waits for, in one line."""
    outside, others, detail = _absent_and_unmatched(recorder, external)
    said = [f"the outside node {', '.join(repr(r) for r in outside)} is not in {recorder.get_namespace()!r} yet"
            if outside else "", detail, f"nodes not in the graph: {', '.join(others)}" if others else ""]
    return "; ".join(part for part in said if part) or "step 0 (every node and writer is there)"


def never_started(recorder: RecorderNode, external: tuple[str, ...], start_timeout_s: float) -> str:
    """Why no step completed within the start timeout: the nodes absent from the graph (an outside
    node first) and the topics without a writer."""
    outside, others, detail = _absent_and_unmatched(recorder, external)
    head = (f"the outside node {', '.join(repr(r) for r in outside)} never appeared in "
            f"{recorder.get_namespace()!r}" if outside else "no step completed")
    detail = f"; {detail}" if detail else ""
    detail += f"; nodes not in the graph: {', '.join(others)}" if others else ""
    return f"{head} within lockstep.start_timeout_s = {start_timeout_s:g} s{detail}"


def drain(executor: EventsExecutor, recorder: RecorderNode, quiet_s: float = 0.3, limit_s: float = 2.0) -> None:
    """Spin the recorder until no message arrived for ``quiet_s`` (at most ``limit_s``)."""
    deadline = time.monotonic() + limit_s
    last = sum(recorder.counts.values())
    last_change = time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - last_change < quiet_s:
        executor.spin_once(timeout_sec=0.02)
        total = sum(recorder.counts.values())
        if total != last:
            last, last_change = total, time.monotonic()


def model_node_classes() -> dict[str, type[LockstepNode]]:
    """The node class of each of the five model roles, in start order."""
    from ck_dob_pkg.dob_node import DobNode
    from ck_master_ctrl_pkg.master_node import MasterNode
    from ck_plant_pkg.injector_node import InjectorNode
    from ck_plant_pkg.plant_node import PlantNode
    from ck_slave_force_pkg.slave_node import SlaveNode

    return {t.PLANT_NODE: PlantNode, t.INJECTOR_NODE: InjectorNode, t.DOB_NODE: DobNode, t.MASTER_NODE: MasterNode,
            t.SLAVE_NODE: SlaveNode}


def model_nodes(external: Sequence[str] = (), **node_kwargs: Any) -> list[LockstepNode]:
    """The model nodes of the graph but the ``external`` roles (started outside the run)."""
    return [cls(**node_kwargs) for role, cls in model_node_classes().items() if role not in external]


def run_composed(
    spec: RunSpec, writer: BagWriter, progress: Progress,
    make_nodes: Callable[..., list[LockstepNode]] = model_nodes,
) -> int:
    """The model nodes (``make_nodes``, given the roles of ``spec.external`` to leave out) and the
    recorder in this process on one EventsExecutor; returns the steps completed."""
    run = GraphRun(spec, writer, progress)
    try:
        run.ask_for_outside_nodes()
        with ros_context(run.lease, run.params_path) as context:
            kw = {"context": context, "namespace": NAMESPACE}
            recorder = RecorderNode(writer, **kw)
            nodes = make_nodes(external=spec.external, **kw)
            executor = EventsExecutor(context=context)
            for n in [recorder, *nodes]:
                executor.add_node(n)
            try:
                return run.spin(executor, recorder, nodes, lambda: None)
            finally:
                with one_cpu():  # the last node takes the DDS participant with it
                    executor.shutdown()
                    for n in [recorder, *nodes]:
                        n.destroy_node()
    finally:
        run.close()


def lower_thread_priority(increment: int) -> None:
    """Lower the scheduling priority of the calling thread, and of the threads it starts from now
    on, by ``increment`` nice levels (Linux: the nice value is per thread)."""
    tid = threading.get_native_id()
    os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + increment))


def run_in_thread(work: Callable[[], int], stop: threading.Event) -> int:
    """``work()`` in a thread of its own while this thread waits, ready for signals.

    An exception raised here while waiting (:class:`RunInterrupted` from a signal) sets ``stop``,
    which ``work`` must heed, and is raised once ``work`` has ended; what ``work`` raises is
    raised here.
    """
    outcome: list[tuple[bool, Any]] = []

    def target() -> None:
        try:
            outcome.append((True, work()))
        except BaseException as exc:  # handed to the waiting thread, raised there
            outcome.append((False, exc))

    thread = threading.Thread(target=target, name="ckdrive-recorder")
    thread.start()
    try:
        while thread.is_alive():
            thread.join(CHECK_EVERY_S)
    except BaseException:
        stop.set()
        thread.join()
        raise
    done, value = outcome[0]
    if not done:
        raise value
    return value


def install_env(install_base: Path) -> dict[str, str]:
    """What sourcing a colcon install's setup script sets for Python nodes: every package's
    site-packages on PYTHONPATH and the install prefixes on AMENT_PREFIX_PATH."""
    prefixes = sorted(p for p in Path(install_base).iterdir() if (p / "share").is_dir())
    site = [str(q) for p in prefixes for q in sorted((p / "lib").glob("python3*/site-packages"))]
    old_path = os.environ.get("PYTHONPATH", "")
    old_ament = os.environ.get("AMENT_PREFIX_PATH", "")
    return {
        "PYTHONPATH": os.pathsep.join([*site, *([old_path] if old_path else [])]),
        "AMENT_PREFIX_PATH": os.pathsep.join([*map(str, prefixes), *([old_ament] if old_ament else [])]),
    }


def die_with_parent() -> None:
    """In the child: receive SIGTERM when the launcher dies, so no node outlives its run."""
    import ctypes

    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    os.setpgrp()


def describe_exit(code: int) -> str:
    """'exited with code 1' or 'was killed by SIGKILL'."""
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"exited with code {code}"


def _log_lines(log_path: Path) -> list[str]:
    """The lines a node process wrote, stripped; none when its log cannot be read."""
    try:
        return [line.strip() for line in log_path.read_text(encoding="utf-8", errors="replace").splitlines()]
    except OSError:
        return []


def reported_error(log_path: Path) -> str:
    """The node's own last 'error:' line, if it wrote one."""
    errors = [line for line in _log_lines(log_path) if line.startswith("error:")]
    return errors[-1][len("error:"):].strip() if errors else ""


def last_error_line(log_path: Path) -> str:
    """The node's own last 'error:' line; else its last line that is not an rclpy INFO log (an
    uncaught exception's), if any."""
    return reported_error(log_path) or next(
        (line for line in reversed(_log_lines(log_path)) if line and not line.startswith("[INFO]")), "")


def outside_node_instructions(role: str, environment: Mapping[str, str], start_timeout_s: float,
                              params_path: Path) -> str:
    """What an outside node must do to take ``role``'s place in the run (docs/contract.md): the
    ``environment`` that puts it in the run's domain (:meth:`DomainLease.env`), its topics, and the
    run's parameter file, scenario included, which the shipped node of the role takes as it is."""
    reads = ", ".join(resolved(name) + (f" (step k-{lag})" if lag else " (step k)")
                      for name, lag in wiring.INPUTS[role])
    writes = ", ".join(resolved(name) for name in wiring.OUTPUTS[role])
    start_with = " ".join(f"{name}={value}" for name, value in environment.items())
    return (f"waiting for the outside node {role!r}: start it as node {role!r} in namespace {NAMESPACE!r}, "
            f"with {start_with}; it reads {reads}; it publishes {writes}, each stamped t_k; once matched "
            f"it publishes '{role}' on {NAMESPACE}/{READY_TOPIC} (docs/contract.md); "
            f"the run's parameters, scenario included, are in {str(params_path)!r} (the shipped node: "
            f"{role}_node --ros-args -r __ns:={NAMESPACE} --params-file {params_path}); "
            f"the run waits lockstep.start_timeout_s = {start_timeout_s:g} s")


SHM_CLOCK_SLACK_S = 1.0
"""The files a run sweeps are those made from this long before it started on (s): the kernel
stamps a file with a coarser clock than ``time.time``."""


def run_processes(spec: RunSpec, writer: BagWriter, progress: Progress) -> int:
    """One OS process per model node (as the launch file lists them), recorder here; returns steps completed."""
    run = GraphRun(spec, writer, progress)
    children: dict[str, subprocess.Popen[bytes]] = {}
    logs: dict[str, Path] = {}
    since_s = time.time() - SHM_CLOCK_SLACK_S
    try:
        plan = launch_plan(spec.params, spec.external, spec.launch_file, run.params_path, spec.bag_path)
        env = {**os.environ, **run.lease.env()}
        if os.environ.get("CKDRIVE_INSTALL_BASE"):
            env.update(install_env(Path(os.environ["CKDRIVE_INSTALL_BASE"])))
        run.ask_for_outside_nodes()
        for node in plan:
            logs[node.name] = Path(run.tmp.name) / f"{node.name}.log"
            with open(logs[node.name], "wb") as log:
                children[node.name] = subprocess.Popen(
                    [str(executable_path(node.package, node.executable)), *node.ros_args()],
                    env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                    preexec_fn=die_with_parent,
                )

        def check() -> None:
            # A stopped node is named first: the others only wait for it (and time out).
            for role, child in children.items():
                if child.poll() is None and is_stopped(child.pid):
                    raise NodeFailure(role, f"process {child.pid} is stopped (SIGSTOP, SIGTSTP or a debugger); "
                                            f"{_its_topics(role)} went quiet (recorded: {recorder.quiet_topics()})")
            # A node fails when it exits non-zero, or as soon as it reports an error (it may take
            # a while to exit, or hang doing so).
            for role, child in children.items():
                code = child.poll()
                if code == 0 or (code is None and not reported_error(logs[role])):
                    continue
                own = last_error_line(logs[role]).removeprefix(f"node {role!r} failed: ")
                culprit = recorder.first_quiet_node()
                if code is None and failed_waiting(own) and culprit not in (None, role) and (
                        culprit not in children or children[culprit].poll() is None):
                    # The reporter waited for a node that stopped publishing: name that node first.
                    # (A node that names a fault of its own is the culprit, whatever the recorder
                    # has not received yet of the others' last step.)
                    raise NodeFailure(culprit, f"its output went missing first (recorded: "
                                               f"{recorder.quiet_topics()}); node {role!r} reported: {own}")
                state = "has not exited yet" if code is None else describe_exit(code)
                if own:
                    raise NodeFailure(role, f"{own} (process {child.pid} {state})")
                raise NodeFailure(role, f"process {child.pid} {state}; "
                                        f"{_its_topics(role)} went quiet (recorded: {recorder.quiet_topics()})")

        def record() -> int:
            # The recorder's own thread, and the DDS threads its context starts, at a lower priority.
            nonlocal recorder
            lower_thread_priority(RECORDER_NICE)
            with ros_context(run.lease, run.params_path) as context:
                recorder = RecorderNode(writer, context=context, namespace=NAMESPACE)
                executor = EventsExecutor(context=context)
                executor.add_node(recorder)
                try:
                    return run.spin(executor, recorder, [], check)
                finally:
                    with one_cpu():  # the recorder takes the DDS participant with it
                        executor.shutdown()
                        recorder.destroy_node()

        recorder: RecorderNode
        steps = run_in_thread(record, run.stop)
        for role, child in children.items():
            try:
                code = child.wait(timeout=STOP_GRACE_S + 5.0)
            except subprocess.TimeoutExpired:
                code = None
            if code not in (0, None):
                raise NodeFailure(role, f"process {child.pid} {describe_exit(code)} after the run's last step: "
                                        f"{last_error_line(logs[role]) or 'its log holds no error line'}")
        return steps
    finally:
        stop_children(children)
        run.close()
        shm_sweep.sweep(since_s)  # as a run removes its other temporary files: without a word


def _its_topics(role: str) -> str:
    """"its topic 'dob/estimate'" or "its topics 'a', 'b'": what ``role`` publishes."""
    outputs = wiring.OUTPUTS[role]
    return f"its topic{'' if len(outputs) == 1 else 's'} " + ", ".join(repr(x) for x in outputs)


def is_stopped(pid: int) -> bool:
    """True while process ``pid`` is stopped (state T or t in ``/proc/<pid>/stat``)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:][:1] in ("T", "t")


def stop_children(children: dict[str, subprocess.Popen[bytes]]) -> None:
    """SIGTERM every child still running (and SIGCONT, so a stopped one takes it), SIGKILL what
    is left after a grace period; reap all."""
    for child in children.values():
        if child.poll() is None:
            child.terminate()
            child.send_signal(signal.SIGCONT)
    deadline = time.monotonic() + STOP_GRACE_S
    for child in children.values():
        try:
            child.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
