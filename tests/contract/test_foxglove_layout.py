"""foxglove/ckdrive.json is the layout ck_drive.foxglove_layout builds, and reads only recorded topics."""

from __future__ import annotations

import json
import re
from pathlib import Path

from ck_contract import pacing
from ck_contract import topics as t
from ck_contract.node_params import PARAMETER_CHANGES_TOPIC
from ck_contract.topics import resolved
from ck_drive.foxglove_layout import ERROR_TOPIC, layout_json

LAYOUT = Path(__file__).resolve().parents[2] / "foxglove" / "ckdrive.json"


def panels(node: dict) -> list[dict]:
    if node.get("type") == "panel":
        return [node]
    return [p for item in node.get("items", []) for p in panels(item["content"])]


def test_the_shipped_layout_is_the_generated_one() -> None:
    assert LAYOUT.read_text(encoding="utf-8") == layout_json(), \
        "regenerate: python -m ck_drive.foxglove_layout > foxglove/ckdrive.json"


def test_every_panel_reads_a_recorded_topic_or_the_layouts_own_script() -> None:
    doc = json.loads(LAYOUT.read_text(encoding="utf-8"))
    recorded = {resolved(spec.name) for spec in t.TOPICS} | {resolved(pacing.PACING_TOPIC),
                                                            resolved(PARAMETER_CHANGES_TOPIC)}
    found = panels(doc["content"])
    assert [p["panelType"] for p in found].count("Plot") == 4
    paths = [s["value"] for p in found if p["panelType"] == "Plot" for s in p["config"]["paths"]]
    paths += [p["config"].get("topicToRender") or p["config"]["topicPath"] for p in found
              if p["panelType"] in ("DiagnosticsDetail", "RawMessages")]
    assert sorted(p["panelType"] for p in found if p["panelType"] != "Plot") == [
        "DiagnosticsDetail", "Parameters", "RawMessages", "RawMessages"]
    for path in paths:
        name = re.match(r"^(/[\w/]+?)(?:\.|$)", path).group(1)
        assert name in recorded | {ERROR_TOPIC}, path
    script = doc["userScripts"]["position_error"]["sourceCode"]
    inputs = json.loads(re.search(r"export const inputs = (\[.*\]);", script).group(1))
    assert set(inputs) <= recorded
    assert f'export const output = "{ERROR_TOPIC}";' in script
