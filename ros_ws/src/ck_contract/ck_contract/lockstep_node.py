"""Base class of every model node: parameters, contract topics, start barrier, per-step gate.

A subclass names itself and implements :meth:`LockstepNode.compute` (one step from the
inputs the gate collected). Time is the stamp of the step; wall time is used for one thing
only, the lockstep timeout. No node reads its ROS clock, so ``use_sim_time`` is left to the
user (default false): set true, rclpy's time source makes the node's clock follow ``/clock``,
at the cost of one more subscription and message per node and step.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import String

from ck_contract import cdr, messages, params, transport, wiring
from ck_contract import topics as t
from ck_contract.errors import CkDriveError, LockstepTimeout
from ck_contract.gate import StepGate
from ck_contract.records import JointFields
from ck_contract.scenarios import Scenario, load_scenario
from ck_contract.timebase import n_steps, period_ns, stamp_ns
from ck_contract.writers import WriterGuard

READY_TOPIC = "lockstep/ready"
PROGRESS_TOPIC = "recorder/progress"
"""rosgraph_msgs/Clock stamped with the first step the recorder does not hold completely yet."""
PROGRESS_EVERY_STEPS = 100
"""The recorder reports its progress every this many steps of /clock."""
RECORDER_WINDOW_STEPS = t.QOS.depth // 2
"""How many steps the plant may run ahead of the recorder: half the writers' KEEP_LAST depth, so
no sample leaves a writer's history before the recorder has taken it."""
HOUSEKEEPING_S = 0.05


class NodeFailure(CkDriveError):
    """A node stopped: carries the node name and the reason."""

    def __init__(self, node: str, reason: str) -> None:
        super().__init__(f"node {node!r} failed: {reason}")
        self.node = node
        self.reason = reason


def declare_contract_parameters(node: Node) -> params.Params:
    """Declare every contract parameter on ``node`` (any type accepted) and validate the set."""
    defaults = params.read_params_file(params.default_params_path())
    descriptor = ParameterDescriptor(dynamic_typing=True)
    raw: dict[str, Any] = {}
    for name in params.SCHEMA:
        value = node.declare_parameter(name, defaults[name], descriptor).value
        raw[name] = value
    return params.validate(raw)


def input_decoder(topic: str) -> Callable[[bytes], Any]:
    """Decoder of a lockstep input's payload: :class:`ck_contract.cdr.JointStateValues`,
    :class:`ck_contract.cdr.WrenchValues`, or the stamp (ns, int) of a /clock message."""
    msg_type = next(spec.msg_type for spec in t.TOPICS if spec.name == topic)
    if msg_type == t.JOINT_STATE:
        return cdr.JointStateDecoder()
    if msg_type == t.WRENCH_STAMPED:
        return cdr.decode_wrench_stamped
    return cdr.decode_clock


