"""The Foxglove layout of a run (``foxglove/ckdrive.json``), built with the Foxglove SDK's layout types.

``python -m ck_drive.foxglove_layout > foxglove/ckdrive.json`` rewrites it; a test fails when the
file and this module disagree. It reads only recorded topics, so it opens a live run
(``ckdrive run --foxglove``), a replay (``ckdrive play --foxglove``) and a bag file alike. The
README explains each panel.
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

from ck_contract import pacing
from ck_contract import topics as t
from ck_contract.node_params import PARAMETER_CHANGES_TOPIC
from ck_contract.topics import resolved

ERROR_TOPIC = "/ckdrive/position_error"
"""Output of the layout's script: servo and tool position error (µm) of every step."""


STATE, REFERENCE, ERRORS = resolved(t.PLANT_STATE), resolved(t.MASTER_REFERENCE), resolved(t.ERROR_SOURCES_TOPIC)
SCALE_INDEX = t.PLANT_JOINTS.index(t.CARRIAGE_SCALE)
CARRIAGE_INDEX = t.PLANT_JOINTS.index(t.CARRIAGE)
ELASTIC_INDEX = t.ERROR_SOURCES.index("elastic")

POSITION_ERROR_SCRIPT = f"""\
// Position error of every step, as ckdrive analyze defines it (docs/metrics.md):
// servo error = scale - reference, tool error = carriage + elastic deflection - reference (um).
import {{ Input }} from "./types.ts";

type Stamp = {{ sec: number; nsec: number }};
type Output = {{ header: {{ stamp: Stamp; frame_id: string }}; servo_error_um: number; tool_error_um: number }};

export const inputs = ["{STATE}", "{ERRORS}", "{REFERENCE}"];
export const output = "{ERROR_TOPIC}";

const state = new Map<number, number[]>();
const elastic = new Map<number, number>();

function key(stamp: Stamp): number {{
  return stamp.sec * 1e9 + stamp.nsec;
}}

export default function script(
  event: Input<"{STATE}"> | Input<"{ERRORS}"> | Input<"{REFERENCE}">,
): Output | undefined {{
  const message = event.message as any;
  const k = key(message.header.stamp);
  if (event.topic === "{STATE}") {{
    state.set(k, message.position);
    return undefined;
  }}
  if (event.topic === "{ERRORS}") {{
    elastic.set(k, message.position[{ELASTIC_INDEX}]);
    return undefined;
  }}
  const position = state.get(k);
  const deflection = elastic.get(k);
  for (const old of state.keys()) if (old <= k) state.delete(old);
  for (const old of elastic.keys()) if (old <= k) elastic.delete(old);
  if (position === undefined || deflection === undefined) return undefined;
  const reference = message.position[0];
  return {{
    header: {{ stamp: message.header.stamp, frame_id: "" }},
    servo_error_um: (position[{SCALE_INDEX}] - reference) * 1e6,
    tool_error_um: (position[{CARRIAGE_INDEX}] + deflection - reference) * 1e6,
  }};
}}
"""


def _plot(title: str, y_label: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
    """A plot of ``(FoxQL path, label)`` series against their header stamps (sim time)."""
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path, label=label, timestamp_method="headerStamp") for path, label in series],
        y_axis_label=y_label, show_legend=True,
    ))


def _force(name: str) -> str:
    return f"{resolved(name)}.wrench.force.x"


def layout() -> fl.Layout:
    """Four plots (position error; mesh forces and preload; cutting force and DOB estimate;
    torque commands), the run's events (the paced plant's reports, the live parameter changes)
    and its parameters (live)."""
    plots = [
        _plot("Position error", "µm", [(f"{ERROR_TOPIC}.servo_error_um", "servo error (scale)"),
                                        (f"{ERROR_TOPIC}.tool_error_um", "tool error")]),
        _plot("Mesh forces and preload", "N", [(_force(t.MASTER_MESH_FORCE), "master mesh force"),
                                               (_force(t.SLAVE_MESH_FORCE), "slave mesh force"),
                                               (_force(t.PRELOAD_COMMAND), "preload command")]),
        _plot("Cutting force and DOB estimate", "N", [(_force(t.CUTTING_FORCE), "cutting force"),
                                                      (_force(t.DOB_ESTIMATE), "DOB estimate")]),
        _plot("Torque commands", "N·m", [(f"{resolved(t.MASTER_TORQUE)}.effort[0]", "master"),
                                         (f"{resolved(t.SLAVE_TORQUE)}.effort[0]", "slave")]),
    ]
    events = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=fl.DiagnosticsDetailPanel(config=fl.DiagnosticsDetailConfig(
            topic_to_render=resolved(pacing.PACING_TOPIC), selected_name=pacing.REPORT_NAME, selected_hardware_id=""))),
        fl.SplitItem(proportion=1, content=fl.RawMessagesPanel(config=fl.RawMessagesConfig(
            topic_path=resolved(pacing.PACING_TOPIC), expansion="all"))),
        fl.SplitItem(proportion=1, content=fl.RawMessagesPanel(title="Parameter changes", config=fl.RawMessagesConfig(
            topic_path=resolved(PARAMETER_CHANGES_TOPIC), expansion="all"))),
        fl.SplitItem(proportion=1, content=fl.ParametersPanel(title="Run parameters")),
    ])
    grid = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=1, content=plots[0]), fl.SplitItem(proportion=1, content=plots[1])])),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=1, content=plots[2]), fl.SplitItem(proportion=1, content=plots[3])])),
    ])
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=3, content=grid), fl.SplitItem(proportion=1, content=events)]),
        user_scripts={"position_error": fl.UserScript(name="Position error", source_code=POSITION_ERROR_SCRIPT)},
    )


def layout_json() -> str:
    """The layout as the indented JSON of ``foxglove/ckdrive.json``."""
    return json.dumps(json.loads(layout().to_json()), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
