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
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterEvent,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from ck_contract import cdr, messages, params, params_doc, transport, wiring
from ck_contract import topics as t
from ck_contract.errors import CkDriveError, LockstepTimeout, ParameterError, raised_at
from ck_contract.executable import (
    SIGINT_CODE,
    SIGTERM_CODE,
    Terminated,
    bounded_shutdown,
    init_error,
    raise_if_interrupted,
    raise_on_sigterm,
)
from ck_contract.gate import StepGate
from ck_contract.log_dir import use_log_dir
from ck_contract.node_params import LIVE_PARAMETERS, NODE_PARAMETERS, PARAMETER_CHANGES_TOPIC
from ck_contract.records import Fields
from ck_contract.scenarios import Scenario, load_scenario
from ck_contract.timebase import n_steps, period_ns, stamp_ns
from ck_contract.writers import WriterGuard, type_name, unmatched_writer

READY_TOPIC = "lockstep/ready"
PROGRESS_TOPIC = "recorder/progress"
"""rosgraph_msgs/Clock stamped with the first step the recorder does not hold completely yet."""
PROGRESS_EVERY_STEPS = 100
"""The recorder reports its progress every this many steps of /clock."""
RECORDER_WINDOW_STEPS = t.QOS.depth // 2
"""How many steps the plant may run ahead of the recorder: half the writers' KEEP_LAST depth, so
no sample leaves a writer's history before the recorder has taken it."""
HOUSEKEEPING_S = 0.05
WAIT_QUIET_S = 1.0
"""A node says what it waits for at the start only once it has waited this long (s): a graph that
comes together at once logs nothing."""


STILL_WAITING, WAITED = WAITING_REASONS = ("still waiting after ", "waited ")
"""How the reason of a node that failed waiting for another node's input begins (start barrier,
then a step: :meth:`LockstepNode.check_timeout` writes them)."""


def failed_waiting(reason: str) -> bool:
    """True when a node's failure ``reason`` says it waited for another node's input, rather than
    naming a fault of its own (a trip, a refused message, a defect)."""
    return reason.startswith(WAITING_REASONS)


class NodeFailure(CkDriveError):
    """A node stopped: carries the node name and the reason."""

    def __init__(self, node: str, reason: str) -> None:
        super().__init__(f"node {node!r} failed: {reason}")
        self.node = node
        self.reason = reason


_ROS_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
              str: ParameterType.PARAMETER_STRING, bool: ParameterType.PARAMETER_BOOL}


def parameter_descriptor(name: str, live: bool) -> ParameterDescriptor:
    """The ROS descriptor of contract parameter ``name``: its type, unit and source (the comment
    beside it in the CK61250 file), its range, and read-only unless it may be set ``live``."""
    spec = params.SCHEMA[name]
    descriptor = ParameterDescriptor(
        name=name, type=_ROS_TYPES[spec.kind], read_only=not live,
        description=params_doc.sources().get(name, ""),
        additional_constraints=f"allowed: {spec.allowed()}" + ("; may be set while the graph runs (applies at the "
                                                               "next step, recorded)" if live else ""),
    )
    if spec.kind is float and spec.lo is not None and spec.hi is not None:
        descriptor.floating_point_range = [FloatingPointRange(from_value=spec.lo, to_value=spec.hi, step=0.0)]
    elif spec.kind is int and spec.lo is not None and spec.hi is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    return descriptor


def declare_parameters(node: Node, names: tuple[str, ...], live: tuple[str, ...] = ()) -> params.Params:
    """Declare parameters ``names`` on ``node`` with their descriptors, defaults from the CK61250
    file, and check each value. An integer given for a floating-point parameter (``-p x:=100``)
    is taken as the float it means. Raises :class:`ParameterError` naming a bad value."""
    defaults = params.default_values()
    overrides = node._parameter_overrides  # rclpy's parsed --params-file / -p values, read before declaring
    values: dict[str, Any] = {}
    for name in names:
        spec = params.SCHEMA[name]
        given = overrides.get(name)
        if spec.kind is float and given is not None and given.type_ == Parameter.Type.INTEGER:
            overrides[name] = Parameter(name, value=float(given.value))
        try:
            values[name] = node.declare_parameter(name, defaults[name], parameter_descriptor(name, name in live)).value
        except (InvalidParameterTypeException, InvalidParameterValueException):
            raise ParameterError(f"parameter {name!r} = {given.value if given else None!r} of node "
                                 f"{node.get_name()!r}; allowed: {spec.allowed()}") from None
    return {name: params.check_value(name, value) for name, value in values.items()}