class LockstepNode(Node):
    """A node of the lockstep graph (see ck_contract.wiring for its inputs and outputs)."""

    def __init__(self, role: str, **node_kwargs: Any) -> None:
        super().__init__(role, **node_kwargs)
        self.role = role
        self.params = declare_contract_parameters(self)
        self.scenario: Scenario = load_scenario(str(self.params["run.scenario"]), str(self.params["run.scenario_file"]))
        self.period_s = float(self.params["control.period_s"])
        self.period_ns = period_ns(self.period_s)
        self.n_steps = n_steps(float(self.scenario["duration_s"]), self.period_s)
        self.timeout_s = float(self.params["lockstep.timeout_s"])
        self.step = 0
        self.failure: NodeFailure | None = None
        self._inputs = wiring.INPUTS[role]
        self._gate = StepGate(self._inputs)
        self._pubs = {
            name: self.create_publisher(messages.TOPIC_CLASSES[name], name, messages.LOCKSTEP_QOS)
            for name in wiring.OUTPUTS[role]
        }
        self._subs = [
            self.create_subscription(
                messages.TOPIC_CLASSES[name], name, self._on_input(name), messages.LOCKSTEP_QOS, raw=True
            )
            for name, _ in self._inputs
        ]
        self._ready_pub = self.create_publisher(String, READY_TOPIC, messages.READY_QOS)
        self._announced = False
        self._waiting_since = time.monotonic()
        self._last_housekeeping = 0.0
        self._writer_guard: WriterGuard | None = None

    # -- start barrier -------------------------------------------------------------------
    def matched(self) -> bool:
        """True when every output has all its readers (model nodes + recorder) and every input a writer."""
        for name, pub in self._pubs.items():
            if pub.get_subscription_count() < len(wiring.subscribers(name)) + 1:
                return False
        return all(sub.get_publisher_count() >= 1 for sub in self._subs)

    def announce_when_matched(self) -> bool:
        """Publish this node's name on the ready topic once it is matched; True once announced."""
        if not self._announced and self.matched():
            self._ready_pub.publish(String(data=self.role))
            self._announced = True
            self._waiting_since = time.monotonic()
        return self._announced

    # -- stepping ------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """True when every step of the run has been computed."""
        return self.step >= self.n_steps

    def _on_input(self, name: str) -> Callable[[bytes], None]:
        """Callback of input ``name``: decode the CDR bytes, file the value under its step.

        Subscriptions are raw (the serialised bytes, no rclpy message object): the values are
        read with :mod:`ck_contract.cdr`, the same module that encodes every payload.
        """
        decode = input_decoder(name)
        is_clock = decode is cdr.decode_clock  # its value is the stamp itself
        put = self._gate.put
        period = self.period_ns  # a local: the callback runs for every message

        def callback(data: bytes) -> None:
            if self.failure is not None:
                return
            try:
                value = decode(data)
            except ValueError as exc:
                self.failure = NodeFailure(self.role, f"undecodable message on {name!r}: {exc}")
                return
            put(name, (value if is_clock else value.stamp_ns) // period, value)
            self._run_ready_steps()

        return callback

    def _run_ready_steps(self) -> None:
        try:
            while not self.done and self._gate.ready(self.step) and self.may_compute(self.step):
                self.compute(self.step, self._gate.take(self.step))
                self.step += 1
                self._waiting_since = time.monotonic()
        except CkDriveError as exc:
            # Raised by housekeeping: out of a callback, the executor would log it with its stack.
            self.failure = NodeFailure(self.role, str(exc))

    def compute(self, k: int, inputs: dict[str, Any]) -> None:
        """Compute step ``k`` from its inputs (decoded values by topic, see :func:`input_decoder`;
        ``None`` before the run starts)."""
        raise NotImplementedError

    def may_compute(self, k: int) -> bool:
        """Whether step ``k``, its inputs in, may run now (the plant holds it back for the recorder)."""
        return True

    def waiting_for(self, k: int) -> list[tuple[str, str]]:
        """``(topic, publishing node)`` of what step ``k`` still waits for."""
        return [(name, wiring.publisher_of(name)) for name in self._gate.missing(k)]

    def check_timeout(self) -> None:
        """Raise :class:`NodeFailure` (a lockstep timeout) when the current step waited too long."""
        if self.done or not self._announced:
            return
        waited_s = time.monotonic() - self._waiting_since
        if waited_s > self.timeout_s:
            quiet = ", ".join(f"{name!r} (from {node!r})" for name, node in self.waiting_for(self.step))
            self.failure = NodeFailure(
                self.role,
                str(LockstepTimeout(f"waited {waited_s:.1f} s for step {self.step}: no message on {quiet}")),
            )
            raise self.failure

    def on_idle(self) -> None:
        """Called by the spin loop between events (the plant starts the run here)."""

    def flush(self, timeout_s: float = 2.0) -> None:
        """Wait until the readers acknowledged every published message (reliable QoS)."""
        from rclpy.duration import Duration

        for pub in self._pubs.values():
            pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def housekeeping(self) -> None:
        """Raise a failure a step ran into; barrier, start, timeout and intruder checks at most
        every HOUSEKEEPING_S of wall time."""
        if self.failure is not None:
            raise self.failure
        now = time.monotonic()
        if now - self._last_housekeeping < HOUSEKEEPING_S:
            return
        self._last_housekeeping = now
        self.announce_when_matched()
        self.on_idle()
        self.check_timeout()
        self.check_intruders()

    def guarded_subscriptions(self) -> list[tuple[Any, str]]:
        """``(subscription, the one node that may publish on it)`` of every input the run relies on."""
        return [(sub, wiring.publisher_of(name)) for sub, (name, _lag) in zip(self._subs, self._inputs, strict=True)]

    def check_intruders(self) -> None:
        """Raise :class:`NodeFailure` when a publisher other than the run's writer (by endpoint
        GID, see :class:`ck_contract.writers.WriterGuard`) is on one of this node's lockstep inputs
        (its messages would corrupt the run)."""
        if self._writer_guard is None:
            guarded = [(sub.topic_name, expected) for sub, expected in self.guarded_subscriptions()]
            self._writer_guard = WriterGuard(self, guarded, self.get_namespace())
        foreign = self._writer_guard.foreign()
        if foreign:
            self.failure = NodeFailure(self.role, f"{foreign}; the run stops instead of integrating its messages")
            raise self.failure

    # -- publishing ----------------------------------------------------------------------
    def stamp_ns(self, k: int) -> int:
        """Stamp of step ``k``."""
        return stamp_ns(k, self.period_s)

    def publish_joints(self, topic: str, k: int, fields: JointFields) -> None:
        """Publish a JointState on ``topic`` for step ``k``."""
        self._pubs[topic].publish(messages.joint_state(self.stamp_ns(k), fields))

    def publish_wrench(self, topic: str, k: int, fields: Any) -> None:
        """Publish a WrenchStamped on ``topic`` for step ``k``."""
        self._pubs[topic].publish(messages.wrench(self.stamp_ns(k), fields))

    def publish_clock(self, k: int) -> None:
        """Publish /clock for step ``k``."""
        self._pubs[t.CLOCK].publish(messages.clock(self.stamp_ns(k)))


def spin_standalone(node_factory: Callable[[], LockstepNode], args: list[str] | None = None) -> int:
    """``main`` of a node executable: init, spin until the run is done or fails, shut down.

    Returns the process exit code: 0 when the run completed, 1 with a one-line message on
    stderr naming the node and the reason otherwise.
    """
    import sys

    from rclpy.experimental import EventsExecutor

    transport.use_graph_profiles()
    rclpy.init(args=args)
    node: LockstepNode | None = None
    executor = None
    code = 0
    try:
        node = node_factory()
        executor = EventsExecutor()
        executor.add_node(node)
        while not node.done:
            executor.spin_once(timeout_sec=HOUSEKEEPING_S)
            node.housekeeping()
        # Let the last messages reach their readers before the process goes away.
        node.flush()
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except NodeFailure as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 1
        if node is not None:
            node.flush()  # what was published before the failure still reaches the recorder
    except CkDriveError as exc:
        print(f"error: node {node.role if node else '?'!r}: {exc}", file=sys.stderr, flush=True)
        code = 1
    finally:
        # The executor goes first: destroying a node it still holds can wait forever on the
        # events queued for that node, which nobody takes once the loop has stopped.
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
