"""The torque protections trip on a command held at its limit and on a loop that swings at full
torque, and never on what a stable loop commands."""

from __future__ import annotations

import math

import pytest

from ck_master_ctrl_pkg.torque_monitor import TorqueLimitTrip, TorqueMonitor, UnstableLoopTrip

PERIOD_S = 0.001


def feed(monitor: TorqueMonitor, torques_Nm: list[float]) -> int:
    """Steps checked before a trip (all of them when none trips)."""
    for k, torque in enumerate(torques_Nm):
        monitor.check(k, torque)
    return len(torques_Nm)


def test_a_command_held_at_its_limit_trips_after_the_limit_time(make_params) -> None:
    p = make_params({"protection.torque_limit_time_s": 0.05})
    limit = float(p["motor.torque_limit_Nm"])
    with pytest.raises(TorqueLimitTrip, match=r"torque-limit trip at step 50: .* 0\.051 s"):
        feed(TorqueMonitor(p), [limit] * 30 + [-limit] * 30)  # its sign does not matter
    assert feed(TorqueMonitor(p), ([limit] * 50 + [0.0]) * 4) == 204, "a break restarts the count"


def test_a_full_torque_oscillation_trips_and_a_slow_one_does_not(make_params) -> None:
    p = make_params()
    swing = 2.0 * float(p["motor.rated_torque_Nm"])
    reversals = int(p["protection.oscillation_reversals"])
    fast = [swing * math.copysign(1.0, math.sin(2 * math.pi * 20.0 * k * PERIOD_S + 0.1)) for k in range(1000)]
    with pytest.raises(UnstableLoopTrip, match=f"swung .* {reversals + 1} times"):
        feed(TorqueMonitor(p), fast)
    # A 1 Hz swing (two reversals a second) and a fast ripple below rated torque are a stable loop's.
    slow = [swing * math.sin(2 * math.pi * 1.0 * k * PERIOD_S) for k in range(5000)]
    ripple = [0.9 * float(p["motor.rated_torque_Nm"]) * (-1) ** k for k in range(5000)]
    assert feed(TorqueMonitor(p), slow) == 5000
    assert feed(TorqueMonitor(p), ripple) == 5000
