"""Parameters the ROS way: a gain set on a running graph applies at a step boundary, is recorded,
is reported by analyze and replayed by a rerun; bad values and read-only parameters are refused."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import rclpy
from helpers import launched, messages_by_topic, printed_domain, run_status
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.context import Context

from ck_analysis.analyze import analyze_bag
from ck_contract import topics as t
from ck_contract.params_doc import sources

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")
GAIN = "master.position_gain_per_s"


def value(v: object) -> ParameterValue:
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v))


def call(node: rclpy.node.Node, context: Context, srv: type, name: str, request: object) -> object:
    client = node.create_client(srv, name)
    assert client.wait_for_service(timeout_sec=20.0), name
    future = client.call_async(request)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 20.0
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    executor.remove_node(node)
    assert future.done(), name
    return future.result()


def set_gain(node: rclpy.node.Node, context: Context, name: str, v: object) -> tuple[bool, str]:
    response = call(node, context, SetParameters, "/ck/master/set_parameters",
                    SetParameters.Request(parameters=[Parameter(name=name, value=value(v))]))
    return response.results[0].successful, response.results[0].reason


def model_topics(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    return {k: v for k, v in messages_by_topic(path).items() if not k.endswith("parameter_changes")}


def test_a_gain_set_live_is_applied_recorded_reported_and_replayed(tmp_path: Path) -> None:
    bag = tmp_path / "live.mcap"
    part = bag.with_name(bag.name + ".part")
    with launched(bag, "reversal_disturbance") as launcher:
        context = Context()
        rclpy.init(context=context, domain_id=printed_domain(launcher))
        try:
            node = rclpy.create_node("tuner", context=context)
            described = call(node, context, DescribeParameters, "/ck/master/describe_parameters",
                             DescribeParameters.Request(names=[GAIN, "carriage.mass_kg"])).descriptors
            assert not described[0].read_only and described[0].floating_point_range[0].to_value == 1e4
            assert described[0].description == sources()[GAIN] != ""
            assert described[1].read_only
            deadline = time.monotonic() + 60.0
            while not (part.exists() and part.stat().st_size > 300_000) and time.monotonic() < deadline:
                time.sleep(0.05)
            ok, reason = set_gain(node, context, GAIN, "banana")
            assert not ok and "type" in reason.lower(), reason
            ok, reason = set_gain(node, context, GAIN, -100.0)
            assert not ok and "range" in reason.lower(), reason
            ok, reason = set_gain(node, context, "carriage.mass_kg", 9000.0)
            assert not ok and "read-only" in reason, reason
            ok, reason = set_gain(node, context, "master.no_such_gain", 1.0)
            assert not ok and reason.startswith("parameter 'master.no_such_gain' is not one of node 'master'"), reason
            ok, reason = set_gain(node, context, GAIN, 250)  # an integer, as `ros2 param set ... 250` sends it
            assert ok, reason
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        _out, err = launcher.communicate(timeout=120)
        assert launcher.returncode == 0, err
    assert run_status(bag)["complete"] == "true"
    changes = analyze_bag(bag)["parameter_changes"]
    assert len(changes) == 1
    change = changes[0]
    assert (change["node"], change["name"], change["new"]) == ("master", GAIN, 250.0)
    assert change["old"] != 250.0 and 0 < change["step"] < 10_000

    # Its effect: the torques of a run without the change are the same up to its step, not after.
    plain = tmp_path / "plain.mcap"
    subprocess.run([CKDRIVE, "run", "reversal_disturbance", "--bag", str(plain), "--no-progress"], check=True,
                   capture_output=True, timeout=120)
    live_torque = model_topics(bag)["/ck/" + t.MASTER_TORQUE]
    plain_torque = model_topics(plain)["/ck/" + t.MASTER_TORQUE]
    k = change["step"]
    assert live_torque[:k] == plain_torque[:k]
    assert live_torque[k] != plain_torque[k]

    # A rerun from the bag's parameters and changes reproduces the run bit for bit.
    rerun = tmp_path / "rerun.mcap"
    result = subprocess.run([CKDRIVE, "run", "--from-bag", str(bag), "--executor", "direct", "--bag", str(rerun),
                             "--no-progress"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"change   step {k}" in result.stdout
    assert model_topics(rerun) == model_topics(bag)


def test_a_live_value_the_start_checks_would_refuse_is_refused_with_their_reason() -> None:
    """A live change passes the cross-checks of a run's parameters, with the run's other values:
    a preload floor one motor cannot hold is refused, as at start, and the node keeps its value."""
    from rclpy.parameter import Parameter as RclpyParameter

    from ck_drive.domains import DomainLease
    from ck_slave_force_pkg.slave_node import SlaveNode

    lease = DomainLease()
    context = Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    try:
        node = SlaveNode(context=context, namespace="/ck")
        before = node.params["slave.preload_min_N"]
        (refused,) = node.set_parameters([RclpyParameter("slave.preload_min_N", value=200_000.0)])
        assert not refused.successful and "beyond what one motor can hold" in refused.reason, refused.reason
        (accepted,) = node.set_parameters([RclpyParameter("slave.preload_min_N", value=before + 500.0)])
        assert accepted.successful, accepted.reason
        assert node._pending == {"slave.preload_min_N": before + 500.0}
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()
