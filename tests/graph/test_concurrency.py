"""Runs at the same time do not hear each other: each records what the same run records alone."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path

from helpers import launched, messages_by_topic

SCENARIO = "step"
CONCURRENT_RUNS = 4
RUN_TIMEOUT_S = 80.0


def test_concurrent_processes_runs_record_the_bytes_of_a_run_alone(tmp_path: Path) -> None:
    alone = tmp_path / "alone.mcap"
    with launched(alone, SCENARIO) as launcher:
        _out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
        assert launcher.returncode == 0, err
    reference = messages_by_topic(alone)

    bags = [tmp_path / f"concurrent_{i}.mcap" for i in range(CONCURRENT_RUNS)]
    with ExitStack() as stack:
        launchers = [stack.enter_context(launched(bag, SCENARIO)) for bag in bags]
        errors = [launcher.communicate(timeout=RUN_TIMEOUT_S)[1] for launcher in launchers]
    assert [launcher.returncode for launcher in launchers] == [0] * CONCURRENT_RUNS, errors
    for bag in bags:
        recorded = messages_by_topic(bag)
        assert sorted(recorded) == sorted(reference), bag.name
        for topic, msgs in reference.items():
            assert recorded[topic] == msgs, f"{bag.name}: {topic} differs from the run alone"
