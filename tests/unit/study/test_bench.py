"""The study section of ckdrive bench: every number present and usable. No timing is asserted."""

from __future__ import annotations

import math

from ck_analysis.study.bench import STAGES, format_study_bench, study_bench


def test_study_bench_reports_throughput_and_the_stages_of_a_run() -> None:
    result = study_bench(runs=2, workers=2, repeats=1)
    t = result["throughput"]
    assert (t["runs"], t["workers"], t["sim_s_per_run"]) == (2, 2, 10.0)
    for name in ("run_wall_s", "whole_s", "runs_per_min", "runs_per_min_whole", "rtf_per_worker", "mean_wall_s",
                 "mean_run_cpu_s", "mean_analyze_cpu_s"):
        assert math.isfinite(t[name]) and t[name] > 0, name
    assert t["whole_s"] >= t["run_wall_s"]
    assert math.isclose(t["runs_per_min"], 120.0 / t["run_wall_s"])
    assert set(result["breakdown_cpu_s"]) == set(STAGES)
    assert all(math.isfinite(v) and v > 0 for v in result["breakdown_cpu_s"].values())
    text = format_study_bench(result)
    assert "runs/min" in text and all(stage in text for stage in STAGES)
