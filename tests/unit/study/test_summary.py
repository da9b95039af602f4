"""The study summary notes a case whose runs all report the same metrics: its varied parameters do not act."""

from __future__ import annotations

from ck_analysis.study.spec import parse_spec
from ck_analysis.study.summary import summarize

SPEC = parse_spec("drives: [dual, single]\nparameters: {master.position_gain_per_s: {values: [50, 90]}}\n"
                  "metrics: [tracking.max_abs_error_um]")


def _row(drive: str, gain: float, error_um: float) -> dict:
    return {"scenario": "reversal_disturbance", "drive": drive, "strategy": "", "complete": True,
            "master.position_gain_per_s": gain, "tracking.max_abs_error_um": error_um,
            "hold.dwells": 1.0, "wall_s": gain / 10}  # wall_s differs run to run: no metric


def test_a_case_whose_runs_do_not_differ_is_noted_and_one_that_does_is_not():
    rows = [_row("dual", 50, 3.0), _row("dual", 90, 2.5), _row("single", 50, 7.0), _row("single", 90, 7.0)]
    notes = summarize(SPEC, rows)["notes"]
    assert notes == ["reversal_disturbance / single: its 2 completed runs report the same value of every metric: "
                     "the parameters varied (master.position_gain_per_s) do not act on this case (a drive that does "
                     "not read them?)"]


def test_a_metric_the_same_in_every_run_says_so_instead_of_an_r2():
    from ck_analysis.study.summary import format_summary

    rows = [_row("dual", 50, 3.0), _row("dual", 90, 3.0), _row("dual", 70, 3.0)]
    text = format_summary(summarize(SPEC, rows))
    assert "main effects (low -> high, the metric is the same in every run): master.position_gain_per_s +0" in text
