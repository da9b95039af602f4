"""Pacer: releases at t0 + k·T/F, counts deadline misses, keeps the worst lateness and the jitter."""

from __future__ import annotations

import pytest

from ck_contract import cdr, pacing


class FakeClock:
    """A monotonic clock (ns) that moves only when slept on or told to; sleeps overshoot by ``overshoot_ns``."""

    def __init__(self, overshoot_ns: int = 0) -> None:
        self.now_ns = 1_000_000_000
        self.overshoot_ns = overshoot_ns
        self.slept_s: list[float] = []

    def clock(self) -> int:
        return self.now_ns

    def sleep(self, seconds: float) -> None:
        self.slept_s.append(seconds)
        self.now_ns += round(seconds * 1e9) + self.overshoot_ns


def make(factor: float = 1.0, overshoot_ns: int = 0, policy: str = "wait") -> tuple[pacing.Pacer, FakeClock]:
    clock = FakeClock(overshoot_ns)
    return pacing.Pacer(1_000_000, factor, policy, clock.clock, clock.sleep), clock


def test_steps_are_released_at_their_deadlines_not_before() -> None:
    pacer, clock = make(factor=2.0)  # 1 ms period at twice real time: a deadline every 0.5 ms
    t0 = clock.now_ns + 100_000  # step 0 is released after 0.1 ms of work: the clock starts then
    for k in range(5):
        clock.now_ns += 100_000  # the step's work: 0.1 ms
        pacer.release(k)
        assert clock.now_ns == t0 + k * 500_000
    assert pacer.misses == 0
    assert pacer.jitter_ns == [0, 0, 0, 0, 0]


def test_a_step_ready_after_its_deadline_is_a_miss_with_its_lateness() -> None:
    pacer, clock = make()
    pacer.release(0)
    clock.now_ns += 2_500_000  # step 1's inputs come 1.5 ms after its deadline
    assert pacer.release(1) == 1_500_000
    clock.now_ns += 100_000  # step 2 is ready 0.4 ms late: no wait, a second miss
    assert pacer.release(2) == 600_000
    pacer.release(3)  # ready early: waits for its deadline
    assert (pacer.misses, pacer.worst_lateness_ns) == (2, 1_500_000)
    assert pacer.jitter_ns[-1] == 0


def test_sleep_overshoot_is_jitter_not_a_miss() -> None:
    pacer, _clock = make(overshoot_ns=70_000)
    for k in range(4):
        pacer.release(k)
    assert pacer.misses == 0
    assert pacer.jitter_ns == [0, 70_000, 70_000, 70_000]


def test_jitter_statistics_are_nearest_rank() -> None:
    values = list(range(1, 201))  # 1 .. 200
    assert pacing.jitter_statistics(values) == {"median": 100, "p99": 198, "max": 200}
    assert pacing.jitter_statistics([]) == {}


def test_the_report_round_trips_through_cdr_and_becomes_the_run_status() -> None:
    pacer, clock = make(policy="hold")
    pacer.release(0)
    clock.now_ns += 3_000_000
    pacer.release(1)
    pacer.note_held(1, ("master/torque_command",))
    first = pacer.report(1, 1_000_000, final=False)
    pacer.note_held(2, ("master/torque_command", "slave/torque_command"))
    last = pacer.report(2, 2_000_000, final=True)
    decoded = [cdr.decode_diagnostic(cdr.encode_diagnostic(r)) for r in (first, last)]
    assert decoded == [first, last]
    assert not pacing.is_final(decoded[0]) and pacing.is_final(decoded[1])
    status = pacing.status_fields([pacing.report_fields(r) for r in decoded])
    assert status["pacing_deadline_misses"] == "1"
    assert status["pacing_worst_lateness_ns"] == "2000000"
    assert pacing.parse_held(status["pacing_held"]) == [
        (1, ("master/torque_command",)), (2, ("master/torque_command", "slave/torque_command"))]
    assert status["pacing_jitter_max_ns"] == "2000000"
    assert pacing.status_fields([]) == {}


@pytest.mark.parametrize("factor", [0.0, -1.0, float("inf"), float("nan")])
def test_a_factor_that_is_not_positive_and_finite_is_refused(factor: float) -> None:
    with pytest.raises(ValueError, match="pace factor"):
        pacing.Pacer(1_000_000, factor)
