"""``ckdrive strategies`` as a user runs it, the strategies case axis of a study spec, the Pareto front."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from ck_analysis.study.spec import parse_spec, plan
from ck_analysis.study.strategies import pareto_front
from ck_contract.errors import ParameterError

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")


def _strategies(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CKDRIVE, "strategies", *args, "--no-progress"], capture_output=True, text=True,
                          timeout=600, check=False)


def test_strategies_writes_the_table_and_plots_of_every_strategy(tmp_path: Path) -> None:
    out = tmp_path / "out"
    done = _strategies("--out", str(out), "--scenarios", "step", "--workers", "2")
    assert done.returncode == 0, done.stderr
    strategies = ["fixed", "adaptive", "acceleration_aware", "load_release"]
    with (out / "strategies.csv").open(encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert [(r["scenario"], r["strategy"]) for r in table] == [("step", s) for s in strategies]
    rows = {r["strategy"]: r for r in pq.read_table(out / "results.parquet").to_pylist()}
    for r in table:  # every cell is the results table's metric of that run's bag
        row = rows[r["strategy"]]
        assert r["complete"] == "True" and row["complete"]
        assert float(r["copper J"]) == pytest.approx(row["drive_cost.copper_J"])
        assert float(r["max error µm"]) == pytest.approx(row["tracking.max_abs_error_um"])
        assert float(r["master open ms"]) == row["contact.master_open_ms"]
    assert len(list((out / "bags").glob("*.mcap"))) == 4
    assert "| step | adaptive |" in (out / "strategies.md").read_text(encoding="utf-8")
    for cost in ("copper", "wear"):
        assert (out / "plots" / f"pareto_{cost}_step.png").stat().st_size > 0
    # the fixed preload holds 8 kN on the flanks, the adaptive floor 5 kN: more tension, more copper
    assert rows["fixed"]["drive_cost.tension_J"] > rows["adaptive"]["drive_cost.tension_J"]


@pytest.mark.parametrize(("args", "named"), [
    (["--scenarios", "warp_speed"], "warp_speed"),
    (["--scenarios", "friction_id"], "'friction_id'; allowed: one or more of step,"),  # it tests no strategy
    (["--strategies", "sometimes"], "sometimes"),
    (["--set", "slave.preload_min_N=-1"], "slave.preload_min_N"),
])
def test_bad_names_are_refused_before_anything_runs(tmp_path: Path, args: list[str], named: str) -> None:
    out = tmp_path / "out"
    done = _strategies("--out", str(out), *args)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0]
    assert not out.exists()


def test_a_spec_s_strategies_axis_is_a_case_of_the_dual_drive_only() -> None:
    spec = parse_spec("scenarios: [step]\ndrives: [dual, single]\nstrategies: [fixed, load_release]\n")
    cases = plan(spec)
    assert [(c.drive, c.strategy) for c in cases] == [("dual", "fixed"), ("dual", "load_release"), ("single", "")]
    assert [c.spec.params["slave.preload_strategy"] for c in cases[:2]] == ["fixed", "load_release"]


@pytest.mark.parametrize(("text", "named"), [
    ("strategies: [fixed, warp]\n", "strategies"),
    ("strategies: [fixed]\nfixed: {slave.preload_strategy: adaptive}\n", "slave.preload_strategy"),
])
def test_a_bad_strategies_axis_is_refused(text: str, named: str) -> None:
    with pytest.raises(ParameterError, match=named):
        parse_spec(text)


def test_pareto_front_keeps_the_points_no_other_beats_on_both_axes() -> None:
    points = [(1.0, 5.0), (2.0, 2.0), (3.0, 3.0), (4.0, 1.0), (2.0, 2.0)]
    assert pareto_front(points) == [0, 1, 4, 3]  # (3, 3) is beaten by (2, 2); equal points both stay


@pytest.mark.parametrize(("name", "value", "points_to"), [
    ("slave.preload_strategy", "fixed", "the strategies are --strategies NAMES"),
    ("control.drive", "single", "the strategies run the dual drive"),
])
def test_a_set_of_what_the_command_chooses_itself_names_its_own_option(name: str, value: str, points_to: str):
    from ck_analysis.study.strategies import strategies_spec
    from ck_contract.errors import ParameterError

    with pytest.raises(ParameterError) as caught:
        strategies_spec(["step"], ["fixed"], {name: value})
    assert str(caught.value).startswith(f"--set {name}={value}: {points_to}, not --set")
