"""Recorder node: writes every contract topic of a run, as serialised on the wire, to one MCAP.

It subscribes with ``raw=True`` (the CDR bytes rclpy received, not re-serialised), takes the
log time from the message stamp (sim time) and counts messages per topic: the run is complete
when every topic holds one message per step (and, in a paced run, the plant's final pacing report
is in: its reports are recorded too). The spin loop asks :attr:`RecorderNode.done` after every
event, so completion is kept as a count of what is still short.

Only the run's writers are recorded: a topic's next message must carry the stamp of the topic's
next step (each writer publishes one message per step, in order, reliably), so a message from
anyone else (another stamp, a step twice) is not written and stops the run; :meth:`RecorderNode.check`
also stops it as soon as a foreign publisher endpoint appears on any topic
(:class:`ck_contract.writers.WriterGuard`).

Hosted by the ``composed`` and ``processes`` executors (which own the bag and close it with
the reason of any failure), or started alone as the ``recorder_node`` executable (``ros2 run``,
a launch file): it then writes the bag named by its parameter ``recorder.bag_path`` and closes it
itself, complete or with the reason it stopped (:func:`main`).
"""

from __future__ import annotations

import datetime as dt
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, ParameterEvent
from rclpy.node import Node
from std_msgs.msg import String

from ck_contract import cdr, messages, pacing, wiring
from ck_contract import topics as t
from ck_contract.errors import BagError, CkDriveError, raised_at
from ck_contract.executable import raise_if_interrupted
from ck_contract.lockstep_node import (
    PROGRESS_EVERY_STEPS,
    PROGRESS_TOPIC,
    READY_TOPIC,
    NodeFailure,
    declare_contract_parameters,
)
from ck_contract.log_dir import use_log_dir
from ck_contract.node_params import PARAMETER_CHANGES_TOPIC
from ck_contract.scenarios import load_scenario
from ck_contract.timebase import n_steps, period_ns, stamp_ns
from ck_contract.writers import NAME_WAIT_S, UNKNOWN_NODE_NAME, WriterGuard, unmatched_writer
from ck_drive.bag_writer import BagWriter
from ck_drive.launch_file import BAG_PATH_PARAMETER

PARAMETER_EVENT = "rcl_interfaces/msg/ParameterEvent"
DEFAULT_BAG_PATH = "bags/"
"""A folder (ending in '/' or existing): the bag is ``<folder>/<scenario>_<UTC time>.mcap``."""
WAIT_LOG_PERIOD_S = 1.0


