"""A study spec is checked whole before any run: each bad entry is named; draws follow the seed."""

from __future__ import annotations

import numpy as np
import pytest

from ck_analysis.study.distributions import TRUNCATION_SIGMAS, Normal
from ck_analysis.study.spec import parse_spec, plan
from ck_contract.errors import CkDriveError, ParameterError

GRID = """
scenarios: [step]
drives: [dual, single]
parameters:
  gear.backlash_m: {values: [1.0e-4, 2.0e-4, 3.0e-4]}
  carriage.mass_kg: {values: [9000, 11000]}
"""
MONTE_CARLO = """
seed: 11
samples: {samples}
scenarios: [step]
parameters:
  gear.backlash_m: {{values: [1.0e-4, 2.0e-4]}}
  carriage.mass_kg: {{normal: {{mean: 10000, std: 500}}}}
  friction.mu: {{uniform: {{low: 0.002, high: 0.004}}}}
"""


@pytest.mark.parametrize(("body", "named"), [
    ("parameters: {carriage.mass: {values: [1.0]}}", "carriage.mass"),
    ("parameters: {gear.backlash_m: {values: []}}", "gear.backlash_m"),
    ("parameters: {gear.backlash_m: {values: [-1.0e-4]}}", "gear.backlash_m"),
    ("seed: 1\nsamples: 2\nparameters: {friction.mu: {uniform: {low: -0.1, high: 0.1}}}", "friction.mu"),
    ("seed: 1\nsamples: 2\nparameters: {carriage.mass_kg: {normal: {mean: 1000, std: 400}}}", "carriage.mass_kg"),
    ("seed: 1\nsamples: 2\nparameters: {gear.teeth: {uniform: {low: 18, high: 22}}}", "gear.teeth"),
    ("samples: 2\nparameters: {friction.mu: {uniform: {low: 0.002, high: 0.004}}}", "seed"),
    ("parameters: {friction.mu: {lognormal: {mean: 0.003}}}", "friction.mu"),
    ("parameters: {}", "parameters"),
    ("grid: 3\nparameters: {friction.mu: {values: [0.003]}}", "grid"),
    ("scenarios: [warp]\nparameters: {friction.mu: {values: [0.003]}}", "scenarios"),
    ("drives: []\nparameters: {friction.mu: {values: [0.003]}}", "drives"),
    ("parameters: {control.drive: {values: [dual]}}", "control.drive"),
    ("fixed: {friction.mu: 0.003}\nparameters: {friction.mu: {values: [0.003]}}", "friction.mu"),
    ("parameters: {friction.mu: {values: [0.003]}}\nmetrics: [trackin.max_abs_error_um]",
     "metric 'trackin.max_abs_error_um': no group 'trackin'; allowed: a metric of tracking,"),
    ("parameters: {friction.mu: {values: [0.003, 0.004}}",
     "study spec: not valid YAML: did not find expected ',' or ']' at line 1, column 49"),
    ("parameters: {friction.mu: {values: [0.003]}}\nmetrics: [tracking.max_abs_eror_um]",
     "metrics: no metric 'tracking.max_abs_eror_um'; closest: tracking.max_abs_error_um"),
])
def test_bad_spec_is_refused_naming_the_entry(body: str, named: str) -> None:
    with pytest.raises(ParameterError, match=named.replace(".", r"\.")):
        parse_spec(body)


def test_a_run_that_does_not_resolve_is_refused_before_any_run() -> None:
    """A preload beyond what the motors hold fails the cross-check of one grid point: the plan names it."""
    spec = parse_spec("parameters: {slave.preload_fixed_N: {values: [8000.0, 500000.0]}}\n"
                      "fixed: {slave.preload_strategy: fixed}")
    with pytest.raises(CkDriveError, match=r"run 1 .*slave\.preload_fixed_N=500000"):
        plan(spec)


def test_grid_is_the_product_of_case_axes_and_values() -> None:
    cases = plan(parse_spec(GRID))
    assert len(cases) == 1 * 2 * 3 * 2
    assert len({c.hash for c in cases}) == len(cases)
    assert [c.run for c in cases] == list(range(len(cases)))
    assert {(c.drive, c.values["gear.backlash_m"], c.values["carriage.mass_kg"]) for c in cases} == {
        (d, b, m) for d in ("dual", "single") for b in (1e-4, 2e-4, 3e-4) for m in (9000.0, 11000.0)}
    for c in cases:  # each run's parameters are the ones its case says
        assert c.spec.params["gear.backlash_m"] == c.values["gear.backlash_m"]
        assert c.spec.params["control.drive"] == c.drive


def test_draws_follow_the_seed_and_a_larger_study_keeps_them() -> None:
    small = plan(parse_spec(MONTE_CARLO.format(samples=3)))
    again = plan(parse_spec(MONTE_CARLO.format(samples=3)))
    large = plan(parse_spec(MONTE_CARLO.format(samples=5)))
    assert [c.hash for c in small] == [c.hash for c in again]
    assert {c.hash for c in small} <= {c.hash for c in large}
    other_seed = plan(parse_spec(MONTE_CARLO.format(samples=3).replace("seed: 11", "seed: 12")))
    assert not {c.hash for c in small} & {c.hash for c in other_seed}
    # common random numbers: draw i is the same at both grid points
    by_sample = {}
    for c in large:
        by_sample.setdefault(c.sample, set()).add(c.values["carriage.mass_kg"])
    assert all(len(masses) == 1 for masses in by_sample.values())


def test_normal_draws_stay_in_their_band_and_match_its_moments() -> None:
    dist = Normal(10.0, 2.0)
    rng = np.random.default_rng(3)
    x = np.array([dist.draw(rng) for _ in range(20000)])
    assert np.all(np.abs(x - 10.0) <= TRUNCATION_SIGMAS * 2.0)
    assert abs(x.mean() - 10.0) < 0.05
    # a normal truncated at ±3σ keeps 98.66 % of its variance: std = 2 · 0.9866^0.5 = 1.973
    assert abs(x.std() - 1.973) < 0.03


def test_a_study_of_more_runs_than_the_cap_is_refused_before_any_is_planned() -> None:
    from ck_analysis.study.spec import MAX_RUNS, plan, run_count

    grid = parse_spec("drives: [dual, single]\nparameters: {master.position_gain_per_s: {values: [50, 70, 90]}}")
    assert run_count(grid) == 6 and len(plan(grid)) == 6
    huge = parse_spec("seed: 1\nsamples: 100000000\n"
                      "parameters: {carriage.mass_kg: {uniform: {low: 9500.0, high: 10500.0}}}")
    assert run_count(huge) == 100_000_000 > MAX_RUNS
    with pytest.raises(CkDriveError, match=r"100000000 runs .*; allowed: at most 100000$"):
        plan(huge)  # at once: 1e8 draws would take hours
