"""What this machine's cross-process messaging allows a lockstep step, with no model in it.

The floor of ``processes`` (:mod:`ck_drive.floor`) keeps the graph's nodes and recorder and
drops their models. The patterns here drop the nodes too: bare rclpy processes (``python -m
ck_drive.messaging PATTERN ROLE STEPS PACE REPORT_JSON``) exchange the contract's payloads (the sizes of
:data:`ck_contract.records.ZERO_CONTENTS`, every value zero) over the graph's QoS and Fast DDS
profile, in lockstep as the graph does: the plant publishes step ``k``, every other process
answers once its inputs of step ``k`` are in (:mod:`ck_contract.wiring` lags), and the plant
publishes step ``k + 1`` once the inputs it waits for are in. Patterns, smallest first:

- ``round_trip``: plant → master → plant, one message each way (an outside node's loop);
- ``star``: plant → injector, master, slave → plant: the nodes a plant step waits for, one
  message each way;
- ``graph``: the five roles, twelve topics and lags of the contract, without a recorder;
- ``graph_recorded``: ``graph`` with a sixth process that reads every topic, as the recorder does;
- ``graph_batched``: ``graph`` with a recorder that gets, from each node, one message every
  :data:`BATCH_STEPS` steps the size of that node's outputs of those steps (recording kept off
  the step's messages);
- ``merged_recorded``: each node's outputs of a step in one message (five writes a step), read
  by every node that reads one of them and by a recorder.

The last two are not how the graph talks: they measure what each of two ways of cutting its
messaging would give before either is built.

With a pace factor the plant releases step ``k`` with :class:`ck_contract.pacing.Pacer`, as the
plant node does: the misses of a pattern are what its messaging alone costs a paced run. Each
process reports one JSON line: the plant its wall time per step (from step :data:`WARM_UP_STEPS`
on), misses and release jitter; every process its CPU time over those steps. The report is
written as a file, so nothing a library prints can garble it.
"""

from __future__ import annotations

import json
import os
import statistics
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from ck_contract import topics as t
from ck_contract import wiring
from ck_contract.errors import CkDriveError
from ck_contract.text_table import text_table
from ck_drive.leftovers import temporary_folder

WARM_UP_STEPS = 100
"""Steps before the timing starts (discovery settling, first allocations)."""
SILENCE_S = 10.0
"""A process that receives nothing for this long gives up (a lost message, a dead peer)."""
BATCH_STEPS = 20
"""Steps of one recording batch (``recorder = "batched"``)."""
READY_TOPIC = "messaging/ready"
RECORDER = "recorder"
_OWN = "messaging/"
"""Prefix of the patterns' own topics (``std_msgs/msg/UInt8MultiArray``: a step number, then zeros)."""
_OWN_STEP = struct.Struct("<Q")
_OWN_STEP_OFFSET = 16  # CDR header, layout (no dimensions, data_offset), data length


class Pattern(NamedTuple):
    """Who reads what (``inputs[role]``: ``(topic, lag)``), who writes what (``outputs[role]``), and
    the recorder: ``""`` none, ``"every"`` reads every topic, ``"batched"`` reads one message per
    node every :data:`BATCH_STEPS` steps holding that node's outputs of those steps."""

    inputs: dict[str, tuple[tuple[str, int], ...]]
    outputs: dict[str, tuple[str, ...]]
    recorder: str = ""

    def readers(self, topic: str) -> int:
        """Processes that read ``topic``: its model readers and an ``"every"`` recorder, or the
        recorder alone for a batch topic."""
        if topic.startswith(f"{_OWN}record/"):
            return 1
        return sum(any(name == topic for name, _ in ins) for ins in self.inputs.values()) + (self.recorder == "every")

    def roles(self) -> tuple[str, ...]:
        """Every process of the pattern, the recorder last."""
        return (*self.inputs, *((RECORDER,) if self.recorder else ()))

    def recorder_inputs(self) -> tuple[str, ...]:
        """What the recorder reads."""
        if self.recorder == "batched":
            return tuple(f"{_OWN}record/{role}" for role in self.inputs)
        return tuple(topic for role in self.inputs for topic in self.outputs[role])

    def batches_per_step(self) -> float:
        """Recording batches written (and delivered) per step: one per node every :data:`BATCH_STEPS`."""
        return len(self.inputs) / BATCH_STEPS if self.recorder == "batched" else 0.0

    def writes_per_step(self) -> float:
        """Messages written per step (a batch counts 1 / :data:`BATCH_STEPS`)."""
        return sum(len(topics) for topics in self.outputs.values()) + self.batches_per_step()

    def deliveries_per_step(self) -> float:
        """Messages delivered per step (one per reader of each written topic)."""
        written = (topic for topics in self.outputs.values() for topic in topics)
        return sum(self.readers(topic) for topic in written) + self.batches_per_step()


