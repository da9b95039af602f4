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
    notes = [n for n in summarize(SPEC, rows)["notes"] if "does not act" in n]
    assert notes == ["reversal_disturbance / single: master.position_gain_per_s does not act on this case: runs "
                     "that differ only in it report the same value of every metric (a drive that does not read it?)"]


def test_of_two_parameters_the_one_that_does_not_act_is_named():
    spec = parse_spec("drives: [single]\nparameters: {master.position_gain_per_s: {values: [50, 90]},\n"
                      "  single.position_gain_per_s: {values: [60, 80]}}\nmetrics: [tracking.max_abs_error_um]")
    rows = [_row("single", gain, 7.0 if single == 60 else 6.0) | {"single.position_gain_per_s": single}
            for gain in (50, 90) for single in (60, 80)]
    notes = summarize(spec, rows)["notes"]
    assert [n.split(": ", 1)[1].split(" does not", 1)[0] for n in notes] == ["master.position_gain_per_s"]


def test_a_metric_the_same_in_every_run_says_so_instead_of_an_r2():
    from ck_analysis.study.summary import format_summary

    rows = [_row("dual", 50, 3.0), _row("dual", 90, 3.0), _row("dual", 70, 3.0)]
    text = format_summary(summarize(SPEC, rows))
    assert "main effects (low -> high, the metric is the same in every run): master.position_gain_per_s +0" in text


def test_too_few_runs_for_main_effects_is_noted():
    notes = summarize(SPEC, [_row("dual", 50, 3.0), _row("dual", 90, 2.5)])["notes"]
    assert notes == ["reversal_disturbance / dual: tracking.max_abs_error_um: no main effects from 2 runs; they need "
                     "at least 3 (one more than the fit's unknowns)"]