def declare_contract_parameters(node: Node) -> params.Params:
    """Declare every contract parameter on ``node``, read-only, and validate the whole set (the
    recorder: it records them all)."""
    return params.validate(declare_parameters(node, tuple(params.SCHEMA)))


def input_decoder(topic: str) -> Callable[[bytes], Any]:
    """Decoder of a lockstep input's payload (:func:`ck_contract.cdr.decoder` of its type)."""
    decode = cdr.decoder(next(spec.msg_type for spec in t.TOPICS if spec.name == topic))
    assert decode is not None, topic  # every contract type has one
    return decode


class LockstepNode(Node):
    """A node of the lockstep graph (see ck_contract.wiring for its inputs and outputs)."""

    def __init__(self, role: str, **node_kwargs: Any) -> None:
        super().__init__(role, **node_kwargs)
        self.role = role
        self.params = declare_parameters(self, NODE_PARAMETERS[role], LIVE_PARAMETERS[role])
        self._live = LIVE_PARAMETERS[role]
        given = {name: value.value for name, value in self._parameter_overrides.items() if name in params.SCHEMA}
        self._run_values: dict[str, Any] = {**params.default_values(), **given}
        """The run's whole parameter set, as its parameter file gives it (the defaults where it is
        silent): what a live change is cross-checked against, as the run was before it started."""
        self._pending: dict[str, params.Value] = {}
        self._changes_pub = self.create_publisher(ParameterEvent, PARAMETER_CHANGES_TOPIC, messages.LOCKSTEP_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.scenario: Scenario = load_scenario(str(self.params["run.scenario"]), str(self.params["run.scenario_file"]))
        self.period_s = float(self.params["control.period_s"])
        self.period_ns = period_ns(self.period_s)
        self.n_steps = n_steps(float(self.scenario["duration_s"]), self.period_s)
        self.timeout_s = float(self.params["lockstep.timeout_s"])
        self.start_timeout_s = float(self.params["lockstep.start_timeout_s"])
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
    def unmatched(self) -> list[str]:
        """What the start barrier still waits for: outputs short of their readers (the model nodes
        that read them, and the recorder), inputs without a writer."""
        missing = []
        for name, pub in self._pubs.items():
            readers = (*wiring.subscribers(name), t.RECORDER_NODE)
            absent = self._absent_readers(pub.topic_name, readers)
            if absent:
                missing.append(f"readers of {pub.topic_name!r} ({len(readers) - len(absent)} of {len(readers)}; "
                               f"missing: {', '.join(absent)})")
        missing += [f"a writer on {why}" for sub, (name, _lag) in zip(self._subs, self._inputs, strict=True)
                    if (why := unmatched_writer(self, sub, wiring.publisher_of(name))) is not None]
        if missing and self.get_namespace() == "/":
            missing.append(f"(this node runs in the root namespace '/'; the launcher and the launch file run the "
                           f"graph in {t.NAMESPACE!r}: -r __ns:={t.NAMESPACE})")
        return missing

    def _absent_readers(self, topic: str, readers: tuple[str, ...]) -> list[str]:
        """The nodes of ``readers`` with no subscription on ``topic`` in this node's namespace (a
        subscriber of another name, a viewer say, stands for none of them)."""
        namespace = self.get_namespace()
        present = {info.node_name for info in self.get_subscriptions_info_by_topic(topic)
                   if info.node_namespace == namespace}
        return [reader for reader in readers if reader not in present]

    def matched(self) -> bool:
        """True when every output has all its readers (model nodes + recorder) and every input a writer."""
        return not self.unmatched()

    def waiting_at_start(self) -> str:
        """What this node waits for before its first step, once it is matched ('' when it waits for
        nothing more than step 0's inputs). The plant names the nodes not ready yet."""
        return ""

    def announce_when_matched(self) -> bool:
        """Publish this node's name on the ready topic once it is matched; True once announced."""
        if not self._announced and self.matched():
            self._ready_pub.publish(String(data=self.role))
            self._announced = True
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

    # -- live parameters -----------------------------------------------------------------
    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """rclpy's (what the ``set_parameters`` services call), with an integer given for a float
        parameter taken as the float it means, as ``-p`` at the start takes it, and a parameter the
        node does not declare refused naming it and what it may set."""
        undeclared = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if undeclared:
            return SetParametersResult(successful=False, reason=(
                f"parameter {undeclared[0]!r} is not one of node {self.role!r}; allowed: its live parameters "
                f"{', '.join(self._live) or '(none)'}"))
        return super().set_parameters_atomically([
            Parameter(p.name, value=float(p.value))
            if p.type_ == Parameter.Type.INTEGER and p.name in params.SCHEMA and params.SCHEMA[p.name].kind is float
            else p for p in parameter_list])

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        """Accept a set of live parameters whose values the schema allows and that pass the checks
        a run's parameters pass before it starts (:func:`ck_contract.params.validate`, with the
        run's other values); they apply at the next step (:meth:`_apply_changes`). rclpy refuses
        read-only parameters, wrong types and values out of a declared range before this is called."""
        staged = {}
        if self.params.get("control.drive", "dual") != "dual":
            return SetParametersResult(successful=False, reason=f"node {self.role!r} runs drive "
                                       f"{self.params['control.drive']!r}; allowed: live gains of drive 'dual' only")
        for change in changes:
            if change.name not in self._live:
                return SetParametersResult(successful=False, reason=f"parameter {change.name!r} of node "
                                           f"{self.role!r} cannot change while the graph runs")
            try:
                staged[change.name] = params.check_value(change.name, change.value)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        try:
            params.validate({**self._run_values, **self.params, **self._pending, **staged})
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending.update(staged)
        return SetParametersResult(successful=True)

    def _apply_changes(self, k: int) -> None:
        """Apply the live changes accepted since the last step, before step ``k``, and record each on
        ``parameter_changes`` stamped t_k (old values: the run's parameters and earlier changes)."""
        event = ParameterEvent(node=self.get_fully_qualified_name())
        event.stamp.sec, event.stamp.nanosec = divmod(self.stamp_ns(k), 1_000_000_000)
        for name, value in self._pending.items():
            self.get_logger().info(f"step {k}: {name} {self.params[name]!r} -> {value!r}")
            self.params[name] = value
            event.changed_parameters.append(Parameter(name, value=value).to_parameter_msg())
        self._pending.clear()
        self.retune(self.params)
        self._changes_pub.publish(event)

    def retune(self, values: params.Params) -> None:
        """Take live-changed parameter ``values`` into the node's core (``self.stage`` of a node
        with live parameters)."""
        self.stage.retune(values)

    def _run_ready_steps(self) -> None:
        try:
            while not self.done and self._gate.ready(self.step) and self.may_compute(self.step):
                if self._pending:
                    self._apply_changes(self.step)
                self.compute(self.step, self._gate.take(self.step))
                self.step += 1
                self._waiting_since = time.monotonic()
        except NodeFailure as exc:
            self.failure = exc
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

    def log_waiting(self) -> None:
        """Before the first step, once it has waited :data:`WAIT_QUIET_S`, log (at most once a
        second) exactly what this node waits for."""
        if self.step > 0 or time.monotonic() - self._waiting_since < WAIT_QUIET_S:
            return
        if not self._announced:
            what = "; ".join(self.unmatched())
            self.get_logger().info(f"waiting at the start barrier for {what}", throttle_duration_sec=1.0)
        else:
            what = self.waiting_at_start() or "step 0 of " + ", ".join(
                f"{self.resolve_topic_name(name)!r} (from {node!r})" for name, node in self.waiting_for(0))
            self.get_logger().info(f"waiting for {what}", throttle_duration_sec=1.0)

    def check_timeout(self) -> None:
        """Raise :class:`NodeFailure` when the start barrier or the current step waited too long:
        ``lockstep.start_timeout_s`` before the first step, ``lockstep.timeout_s`` after it."""
        if self.done:
            return
        waited_s = time.monotonic() - self._waiting_since
        if self.step == 0 and waited_s > self.start_timeout_s:
            what = "; ".join(self.unmatched()) if not self._announced else (
                self.waiting_at_start() or "step 0 of its inputs")
            self.failure = NodeFailure(self.role, f"{STILL_WAITING}lockstep.start_timeout_s = "
                                                  f"{self.start_timeout_s:g} s for {what}")
            raise self.failure
        if not self._announced or self.step == 0:
            return
        if waited_s > self.timeout_s:
            quiet = ", ".join(f"{name!r} (from {node!r})" for name, node in self.waiting_for(self.step))
            self.failure = NodeFailure(
                self.role,
                str(LockstepTimeout(f"{WAITED}{waited_s:.1f} s for step {self.step}: no message on {quiet}")),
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
        self.log_waiting()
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
            guarded = [(sub.topic_name, expected, type_name(sub.msg_type))
                       for sub, expected in self.guarded_subscriptions()]
            self._writer_guard = WriterGuard(self, guarded, self.get_namespace())
        foreign = self._writer_guard.foreign()
        if foreign:
            self.failure = NodeFailure(self.role, f"{foreign}; the run stops instead of integrating its messages")
            raise self.failure

    # -- publishing ----------------------------------------------------------------------
    def stamp_ns(self, k: int) -> int:
        """Stamp of step ``k``."""
        return stamp_ns(k, self.period_s)

    def publish_contents(self, topic: str, k: int, fields: Fields | None) -> None:
        """Publish on ``topic`` for step ``k`` the message with contents ``fields``
        (:func:`ck_contract.cdr.payload`; ``None``: a Clock)."""
        self._pubs[topic].publish(cdr.payload(self.stamp_ns(k), fields))


def spin_standalone(node_factory: Callable[[], LockstepNode], args: list[str] | None = None) -> int:
    """``main`` of a node executable: init, spin until the run is done or fails, shut down.

    Returns the process exit code: 0 when the run completed; 1 with a one-line message on stderr
    naming the node and the reason otherwise; 130 after SIGINT and 143 after SIGTERM, each with a
    line saying so (:mod:`ck_contract.executable`).
    """
    import sys

    from rclpy.experimental import EventsExecutor

    transport.use_graph_profiles()
    use_log_dir()
    why = init_error(args)
    if why is not None:
        print(f"error: cannot start: {why}", file=sys.stderr, flush=True)
        return 1
    node: LockstepNode | None = None
    executor = None
    code = 0
    try:
        raise_on_sigterm()
        node = node_factory()
        executor = EventsExecutor()
        executor.add_node(node)
        while not node.done:
            executor.spin_once(timeout_sec=HOUSEKEEPING_S)
            raise_if_interrupted(node)
            node.housekeeping()
        # Let the last messages reach their readers before the process goes away.
        node.flush()
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f"node {node.role if node else 'start-up'}: interrupted (SIGINT)", file=sys.stderr, flush=True)
        code = SIGINT_CODE
    except Terminated:
        print(f"node {node.role if node else 'start-up'}: stopped (SIGTERM)", file=sys.stderr, flush=True)
        code = SIGTERM_CODE
    except NodeFailure as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 1
        if node is not None:
            node.flush()  # what was published before the failure still reaches the recorder
    except CkDriveError as exc:  # before the node exists, the error names it itself
        print(f"error: node {node.role!r}: {exc}" if node else f"error: {exc}", file=sys.stderr, flush=True)
        code = 1
    except Exception as exc:  # rclpy's, when SIGINT shuts the context down under a call; or a defect
        if node is not None and not node.context.ok():
            print(f"node {node.role}: interrupted (SIGINT)", file=sys.stderr, flush=True)
            code = SIGINT_CODE
        else:
            print(f"error: node {node.role if node else 'start-up'!r}: {type(exc).__name__}: {exc} "
                  f"({raised_at(exc)})", file=sys.stderr, flush=True)
            code = 1
    finally:
        # The executor goes first: destroying a node it still holds can wait forever on the
        # events queued for that node, which nobody takes once the loop has stopped.
        with bounded_shutdown():
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return code
