"""ckdrive compare: every metric group the analysis returns, side by side, differences from the first run."""

from __future__ import annotations

from pathlib import Path

import pytest

import ckdrive
from ck_analysis.bag import read_bag
from ck_analysis.compare import compare_results, format_comparison, metric_rows
from ck_analysis.signals import plotted_signals
from ck_contract.errors import ParameterError


def _result(bag: str, **groups: dict[str, float]) -> dict:
    return {"bag": bag, "scenario": "step", "drive": "dual", "executor": "direct", "complete": True, "steps": 5,
            "notes": [], "iso230_2_targets": [{"target_m": 0.1}], **groups}


def test_every_numeric_group_is_compared_whatever_its_name():
    a = _result("a.mcap", tracking={"max_abs_error_um": 3.0}, contact={"min_flank_force_kN": 1.5})
    b = _result("b.mcap", tracking={"max_abs_error_um": 5.0, "rms_error_um": 1.0})
    assert metric_rows(a) == {"tracking.max_abs_error_um": 3.0, "contact.min_flank_force_kN": 1.5}
    comparison = compare_results([a, b], ["a", "b"])
    assert comparison["schema_version"] == 2
    assert comparison["metrics"] == {
        "tracking.max_abs_error_um": {"values": [3.0, 5.0], "differences": [0.0, 2.0]},
        "contact.min_flank_force_kN": {"values": [1.5, None], "differences": [0.0, None]},
        "tracking.rms_error_um": {"values": [None, 1.0], "differences": [None, None]},
    }
    text = format_comparison(comparison)
    assert "Δ b" in text and "contact.min_flank_force_kN" in text
    # a group that also holds other values (a paced run's policy and held steps) gives its numbers
    paced = _result("p.mcap", pacing={"deadline_misses": 4, "on_deadline_miss": "hold", "held": [3, 9]})
    assert metric_rows(paced) == {"pacing.deadline_misses": 4.0}


def test_each_runs_own_notes_follow_the_table_with_its_number() -> None:
    noted = _result("b.mcap") | {"notes": ["friction: suggested --set master.friction_ff_N=1302"]}
    text = format_comparison(compare_results([_result("a.mcap"), noted], ["a", "b"]))
    assert text.splitlines()[-1] == "note, run 2 (b): friction: suggested --set master.friction_ff_N=1302"


def test_runs_of_different_scenarios_are_compared_with_a_note():
    same = compare_results([_result("a.mcap"), _result("b.mcap")], ["a", "b"])
    assert same["notes"] == [] and "note:" not in format_comparison(same)
    other = _result("c.mcap") | {"scenario": "iso230_2"}
    mixed = compare_results([_result("a.mcap"), other], ["a", "c"])
    note = "the runs play different scenarios (step, iso230_2): their differences are not of one motion"
    assert mixed["notes"] == [note] and format_comparison(mixed).endswith(f"note: {note}")


def test_two_runs_compared_with_overlaid_figures(tmp_path: Path):
    bags = []
    for drive in ("dual", "single"):
        bags.append(tmp_path / f"{drive}.mcap")
        ckdrive.run("step", drive=drive, bag=bags[-1], check=True)
    comparison = ckdrive.compare(bags, plots_dir=tmp_path / "plots")
    dual, single = (ckdrive.analyze(b).metrics for b in bags)
    row = comparison["metrics"]["tracking.rms_error_um"]
    assert row["values"] == [dual["tracking"]["rms_error_um"], single["tracking"]["rms_error_um"]]
    assert row["differences"][1] == single["tracking"]["rms_error_um"] - dual["tracking"]["rms_error_um"]
    assert comparison["metrics"]["preload.mean_kN"]["values"][1] is None  # the baseline has no preload
    assert [r["drive"] for r in comparison["runs"]] == ["dual", "single"]
    names = sorted(Path(p).name for p in comparison["figures"])
    assert names == ["compare_error.png", "compare_forces.png", "compare_preload.png"]
    assert all(Path(p).read_bytes().startswith(b"\x89PNG") for p in comparison["figures"])
    # the figures draw a slave and a preload of the dual drive only (the baseline records zeros for them)
    drawn = [plotted_signals(read_bag(b)) for b in bags]
    assert drawn[0].slave_mesh_force_N is not None and drawn[0].preload_command_N is not None
    assert drawn[1].slave_mesh_force_N is None and drawn[1].preload_command_N is None
    assert drawn[1].master_mesh_force_N is not None
    # the runs differ in their drive alone, and the comparison says so
    assert comparison["parameters"] == {"control.drive": ["dual", "single"]}


def test_the_parameters_that_differ_are_listed_with_each_runs_value(tmp_path: Path):
    bags = [tmp_path / "off.mcap", tmp_path / "on.mcap"]
    for bag, on in zip(bags, (False, True), strict=True):
        ckdrive.run("step", overrides={"master.thermal_compensation": on, "carriage.mass_kg": 9000.0 + on},
                    bag=bag, check=True)
    comparison = ckdrive.compare(bags)
    assert comparison["parameters"] == {"carriage.mass_kg": [9000.0, 9001.0],
                                        "master.thermal_compensation": [False, True]}
    text = format_comparison(comparison)
    assert "parameters that differ" in text
    assert next(line for line in text.splitlines() if "master.thermal_compensation" in line).split() == [
        "master.thermal_compensation", "False", "True"]


def test_one_bag_is_refused():
    with pytest.raises(ParameterError, match="two or more bags; got 1"):
        ckdrive.compare(["a.mcap"])


@pytest.mark.parametrize(("paths", "labels"), [
    (["b/reversal_disturbance_dual_direct_20261218T033611761142.mcap",
      "b/reversal_disturbance_single_direct_20261218T033612000000.mcap"], ["dual…", "single…"]),
    (["s/0702c0f1c2f63493f5bb6cae9a4bf8748f01f878fac00e68ceb4b6ed5b97d122.mcap",
      "s/0997a8f059189872afdaf5c2ecb399fcc889274c015a30edaccde3e6a0534cfb.mcap"], ["0702c0f1…", "0997a8f0…"]),
    (["x/dual.mcap", "y/single.mcap"], ["dual", "single"]),
    (["x/run.mcap", "y/run.mcap"], ["run (1)", "run (2)"]),
    (["x/step_a.mcap", "y/sine.mcap"], ["step_a", "sine"]),
])
def test_labels_are_short_and_tell_the_runs_apart(paths: list[str], labels: list[str]) -> None:
    from ck_analysis.compare import labels_of

    assert labels_of(paths) == labels
