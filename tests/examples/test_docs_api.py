"""Every Python block of docs/api.md runs, in order, as a user pasting them into one script would."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"


@pytest.mark.usefixtures("no_user_domain")
def test_the_blocks_of_docs_api_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 6
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "docs_api"}
    for n, block in enumerate(blocks):
        exec(compile(block, f"{DOC}:block{n + 1}", "exec"), namespace)
    out = capfd.readouterr().out  # capfd: rclpy's EventsExecutor enables faulthandler on the stderr descriptor
    assert "False" in out and "following-error trip" in out  # the tripped run says so
    assert sorted(os.listdir(tmp_path)) == ["compare", "gains.yaml", "mine.mcap", "plots", "step_dual.mcap",
                                            "step_dual.parquet", "step_single.mcap", "study"]
    study = namespace["done"]
    assert (study.planned, study.ran, study.engine) == (2, 2, "local pool of 2 workers")
    assert sorted(os.listdir(tmp_path / "study")) == ["plots", "results.parquet", "summary.json"]
    assert namespace["mine"].complete and namespace["mine"].analysis.metric("tracking.overshoot_pct") == \
        namespace["result"].analysis.metric("tracking.overshoot_pct")
