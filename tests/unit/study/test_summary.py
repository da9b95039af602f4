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


NOISE = 2e-13  # what summing in another order leaves on a 5 µm metric


def test_floating_point_noise_is_no_effect_and_a_parameter_that_only_makes_noise_does_not_act():
    # single: the gain acts, the backlash only changes the last bits (a preloaded drive's backlash)
    spec = parse_spec("drives: [single]\nparameters: {master.position_gain_per_s: {values: [50, 90]},\n"
                      "  gear.backlash_m: {values: [0.0001, 0.0002]}}\nmetrics: [tracking.max_abs_error_um]")
    rows = [_row("single", gain, (6.0 if gain == 50 else 5.0) + (NOISE if backlash == 0.0002 else 0.0))
            | {"gear.backlash_m": backlash} for gain in (50, 90) for backlash in (0.0001, 0.0002)]
    summary = summarize(spec, rows)
    effects = {e["parameter"]: e["effect"] for e in
               summary["cases"][0]["metrics"]["tracking.max_abs_error_um"]["effects"]["by_parameter"]}
    assert effects["gear.backlash_m"] == 0.0 and abs(effects["master.position_gain_per_s"] + 1.0) < 1e-9
    assert [n.split(": ", 1)[1].split(" does not", 1)[0] for n in summary["notes"]] == ["gear.backlash_m"]


def test_failed_runs_are_counted_by_reason_with_their_run_indices():
    from ck_analysis.study.summary import format_summary

    rows = [_row("dual", 50, 3.0) | {"run": 0}, _row("dual", 90, 2.5) | {"run": 1}]
    rows += [{**_row("dual", g, 0.0), "run": i, "complete": False, "reason": "following error"}
             for i, g in ((2, 70), (3, 80))]
    case = summarize(SPEC, rows)["cases"][0]
    assert case["failures"] == [{"reason": "following error", "runs": [2, 3]}]
    assert case["metrics"]["tracking.max_abs_error_um"]["n"] == 2
    assert "  failed, 2 runs (2, 3): following error" in format_summary({"cases": [case], "notes": []})


def test_a_default_metric_a_case_does_not_report_is_no_note_and_a_named_one_is():
    rows = [{k: v for k, v in _row("dual", g, 3.0 + g / 100).items()} for g in (50, 90, 70)]
    default = parse_spec("parameters: {master.position_gain_per_s: {values: [50, 90, 70]}}")
    assert not default.metrics_named and "reversal.max_error_um" in default.metrics
    assert not [n for n in summarize(default, rows)["notes"] if "reports" in n]
    named = parse_spec("parameters: {master.position_gain_per_s: {values: [50, 90, 70]}}\n"
                       "metrics: [tracking.max_abs_error_um, reversal.max_error_um]")
    assert [n for n in summarize(named, rows)["notes"] if "reports" in n] == [
        "reversal_disturbance / dual: no completed run reports reversal.max_error_um"]


def test_a_case_of_one_run_has_no_spread_and_says_so_instead_of_nan():
    from ck_analysis.study.summary import format_summary

    text = format_summary(summarize(SPEC, [_row("dual", 50, 3.0)]))
    line, = (line for line in text.splitlines() if "tracking.max_abs_error_um" in line and "mean" in line)
    assert "std       n/a" in line and "nan" not in line, line
