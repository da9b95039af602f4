"""A replacement master written from docs/contract.md alone (rclpy and the message types, no
ckdrive module) takes the master's place in a processes run: the run completes and the bag
holds the torques it computed."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from helpers import CKDRIVE, launched, messages_by_topic, printed_domain, run_env, run_status
from mcap.reader import make_reader
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Float64, String

LOCKSTEP = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST, depth=1000)
READY = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                   history=HistoryPolicy.KEEP_LAST, depth=10)
PERIOD_NS = 1_000_000
STIFFNESS_NM_PER_M = 2.0e5
DAMPING_NMS_PER_RAD = 5.0


class HoldPositionMaster:
    """The contract's master, holding the carriage where step 0 finds it:
    tau = K (x_ref - x_scale) - D w_master."""

    def __init__(self, context: Context) -> None:
        self.node = rclpy.create_node("master", namespace="/ck", context=context)
        self.torque_pub = self.node.create_publisher(JointState, "master/torque_command", LOCKSTEP)
        self.reference_pub = self.node.create_publisher(JointState, "master/reference", LOCKSTEP)
        self.ready_pub = self.node.create_publisher(String, "lockstep/ready", READY)
        self.subs = [
            self.node.create_subscription(JointState, "plant/joint_states", self.on_state, LOCKSTEP),
            self.node.create_subscription(WrenchStamped, "dob/estimate", lambda _m: None, LOCKSTEP),
            self.node.create_subscription(WrenchStamped, "slave/preload_command", lambda _m: None, LOCKSTEP),
            self.node.create_subscription(Temperature, "plant/bed_temperature", lambda _m: None, LOCKSTEP),
        ]
        self.announced = False
        self.x_ref_m: float | None = None
        self.torques_Nm: list[float] = []

    def announce_when_matched(self) -> None:
        """Start barrier: torque readers plant, dob, recorder; reference reader recorder; every input a writer."""
        matched = (self.torque_pub.get_subscription_count() >= 3 and self.reference_pub.get_subscription_count() >= 1
                   and all(s.get_publisher_count() >= 1 for s in self.subs))
        if matched and not self.announced:
            self.ready_pub.publish(String(data="master"))
            self.announced = True

    def on_state(self, msg: JointState) -> None:
        k = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) // PERIOD_NS
        assert k == len(self.torques_Nm), f"step {k} after {len(self.torques_Nm)} steps"
        scale_m = msg.position[msg.name.index("carriage_scale")]
        if self.x_ref_m is None:
            self.x_ref_m = scale_m
        torque_Nm = (STIFFNESS_NM_PER_M * (self.x_ref_m - scale_m)
                     - DAMPING_NMS_PER_RAD * msg.velocity[msg.name.index("master_motor")])
        self.torques_Nm.append(torque_Nm)
        command = JointState(name=["master_motor"], effort=[torque_Nm])
        command.header.stamp = msg.header.stamp
        reference = JointState(name=["carriage_reference"], position=[self.x_ref_m], velocity=[0.0], effort=[0.0])
        reference.header.stamp = msg.header.stamp
        self.torque_pub.publish(command)
        self.reference_pub.publish(reference)


def run_with_outside_master(bag: Path, make_master: Callable[[Context], HoldPositionMaster],
                            *extra: str, executor: str = "processes") -> tuple[int, str, HoldPositionMaster]:
    """``step`` on ``executor`` with the master ``make_master(context)`` builds in place of ours, spun
    in this process in the domain the launcher prints; returns the launcher's exit code, its output,
    and the master."""
    with launched(bag, "step", extra=("--external", "master", *extra), executor=executor) as launcher:
        context = Context()
        rclpy.init(context=context, domain_id=printed_domain(launcher))
        try:
            master = make_master(context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(master.node)
            deadline = time.monotonic() + 120.0
            while launcher.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
                master.announce_when_matched()
            executor.shutdown()
            master.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        out, err = launcher.communicate(timeout=30)
    return launcher.returncode, out + err, master


def test_an_outside_master_from_the_contract_runs_the_scenario(tmp_path: Path) -> None:
    bag = tmp_path / "outside.mcap"
    code, output, master = run_with_outside_master(bag, HoldPositionMaster)
    assert code == 0, output
    status = run_status(bag)
    assert status["complete"] == "true"
    assert len(master.torques_Nm) == int(status["n_steps"])
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with open(bag, "rb") as f:
        recorded = [typestore.deserialize_cdr(m.data, "sensor_msgs/msg/JointState").effort[0]
                    for _s, _c, m in make_reader(f).iter_messages(topics=["/ck/master/torque_command"])]
    assert recorded == master.torques_Nm
    assert max(abs(x) for x in recorded) > 0.0


class FallsSilentMaster(HoldPositionMaster):
    """The contract's master that stops publishing after ``SILENT_AFTER_STEPS`` steps and stays
    alive (a node hung in its own code): no exit, no error line, no stopped process to see."""

    SILENT_AFTER_STEPS = 50

    def on_state(self, msg: JointState) -> None:
        if len(self.torques_Nm) < self.SILENT_AFTER_STEPS:
            super().on_state(msg)


def test_an_outside_node_that_falls_silent_is_named_not_the_nodes_that_waited_for_it(tmp_path: Path) -> None:
    """The nodes waiting for the silent master fail on lockstep.timeout_s; the run names the
    master, whose topics the recorder holds the fewest messages of, and what the waiting node said.
    Which node times out first is a race (seen: a node waiting for the master's step 50, and the
    injector, which had answered step 50, waiting for the plant's step 51)."""
    bag = tmp_path / "silent.mcap"
    code, output, master = run_with_outside_master(bag, FallsSilentMaster, "--set", "lockstep.timeout_s=2")
    assert code == 1, output
    error, = (line for line in output.splitlines() if line.startswith("error:"))
    assert error.startswith("error: run failed: node 'master' failed: its output went missing first (recorded: "), \
        error
    assert f"after {FallsSilentMaster.SILENT_AFTER_STEPS} messages); node " in error, error
    assert re.search(r"node '\w+' reported: waited \d+\.\d s for step 5[01]: no message on '[\w/]+' "
                     r"\(from '\w+'\)", error), error
    assert run_status(bag)["complete"] == "false"
    assert len(master.torques_Nm) == FallsSilentMaster.SILENT_AFTER_STEPS


class WrongTorqueMaster(HoldPositionMaster):
    """A master of one's own whose torque publisher is not the contract's: ``msg_type`` with ``qos``."""

    def __init__(self, context: Context, msg_type: type, qos: QoSProfile) -> None:
        super().__init__(context)
        self.node.destroy_publisher(self.torque_pub)
        self.torque_pub = self.node.create_publisher(msg_type, "master/torque_command", qos)


@pytest.mark.parametrize(("msg_type", "qos", "said"), [
    (Float64, LOCKSTEP, "a writer of std_msgs/msg/Float64 is on it; allowed: sensor_msgs/msg/JointState"),
    (JointState, QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, depth=10),
     "a writer of sensor_msgs/msg/JointState with QoS it does not match is on it (best_effort, volatile)"),
], ids=["type", "qos"])
def test_an_outside_node_whose_writer_does_not_match_is_named_with_what_is_wrong(
        tmp_path: Path, msg_type: type, qos: QoSProfile, said: str) -> None:
    bag = tmp_path / "never.mcap"
    code, output, _ = run_with_outside_master(bag, lambda c: WrongTorqueMaster(c, msg_type, qos),
                                              "--set", "lockstep.start_timeout_s=12")
    assert code == 1, output
    # said while it waits (every 10 s), and when it gives up
    assert re.search(r"still waiting, 1\d s of lockstep.start_timeout_s = 12 s: topics without a writer: "
                     rf"'/ck/master/torque_command' \(from 'master'\): {re.escape(said)}", output), output
    assert f"no step completed within lockstep.start_timeout_s = 12 s; topics without a writer: " \
           f"'/ck/master/torque_command' (from 'master'): {said}" in output, output