def _merged_inputs() -> dict[str, tuple[tuple[str, int], ...]]:
    """The contract's wiring with each node's outputs in one message: ``messaging/<node>``, read at
    the smallest lag any of its topics is read at."""
    out = {}
    for role, ins in wiring.INPUTS.items():
        lags: dict[str, int] = {}
        for topic, lag in ins:
            source = f"{_OWN}{wiring.publisher_of(topic)}"
            lags[source] = min(lag, lags.get(source, lag))
        out[role] = tuple(lags.items())
    return out


_STATE, _PLANT = t.PLANT_STATE, t.PLANT_NODE
PATTERNS: dict[str, Pattern] = {
    "round_trip": Pattern({_PLANT: ((t.MASTER_TORQUE, 0),), t.MASTER_NODE: ((_STATE, 0),)},
                          {_PLANT: (_STATE,), t.MASTER_NODE: (t.MASTER_TORQUE,)}),
    "star": Pattern(
        {_PLANT: ((t.MASTER_TORQUE, 0), (t.SLAVE_TORQUE, 0), (t.CUTTING_FORCE, 0)),
         t.INJECTOR_NODE: ((_STATE, 0),), t.MASTER_NODE: ((_STATE, 0),), t.SLAVE_NODE: ((_STATE, 0),)},
        {_PLANT: (_STATE,), t.INJECTOR_NODE: (t.CUTTING_FORCE,), t.MASTER_NODE: (t.MASTER_TORQUE,),
         t.SLAVE_NODE: (t.SLAVE_TORQUE,)}),
    "graph": Pattern(dict(wiring.INPUTS), dict(wiring.OUTPUTS)),
    "graph_recorded": Pattern(dict(wiring.INPUTS), dict(wiring.OUTPUTS), "every"),
    "graph_batched": Pattern(dict(wiring.INPUTS), dict(wiring.OUTPUTS), "batched"),
    "merged_recorded": Pattern(_merged_inputs(), {role: (f"{_OWN}{role}",) for role in wiring.MODEL_NODES}, "every"),
}
"""The patterns, smallest first (the module's docstring says what each stands for)."""


class _Payloads:
    """The bytes of every topic of a pattern at step ``k``, and the step of received bytes."""

    def __init__(self, period_ns: int) -> None:
        from ck_contract import cdr
        from ck_contract.records import ZERO_CONTENTS

        self._cdr, self._zero, self.period_ns = cdr, ZERO_CONTENTS, period_ns
        node_bytes = {role: sum(len(cdr.payload(0, ZERO_CONTENTS[n])) for n in wiring.OUTPUTS[role])
                      for role in wiring.MODEL_NODES}
        self._own_size = {**{f"{_OWN}{role}": size for role, size in node_bytes.items()},
                          **{f"{_OWN}record/{role}": BATCH_STEPS * size for role, size in node_bytes.items()}}

    @staticmethod
    def message_class(topic: str) -> Any:
        """The message class of ``topic``."""
        from std_msgs.msg import UInt8MultiArray

        from ck_contract import messages

        return UInt8MultiArray if topic.startswith(_OWN) else messages.TOPIC_CLASSES[topic]

    def payload(self, topic: str, k: int) -> bytes:
        """Serialised message of ``topic`` at step ``k`` (the contract's payload, every value zero,
        or a UInt8MultiArray of the size the pattern gives the topic)."""
        if not topic.startswith(_OWN):
            return self._cdr.payload(k * self.period_ns, self._zero[topic])
        size = max(self._own_size[topic], _OWN_STEP.size)
        head = b"\x00\x01\x00\x00" + struct.pack("<III", 0, 0, size)
        return head + _OWN_STEP.pack(k) + bytes(size - _OWN_STEP.size)

    def step(self, topic: str, data: bytes) -> int:
        """The step of received ``data`` on ``topic``."""
        if topic.startswith(_OWN):
            return _OWN_STEP.unpack_from(data, _OWN_STEP_OFFSET)[0]
        return self._cdr.stamp_ns_of(data) // self.period_ns


