"""The paper report: tables and text from a known results dict, and a small run of the machinery."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from ck_analysis import paper_report as rep
from ck_analysis.figures import iso230_2_figure
from ck_analysis.paper import plan_jobs, run_paper
from ck_analysis.sensitivity import SOURCES
from ck_contract.errors import ParameterError, ScenarioError


def fake_results() -> dict:
    """Two drives on accuracy_10s and step_ideal, a sensitivity study, a budget; values chosen by hand."""
    runs = {
        "accuracy_10s_dual": {"scenario": "accuracy_10s", "drive": "dual", "complete": True, "sim_s": 10.0,
                              "wall_s": 3.0, "analysis": {"tracking": {"max_abs_error_um": 15.0,
                                                                       "rms_error_um": 6.3}, "notes": []},
                              "budget": {f"{s}_share_pct": 20.0 for s in SOURCES}},
        "accuracy_10s_single": {"scenario": "accuracy_10s", "drive": "single", "complete": True,
                                "analysis": {"tracking": {"max_abs_error_um": 60.0}, "notes": []}},
        "step_ideal_dual": {"scenario": "step_ideal", "drive": "dual", "complete": True,
                      "analysis": {"tracking": {"settling_time_ms": 10.0, "overshoot_pct": 20.0}, "notes": []}},
        "step_ideal_single": {"scenario": "step_ideal", "drive": "single", "complete": False, "reason": "tripped",
                        "analysis": {"tracking": {"overshoot_pct": 50.0},
                                     "notes": ["tracking: undefined for this recording, left out: settling_time_ms"]}},
    }
    shares = {"thermal": 50.0, "control": 30.0, "geometric": 0.0, "elastic": 0.0, "vibration": 20.0}
    sensitivity = {"sources": {s: {"share_pct": shares[s], "trace_share_pct": shares[s], "delta_max_um": shares[s] / 5}
                               for s in SOURCES}}
    return {"executor": "direct", "jobs": 2, "wall_s": 12.0, "first_mode_Hz": 91.6, "runs": runs,
            "sensitivity": sensitivity}


def records(tables: list[rep.Table], title_start: str) -> list[dict]:
    return next(t for t in tables if t.title.startswith(title_start)).records


def by_quantity(rows: list[dict], quantity: str) -> dict:
    return next(r for r in rows if r["quantity"] == quantity)


def test_table_1_puts_each_share_beside_the_papers():
    rows = records(rep.build_tables(fake_results()), "Table 1")
    assert [r["source"] for r in rows] == list(SOURCES)
    thermal = rows[0]
    assert (thermal["paper_pct"], thermal["share_pct"], thermal["budget_share_pct"]) == (38.0, 50.0, 20.0)
    assert thermal["delta_max_um"] == 10.0
    assert thermal["difference"].startswith("1.32 times the paper's value.")
    assert rows[1]["difference"].startswith("1.36 times")


def test_value_rows_say_how_ours_stands_against_the_paper():
    tables = rep.build_tables(fake_results())
    table6 = records(tables, "Table 6")
    assert by_quantity(table6, "max positioning error, 10 s cycle")["ours"] == 15.0
    assert by_quantity(table6, "RMS positioning error, 10 s cycle")["difference"].startswith("Agrees with the paper")
    assert by_quantity(table6, "ISO 230-2 accuracy A")["difference"].startswith("Not in this report")
    table3 = records(tables, "Table 3")
    assert by_quantity(table3, "settling time, ideal step (step_ideal)")["difference"].startswith(
        "2 times the paper's value.")
    # the interpolated step has no paper number beside it: the paper's step is an ideal one
    assert by_quantity(table3, "overshoot, step through the interpolator")["paper"] is None
    assert by_quantity(table3, "max tracking error, sine")["paper_text"] == "≤ 15"


def test_table_7_compares_both_drives_in_the_same_scenario():
    rows = records(rep.build_tables(fake_results()), "Table 7")
    error = by_quantity(rows, "max positioning error, 10 s cycle")
    assert (error["ours_single"], error["ours_dual"], error["ours_ratio"], error["paper_ratio"]) == (60.0, 15.0, 4.0,
                                                                                                      3.0)
    assert "The paper's baseline is 3 times its dual drive, ours 4 times." in error["difference"]
    settling = by_quantity(rows, "settling time, ideal step (step_ideal)")
    assert settling["ours_single"] is None and "Not computed for one of the drives" in settling["difference"]
    assert by_quantity(rows, "max reversal error")["difference"].startswith("Not in this report")


def test_table_7_says_there_is_no_ratio_when_the_baseline_is_zero():
    results = fake_results()
    results["runs"]["step_ideal_single"]["analysis"]["tracking"]["overshoot_pct"] = 0.0
    overshoot = by_quantity(records(rep.build_tables(results), "Table 7"), "overshoot, ideal step (step_ideal)")
    assert overshoot["difference"].startswith("Our baseline's value is 0, the dual drive's 20 %: there is no ratio.")


@pytest.mark.parametrize(("paper", "ours", "bound", "said"), [
    (10.0, None, False, "Not computed"),
    (None, 3.0, False, "The paper gives no number."),
    (15.0, 14.0, True, "Within the paper's limit."),
    (15.0, -16.0, True, "Above the paper's limit of 15 µm."),
    (10.0, 10.9, False, "Agrees with the paper within 10 %."),
    (10.0, 25.0, False, "2.5 times the paper's value."),
    (10.0, -5.0, False, "Differs from the paper's 10 µm in sign or from zero."),
])
def test_verdict(paper, ours, bound, said):
    assert rep.verdict(paper, ours, "µm", bound).startswith(said)


def test_report_text_holds_every_table_the_runs_and_their_notes():
    results = fake_results()
    tables = rep.build_tables(results)
    text = rep.render_report(results, tables, ["figures/error_shares.png", "figures/other.png"])
    for number in ("1", "3", "4", "5", "6", "7"):
        assert f"### Table {number}:" in text
    assert "docs/metrics.md" in text and "91.6 Hz" in text
    assert "![figures/error_shares.png](figures/error_shares.png)" in text
    assert text.index("error_shares.png") < text.index("## Where we differ")  # shown with Table 1
    assert "## All other figures" in text and "figures/other.png" in text
    assert "| step_ideal_single | step_ideal | single | no |" in text and "tripped; tracking: undefined" in text
    assert "\\|x_tool − x_ref\\|" in text  # a bar inside a cell is escaped


def test_plan_runs_the_longest_first_and_adds_the_sensitivity_runs():
    jobs = plan_jobs(["step", "iso230_2"], sensitivity=True)
    names = [j.name for j in jobs]
    assert names[:3] == ["iso230_2_dual", "iso230_2_single", "iso230_2_single_pid"]
    assert {"step_dual", "step_single", "step_single_pid", "accuracy_10s_dual",
            "sensitivity_control_only"} <= set(names)
    assert not any(j.figures for j in jobs if j.name.startswith(("sensitivity_", "iso230_2_")))  # long or many
    assert all(j.figures for j in jobs if j.name.startswith(("step_", "accuracy_10s_")))
    assert [j.name for j in plan_jobs(["step"], sensitivity=False)] == ["step_dual", "step_single", "step_single_pid"]


def test_small_run_writes_bags_figures_report_and_results(tmp_path: Path):
    results = run_paper(tmp_path, jobs=2, show_progress=False, scenarios=("step",), sensitivity=False)
    assert set(results["runs"]) == {"step_dual", "step_single", "step_single_pid"}
    for name, run in results["runs"].items():
        assert (tmp_path / run["bag"]).is_file() and run["bag"] == f"bags/{name}.mcap"
        assert run["analysis"]["scenario"] == "step" and run["drive"] == name.removeprefix("step_")
        assert "tracking" in run["analysis"] and "control_share_pct" in run["budget"]
    figures = results["figures"]
    assert "figures/step_dual_vs_single.png" in figures and "figures/step_dual_budget.png" in figures
    assert all((tmp_path / f).read_bytes().startswith(b"\x89PNG") for f in figures)
    assert json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))["runs"].keys() == results["runs"].keys()
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "### Table 7:" in report and "| step_dual | step | dual |" in report
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    shown = re.findall(r"!\[[^]]*\]\(([^)]+)\)", report)
    assert shown and page.count('src="data:image/png;base64,') == len(shown) and 'src="figures/' not in page
    assert "<h3>Table 7:" in page
    assert json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))["schema_version"] == 2


@pytest.mark.parametrize(("kwargs", "error"), [({"executor": "ros"}, ParameterError), ({"jobs": 0}, ParameterError),
                                               ({"scenarios": ("nope",)}, ScenarioError)])
def test_bad_inputs_are_refused_before_any_run(tmp_path: Path, kwargs, error):
    with pytest.raises(error, match="allowed"):
        run_paper(tmp_path / "out", show_progress=False, **kwargs)
    assert not (tmp_path / "out").exists()


def test_iso230_2_figure_draws_both_directions_of_each_drive(tmp_path: Path):
    row = {"target_m": 0.1, "mean_up_m": 2e-6, "mean_down_m": 0.0, "std_up_m": 1e-6, "std_down_m": 1e-6}
    rows = [row, {**row, "target_m": 0.3}]
    path = iso230_2_figure({"dual drive": rows, "single drive": rows}, tmp_path / "iso.png")
    assert path.read_bytes().startswith(b"\x89PNG")