class ReplacedMaster(HoldPositionMaster):
    """An outside master whose torque publisher is first of the wrong type (std_msgs/Float64), as a
    first try of one's own node is, and after a while the contract's: destroyed at 3 s, the right
    one made at 5 s, as a user stops the wrong node and starts the right one."""

    def __init__(self, context: Context) -> None:
        super().__init__(context)
        self.node.destroy_publisher(self.torque_pub)
        self.torque_pub = self.node.create_publisher(Float64, "master/torque_command", LOCKSTEP)
        self.made_s = time.monotonic()
        self.stage = "wrong"

    def announce_when_matched(self) -> None:
        elapsed_s = time.monotonic() - self.made_s
        if self.stage == "wrong" and elapsed_s > 3.0:
            self.node.destroy_publisher(self.torque_pub)
            self.stage = "none"
        elif self.stage == "none" and elapsed_s > 5.0:
            self.torque_pub = self.node.create_publisher(JointState, "master/torque_command", LOCKSTEP)
            self.stage = "right"
        if self.stage == "right":
            super().announce_when_matched()


def test_a_writer_of_the_wrong_type_replaced_by_the_right_one_is_not_taken_for_the_run_s(tmp_path: Path) -> None:
    """The wrong writer is named while the run waits; once the right one replaces it, the run
    takes that one as the topic's writer and completes (the wrong one was never pinned)."""
    bag = tmp_path / "replaced.mcap"
    code, output, master = run_with_outside_master(bag, ReplacedMaster, "--set", "lockstep.start_timeout_s=30")
    assert code == 0, output
    assert run_status(bag)["complete"] == "true"
    assert len(master.torques_Nm) == int(run_status(bag)["n_steps"])