def serve(pattern_name: str, role: str, steps: int, pace: float, report_path: Path) -> None:
    """Run ``role`` of a pattern for ``steps`` steps in this process (ROS domain from the
    environment); write its report (JSON) to ``report_path`` before the teardown, which the
    launcher does not wait for."""
    from ck_contract import messages, pacing, transport
    from ck_contract.log_dir import use_log_dir
    from ck_contract.teardown import one_cpu
    from ck_contract.timebase import period_ns

    transport.use_graph_profiles()
    use_log_dir()
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import String

    pattern = PATTERNS[pattern_name]
    codec = _Payloads(period_ns(1e-3))
    recorder = role == RECORDER
    inputs = tuple((name, 0) for name in pattern.recorder_inputs()) if recorder else pattern.inputs[role]
    outputs = () if recorder else pattern.outputs[role]
    batch_topic = f"{_OWN}record/{role}" if pattern.recorder == "batched" and not recorder else ""
    per_input = -(-steps // BATCH_STEPS) if pattern.recorder == "batched" else steps
    warm_up = -(-WARM_UP_STEPS // BATCH_STEPS) if pattern.recorder == "batched" else WARM_UP_STEPS
    rclpy.init(args=[])
    node = rclpy.create_node(f"messaging_{role}")
    pubs = {name: node.create_publisher(codec.message_class(name), name, messages.LOCKSTEP_QOS)
            for name in (*outputs, *((batch_topic,) if batch_topic else ()))}
    arrived: set[tuple[str, int]] = set()
    state = {"k": 0, "received": 0, "cpu0": 0.0, "t0": 0.0}
    pacer = pacing.Pacer(codec.period_ns, pace) if pace > 0 and role == _PLANT else None
    last_in = [time.monotonic()]

    def publish(k: int) -> None:
        if pacer is not None:
            pacer.release(k)
        for name in outputs:
            pubs[name].publish(codec.payload(name, k))
        if batch_topic and ((k + 1) % BATCH_STEPS == 0 or k == steps - 1):
            pubs[batch_topic].publish(codec.payload(batch_topic, k))

    def step_ready(k: int) -> bool:
        return all(k < lag or (name, k - lag) in arrived for name, lag in inputs)

    def advance() -> None:
        while state["k"] < steps and step_ready(state["k"]):
            k = state["k"]
            arrived.difference_update((name, k - lag) for name, lag in inputs)
            if k == WARM_UP_STEPS:
                state["t0"], state["cpu0"] = time.perf_counter(), time.process_time()
            if role != _PLANT:
                publish(k)
            elif k + 1 < steps:
                publish(k + 1)
            state["k"] += 1

    def on_message(name: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            last_in[0] = time.monotonic()
            state["received"] += 1
            if recorder:
                if state["received"] == warm_up * len(inputs):
                    state["t0"], state["cpu0"] = time.perf_counter(), time.process_time()
                return
            arrived.add((name, codec.step(name, data)))
            advance()
        return callback

    subs = [node.create_subscription(codec.message_class(name), name, on_message(name), messages.LOCKSTEP_QOS,
                                     raw=True) for name, _ in inputs]
    ready: set[str] = set()
    ready_pub = node.create_publisher(String, READY_TOPIC, messages.READY_QOS)
    node.create_subscription(String, READY_TOPIC, lambda msg: ready.add(msg.data), messages.READY_QOS)
    executor = EventsExecutor()
    executor.add_node(node)
    expected = per_input * len(inputs)
    try:
        _barrier(executor, pubs, subs, pattern, ready, ready_pub, role)
        if role == _PLANT:
            publish(0)
        last_in[0] = time.monotonic()
        while (state["received"] < expected) if recorder else (state["k"] < steps):
            executor.spin_once(timeout_sec=0.5)
            if time.monotonic() - last_in[0] > SILENCE_S:
                raise CkDriveError(f"messaging {pattern_name!r}: {role!r} received nothing for {SILENCE_S:g} s "
                                   f"({state['received']} of {expected} messages)")
        report: dict[str, Any] = {"role": role, "cpu_s": time.process_time() - state["cpu0"],
                                  "timed_steps": steps - WARM_UP_STEPS, "received": state["received"]}
        if role == _PLANT:
            report["us_per_step"] = (time.perf_counter() - state["t0"]) / (steps - WARM_UP_STEPS) * 1e6
            if pacer is not None:
                jitter = pacing.jitter_statistics(pacer.jitter_ns)
                report.update(misses=pacer.misses, released=len(pacer.jitter_ns),
                              worst_lateness_ms=pacer.worst_lateness_ns / 1e6,
                              **{f"jitter_{name}_ms": value / 1e6 for name, value in jitter.items()})
        from rclpy.duration import Duration

        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2.0))
        partial = report_path.with_suffix(".partial")
        partial.write_text(json.dumps(report), encoding="utf-8")
        partial.replace(report_path)
    finally:
        with one_cpu():  # the node takes the DDS participant with it
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()


def _barrier(executor: Any, pubs: dict[str, Any], subs: list[Any], pattern: Pattern, ready: set[str],
             ready_pub: Any, role: str) -> None:
    """Spin until this process is matched (every output has its readers, every input a writer)
    and, for the plant, every other process said so on :data:`READY_TOPIC`."""
    from std_msgs.msg import String

    others = set(pattern.roles()) - {_PLANT}
    announced = False
    give_up = time.monotonic() + 30.0
    while True:
        executor.spin_once(timeout_sec=0.05)
        matched = (all(pub.get_subscription_count() >= pattern.readers(name) for name, pub in pubs.items())
                   and all(sub.get_publisher_count() >= 1 for sub in subs))
        if matched and not announced:
            ready_pub.publish(String(data=role))
            announced = True
        if announced and (role != _PLANT or others <= ready):
            return
        if time.monotonic() > give_up:
            raise CkDriveError(f"messaging: {role!r} not matched after 30 s")


def measure(pattern_name: str, steps: int, pace: float = 0.0, priority: int = 0) -> dict[str, Any]:
    """Run a pattern in processes of its own (under SCHED_FIFO ``priority`` when > 0) in a leased
    domain; returns the plant's report with the pattern's counts and the CPU of every process."""
    from ck_drive.domains import DomainLease
    from ck_drive.graph import die_with_parent, stop_children
    from ck_drive.realtime import fifo_scheduling

    if pattern_name not in PATTERNS:
        raise CkDriveError(f"messaging pattern {pattern_name!r}; allowed: {', '.join(PATTERNS)}")
    if steps <= WARM_UP_STEPS:
        raise CkDriveError(f"messaging steps {steps}; allowed: more than {WARM_UP_STEPS}")
    pattern = PATTERNS[pattern_name]
    lease = DomainLease()
    children: dict[str, subprocess.Popen[bytes]] = {}
    try:
        env = {**os.environ, **lease.env()}
        with temporary_folder("messaging") as folder, fifo_scheduling(priority):
            for role in pattern.roles():
                with open(Path(folder) / f"{role}.log", "wb") as log:
                    children[role] = subprocess.Popen(
                        [sys.executable, "-m", "ck_drive.messaging", pattern_name, role, str(steps), repr(pace),
                         str(Path(folder) / f"{role}.json")],
                        env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                        preexec_fn=die_with_parent)
            give_up = time.monotonic() + steps * 0.05 + 60.0
            reports = {role: _report(role, child, Path(folder), give_up) for role, child in children.items()}
    finally:
        stop_children(children)
        lease.release()
    plant = reports[_PLANT]
    result = {"pattern": pattern_name, "steps": steps, "pace": pace, "realtime_priority": priority,
              "processes": len(children), "writes_per_step": pattern.writes_per_step(),
              "deliveries_per_step": pattern.deliveries_per_step(),
              "cpu_us_per_step": sum(r["cpu_s"] for r in reports.values()) / plant["timed_steps"] * 1e6,
              **{k: v for k, v in plant.items() if k not in ("role", "cpu_s", "received")}}
    if pace > 0:
        result["miss_pct"] = 100.0 * plant["misses"] / plant["released"]
    return result


def _report(role: str, child: subprocess.Popen[bytes], folder: Path, give_up: float) -> dict[str, Any]:
    """The report ``child`` wrote to ``<folder>/<role>.json`` (it may still be tearing down);
    CkDriveError naming the role, with its last line of output, when it failed or wrote none by
    ``give_up`` (monotonic s)."""
    report = folder / f"{role}.json"
    while not report.exists():
        code = child.poll()
        if code is not None or time.monotonic() > give_up:
            if report.exists():  # written just before it exited
                break
            lines = (folder / f"{role}.log").read_text(encoding="utf-8", errors="replace").strip().splitlines()
            what = f"exited with code {code}" if code is not None else "wrote no report in time"
            raise CkDriveError(f"messaging: process {role!r} {what}: {lines[-1] if lines else 'no output'}")
        time.sleep(0.05)
    return json.loads(report.read_text(encoding="utf-8"))


def messaging_bench(steps: int, priorities: list[int], repeats: int = 1, show_progress: bool = False) -> dict[str, Any]:
    """Every pattern as fast as it goes, then at pace 1 (1 kHz) with each SCHED_FIFO priority of
    ``priorities`` (0: ordinary scheduling), the whole series ``repeats`` times in turn (a slow
    spell of the machine then spreads over every pattern); ``{"machine": ..., "runs": [...]}``."""
    from tqdm import tqdm

    from ck_drive.machine import machine_facts
    from ck_drive.progress import bar_disabled
    from ck_drive.realtime import check_priorities

    check_priorities("real-time priorities", priorities)
    series = [(name, 0.0, 0) for name in PATTERNS] + [(name, 1.0, p) for name in PATTERNS for p in priorities]
    runs = []
    for name, pace, priority in tqdm(series * repeats, unit="run", desc="ckdrive bench messaging", file=sys.stderr,
                                     disable=bar_disabled(show_progress), leave=False):
        runs.append({**measure(name, steps, pace, priority), "load_average_1min": os.getloadavg()[0]})
    return {"machine": machine_facts(), "repeats": repeats, "runs": runs}


def format_messaging(result: dict[str, Any]) -> str:
    """:func:`messaging_bench` as a table (medians over the repeats, the least and the most in
    brackets when there are several), with the machine it was measured on."""
    from ck_drive.machine import describe

    groups: dict[tuple[str, float, int], list[dict[str, Any]]] = {}
    for run in result["runs"]:
        groups.setdefault((run["pattern"], run["pace"], run["realtime_priority"]), []).append(run)

    def spread(runs: list[dict[str, Any]], key: str, digits: int) -> str:
        values = sorted(run[key] for run in runs)
        text = f"{statistics.median(values):.{digits}f}"
        return text + (f" ({values[0]:.{digits}f}-{values[-1]:.{digits}f})" if len(values) > 1 else "")

    titles = ("pattern", "processes", "writes/step", "deliveries/step", "pace", "scheduling", "us/step",
              "CPU us/step", "misses %", "jitter p99 ms")
    rows = []
    for (name, pace, priority), runs in groups.items():
        first = runs[0]
        rows.append((name, str(first["processes"]), f"{first['writes_per_step']:g}",
                     f"{first['deliveries_per_step']:g}", f"{pace:g}", f"FIFO {priority}" if priority else "ordinary",
                     spread(runs, "us_per_step", 0), spread(runs, "cpu_us_per_step", 0),
                     spread(runs, "miss_pct", 2) if pace > 0 else "-",
                     spread(runs, "jitter_p99_ms", 3) if pace > 0 else "-"))
    lines = text_table(titles, rows)
    lines.append(f"messaging patterns, no model, 1 kHz steps ({WARM_UP_STEPS} untimed), median of "
                 f"{result['repeats']} (least-most); {describe(result['machine'])}; pace 1: misses of the plant's "
                 "deadlines (ck_contract.pacing)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m ck_drive.messaging PATTERN ROLE STEPS PACE REPORT_JSON``: one process of a pattern."""
    pattern_name, role, steps, pace, report = (sys.argv[1:] if argv is None else argv)[:5]
    try:
        serve(pattern_name, role, int(steps), float(pace), Path(report))
    except CkDriveError as exc:
        print(f"error: {exc}", flush=True)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
