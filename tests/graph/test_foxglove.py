"""``ckdrive run --foxglove PORT``: a Foxglove WebSocket client sees every topic live, and a viewer
that connects and disconnects mid-run changes nothing in the bag."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import time
from pathlib import Path

import pytest
import websockets
from helpers import CKDRIVE, free_port, launched, messages_by_topic, run_env

from ck_contract import cdr, pacing
from ck_contract import topics as t
from ck_contract.topics import resolved
from ck_drive.bag_writer import message_definition

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk servers speak (the ws-protocol of foxglove.websocket.v1)
MESSAGE_DATA = 0x01
WANTED = 20  # messages to receive before disconnecting


RUN_TOPICS = frozenset({resolved(spec.name) for spec in t.TOPICS} | {resolved(pacing.PACING_TOPIC)})


async def connect(port: int, give_up: float) -> websockets.ClientConnection:
    """A client connection to the server on ``port``, tried until it comes up or ``give_up``
    (monotonic s) passes."""
    while True:
        try:
            return await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL])
        except OSError:
            assert time.monotonic() < give_up, "the Foxglove server never came up"
            await asyncio.sleep(0.1)


async def watch(port: int, topic: str, expected: frozenset[str] = RUN_TOPICS,
                deadline_s: float = 60.0) -> tuple[dict[str, dict], list[tuple[int, bytes]]]:
    """Connect, wait for the advertisement of every ``expected`` topic, subscribe to ``topic``,
    receive WANTED messages."""
    give_up = time.monotonic() + deadline_s
    ws = await connect(port, give_up)
    channels: dict[str, dict] = {}
    received: list[tuple[int, bytes]] = []
    subscribed = False
    async with ws:
        assert ws.subprotocol == SUBPROTOCOL
        while len(received) < WANTED:
            frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, give_up - time.monotonic()))
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "advertise":
                    channels.update({c["topic"]: c for c in message["channels"]})
            else:
                assert frame[0] == MESSAGE_DATA
                _sub, log_time_ns = struct.unpack_from("<IQ", frame, 1)
                received.append((log_time_ns, frame[13:]))
            if not subscribed and expected <= set(channels):
                sub = {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channels[topic]["id"]}]}
                await ws.send(json.dumps(sub))
                subscribed = True
    return channels, received


@pytest.mark.parametrize("executor", ["direct", "processes"])  # composed records as processes does
def test_a_viewer_sees_every_topic_live_and_changes_nothing_in_the_bag(tmp_path: Path, executor: str) -> None:
    port = free_port()
    pace = ("--pace", "0.5")  # 1 s of wall time for the 0.5 s scenario: room to connect mid-run
    watched = tmp_path / "watched.mcap"
    with launched(watched, "step", extra=(*pace, "--foxglove", str(port)), executor=executor) as launcher:
        channels, received = asyncio.run(watch(port, resolved(t.PLANT_STATE)))
        out, err = launcher.communicate(timeout=120)
        assert launcher.returncode == 0, err
    assert f"foxglove: ws://127.0.0.1:{port}" in out
    for spec in t.TOPICS:
        channel = channels[resolved(spec.name)]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == ("cdr", spec.msg_type,
                                                                                        "ros2msg")
        assert channel["schema"] == message_definition(spec.msg_type)
    stamps = [cdr.decode_joint_state(data).stamp_ns for _, data in received]
    assert stamps == sorted(set(stamps)) and [lt for lt, _ in received] == stamps
    recorded = dict(messages_by_topic(watched)[resolved(t.PLANT_STATE)])
    assert all(recorded[lt] == data for lt, data in received), "the viewer got other bytes than the bag holds"

    alone = tmp_path / "alone.mcap"
    done = subprocess.run([CKDRIVE, "run", "step", "--executor", executor, "--bag", str(alone), "--no-progress", *pace],
                          capture_output=True, text=True, timeout=120, env=run_env())
    assert done.returncode == 0, done.stderr
    # Every recorded topic holds the same bytes at the same log times; the pacing reports hold
    # wall-clock measurements of each run, so only their number is the same.
    with_viewer, without = messages_by_topic(watched), messages_by_topic(alone)
    pacing_topic = resolved(pacing.PACING_TOPIC)
    assert len(with_viewer.pop(pacing_topic)) == len(without.pop(pacing_topic))
    assert with_viewer == without


def test_a_port_in_use_is_refused_before_the_run(tmp_path: Path) -> None:
    bag = tmp_path / "b.mcap"
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = subprocess.run([CKDRIVE, "run", "step", "--bag", str(bag), "--no-progress", "--foxglove", str(port)],
                              capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert done.stderr.strip() == f"error: --foxglove port {port} on 127.0.0.1 is in use; allowed: a free port"
    assert list(tmp_path.iterdir()) == []


def test_the_port_a_viewer_just_left_serves_the_next_run(tmp_path: Path) -> None:
    """The server closes a viewer's connection first, so its end stays in TIME-WAIT for a minute:
    the port is free all the same (no socket listens on it), and the next run takes it."""
    port = free_port()
    with launched(tmp_path / "first.mcap", "step", extra=("--pace", "0.5", "--foxglove", str(port)),
                  executor="direct") as launcher:
        asyncio.run(watch(port, resolved(t.PLANT_STATE)))
        _out, err = launcher.communicate(timeout=120)
        assert launcher.returncode == 0, err
    with socket.socket() as plain, pytest.raises(OSError):
        plain.bind(("127.0.0.1", port))  # TIME-WAIT: what a bind without SO_REUSEADDR refuses
    done = subprocess.run([CKDRIVE, "run", "step", "--bag", str(tmp_path / "next.mcap"), "--no-progress",
                           "--foxglove", str(port)], capture_output=True, text=True, timeout=120, env=run_env())
    assert done.returncode == 0, done.stderr
    assert f"foxglove: ws://127.0.0.1:{port}" in done.stdout


async def drop(port: int, deadline_s: float = 60.0) -> None:
    """Connect, take the server's first frames, and cut the connection with no WebSocket close (a
    browser tab closed, a viewer killed)."""
    ws = await connect(port, time.monotonic() + deadline_s)
    await ws.recv()
    # A reset (linger 0), not a FIN: the server also fails to send to it.
    ws.transport.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    ws.transport.abort()


def test_a_viewer_that_drops_its_connection_is_no_error_of_the_run(tmp_path: Path) -> None:
    port = free_port()
    with launched(tmp_path / "b.mcap", "step", extra=("--pace", "0.5", "--foxglove", str(port)),
                  executor="direct") as launcher:
        asyncio.run(drop(port))
        _out, err = launcher.communicate(timeout=120)
    assert launcher.returncode == 0, err
    assert err == ""


def test_play_serves_a_bag_to_foxglove(tmp_path: Path) -> None:
    bag = tmp_path / "step.mcap"
    made = subprocess.run([CKDRIVE, "run", "step", "--bag", str(bag), "--no-progress"], capture_output=True, text=True,
                          timeout=120)
    assert made.returncode == 0, made.stderr
    port = free_port()
    topics = frozenset({resolved(spec.name) for spec in t.TOPICS})
    player = subprocess.Popen([CKDRIVE, "play", str(bag), "--rate", "0.2", "--delay", "1", "--foxglove", str(port)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=run_env())
    try:
        channels, received = asyncio.run(watch(port, resolved(t.SLAVE_MESH_FORCE), topics))
        _out, err = player.communicate(timeout=60)
    finally:
        if player.poll() is None:
            player.kill()
            player.communicate()
    assert player.returncode == 0, err
    assert set(channels) == topics
    recorded = dict(messages_by_topic(bag)[resolved(t.SLAVE_MESH_FORCE)])
    stamps = [cdr.decode_wrench_stamped(data).stamp_ns for _, data in received]
    assert stamps == sorted(set(stamps))
    assert all(recorded[log_time] == data for log_time, data in received)