def test_an_outside_master_in_a_composed_run_gives_the_bag_of_a_processes_run(tmp_path: Path) -> None:
    """The rest of the graph in one process (composed) or in one process per node: the same
    outside master gives the same messages on every topic, its own as it sent them."""
    bags = {}
    for executor in ("composed", "processes"):
        bags[executor] = tmp_path / f"{executor}.mcap"
        code, output, master = run_with_outside_master(bags[executor], HoldPositionMaster, executor=executor)
        assert code == 0, output
        assert "waiting for the outside node 'master'" in output
        assert run_status(bags[executor])["complete"] == "true"
        assert len(master.torques_Nm) == int(run_status(bags[executor])["n_steps"])
    composed, processes = (messages_by_topic(bags[e]) for e in ("composed", "processes"))
    assert sorted(composed) == sorted(processes)
    for topic, messages in processes.items():
        if not topic.endswith(("pacing", "parameter_changes")):
            assert composed[topic] == messages, topic


def test_the_shipped_master_started_as_the_waiting_line_says_runs_the_runs_scenario(tmp_path: Path) -> None:
    """The waiting line names the run's parameter file: the shipped master started with it, as
    the line says, plays the run's scenario (here not the default one) and the run is the direct
    run, bit for bit."""
    bag = tmp_path / "outside.mcap"
    launcher = subprocess.Popen([CKDRIVE, "run", "step", "--executor", "composed", "--external", "master", "--bag",
                                 str(bag), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=run_env())
    master = None
    try:
        assert launcher.stderr is not None
        line = next(line for line in launcher.stderr if "waiting for the outside node 'master'" in line)
        told = dict(re.findall(r"(ROS_\w+)=(\w+)", line.split("; it reads", 1)[0]))
        assert set(told) == {"ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"}, line
        command = re.search(r"\(the shipped node: (master_node [^)]*)\)", line).group(1).split()
        env = {**run_env(), **told}
        master = subprocess.Popen([str(Path(sys.executable).parent / command[0]), *command[1:]], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        _, err = launcher.communicate(timeout=180)
        assert launcher.returncode == 0, err
        assert master.wait(timeout=60) == 0, master.communicate()[0]
    finally:
        for process in (launcher, master):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
    direct = tmp_path / "direct.mcap"
    done = subprocess.run([CKDRIVE, "run", "step", "--bag", str(direct), "--no-progress"], capture_output=True,
                          text=True, timeout=120, env=run_env())
    assert done.returncode == 0, done.stderr
    ours, theirs = messages_by_topic(bag), messages_by_topic(direct)
    for topic, messages in theirs.items():
        if not topic.endswith(("pacing", "parameter_changes")):
            assert ours[topic] == messages, topic
