"""Replay a recorded run as ``ros2 bag play`` does: a bag's messages on their topics, with their
recorded QoS, in the ROS domain a run would take (``ROS_DOMAIN_ID`` when set, else a free one),
at ``rate`` times real time.

Messages go out in log-time order (the bag's log times are sim time: step ``k`` at ``k·T``), each
as the CDR bytes the bag holds (a serialised publish, nothing decoded), ``(log time - first log
time) / rate`` of wall time after the start of the pass. With ``clock_Hz`` the player publishes
``/clock`` itself, the time of the message being played, that often (the recorded ``/clock`` is
then not played, so ``/clock`` has one publisher). Every message played is also handed to the
taps (a Foxglove server).
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from ck_contract import cdr
from ck_contract import topics as t
from ck_contract.errors import BagError, CkDriveError
from ck_contract.log_dir import use_log_dir
from ck_contract.teardown import one_cpu
from ck_drive.bag_writer import MAGIC
from ck_drive.domains import DomainLease
from ck_drive.taps import Tap

CLOCK_TYPE = t.CLOCK_MSG


@dataclass(frozen=True)
class PlayedTopic:
    """A topic of the bag to play: name, type and the QoS its recorded publisher offered."""

    name: str
    msg_type: str
    qos: dict[str, Any]


def _qos_of(channel_metadata: dict[str, str]) -> dict[str, Any]:
    """History, depth, reliability and durability of the first publisher in a channel's
    ``offered_qos_profiles`` (rosbag2's YAML); rosbag2's defaults where there is none."""
    profiles = yaml.safe_load(channel_metadata.get("offered_qos_profiles", "") or "[]") or []
    first = profiles[0] if isinstance(profiles, list) and profiles and isinstance(profiles[0], dict) else {}
    return {
        "history": str(first.get("history", "keep_last")),
        "depth": int(first.get("depth", 10)),
        "reliability": str(first.get("reliability", "reliable")),
        "durability": str(first.get("durability", "volatile")),
    }


class Bag:
    """An MCAP bag opened for playing; :class:`BagError` when it is not one or has no summary."""

    def __init__(self, path: str | Path) -> None:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader

        self.path = Path(path)
        try:
            with open(self.path, "rb") as f:
                head = f.read(len(MAGIC))
                f.seek(max(0, self.path.stat().st_size - len(MAGIC)))
                tail = f.read(len(MAGIC))
        except OSError as exc:
            raise BagError(f"bag {str(path)!r} cannot be read: {exc.strerror}") from None
        if head != MAGIC:
            raise BagError(f"bag {str(path)!r} is not an MCAP file; allowed: a .mcap bag that ckdrive run wrote")
        if tail != MAGIC:  # an MCAP file ends with its magic, after the footer
            raise BagError(f"bag {str(path)!r} is cut short (it does not end as an MCAP file ends: a run that was "
                           "killed, a copy that did not finish?); allowed: a closed bag")
        self._make_reader = make_reader
        try:
            with open(self.path, "rb") as f:
                summary = make_reader(f).get_summary()
        except (McapError, ValueError, EOFError) as exc:
            raise BagError(f"bag {str(path)!r} does not read: {exc}") from None
        if summary is None:
            raise BagError(f"bag {str(path)!r} has no summary (a run that was killed?); allowed: a closed bag")
        self.topics = {
            channel.topic: PlayedTopic(
                channel.topic, summary.schemas[channel.schema_id].name, _qos_of(channel.metadata))
            for channel in summary.channels.values()
        }
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        self.counts = {channel.topic: counts.get(channel.id, 0) for channel in summary.channels.values()}

    def parameters(self) -> dict[str, Any]:
        """The run's parameters from the bag's ``ckdrive`` metadata ({} when it has none)."""
        from ck_contract.params import parse_params_text

        with open(self.path, "rb") as f:
            record = next((m.metadata for m in self._make_reader(f).iter_metadata() if m.name == "ckdrive"), {})
        text = record.get("params_yaml", "")
        return dict(parse_params_text(text, source=f"of bag {str(self.path)!r}")) if text else {}

    def select(self, names: Sequence[str] | None) -> list[PlayedTopic]:
        """The topics ``names`` (all when None), each by its full name or its name relative to the
        run's namespace (``plant/joint_states``); :class:`BagError` naming one the bag lacks."""
        if names is None:
            return list(self.topics.values())
        keys = []
        for name in names:
            key = name if name in self.topics else None if name.startswith("/") else t.find_topic(self.topics, name)
            if key is None:
                raise BagError(f"--topics {name!r}: no such topic in {str(self.path)!r}; "
                               f"allowed: {', '.join(sorted(self.topics))}")
            keys.append(key)
        return [self.topics[key] for key in dict.fromkeys(keys)]

    def messages(self, topics: Sequence[str]) -> Iterator[tuple[str, int, bytes]]:
        """``(topic, log time ns, CDR bytes)`` of the messages of ``topics``, in log-time order."""
        with open(self.path, "rb") as f:
            reader = self._make_reader(f)
            for _schema, channel, message in reader.iter_messages(topics=list(topics), log_time_order=True):
                yield channel.topic, message.log_time, message.data


def message_class(msg_type: str) -> Any:
    """The rclpy class of ``pkg/msg/Type``; :class:`BagError` when it is not installed."""
    package, _, name = msg_type.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {msg_type!r} of the bag is not installed here") from None


def qos_profile(qos: dict[str, Any]) -> Any:
    """The rclpy QoSProfile of a :class:`PlayedTopic`'s QoS."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if qos["history"] == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=max(1, qos["depth"]),
        reliability=(ReliabilityPolicy.BEST_EFFORT if qos["reliability"] == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos["durability"] == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


@dataclass
class PlayOptions:
    """How to play: ``rate`` (× real time, > 0), which topics (None: all), loop, own ``/clock``
    (Hz, None: not), seconds to wait before each pass."""

    rate: float = 1.0
    topics: Sequence[str] | None = None
    loop: bool = False
    clock_Hz: float | None = None
    delay_s: float = 0.0

    def check(self) -> None:
        """:class:`CkDriveError` naming the first bad option."""
        if not self.rate > 0 or self.rate == float("inf"):
            raise CkDriveError(f"--rate {self.rate!r}; allowed: a finite number > 0 (1 = real time)")
        if self.clock_Hz is not None and not 0 < self.clock_Hz < float("inf"):
            raise CkDriveError(f"--clock {self.clock_Hz!r}; allowed: a frequency in Hz > 0")
        if not 0 <= self.delay_s < float("inf"):
            raise CkDriveError(f"--delay {self.delay_s!r}; allowed: seconds >= 0")


Publish = Callable[[str, int, bytes], None]


class Played(NamedTuple):
    """What playing did: the messages played, and how late (ns) the latest of them was against its
    time (``(log time − first) / rate`` after the pass began)."""

    messages: int
    worst_late_ns: int


def play_pass(bag: Bag, topics: Sequence[str], options: PlayOptions, publish: Publish,
              clock_ns: Callable[[], int] = time.monotonic_ns, sleep_s: Callable[[float], None] = time.sleep) -> Played:
    """One pass over the bag: ``publish(topic, log time ns, data)`` of every message of ``topics``
    at its wall time, and of ``/clock`` every 1/clock_Hz when asked, and once more at the last
    message's time (so a sim-time reader reaches the end of the bag)."""
    start_ns: int | None = None
    first_log_ns = 0
    clock_every_ns = None if options.clock_Hz is None else round(1e9 / options.clock_Hz)
    next_clock_ns = 0
    played = worst_late_ns = 0
    last_clock_ns = last_log_ns = None
    for topic, log_ns, data in bag.messages(topics):
        if start_ns is None:
            start_ns, first_log_ns = clock_ns(), log_ns
        due_ns = start_ns + round((log_ns - first_log_ns) / options.rate)
        while True:
            now = clock_ns()
            if clock_every_ns is not None and now >= start_ns + next_clock_ns:
                last_clock_ns = min(first_log_ns + round((now - start_ns) * options.rate), log_ns)
                publish(t.CLOCK, last_clock_ns, cdr.encode_clock(last_clock_ns))
                next_clock_ns += clock_every_ns
                continue
            wake = due_ns if clock_every_ns is None else min(due_ns, start_ns + next_clock_ns)
            if now >= due_ns:
                break
            sleep_s((wake - now) / 1e9)
        worst_late_ns = max(worst_late_ns, now - due_ns)
        publish(topic, log_ns, data)
        played += 1
        last_log_ns = log_ns
    if clock_every_ns is not None and last_log_ns is not None and last_clock_ns != last_log_ns:
        publish(t.CLOCK, last_log_ns, cdr.encode_clock(last_log_ns))  # the clock ends where the bag does
    return Played(played, worst_late_ns)


def play(
    bag: Bag, options: PlayOptions, lease: DomainLease, taps: Sequence[Tap] = (),
    announce: Callable[[str], None] = print,
) -> Played:
    """Play ``bag`` with ``options`` (checked by the caller) in the domain of ``lease`` (the one
    a run would take: ``DomainLease.for_environment``), printed through ``announce``; returns the
    messages played and the worst lateness."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    chosen = bag.select(options.topics)
    if options.clock_Hz is not None:
        chosen = [topic for topic in chosen if topic.name != t.CLOCK]
    classes = {topic.name: message_class(topic.msg_type) for topic in chosen}
    context = Context()
    try:
        os.environ.update(lease.env())
        use_log_dir()
        rclpy.init(context=context, domain_id=lease.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("ckdrive_player", context=context)
        try:
            publishers = {topic.name: node.create_publisher(classes[topic.name], topic.name, qos_profile(topic.qos))
                          for topic in chosen}
            if options.clock_Hz is not None:
                publishers[t.CLOCK] = node.create_publisher(
                    message_class(CLOCK_TYPE), t.CLOCK, qos_profile(_qos_of({})))
            for tap in taps:
                for topic in chosen:
                    tap.add_topic(topic.name, topic.msg_type)
                if options.clock_Hz is not None:
                    tap.add_topic(t.CLOCK, CLOCK_TYPE)
            announce(f"domain {lease.domain_id} (to listen: {' '.join(f'{k}={v}' for k, v in lease.env().items())})")
            own_clock = "" if options.clock_Hz is None else (
                f", and {t.CLOCK} of its own at {options.clock_Hz:g} Hz (the recorded one is not played)")
            announce(f"playing {str(bag.path)!r}: {sum(bag.counts[x.name] for x in chosen)} messages on "
                     f"{len(chosen)} topic{'' if len(chosen) == 1 else 's'}{own_clock} at {options.rate:g}x real "
                     f"time{', looping' if options.loop else ''}")

            def publish(topic: str, log_ns: int, data: bytes) -> None:
                publishers[topic].publish(data)
                for tap in taps:
                    tap.message(topic, log_ns, data)

            played = Played(0, 0)
            while True:
                time.sleep(options.delay_s)
                one = play_pass(bag, [x.name for x in chosen], options, publish)
                played = Played(played.messages + one.messages, max(played.worst_late_ns, one.worst_late_ns))
                if not options.loop:
                    break
            from rclpy.duration import Duration

            for publisher in publishers.values():
                publisher.wait_for_all_acked(Duration(seconds=2.0))
            return played
        finally:
            with one_cpu():  # the node takes the DDS participant with it
                node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
