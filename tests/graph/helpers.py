"""What the graph tests share: launching ``ckdrive run``, watching its processes, reading its bag."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from mcap.reader import make_reader

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")
STOP_TIMEOUT_S = 10.0


def _stat_fields(pid: int) -> tuple[str, list[str]] | None:
    """Command name and the fields after it of ``/proc/<pid>/stat``; None once the process is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat[stat.index("(") + 1:stat.rindex(")")], stat[stat.rindex(")") + 2:].split()


def children_of(pid: int) -> dict[int, str]:
    """pid -> command name of every live process whose parent is ``pid``."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        fields = _stat_fields(int(entry.name))
        if fields is not None and int(fields[1][1]) == pid and fields[1][0] != "Z":
            out[int(entry.name)] = fields[0]
    return out


def alive(pid: int) -> bool:
    """True while process ``pid`` exists and is not a zombie."""
    fields = _stat_fields(pid)
    return fields is not None and fields[1][0] != "Z"


def run_env() -> dict[str, str]:
    """This process's environment without a ROS domain or discovery range: a run started with it
    leases a free domain, as it does for a user who set none."""
    return {k: v for k, v in os.environ.items() if k not in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}


def free_port() -> int:
    """A TCP port of 127.0.0.1 free at the time of the call."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_run(bag: Path, scenario: str | None = "reversal_disturbance", env: Mapping[str, str] | None = None,
              extra: tuple[str, ...] = (), executor: str = "processes", job_control: bool = False,
              ) -> subprocess.Popen[str]:
    """``ckdrive run SCENARIO --executor EXECUTOR --bag BAG EXTRA...`` as a child of this process
    (environment ``env``, default :func:`run_env`; no SCENARIO when None, for a ``--scenario-file``
    in ``extra``). ``job_control``: in a process group of its own with the default signal
    dispositions, as a shell with job control starts a job."""
    return subprocess.Popen(
        [CKDRIVE, "run", *([scenario] if scenario else []), "--executor", executor, "--bag", str(bag),
         "--no-progress", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=run_env() if env is None else dict(env),
        process_group=0 if job_control else None,
    )


def stop_run(launcher: subprocess.Popen[str]) -> None:
    """End ``launcher`` and every node process it started, whatever state they are in."""
    kids = children_of(launcher.pid)
    if launcher.poll() is None:
        launcher.kill()
    launcher.communicate(timeout=STOP_TIMEOUT_S)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    while any(alive(pid) for pid in kids) and time.monotonic() < deadline:
        time.sleep(0.1)  # the nodes receive SIGTERM when their launcher dies
    for pid, name in kids.items():
        fields = _stat_fields(pid)
        if fields is not None and fields[0] == name and fields[1][0] != "Z":
            os.kill(pid, signal.SIGKILL)


@contextmanager
def launched(bag: Path, scenario: str | None = "reversal_disturbance", env: Mapping[str, str] | None = None,
             extra: tuple[str, ...] = (), executor: str = "processes", job_control: bool = False,
             ) -> Iterator[subprocess.Popen[str]]:
    """:func:`start_run`, stopped with :func:`stop_run` when the block exits."""
    launcher = start_run(bag, scenario, env, extra, executor, job_control)
    try:
        yield launcher
    finally:
        stop_run(launcher)


def wait_for_nodes(launcher: subprocess.Popen[str], bag: Path, n: int = 5, timeout_s: float = 60.0) -> dict[int, str]:
    """Wait until the launcher has its node processes and the run has recorded some steps."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        kids = children_of(launcher.pid)
        part = bag.with_name(bag.name + ".part")
        if len(kids) >= n and part.exists() and part.stat().st_size > 200_000:
            return kids
        assert launcher.poll() is None, launcher.communicate()
        time.sleep(0.1)
    raise AssertionError("the run did not start recording in time")


def run_status(bag: Path) -> dict[str, str]:
    """The ``run_status`` metadata record of a closed bag, read through its summary."""
    with open(bag, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        return dict(next(m for m in reader.iter_metadata() if m.name == "run_status").metadata)


def messages_by_topic(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """(log time, CDR bytes) of every message, per topic, read with CRC validation."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    for msgs in out.values():
        msgs.sort(key=lambda m: m[0])
    return out


BY_HAND = (("ck_drive", "recorder_node"), ("ck_plant_pkg", "plant_node"), ("ck_plant_pkg", "injector_node"),
           ("ck_dob_pkg", "dob_node"), ("ck_master_ctrl_pkg", "master_node"), ("ck_slave_force_pkg", "slave_node"))
"""The six executables of a run, as ``ros2 run PACKAGE EXECUTABLE`` names them."""


def run_by_hand(executable: Callable[[str, str], Path], env: Mapping[str, str], cwd: Path, scenario: str,
                order: list[int], extra: tuple[str, ...] = (), timeout_s: float = 120.0) -> dict[str, tuple[int, str]]:
    """Start the six executables alone, in ``order``, each with the default parameter file,
    namespace /ck and ``-p run.scenario:=SCENARIO``; wait for all to exit.

    ``executable(package, name)`` is the path to start. Returns name -> (exit code, output);
    a process still running after ``timeout_s`` is killed and reported with code None.
    """
    from ck_contract.params import default_params_path

    procs = {}
    try:
        for i in order:
            package, name = BY_HAND[i]
            procs[name] = subprocess.Popen(
                [str(executable(package, name)), "--ros-args", "--params-file", str(default_params_path()),
                 "-r", "__ns:=/ck", "-p", f"run.scenario:={scenario}", *extra],
                env=dict(env), cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True,
            )
        deadline = time.monotonic() + timeout_s
        out = {}
        for name, p in procs.items():
            try:
                text, _ = p.communicate(timeout=max(0.1, deadline - time.monotonic()))
                out[name] = (p.returncode, text)
            except subprocess.TimeoutExpired:
                p.kill()
                out[name] = (None, p.communicate()[0])
        return out
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()


def printed_domain(launcher: subprocess.Popen[str]) -> int:
    """The ROS domain a launcher started with ``stdout=PIPE`` prints in its first line (``domain N``)."""
    assert launcher.stdout is not None
    for line in launcher.stdout:
        match = re.match(r"domain (\d+)", line)
        if match:
            return int(match.group(1))
    raise AssertionError(f"the launcher printed no domain; exit code {launcher.wait()}")


def environ_of(pid: int) -> dict[str, str]:
    """The environment process ``pid`` was started with."""
    entries = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(entry.decode().split("=", 1) for entry in entries if b"=" in entry)
