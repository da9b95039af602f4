"""`ckdrive analyze` on a bag of the contract's topics recorded without ckdrive's metadata (as
`ros2 bag record` writes it): parameters from --params (or the defaults), said in one line; a
missing topic is named."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from ck_drive.run_spec import prepare
from ck_drive.runner import execute

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")


def without_metadata(source: Path, target: Path, drop_topics: tuple[str, ...] = ()) -> None:
    """Copy every message of ``source`` but those of ``drop_topics`` into ``target``, with no metadata."""
    with open(source, "rb") as f_in, open(target, "wb") as f_out:
        writer = Writer(f_out)
        writer.start(profile="ros2", library="test")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in make_reader(f_in).iter_messages(log_time_order=False):
            if channel.topic.endswith(drop_topics) and drop_topics:
                continue
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                               schemas[schema.id], channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("foreign")
    spec = prepare("step", bag_path=folder / "step.mcap")
    assert execute(spec, show_progress=False).complete
    return spec.bag_path


def analyze(bag: Path, tmp_path: Path, *extra: str) -> tuple[int, str, str, dict]:
    out_json = tmp_path / "out.json"
    result = subprocess.run([CKDRIVE, "analyze", str(bag), "--json", str(out_json), *extra], capture_output=True,
                            text=True, timeout=120)
    data = json.loads(out_json.read_text()) if out_json.exists() else {}
    return result.returncode, result.stdout, result.stderr, data


def test_a_bag_without_metadata_is_analysed_with_the_given_parameters(recorded: Path, tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.mcap"
    without_metadata(recorded, foreign)
    params = tmp_path / "run.yaml"
    params.write_text("/**:\n  ros__parameters:\n    run:\n      scenario: step\n", encoding="utf-8")
    code, out, err, data = analyze(foreign, tmp_path, "--params", str(params))
    assert code == 0, err
    notes = [line for line in out.splitlines() if "no ckdrive metadata" in line]
    assert notes == [f"note: the bag has no ckdrive metadata: parameters from parameter file {str(params)!r}, "
                     "scenario 'step' from their run.scenario"]
    _, _, _, original = analyze(recorded, tmp_path)
    for group in ("tracking", "preload", "protection"):
        assert data[group] == original[group], group


def test_without_a_parameter_file_the_defaults_are_said(recorded: Path, tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.mcap"
    without_metadata(recorded, foreign)
    code, out, err, _ = analyze(foreign, tmp_path)
    assert code == 0, err
    assert "parameters from the CK61250 defaults" in out


def test_missing_topics_are_named(recorded: Path, tmp_path: Path) -> None:
    no_dob = tmp_path / "no_dob.mcap"
    without_metadata(recorded, no_dob, ("/dob/estimate",))
    code, out, err, _ = analyze(no_dob, tmp_path)
    assert code == 0, err
    assert "the bag has no topic 'dob/estimate'" in out
    no_errors = tmp_path / "no_errors.mcap"
    without_metadata(recorded, no_errors, ("/plant/error_sources",))
    code, out, err, _ = analyze(no_errors, tmp_path)
    assert code == 1 and err.count("\n") == 1 and "'plant/error_sources'" in err, err


def test_params_for_a_bag_that_records_its_own_are_refused(recorded: Path, tmp_path: Path) -> None:
    params = tmp_path / "run.yaml"
    params.write_text("/**:\n  ros__parameters:\n    run:\n      scenario: step\n", encoding="utf-8")
    code, _, err, _ = analyze(recorded, tmp_path, "--params", str(params))
    assert code == 1 and "records its own parameters" in err
