"""The three executors record bit-identical runs (message bytes compared one by one)."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from ck_drive.run_spec import prepare
from ck_drive.runner import execute


def messages_by_topic(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """(log time, CDR bytes) of every message, per topic, read with CRC validation."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    for msgs in out.values():
        msgs.sort(key=lambda m: m[0])
    return out


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("executors")
    paths = {}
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
