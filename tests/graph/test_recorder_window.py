"""A recorder slower than the lockstep holds the plant back instead of losing samples.

The writers keep the last ``QOS.depth`` samples of each topic; a recorder further behind than
that would lose the oldest. The plant runs at most ``RECORDER_WINDOW_STEPS`` steps ahead of the
recorder's reported progress, so a run whose recorder takes 3 ms a step (three times the
lockstep's own pace) still records every message.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest
from helpers import messages_by_topic

from ck_contract import topics as t
from ck_contract.lockstep_node import RECORDER_WINDOW_STEPS
from ck_contract.scenarios import builtin_scenario
from ck_contract.topics import resolved
from ck_drive import graph
from ck_drive.recorder_node import RecorderNode
from ck_drive.run_spec import prepare
from ck_drive.runner import execute

N_STEPS = 3000
RECORD_S_PER_STEP = 0.003
LOCKSTEP_S_PER_STEP = 0.0012  # at most, on 2 CPUs (docs/benchmarks.md)


class SlowRecorder(RecorderNode):
    """A recorder that takes RECORD_S_PER_STEP for every /clock message it writes."""

    def _on_message(self, topic: str) -> Any:
        callback = super()._on_message(topic)
        if topic != t.CLOCK:
            return callback

        def slow(data: bytes) -> None:
            time.sleep(RECORD_S_PER_STEP)
            callback(data)

        return slow


@pytest.mark.usefixtures("no_user_domain")
def test_a_slow_recorder_slows_the_run_and_loses_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    unbounded_lag_steps = N_STEPS * (1.0 - LOCKSTEP_S_PER_STEP / RECORD_S_PER_STEP)
    assert unbounded_lag_steps > t.QOS.depth > RECORDER_WINDOW_STEPS, \
        "without the window the recorder would not fall far enough behind to lose samples"
    monkeypatch.setattr(graph, "RecorderNode", SlowRecorder)
    scenario = {**builtin_scenario("reversal_disturbance"), "duration_s": N_STEPS * 0.001}
    scenario_file = tmp_path / "scenario.json"
    scenario_file.write_text(json.dumps(scenario), encoding="utf-8")
    spec = prepare("reversal_disturbance", executor="processes", scenario_file=str(scenario_file),
                   bag_path=tmp_path / "slow.mcap")
    start = time.monotonic()
    outcome = execute(spec, show_progress=False)
    assert outcome.complete, outcome.reason
    assert time.monotonic() - start > N_STEPS * RECORD_S_PER_STEP, "the recorder was not the bottleneck"
    recorded = messages_by_topic(outcome.bag_path)
    assert sorted(recorded) == sorted(resolved(topic.name) for topic in t.TOPICS)
    for topic, msgs in recorded.items():
        assert len(msgs) == N_STEPS, topic
