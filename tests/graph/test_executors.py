"""The three executors record bit-identical runs (message bytes compared one by one)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import messages_by_topic

from ck_drive.run_spec import prepare
from ck_drive.runner import execute


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("executors")
    paths = {}
    with pytest.MonkeyPatch.context() as env:
        env.delenv("ROS_DOMAIN_ID", raising=False)  # each run leases a domain of its own
        for executor in ("direct", "composed", "processes"):
            spec = prepare("step", executor=executor, bag_path=folder / f"{executor}.mcap")
            outcome = execute(spec, show_progress=False)
            assert outcome.complete, outcome.reason
            paths[executor] = outcome.bag_path
    return paths


@pytest.mark.parametrize("executor", ["composed", "processes"])
def test_executor_matches_direct_bit_for_bit(bags: dict[str, Path], executor: str) -> None:
    reference = messages_by_topic(bags["direct"])
    other = messages_by_topic(bags[executor])
    assert sorted(other) == sorted(reference)
    n_steps = 500
    for topic, msgs in reference.items():
        assert len(msgs) == n_steps, topic
        assert len(other[topic]) == n_steps, topic
        for k, (a, b) in enumerate(zip(msgs, other[topic], strict=True)):
            assert a == b, f"{topic}: step {k} differs between direct and {executor}"