class RecorderNode(Node):
    """Subscribes to every topic of :data:`ck_contract.topics.TOPICS` and writes them to ``writer``.

    Without a ``writer`` (the node started alone) it opens the bag named by its parameter
    ``recorder.bag_path`` itself, with the run's parameters and scenario as metadata.
    """

    def __init__(self, writer: BagWriter | None = None, **node_kwargs: Any) -> None:
        super().__init__(t.RECORDER_NODE, **node_kwargs)
        self.params = declare_contract_parameters(self)
        bag_path = self.declare_parameter(BAG_PATH_PARAMETER, DEFAULT_BAG_PATH, ParameterDescriptor(
            description="where the recorder started alone writes its bag: a .mcap path, or a folder (ending in '/') "
                        "that gets <scenario>_<UTC time>.mcap; hosted by ckdrive, the bag is ckdrive's --bag",
            read_only=True)).value
        scenario = load_scenario(str(self.params["run.scenario"]), str(self.params["run.scenario_file"]))
        self.period_s = float(self.params["control.period_s"])
        self.n_steps = n_steps(float(scenario["duration_s"]), self.period_s)
        if writer is None:
            writer = open_standalone_bag(str(bag_path), self.params, scenario)
        self.writer = writer
        self.counts: dict[str, int] = {}
        self._incomplete = len(t.TOPICS) if self.n_steps > 0 else 0
        self._subs: list[tuple[Any, str]] = []
        """Each subscription whose writer the start barrier waits for, with the node that writes it."""
        for spec in t.TOPICS:
            # Record under the resolved name (namespace applied), as the graph sees it.
            topic = self.resolve_topic_name(spec.name)
            writer.add_topic(topic, spec.msg_type)
            self.counts[topic] = 0
            sub = self.create_subscription(
                messages.TOPIC_CLASSES[spec.name], spec.name, self._on_message(topic), messages.LOCKSTEP_QOS,
                raw=True,
            )
            self._subs.append((sub, spec.publisher))
        if float(self.params["lockstep.pace"]) > 0:
            self._subs.append((self._record_pacing(), t.PLANT_NODE))
        changes = self.resolve_topic_name(PARAMETER_CHANGES_TOPIC)
        writer.add_topic(changes, PARAMETER_EVENT, per_step=False)
        self.changes = 0
        self._changes_sub = self.create_subscription(
            ParameterEvent, PARAMETER_CHANGES_TOPIC, self._on_change(changes), messages.LOCKSTEP_QOS, raw=True)
        self._ready_pub = self.create_publisher(String, READY_TOPIC, messages.READY_QOS)
        self._progress_pub = self.create_publisher(
            messages.TOPIC_CLASSES[t.CLOCK], PROGRESS_TOPIC, messages.LOCKSTEP_QOS)
        self._reported_steps = 0
        self._announced = False
        self.failure: NodeFailure | None = None
        self.refused = 0
        """Messages not recorded: not from the topic's writer."""
        self._refused_first: tuple[str, int, int, float] | None = None
        self._writers = WriterGuard(self, [(self.resolve_topic_name(s.name), s.publisher, s.msg_type)
                                           for s in t.TOPICS], self.get_namespace())

    def _on_message(self, topic: str) -> Any:
        """Callback recording the payloads of ``topic`` (its resolved name). Every
        PROGRESS_EVERY_STEPS messages it reports the steps held completely: the last topic to
        reach a multiple reports it, whichever topic lags."""
        write = self.writer.write
        counts = self.counts
        stamp_ns_of = cdr.stamp_ns_of
        period = period_ns(self.period_s)

        def callback(data: bytes) -> None:
            stamp = stamp_ns_of(data)
            if stamp != counts[topic] * period:
                self._refuse(topic, stamp)
                return
            try:
                write(topic, stamp, data)
            except BagError as exc:  # disk full ...: the run stops, the bag keeps what it holds
                self.failure = self.failure or NodeFailure(t.RECORDER_NODE, str(exc))
                return
            count = counts[topic] = counts[topic] + 1
            if count == self.n_steps:
                self._incomplete -= 1
            if count % PROGRESS_EVERY_STEPS == 0:
                self.report_progress()

        return callback

    def _record_pacing(self) -> Any:
        """Subscribe to the paced plant's reports and record them; the run is complete once the
        final one is in as well."""
        topic = self.resolve_topic_name(pacing.PACING_TOPIC)
        self.writer.add_topic(topic, pacing.PACING_MSG, per_step=False)
        if self.n_steps > 0:
            self._incomplete += 1

        def callback(data: bytes) -> None:
            self.writer.write(topic, cdr.stamp_ns_of(data), data)
            if pacing.is_final(cdr.decode_diagnostic(data)):
                self._incomplete -= 1

        return self.create_subscription(DiagnosticArray, pacing.PACING_TOPIC, callback, messages.LOCKSTEP_QOS, raw=True)

    def _on_change(self, topic: str) -> Any:
        """Callback recording a live parameter change (logged at the step it applies to)."""
        def callback(data: bytes) -> None:
            self.writer.write(topic, cdr.stamp_ns_of(data), data)
            self.changes += 1

        return callback

    def _refuse(self, topic: str, stamp: int) -> None:
        """Leave out a message that is not the next of ``topic``'s writer; :meth:`check` fails the run."""
        self.refused += 1
        if self._refused_first is None:
            self._refused_first = (topic, stamp, self.counts[topic], time.monotonic())

    def check(self) -> None:
        """Raise :class:`NodeFailure` when a message was refused or a foreign publisher is on a topic."""
        if self.failure is None and self._refused_first is not None:
            topic, stamp, k, when = self._refused_first
            others = self._writers.others(topic)
            if UNKNOWN_NODE_NAME not in others or time.monotonic() - when > NAME_WAIT_S:  # named, or waited
                self.failure = NodeFailure(
                    t.RECORDER_NODE,
                    f"a message on {topic!r} stamped {stamp} ns where step {k} ({stamp_ns(k, self.period_s)} ns) "
                    f"was due: the lockstep takes one message per step, in order, so its writer skipped or "
                    f"repeated a step, or another publisher sent it (other publishers on it: {others or 'none'}); "
                    "it is not recorded and the run stops",
                )
        if self.failure is None:
            foreign = self._writers.foreign()
            if foreign:
                self.failure = NodeFailure(t.RECORDER_NODE, f"{foreign}; the run stops, and the bag holds only "
                                                            "its writer's messages")
        if self.failure is not None:
            raise self.failure

    def report_progress(self) -> None:
        """Publish the stamp of the first step not held completely, if it moved on since the last report."""
        steps = self.steps_complete()
        if steps > self._reported_steps:
            self._reported_steps = steps
            self._progress_pub.publish(cdr.encode_clock(stamp_ns(steps, self.period_s)))

    def unmatched_topics(self) -> list[str]:
        """The recorded topics that have no matched publisher yet, each with the node that should
        publish it, and what is on it instead (:func:`ck_contract.writers.unmatched_writer`)."""
        return [why for sub, node in self._subs if (why := unmatched_writer(self, sub, node)) is not None]

    def announce_when_matched(self) -> bool:
        """Announce readiness once every topic has its publisher."""
        if not self._announced and not self.unmatched_topics():
            self._ready_pub.publish(String(data=t.RECORDER_NODE))
            self._announced = True
        return self._announced

    @property
    def done(self) -> bool:
        """True when every topic holds one message per step."""
        return self._incomplete == 0

    def steps_complete(self) -> int:
        """Number of steps for which every topic has been recorded."""
        return min(self.counts.values()) if self.counts else 0

    def quiet_topics(self) -> str:
        """Topics with the fewest recorded messages (those that went quiet first)."""
        low = min(self.counts.values())
        names = [name for name, c in self.counts.items() if c == low]
        return ", ".join(repr(n) for n in names) + f" after {low} messages"

    def first_quiet_node(self) -> str | None:
        """The node whose outputs alone have the fewest recorded messages (the first to stop
        publishing); None when the fewest are shared by several nodes' topics."""
        low = min(self.counts.values())
        owners = {wiring.publisher_of(spec.name) for spec in t.TOPICS
                  if self.counts[self.resolve_topic_name(spec.name)] == low}
        return owners.pop() if len(owners) == 1 else None


