"""Foxglove live view: a Foxglove WebSocket server fed with the messages a run records.

One server (Foxglove SDK, ``foxglove-sdk``) on ``HOST:PORT``; one channel per recorded topic with
the topic's ``ros2msg`` schema (the complete definition the bag stores) and message encoding
``cdr``; each message is logged as the CDR bytes the recorder received, its log time the bag's
(sim time, ns). It is a :class:`ck_drive.taps.Tap`: the SDK queues each message for the clients
connected and drops what a slow client cannot take, so a viewer never holds the run back.

With ``parameters`` the server also has the Parameters capability: a client (Foxglove's
Parameters panel) reads the run's parameters, by their flat names (``carriage.mass_kg``); they are
read-only here, a set request gets the values back unchanged.
"""

from __future__ import annotations

import errno
import logging
import socket
from collections.abc import Mapping

import foxglove
from ck_contract.errors import CkDriveError
from ck_drive.bag_writer import MESSAGE_ENCODING, SCHEMA_ENCODING, message_definition

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
SERVER_NAME = "ckdrive"


VIEWER_POLLER_LOGGER = "foxglove.websocket.connected_client.poller"
"""The SDK's logger of a client's connection (its Rust target ``foxglove::websocket::...``)."""
VIEWER_LEFT = ("without closing handshake", "Connection reset by peer")
"""What the SDK's errors say when a viewer's connection ends with no WebSocket close (a Foxglove tab
closed, a viewer killed): on receiving, and on sending to it."""


class _ViewerLeftIsNoError(logging.Filter):
    """A viewer that went away without closing is logged at INFO, not as an error of the run."""

    def filter(self, record: logging.LogRecord) -> bool:
        if any(words in record.getMessage() for words in VIEWER_LEFT):
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


logging.getLogger(VIEWER_POLLER_LOGGER).addFilter(_ViewerLeftIsNoError())


class FoxgloveError(CkDriveError):
    """The Foxglove server cannot start (port taken, not a port)."""


def check_port(host: str, port: int) -> None:
    """Raise :class:`FoxgloveError` unless ``port`` is a TCP port free on ``host``."""
    if not 1 <= port <= 65535:
        raise FoxgloveError(f"--foxglove port {port}; allowed: 1..65535")
    probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    # As a server binds: a port whose last connection is in TIME-WAIT (a viewer that just left) is
    # free; one another socket listens on is not.
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        probe.bind((host, port))
    except OSError as exc:
        why = "is in use" if exc.errno == errno.EADDRINUSE else f"cannot be opened ({exc.strerror})"
        raise FoxgloveError(f"--foxglove port {port} on {host} {why}; allowed: a free port") from None
    finally:
        probe.close()


class _ReadOnlyParameters(foxglove.ServerListener):
    """Answers parameter requests with the run's parameters; changes none."""

    def __init__(self, parameters: Mapping[str, bool | int | float | str]) -> None:
        self._parameters = dict(parameters)

    def _values(self, names: list[str]) -> list[foxglove.Parameter]:
        wanted = names or sorted(self._parameters)
        return [foxglove.Parameter(name, value=self._parameters[name]) for name in wanted if name in self._parameters]

    def on_get_parameters(self, client: object, param_names: list[str], request_id: str | None = None) -> list:
        """The values of ``param_names`` (every parameter when empty)."""
        return self._values(param_names)

    def on_set_parameters(self, client: object, parameters: list, request_id: str | None = None) -> list:
        """Nothing is changed: the current values of the parameters named."""
        return self._values([parameter.name for parameter in parameters])


class FoxgloveTap:
    """A Foxglove WebSocket server on ``host:port`` serving every topic it is given, and
    ``parameters`` (flat name -> value) when given."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                 parameters: Mapping[str, bool | int | float | str] | None = None) -> None:
        check_port(host, port)
        self._context = foxglove.Context()
        self._channels: dict[str, foxglove.Channel] = {}
        extra = {} if not parameters else {"capabilities": [foxglove.Capability.Parameters],
                                           "server_listener": _ReadOnlyParameters(parameters)}
        try:
            self._server = foxglove.start_server(name=SERVER_NAME, host=host, port=port, context=self._context,
                                                 **extra)
        except RuntimeError as exc:  # taken between the check and the start
            raise FoxgloveError(f"--foxglove port {port} on {host}: {exc}") from None
        self.host = host
        self.port = self._server.port

    @property
    def url(self) -> str:
        """Where Foxglove connects: ``ws://HOST:PORT``."""
        return f"ws://{self.host}:{self.port}"

    def add_topic(self, topic: str, msg_type: str) -> None:
        """Advertise ``topic`` with the ``ros2msg`` schema of ``msg_type``."""
        if topic in self._channels:
            return
        schema = foxglove.Schema(name=msg_type, encoding=SCHEMA_ENCODING,
                                 data=message_definition(msg_type).encode("utf-8"))
        self._channels[topic] = foxglove.Channel(
            topic, schema=schema, message_encoding=MESSAGE_ENCODING, context=self._context)

    def message(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Send one CDR payload of ``topic`` to the subscribed clients, as it is."""
        self._channels[topic].log(data, log_time=log_time_ns)

    def close(self) -> None:
        """Close the channels and stop the server."""
        for channel in self._channels.values():
            channel.close()
        self._channels.clear()
        self._server.stop()
