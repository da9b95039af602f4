"""The Foxglove server of a run: the run's parameters read-only over the Parameters capability."""

from __future__ import annotations

import asyncio
import json
import socket

import websockets

from ck_drive.foxglove_tap import FoxgloveTap

SUBPROTOCOL = "foxglove.sdk.v1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def ask(port: int, requests: list[dict]) -> list[dict]:
    """Send each request, return the parameterValues answer to each."""
    answers = []
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:
        for request in requests:
            await ws.send(json.dumps(request))
            while True:
                frame = json.loads(await asyncio.wait_for(ws.recv(), timeout=10))
                if frame.get("op") == "parameterValues" and frame.get("id") == request["id"]:
                    answers.append(frame)
                    break
    return answers


def test_a_client_reads_the_runs_parameters_and_cannot_change_them() -> None:
    port = free_port()
    tap = FoxgloveTap(port, parameters={"carriage.mass_kg": 12000.0, "control.drive": "dual", "plant.substeps": 10})
    try:
        every, some, after_set = asyncio.run(ask(port, [
            {"op": "getParameters", "parameterNames": [], "id": "all"},
            {"op": "getParameters", "parameterNames": ["control.drive", "nope"], "id": "some"},
            {"op": "setParameters", "parameters": [{"name": "carriage.mass_kg", "value": 1.0}], "id": "set"},
        ]))
    finally:
        tap.close()
    assert {p["name"]: p["value"] for p in every["parameters"]} == {
        "carriage.mass_kg": 12000.0, "control.drive": "dual", "plant.substeps": 10}
    assert [(p["name"], p["value"]) for p in some["parameters"]] == [("control.drive", "dual")]
    assert [(p["name"], p["value"]) for p in after_set["parameters"]] == [("carriage.mass_kg", 12000.0)]