def standalone_bag_path(bag_path: str, scenario_name: str) -> Path:
    """The bag a recorder started alone writes: ``bag_path`` itself, or, when it names a folder
    (ends in '/' or exists as one), ``<folder>/<scenario>_<UTC time>.mcap`` in it (created)."""
    path = Path(bag_path)
    if bag_path.endswith("/") or path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        when = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S%f")
        return path / f"{scenario_name}_{when}.mcap"
    return path


def open_standalone_bag(bag_path: str, params: dict[str, Any], scenario: dict[str, Any]) -> BagWriter:
    """The writer of a recorder started alone, its metadata as ``ckdrive run`` writes it
    (executor ``standalone``; the domain the process's ``ROS_DOMAIN_ID`` names, 0 unset; the wall
    clock now). Raises :class:`BagError` naming a bad ``recorder.bag_path``."""
    import os

    from ck_drive.run_spec import check_bag_path, resolve_measurements, run_metadata
    from ck_drive.runner import WALL_CLOCK, wall_clock_record

    resolve_measurements(scenario)
    path = standalone_bag_path(bag_path, str(scenario["name"]))
    try:
        check_bag_path(path)
    except BagError as exc:
        raise BagError(f"parameter {BAG_PATH_PARAMETER!r}: {exc}") from None
    metadata = run_metadata(params, scenario, "standalone")
    metadata["ckdrive"]["ros_domain_id"] = os.environ.get("ROS_DOMAIN_ID", "").strip() or "0"
    return BagWriter(path, metadata={**metadata, WALL_CLOCK: wall_clock_record(time.time_ns())})


