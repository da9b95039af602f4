"""Main effects: exact on a linear response, the classical main effect on a factorial grid."""

from __future__ import annotations

import itertools

import numpy as np

from ck_analysis.study.effects import main_effects


def test_linear_response_is_recovered_exactly() -> None:
    rng = np.random.default_rng(5)
    a, b = rng.uniform(1.0, 3.0, 50), rng.uniform(-2.0, 0.0, 50)
    y = 4.0 + 2.0 * a - 5.0 * b
    fit = main_effects({"a": a, "b": b, "flat": np.full(50, 7.0)}, y)
    assert fit is not None
    by_name = {e.parameter: e for e in fit.effects}
    assert set(by_name) == {"a", "b"}  # a parameter that never varies has no effect to show
    assert np.isclose(by_name["a"].effect, 2.0 * (a.max() - a.min()))
    assert np.isclose(by_name["b"].effect, -5.0 * (b.max() - b.min()))
    assert fit.effects[0].parameter == "b"  # largest first
    assert np.isclose(fit.r2, 1.0)


def test_factorial_grid_gives_the_difference_of_level_means() -> None:
    levels = list(itertools.product([0.0, 1.0], [10.0, 20.0]))
    x1 = np.array([p[0] for p in levels])
    x2 = np.array([p[1] for p in levels])
    y = np.array([1.0, 2.0, 5.0, 9.0])  # with an interaction the linear model does not hold
    fit = main_effects({"x1": x1, "x2": x2}, y)
    assert fit is not None
    by_name = {e.parameter: e.effect for e in fit.effects}
    assert np.isclose(by_name["x1"], y[x1 == 1].mean() - y[x1 == 0].mean())
    assert np.isclose(by_name["x2"], y[x2 == 20].mean() - y[x2 == 10].mean())
    assert fit.r2 < 1.0


def test_too_few_runs_give_no_fit() -> None:
    assert main_effects({"a": np.array([1.0, 2.0])}, np.array([1.0, np.nan])) is None


def test_a_metric_the_same_in_every_run_has_zero_effects_and_no_r2() -> None:
    fit = main_effects({"a": np.array([1.0, 2.0, 3.0, 4.0])}, np.full(4, 0.1 + 0.2))
    assert fit is not None and fit.effects[0].effect == 0.0 and fit.centre == 0.1 + 0.2
    assert np.isnan(fit.r2)


def test_values_equal_up_to_floating_point_noise_are_one_value_and_one_histogram_bar() -> None:
    from ck_analysis.study.effects import same_values
    from ck_analysis.study.plots import histogram_edges

    noisy = np.array([5.251275187848641, 5.2512751878484485])  # a study's two "different" values
    assert same_values(noisy) and not same_values(np.array([5.25, 5.26]))
    assert same_values(np.array([np.nan, np.nan])) and not same_values(np.array([1.0, np.nan]))
    edges = histogram_edges(noisy)
    assert edges.size == 2 and edges[0] < noisy.min() and noisy.max() < edges[1]
    counts, _ = np.histogram(noisy, bins=edges)
    assert counts.tolist() == [2]
    assert histogram_edges(np.array([1.0, 3.0]), bins=4).tolist() == [1.0, 1.5, 2.0, 2.5, 3.0]
