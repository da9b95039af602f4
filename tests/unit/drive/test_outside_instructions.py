"""What ``--external ROLE`` tells the outside node names the topics the graph really uses."""

from __future__ import annotations

from pathlib import Path

import pytest

from ck_contract import wiring
from ck_contract.topics import CLOCK, resolved
from ck_drive.graph import outside_node_instructions


@pytest.mark.parametrize("role", wiring.MODEL_NODES)
def test_the_instructions_name_every_input_and_output_as_the_graph_resolves_it(role: str) -> None:
    text = outside_node_instructions(role, {"ROS_DOMAIN_ID": "7"}, 10.0, Path("/tmp/params.yaml"))
    reads, writes = text.split("; it reads ", 1)[1].split("; it publishes ", 1)
    writes = writes.split(", each stamped", 1)[0]
    assert [r.rsplit(" (step", 1)[0] for r in reads.split("; it publishes")[0].split(", ")] == [
        resolved(name) for name, _lag in wiring.INPUTS[role]]
    assert writes.split(", ") == [resolved(name) for name in wiring.OUTPUTS[role]]
    assert "/ck/clock" not in text  # the clock is absolute: /clock
    if role in ("plant", "injector"):
        assert f" {CLOCK}" in text
