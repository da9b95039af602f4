"""Bad input is refused before any node starts, with a message naming it; no bag is left."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from ck_analysis.cli import main
from ck_drive.domains import DomainLease

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")

GOOD_YAML = "/**:\n  ros__parameters:\n    carriage:\n      mass_kg: 12000.0\n"


def _yaml(tmp_path: Path, body: str, name: str = "p.yaml") -> str:
    path = tmp_path / name
    path.write_text(body, encoding="utf-8")
    return str(path)


def _params(tmp_path: Path, group: str, name: str, value: str) -> str:
    return _yaml(tmp_path, f"/**:\n  ros__parameters:\n    {group}:\n      {name}: {value}\n")


CASES = [
    # (id, extra argv builder, text that must appear in the error)
    ("zero mass", lambda d: ["--set", "carriage.mass_kg=0"], "carriage.mass_kg"),
    ("negative mass", lambda d: ["--set", "carriage.mass_kg=-5"], "carriage.mass_kg"),
    ("negative inertia", lambda d: ["--set", "motor.inertia_kgm2=-0.01"], "motor.inertia_kgm2"),
    ("zero reducer stiffness", lambda d: ["--set", "reducer.stiffness_Nm_per_rad=0"], "reducer.stiffness_Nm_per_rad"),
    ("negative mesh stiffness", lambda d: ["--set", "gear.single_pair_stiffness_N_per_mm_um=-1"],
     "gear.single_pair_stiffness_N_per_mm_um"),
    ("negative backlash", lambda d: ["--set", "gear.backlash_m=-0.0001"], "gear.backlash_m"),
    ("negative reducer backlash", lambda d: ["--set", "reducer.backlash_arcmin=-1"], "reducer.backlash_arcmin"),
    ("period too long for stiffness", lambda d: ["--set", "control.period_s=0.005", "--set", "plant.substeps=1"],
     "control.period_s"),
    ("preload beyond motors", lambda d: ["--set", "slave.preload_fixed_N=500000"], "slave.preload_fixed_N"),
    ("preload floor beyond motors", lambda d: ["--set", "slave.preload_min_N=900000"], "slave.preload_min_N"),
    ("unknown parameter", lambda d: ["--set", "carriage.mass=100"], "carriage.mass"),
    ("wrong type (string for float)", lambda d: ["--set", "carriage.mass_kg=heavy"], "carriage.mass_kg"),
    ("wrong type (float for int)", lambda d: ["--set", "plant.substeps=2.5"], "plant.substeps"),
    ("wrong type (bool for float)", lambda d: ["--set", "friction.mu=true"], "friction.mu"),
    ("bad choice", lambda d: ["--set", "slave.preload_strategy=sometimes"], "slave.preload_strategy"),
    ("renamed parameter", lambda d: ["--set", "slave.preload_mode=fixed"], "is now 'slave.preload_strategy'"),
    ("release hysteresis inverted", lambda d: ["--set", "slave.engage_torque_Nm=30"], "slave.engage_torque_Nm"),
    ("efficiency above 1", lambda d: ["--set", "reducer.efficiency=1.2"], "reducer.efficiency"),
    ("NaN value", lambda d: ["--set", "carriage.mass_kg=.nan"], "carriage.mass_kg"),
    ("missing parameter file", lambda d: ["--params", str(d / "nope.yaml")], "nope.yaml"),
    ("malformed YAML", lambda d: ["--params", _yaml(d, "/**:\n  ros__parameters: [unclosed\n")],
     "is not valid YAML: did not find expected ',' or ']' at line 3, column 1"),
    ("YAML without ros__parameters", lambda d: ["--params", _yaml(d, "plant:\n  mass: 3\n")], "ros__parameters"),
    ("unknown name in file", lambda d: ["--params", _params(d, "carriage", "weight_kg", "1.0")], "carriage.weight_kg"),
    ("unknown executor", lambda d: ["--executor", "threads"], "threads"),
    ("unknown drive", lambda d: ["--drive", "triple"], "triple"),
    ("--external with direct", lambda d: ["--external", "master"],
     "--external 'master' with executor 'direct'; allowed: executor 'composed' or 'processes'"),
    ("--external not a model node", lambda d: ["--executor", "composed", "--external", "recorder"],
     "--external 'recorder'; allowed: one of plant, injector, dob, master, slave"),
    ("unknown scenario", lambda d: ["warp_speed"], "warp_speed"),
    ("unwritable bag folder", lambda d: ["--bag", str(d / "ro" / "x.mcap")], "not writable"),
    ("missing bag folder", lambda d: ["--bag", str(d / "missing" / "x.mcap")], "does not exist"),
    ("bag path not .mcap", lambda d: ["--bag", str(d / "x.bag")], ".mcap"),
    ("scenario file not JSON", lambda d: ["--scenario-file", _yaml(d, "{not json", "s.json")], "JSON"),
    ("force table with gaps", lambda d: ["--scenario-file", _gappy_table_scenario(d)], "forces.csv"),
    ("scenario field unknown", lambda d: _scenario_with(d, trajectry={}), "field 'trajectry'; allowed: name,"),
    ("scenario summary not text", lambda d: _scenario_with(d, summary=3), "'summary' = 3 has the wrong type; allowed"),
    ("scenario duration as text", lambda d: _scenario_with(d, duration_s="0.6"), "allowed: a number in (0, 3600]"),
    ("scenario overrides a list", lambda d: _scenario_with(d, overrides=[1, 2]), "'overrides' = [1, 2]"),
    ("scenario overrides a bad value", lambda d: _scenario_with(d, overrides={"carriage.mass_kg": -1.0}),
     "changed.json' overrides: parameter 'carriage.mass_kg'"),
    ("scenario overrides a run choice", lambda d: _scenario_with(d, overrides={"run.scenario": "sine"}),
     "overrides set 'run.scenario'"),
    ("scenario analysis group unknown", lambda d: _scenario_with(d, analysis={"groups": ["tracking", "speed"]}),
     "analysis 'groups' = ['tracking', 'speed']; allowed: a list of tracking,"),
    ("scenario analysis section unknown", lambda d: _scenario_with(d, analysis={"stepp": {}}),
     "analysis field 'stepp'; allowed:"),
    ("scenario analysis field not a number", lambda d: _scenario_with(d, analysis={"step": {"time_s": "x"}}),
     "analysis field 'step.time_s' = 'x'; allowed: a finite number"),
    ("scenario name leaving the bag folder", lambda d: _scenario_with(d, name="../../evil"),
     "name = '../../evil'; allowed: letters, digits"),
    ("scenario trajectory of an unknown kind", lambda d: _scenario_with(d, trajectory={"kind": "zigzag"}),
     "changed.json': trajectory field 'kind' = 'zigzag'"),
    ("scenario argument and scenario file", lambda d: ["sine", *_scenario_with(d)],
     "scenario 'sine' with scenario file"),
    ("negative pace", lambda d: ["--pace", "-1"], "--pace -1.0; allowed: a float in [0, 1000]"),
    ("pace too small for the clock", lambda d: ["--pace", "1e-300"],
     "lockstep.pace = 1e-300 makes a step of control.period_s = 0.001 s last 1e+297 s of wall time"),
    ("infinite pace", lambda d: ["--pace", "inf"], "--pace inf"),
    ("negative pace parameter", lambda d: ["--set", "lockstep.pace=-0.5"], "lockstep.pace"),
    ("unknown deadline-miss policy", lambda d: ["--set", "lockstep.on_deadline_miss=skip"],
     "lockstep.on_deadline_miss"),
    ("real-time priority out of range", lambda d: ["--set", "lockstep.realtime_priority=100"],
     "lockstep.realtime_priority"),
    ("Foxglove port out of range", lambda d: ["--foxglove", "70000"], "--foxglove port 70000; allowed: 1..65535"),
    ("bag path of 4 kB", lambda d: ["--bag", str(d / ("x" * 4096 + ".mcap"))], "File name too long"),
    ("bag name beyond the file system's", lambda d: ["--bag", str(d / ("y" * 300 + ".mcap"))], "File name too long"),
    ("bag another run is writing", lambda d: ["--bag", _busy_bag(d)], ".part' exists"),
    ("--set drive against --drive", lambda d: ["--drive", "dual", "--set", "control.drive=single"], "contradicts"),
    ("parameter file drive against --drive",
     lambda d: ["--drive", "dual", "--params", _params(d, "control", "drive", "single")], "contradicts"),
    ("--set scenario against the argument", lambda d: ["step", "--set", "run.scenario=sine"], "contradicts"),
    ("--set unknown scenario", lambda d: ["--set", "run.scenario=nosuch"], "nosuch"),
    ("--set missing scenario file", lambda d: ["--set", "run.scenario_file=/nonexistent.json"], "nonexistent.json"),
    ("--set scenario file against --scenario-file",
     lambda d: ["--scenario-file", _gappy_table_scenario(d), "--set", f"run.scenario_file={d / 'other.json'}"],
     "contradicts"),
    ("nan as text", lambda d: ["--set", "carriage.mass_kg=nan"], "is text, not a number"),
    ("one parameter set twice to two values",
     lambda d: ["--set", "master.position_gain_per_s=100", "--set", "master.position_gain_per_s=200"],
     "--set master.position_gain_per_s=100 and --set master.position_gain_per_s=200; allowed: one value"),
    ("launch file with composed", lambda d: ["--executor", "composed", "--launch-file", _yaml(d, "<launch/>", "l.xml")],
     "with executor 'composed'; allowed: executor 'processes'"),
    ("--json into a missing folder", lambda d: ["--json", str(d / "missing" / "s.json")], "does not exist"),
    ("--json at a folder", lambda d: ["--json", str(d)], "is a folder"),
    ("more steps than the limit", lambda d: ["iso230_2", "--set", "control.period_s=1e-5"], "--max-steps"),
    ("more steps than --max-steps", lambda d: ["step", "--max-steps", "100"], "limit of 100"),
    ("negative --max-steps", lambda d: ["step", "--max-steps", "-5"], "--max-steps -5; allowed: an integer >= 1"),
]


def _busy_bag(d: Path) -> str:
    """A bag path whose ``.part`` exists, as while another run writes it."""
    (d / "busy.mcap.part").write_bytes(b"")
    return str(d / "busy.mcap")


def _scenario_with(d: Path, **fields: object) -> list[str]:
    """``--scenario-file`` of the built-in step scenario with ``fields`` changed."""
    from ck_contract.scenarios import builtin_scenario

    path = d / "changed.json"
    path.write_text(json.dumps({**builtin_scenario("step"), **fields}), encoding="utf-8")
    return ["--scenario-file", str(path)]


def _gappy_table_scenario(d: Path) -> str:
    table = d / "forces.csv"
    table.write_text("time_s,force_N\n0.0,0\n0.1,\n0.2,1000\n", encoding="utf-8")
    scenario = {"name": "table", "duration_s": 0.2, "trajectory": {"kind": "step", "at_s": 0.1, "from_m": 0.0,
                "to_m": 1e-5}, "force": {"kind": "table", "path": str(table)}}
    path = d / "table.json"
    path.write_text(json.dumps(scenario), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize(("case", "argv", "expect"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, case: str, argv, expect: str
) -> None:
    bags = tmp_path / "bags"
    bags.mkdir()
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    monkeypatch.setenv("CKDRIVE_BAGS", str(bags))
    extra = argv(tmp_path)
    scenario = [] if (extra and not extra[0].startswith("-")) or "--scenario-file" in extra else ["step"]
    if os.geteuid() == 0 and case == "unwritable bag folder":
        # root may write anywhere: make the folder a file's child instead, which nobody can write.
        (tmp_path / "ro_file").write_text("", encoding="utf-8")
        extra = ["--bag", str(tmp_path / "ro_file" / "x.mcap")]
        expect = "does not exist"
    before = set(tmp_path.rglob("*"))
    code = main(["run", *scenario, "--no-progress", *extra])
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("error: "), err
    assert err.count("\n") == 1, err
    assert expect in err, err
    assert "Traceback" not in err
    assert list(bags.iterdir()) == [], "a refused run must not leave a bag"
    assert set(tmp_path.rglob("*")) == before, "a refused run must not leave a file"


def test_sched_fifo_refused_to_this_user_is_a_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(*_args: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    bag = tmp_path / "run.mcap"
    code = main(["run", "step", "--no-progress", "--bag", str(bag), "--pace", "1",
                 "--set", "lockstep.realtime_priority=10"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.strip().splitlines() == [
        "error: parameter 'lockstep.realtime_priority' = 10: this user may not use SCHED_FIFO "
        "(needs CAP_SYS_NICE or an rtprio limit); allowed: 0 (ordinary scheduling)"]




@pytest.mark.parametrize(("case", "domain", "expect"), [
    ("not a number", "five", "ROS_DOMAIN_ID='five'"),
    ("beyond ROS 2's range", "300", "ROS_DOMAIN_ID='300'"),
    ("held by another run", "held", "held by another ckdrive run"),
])
def test_a_bad_or_busy_ros_domain_is_refused_before_any_node_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, case: str, domain: str,
    expect: str,
) -> None:
    lease = DomainLease() if domain == "held" else None
    try:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id) if lease else domain)
        code = main(["run", "step", "--executor", "composed", "--no-progress", "--bag", str(tmp_path / "x.mcap")])
    finally:
        if lease is not None:
            lease.release()
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert expect in err, err
    assert list(tmp_path.iterdir()) == [], "a refused run must not leave a file"


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bag of a 0.5 s direct run."""
    bag = tmp_path_factory.mktemp("bag") / "step.mcap"
    assert main(["run", "step", "--no-progress", "--bag", str(bag)]) == 0
    return bag


