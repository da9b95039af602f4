"""``ckdrive play``: a subscriber in the printed domain receives every message of the chosen topics,
in order, with the bag's bytes; bad input is refused before anything starts."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from helpers import CKDRIVE, free_port, messages_by_topic, run_env
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from test_user_domain import WATCHED_TOPIC, Watcher

from ck_contract import messages
from ck_contract import topics as t
from ck_contract.topics import resolved
from ck_drive.domains import DomainLease
from ck_drive.run_spec import prepare
from ck_drive.runner import execute

CHOSEN = (resolved(t.PLANT_STATE), resolved(t.MASTER_TORQUE), t.CLOCK)
DELAY_S = 8.0  # what the player waits before its first message: the subscriber's discovery


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    spec = prepare("step", executor="direct", bag_path=tmp_path_factory.mktemp("play") / "step.mcap")
    return execute(spec, show_progress=False).bag_path


def test_a_subscriber_gets_every_message_of_the_chosen_topics_in_order(
    bag: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    player = subprocess.Popen([CKDRIVE, "play", str(bag), "--rate", "5", "--delay", str(DELAY_S), "--topics", *CHOSEN],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=run_env())
    try:
        first = player.stdout.readline().strip() if player.stdout else ""
        assert first.startswith("domain "), (first, player.stderr.read() if player.stderr else "")
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        context = Context()
        rclpy.init(context=context, domain_id=int(first.split()[1]), signal_handler_options=SignalHandlerOptions.NO)
        received: dict[str, list[bytes]] = {topic: [] for topic in CHOSEN}
        try:
            node = rclpy.create_node("listener", context=context)
            for topic in CHOSEN:
                node.create_subscription(messages.TOPIC_CLASSES[topic.removeprefix("/ck/")], topic,
                                         received[topic].append, messages.LOCKSTEP_QOS, raw=True)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            give_up = time.monotonic() + DELAY_S + 60.0
            while player.poll() is None and time.monotonic() < give_up:
                executor.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            executor.shutdown()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        out, err = player.communicate(timeout=30)
    finally:
        if player.poll() is None:
            player.kill()
            player.communicate()
    assert player.returncode == 0, err
    recorded = messages_by_topic(bag)
    assert f"played {sum(len(recorded[topic]) for topic in CHOSEN)} messages" in out
    for topic in CHOSEN:
        assert received[topic] == [data for _, data in recorded[topic]], topic


def test_topics_are_chosen_by_full_or_relative_name(bag: Path) -> None:
    done = subprocess.run([CKDRIVE, "play", str(bag), "--rate", "1000", "--topics", "plant/joint_states",
                           resolved(t.MASTER_TORQUE), "master/torque_command"],
                          capture_output=True, text=True, timeout=60, env=run_env())
    assert done.returncode == 0, done.stderr
    recorded = messages_by_topic(bag)
    count = len(recorded[resolved(t.PLANT_STATE)]) + len(recorded[resolved(t.MASTER_TORQUE)])
    assert f"{count} messages on 2 topics" in done.stdout and f"played {count} messages" in done.stdout


def played_on_a_clock_of_its_own(path: Path, publish_cost_ns: int) -> tuple[int, int, int]:
    """One pass over the bag at ``path`` on a simulated clock that only publishing (``publish_cost_ns``
    a message) and sleeping move: messages played, worst lateness (ns), messages in the bag."""
    from ck_drive.play import Bag, PlayOptions, play_pass

    now = [0]

    def publish(_topic: str, _log_ns: int, _data: bytes) -> None:
        now[0] += publish_cost_ns

    def sleep_s(seconds: float) -> None:
        now[0] += round(seconds * 1e9)

    recorded = Bag(path)
    played = play_pass(recorded, [x.name for x in recorded.select(None)], PlayOptions(), publish,
                       clock_ns=lambda: now[0], sleep_s=sleep_s)
    return played.messages, played.worst_late_ns, sum(recorded.counts.values())


def test_a_pass_tells_how_late_its_latest_message_was(bag: Path) -> None:
    """A publisher that takes no time plays every message on time; one that takes 1 ms a message
    falls behind the 12 messages each 1 ms step of the bag holds."""
    played, late_ns, count = played_on_a_clock_of_its_own(bag, 0)
    assert played == count and late_ns == 0
    played, late_ns, count = played_on_a_clock_of_its_own(bag, 1_000_000)
    # the last message, due 0.599 s after the first, goes out after count - 1 ms of publishing
    assert played == count and late_ns == (count - 1) * 1_000_000 - 599 * 1_000_000


@pytest.mark.parametrize(("args", "message"), [
    (("--topics", "/ck/nope"), "--topics '/ck/nope': no such topic"),
    (("--rate", "0"), "--rate 0.0; allowed: a finite number > 0"),
    (("--rate", "inf"), "--rate inf; allowed: a finite number > 0"),
])
def test_bad_options_are_refused_on_one_line(bag: Path, args: tuple[str, ...], message: str) -> None:
    done = subprocess.run([CKDRIVE, "play", str(bag), *args], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert len(done.stderr.strip().splitlines()) == 1 and message in done.stderr
    assert "domain" not in done.stdout


def test_a_file_that_is_not_mcap_is_refused(tmp_path: Path) -> None:
    fake = tmp_path / "run.mcap"
    fake.write_bytes(b"not a bag at all")
    done = subprocess.run([CKDRIVE, "play", str(fake)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert done.stderr.strip() == (
        f"error: bag {str(fake)!r} is not an MCAP file; allowed: a .mcap bag that ckdrive run wrote")
    assert sorted(tmp_path.iterdir()) == [fake]


def test_the_player_talks_in_the_users_domain_to_a_subscriber_already_listening(bag: Path) -> None:
    """As ``ros2 bag play``: ROS_DOMAIN_ID set, the player uses that domain, so a tool started
    before it (rqt, PlotJuggler, a node under development) hears it."""
    free = DomainLease()
    domain_id = free.domain_id
    free.release()  # the player takes it
    watcher = Watcher(domain_id)
    try:
        done = subprocess.run(
            [CKDRIVE, "play", str(bag), "--rate", "5", "--delay", "4", "--topics", WATCHED_TOPIC],
            env={**run_env(), "ROS_DOMAIN_ID": str(domain_id)}, capture_output=True, text=True, timeout=120)
    finally:
        time.sleep(1.0)  # the last messages in flight
        received = watcher.stop()
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0].startswith(f"domain {domain_id} "), done.stdout
    assert received == len(messages_by_topic(bag)[WATCHED_TOPIC])


def test_a_busy_users_domain_is_refused_before_anything_starts(bag: Path, tmp_path: Path) -> None:
    port = free_port()  # the refused player must not serve it
    lease = DomainLease()
    try:
        done = subprocess.run([CKDRIVE, "play", str(bag), "--foxglove", str(port)],
                              env={**run_env(), "ROS_DOMAIN_ID": str(lease.domain_id)},
                              capture_output=True, text=True, timeout=60)
    finally:
        lease.release()
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [done.stderr.strip()] and "held by another ckdrive run" in done.stderr
    assert done.stdout == ""  # no domain announced, no Foxglove server started


def test_a_bag_cut_short_is_refused(bag: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    done = subprocess.run([CKDRIVE, "play", str(cut)], capture_output=True, text=True, timeout=60, env=run_env())
    assert done.returncode == 1
    assert done.stderr.strip() == (f"error: bag {str(cut)!r} is cut short (it does not end as an MCAP file ends: a "
                                   "run that was killed, a copy that did not finish?); allowed: a closed bag")
    assert done.stdout == ""  # nothing announced, nothing played


def test_its_own_clock_runs_to_the_last_message(bag: Path) -> None:
    """With --clock, /clock ticks at its rate, never ahead of the message being played, and once more at
    the last message's time: a sim-time reader reaches the end of the bag."""
    from ck_drive.play import Bag, PlayOptions, play_pass

    now, clocks, last = [0], [], [0]

    def publish(topic: str, log_ns: int, _data: bytes) -> None:
        if topic == "/clock":
            clocks.append(log_ns)
        else:
            last[0] = log_ns

    def sleep_s(seconds: float) -> None:
        now[0] += max(1, round(seconds * 1e9))

    recorded = Bag(bag)
    topics = [x.name for x in recorded.select(None) if x.name != "/clock"]
    play_pass(recorded, topics, PlayOptions(clock_Hz=40.0), publish, clock_ns=lambda: now[0], sleep_s=sleep_s)
    assert clocks == sorted(clocks) and len(clocks) >= 0.599 * 40
    assert clocks[-1] == last[0]  # the last message's time, 0.599 s after the first