def record(node: RecorderNode, executor: Any) -> None:
    """Spin ``node`` alone until every step is recorded; raises :class:`CkDriveError` when nothing
    started within ``lockstep.start_timeout_s``, the run went quiet for ``lockstep.timeout_s``, or a
    message or publisher not of the run's writers appeared (:meth:`RecorderNode.check`).
    While the start barrier is not passed it logs, once a second, the topics that lack a writer."""
    log = node.get_logger()
    start_timeout_s = float(node.params["lockstep.start_timeout_s"])
    timeout_s = float(node.params["lockstep.timeout_s"])
    started = last_change = time.monotonic()
    last_log = 0.0
    last_total = 0
    while not node.done:
        executor.spin_once(timeout_sec=0.05)
        raise_if_interrupted(node)
        node.check()
        now = time.monotonic()
        total = sum(node.counts.values())
        if total != last_total:
            last_total, last_change = total, now
        if not node.announce_when_matched():
            if now - last_log >= WAIT_LOG_PERIOD_S:
                last_log = now
                log.info(f"waiting at the start barrier for a writer on: {', '.join(node.unmatched_topics())}")
            if now - started > start_timeout_s:
                raise CkDriveError(f"node 'recorder': no writer appeared within lockstep.start_timeout_s = "
                                   f"{start_timeout_s:g} s on: {', '.join(node.unmatched_topics())}")
        elif total == 0:
            if now - last_log >= WAIT_LOG_PERIOD_S:
                last_log = now
                log.info("every topic has its writer; waiting for the plant to publish step 0")
            if now - started > start_timeout_s:
                raise CkDriveError(f"node 'recorder': the plant published no step 0 within "
                                   f"lockstep.start_timeout_s = {start_timeout_s:g} s")
        elif now - last_change > timeout_s:
            culprit = node.first_quiet_node()
            first = "" if culprit is None else f"the output of node {culprit!r} went missing first; "
            raise CkDriveError(f"node 'recorder': no message for {now - last_change:.1f} s "
                               f"(lockstep.timeout_s = {timeout_s:g} s); {first}quiet topics: {node.quiet_topics()}")


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``recorder_node`` executable: record one run to ``recorder.bag_path``.

    Exit code 0 when the bag holds every step, 1 (one line on stderr) when the run stopped or the
    bag cannot be written, 130 after SIGINT and 143 after SIGTERM (:mod:`ck_contract.executable`);
    the bag is closed with its ``run_status`` in every case it was opened.
    """
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from ck_contract import transport
    from ck_contract.executable import (
        SIGINT_CODE,
        SIGTERM_CODE,
        Terminated,
        bounded_shutdown,
        init_error,
        raise_on_sigterm,
    )

    transport.use_graph_profiles()
    use_log_dir()
    why = init_error(args)
    if why is not None:
        print(f"error: cannot start: {why}", file=sys.stderr, flush=True)
        raise SystemExit(1)
    node: RecorderNode | None = None
    executor = None
    code, reason = 0, ""
    start = time.monotonic()
    try:
        raise_on_sigterm()
        node = RecorderNode()
        node.get_logger().info(f"recording {node.n_steps} steps to {str(node.writer.path)!r}")
        executor = EventsExecutor()
        executor.add_node(node)
        record(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        code, reason = SIGINT_CODE, "interrupted (SIGINT)"
    except Terminated:
        code, reason = SIGTERM_CODE, "stopped (SIGTERM)"
    except CkDriveError as exc:
        code, reason = 1, str(exc)
        print(f"error: {reason}", file=sys.stderr, flush=True)
    except Exception as exc:  # the bag is closed with the reason, whatever stopped the recording
        if node is not None and not node.context.ok():  # SIGINT shut the context down under a call
            code, reason = SIGINT_CODE, "interrupted (SIGINT)"
        else:
            code, reason = 1, f"{type(exc).__name__}: {exc} ({raised_at(exc)})"
            print(f"error: node 'recorder': {reason}", file=sys.stderr, flush=True)
    finally:
        with bounded_shutdown():
            if executor is not None:
                executor.shutdown()
        if node is not None:
            if code == 0 and node.steps_complete() < node.n_steps:  # never call a short bag complete
                code, reason = 1, f"the recording ended after {node.steps_complete()} of {node.n_steps} steps"
            status = {"complete": "true" if code == 0 else "false", "reason": reason,
                      "steps": str(node.steps_complete()), "n_steps": str(node.n_steps),
                      "wall_s": f"{time.monotonic() - start:.3f}"}
            path = node.writer.close(status)
            print(f"bag: {path} ({'complete' if code == 0 else 'incomplete: ' + reason}, "
                  f"{status['steps']} of {status['n_steps']} steps)", flush=True)
        with bounded_shutdown():  # the bag is closed: what is left is ROS's teardown
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    raise SystemExit(code)