@pytest.mark.parametrize(("case", "argv", "expect"), [
    ("--json into a missing folder", lambda d: ["--json", str(d / "missing" / "a.json")], "does not exist"),
    ("--plots at a file", lambda d: ["--json", str(d / "a.json"), "--plots", _file(d)], "is a file"),
    ("--plots under a file", lambda d: ["--plots", str(Path(_file(d)) / "plots")], "lies under the file"),
], ids=lambda c: c if isinstance(c, str) else "")
def test_analyze_refuses_unusable_outputs_before_writing_any(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], small_bag: Path, case: str, argv, expect: str
) -> None:
    extra = argv(tmp_path)
    before = set(tmp_path.rglob("*"))
    code = main(["analyze", str(small_bag), *extra])
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert expect in err, err
    assert set(tmp_path.rglob("*")) == before, "nothing is written when an output is refused"


def _file(d: Path) -> str:
    path = d / "plots.txt"
    path.write_text("", encoding="utf-8")
    return str(path)


def test_a_closed_pipe_ends_the_listing_quietly(tmp_path: Path) -> None:
    # The reader exits at once, so the listing meets a closed pipe (as with `| head -1` on a long one).
    done = subprocess.run(["bash", "-o", "pipefail", "-c", f"{CKDRIVE} scenarios | true"], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    assert done.stderr == "", done.stderr
    assert done.returncode == 141, "128 + SIGPIPE, as a shell reports a writer whose reader went away"
    assert list(tmp_path.iterdir()) == []


def test_the_error_classes_the_api_names_are_in_ckdrive() -> None:
    """docs/api.md: a bad input raises a ckdrive.CkDriveError subclass (ParameterError, ScenarioError, BagError)."""
    import ckdrive

    for name in ("ParameterError", "ScenarioError", "BagError"):
        assert issubclass(getattr(ckdrive, name), ckdrive.CkDriveError) and name in ckdrive.__all__
    with pytest.raises(ckdrive.ParameterError, match=r"carriage\.mass_kg"):
        ckdrive.run("step", overrides={"carriage.mass_kg": -1.0})


def test_the_api_runs_a_scenario_file_and_refuses_a_name_beside_it(tmp_path: Path) -> None:
    import ckdrive
    from ck_contract.scenarios import builtin_scenario

    path = tmp_path / "short.json"
    path.write_text(json.dumps({**builtin_scenario("step"), "name": "short", "duration_s": 0.05}), encoding="utf-8")
    result = ckdrive.run(scenario_file=path)
    assert result.complete and result.steps == 50
    with pytest.raises(ckdrive.ParameterError, match="scenario 'sine' with scenario file"):
        ckdrive.run("sine", scenario_file=path)
    with pytest.raises(ckdrive.ParameterError, match=r"^scenario 5; allowed: a built-in scenario's name"):
        ckdrive.run(5)
