"""The direct executor's block recording against the bag written one message at a time.

The reference is the step schedule's per-topic contents (:meth:`StepSchedule.step`), each
encoded with :func:`ck_contract.cdr.payload` and written with :meth:`BagWriter.write`: the way
the nodes publish and the recorder writes. The direct executor must write the same file, byte
for byte, for a whole run, a run that stops on a protection, and its messaging floor.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from ck_contract import cdr, records
from ck_contract import topics as t
from ck_contract.errors import CkDriveError
from ck_contract.timebase import period_ns
from ck_contract.topics import resolved
from ck_drive.bag_writer import BagWriter
from ck_drive.direct import run_direct
from ck_drive.floor import run_direct_floor
from ck_drive.progress import Progress
from ck_drive.run_spec import RunSpec, prepare
from ck_drive.schedule import StepSchedule

STATUS = {"complete": "true"}
PUBLISH_ORDER = [topic for quantity in records.STEP_QUANTITIES for topic, _ in quantity.topics]


def spec_of(folder: Path, name: str, scenario: dict[str, Any], **overrides: Any) -> RunSpec:
    path = folder / f"{name}.json"
    path.write_text(json.dumps(scenario), encoding="utf-8")
    return prepare(name, scenario_file=str(path), bag_path=folder / f"{name}.mcap", overrides=overrides)


def reversal(duration_s: float) -> dict[str, Any]:
    from ck_contract.scenarios import builtin_scenario

    return {**builtin_scenario("reversal_disturbance"), "name": "reversal", "duration_s": duration_s}


def overload() -> dict[str, Any]:
    """300 kN against the carriage from 0.05 s: the following error trips within the run."""
    return {"name": "overload", "duration_s": 0.3, "force": {"kind": "step", "time_s": 0.05, "force_N": -3e5},
            "trajectory": {"kind": "step", "at_s": 0.25, "from_m": 0.0, "to_m": 0.0}}


def written(path: Path, spec: RunSpec, run: Callable[[BagWriter], object]) -> tuple[bytes, BaseException | None]:
    """Bytes of the bag ``run(writer)`` writes to ``path``, and what it raised."""
    writer = BagWriter(path, metadata=spec.metadata)
    failure = None
    try:
        run(writer)
    except CkDriveError as exc:
        failure = exc
    return writer.close(STATUS).read_bytes(), failure


def message_by_message(spec: RunSpec, contents_of: Callable[[int, Callable], None]) -> Callable[[BagWriter], None]:
    """A run writing each topic's contents, as ``contents_of(k, sink)`` hands them, one message at a time."""

    def run(writer: BagWriter) -> None:
        for topic_spec in t.TOPICS:
            writer.add_topic(resolved(topic_spec.name), topic_spec.msg_type)
        step_ns = period_ns(float(spec.params["control.period_s"]))

        def sink(k: int, topic: str, fields: records.JointFields | records.WrenchFields | None) -> None:
            writer.write(resolved(topic), k * step_ns, cdr.payload(k * step_ns, fields))

        for k in range(spec.n_steps):
            contents_of(k, sink)

    return run


def progress(spec: RunSpec) -> Progress:
    return Progress(spec.n_steps, float(spec.params["control.period_s"]), "test", enabled=False)


@pytest.mark.parametrize(("name", "scenario", "overrides"), [
    ("reversal", reversal(2.5), {}),
    ("reversal_2kHz", reversal(0.7), {"control.period_s": 0.0005, "plant.substeps": 5}),
    ("overload", overload(), {}),
])
def test_the_direct_bag_is_the_message_by_message_bag(tmp_path, name, scenario, overrides):
    spec = spec_of(tmp_path, name, scenario, **overrides)
    schedule = StepSchedule(spec.params, spec.scenario)
    expected, expected_failure = written(tmp_path / "messages.mcap", spec, message_by_message(spec, schedule.step))
    ours, failure = written(spec.bag_path, spec, lambda writer: run_direct(spec, writer, progress(spec)))
    assert ours == expected
    assert repr(failure) == repr(expected_failure)
    assert (failure is None) == (name != "overload"), "the overload trips, the others complete"


def test_the_direct_floor_records_zero_contents_as_the_run_records_its_own(tmp_path):
    spec = spec_of(tmp_path, "floor", reversal(1.2))

    def zeros(k: int, sink: Callable) -> None:
        for topic in PUBLISH_ORDER:
            sink(k, topic, records.ZERO_CONTENTS[topic])

    expected, _ = written(tmp_path / "messages.mcap", spec, message_by_message(spec, zeros))
    ours, _ = written(spec.bag_path, spec, lambda writer: run_direct_floor(spec, writer, progress(spec)))
    assert ours == expected


def test_the_schedule_hands_every_topic_in_publish_order(tmp_path):
    spec = spec_of(tmp_path, "order", reversal(0.01))
    schedule = StepSchedule(spec.params, spec.scenario)
    seen: list[tuple[int, str, type]] = []
    for k in range(3):
        schedule.step(k, lambda k, topic, fields: seen.append((k, topic, type(fields))))
    kinds = {t.CLOCK_MSG: type(None), t.JOINT_STATE: records.JointFields, t.WRENCH_STAMPED: records.WrenchFields,
             t.TEMPERATURE: records.TemperatureFields}
    msg_types = {topic_spec.name: topic_spec.msg_type for topic_spec in t.TOPICS}
    assert seen == [(k, topic, kinds[msg_types[topic]]) for k in range(3) for topic in PUBLISH_ORDER]
    assert sorted(PUBLISH_ORDER) == sorted(msg_types)

