"""Cutting-force profiles: every kind against hand values, CSV tables, deterministic noise, bad specs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ck_contract.errors import ScenarioError
from ck_plant_pkg.injector import make_profile, noise_sample

PERIOD_S = 1e-3


def forces(spec, times_s):
    profile = make_profile(spec)
    return [profile.force_N(round(t / PERIOD_S), t) for t in times_s]


def test_constant():
    assert forces({"kind": "constant", "force_N": -1200.0}, [0.0, 3.3, 100.0]) == [-1200.0] * 3


def test_step():
    spec = {"kind": "step", "time_s": 2.0, "force_N": -5000}
    assert forces(spec, [0.0, 1.999, 2.0, 9.0]) == [0.0, 0.0, -5000.0, -5000.0]


def test_window_of_the_paper():
    spec = {"kind": "window", "start_s": 5, "end_s": 7, "force_N": -50000, "noise_std_N": 0, "seed": 0}
    assert forces(spec, [4.999, 5.0, 6.0, 6.999, 7.0, 8.0]) == [0.0, -50000.0, -50000.0, -50000.0, 0.0, 0.0]


def test_window_with_ramped_edges():
    spec = {"kind": "window", "start_s": 5.0, "end_s": 7.0, "force_N": 50000.0, "ramp_s": 0.02}
    times = [4.99, 5.0, 5.005, 5.01, 5.02, 6.0, 6.99, 6.995, 7.0]
    assert forces(spec, times) == pytest.approx([0, 0, 12500, 25000, 50000, 50000, 25000, 12500, 0], abs=1e-6)


def test_ramp():
    spec = {"kind": "ramp", "start_s": 1.0, "end_s": 3.0, "from_N": -1000.0, "to_N": -5000.0}
    assert forces(spec, [0.0, 1.0, 1.5, 2.0, 3.0, 4.0]) == pytest.approx([-1000, -1000, -2000, -3000, -5000, -5000])


def test_sinusoid():
    spec = {"kind": "sinusoid", "mean_N": -2000.0, "amplitude_N": 500.0, "freq_Hz": 2.0, "phase_rad": math.pi / 2}
    assert forces(spec, [0.0, 0.125, 0.25, 0.5]) == pytest.approx([-1500.0, -2000.0, -2500.0, -1500.0], abs=1e-9)


def test_table_interpolates_and_holds(tmp_path):
    path = tmp_path / "cut.csv"
    path.write_text("time_s,force_N\n1.0,0\n2.0,-1000\n4.0,-3000\n\n", encoding="utf-8")
    spec = {"kind": "table", "path": str(path)}
    assert forces(spec, [0.0, 1.0, 1.5, 3.0, 4.0, 10.0]) == pytest.approx([0.0, 0.0, -500.0, -2000.0, -3000.0, -3000.0])


def test_table_without_header(tmp_path):
    path = tmp_path / "cut.csv"
    path.write_text("0, -10\n1, -20\n", encoding="utf-8")
    assert forces({"kind": "table", "path": path}, [0.5]) == pytest.approx([-15.0])


@pytest.mark.parametrize(
    ("text", "line", "what"),
    [
        ("time_s,force_N\n0,1\n\n2,3\n", 3, "blank"),
        ("0,1\n1,\n", 2, "empty or extra cell"),
        ("0,1\n1,2,3\n", 2, "empty or extra cell"),
        ("0,1\n1,abc\n", 2, "not numeric"),
        ("0,1\n1,nan\n", 2, "not finite"),
        ("0,1\n2,2\n2,3\n", 3, "does not exceed"),
        ("0,1\n2,2\n1,3\n", 3, "does not exceed"),
        ("force_N,time_s\n0,1\n", 1, "not numeric"),
    ],
)
def test_bad_tables_are_refused(tmp_path, text, line, what):
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        make_profile({"kind": "table", "path": str(path)})
    message = str(err.value)
    assert str(path) in message
    assert f"line {line}" in message
    assert what in message
    assert "allowed" in message


def test_missing_or_empty_table(tmp_path):
    with pytest.raises(ScenarioError, match="cannot be read"):
        make_profile({"kind": "table", "path": str(tmp_path / "absent.csv")})
    empty = tmp_path / "empty.csv"
    empty.write_text("time_s,force_N\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match="no rows"):
        make_profile({"kind": "table", "path": str(empty)})


def test_noise_is_deterministic_per_seed_and_step():
    spec = {"kind": "constant", "force_N": -1000.0, "noise_std_N": 50.0, "seed": 11}
    a, b = make_profile(spec), make_profile(spec)
    steps = [0, 1, 2, 500, 7, 1]
    first = [a.force_N(k, k * PERIOD_S) for k in steps]
    # Another instance, in another order: the same value for the same (seed, k).
    second = {k: b.force_N(k, k * PERIOD_S) for k in reversed(steps)}
    assert first == [second[k] for k in steps]
    assert first[1] == first[-1]
    assert first[0] == -1000.0 + 50.0 * noise_sample(11, 0)
    other_seed = make_profile(dict(spec, seed=12))
    assert other_seed.force_N(1, PERIOD_S) != first[1]
    samples = np.array([a.force_N(k, k * PERIOD_S) for k in range(4000)])
    assert samples.mean() == pytest.approx(-1000.0, abs=5.0)
    assert samples.std() == pytest.approx(50.0, rel=0.05)


def test_no_noise_by_default():
    profile = make_profile({"kind": "constant", "force_N": -1.0})
    assert profile.noise_std_N == 0.0
    assert profile.force_N(3, 0.003) == -1.0


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"kind": "chirp", "force_N": 1.0}, "'kind'"),
        ({"force_N": 1.0}, "'kind'"),
        ({"kind": "constant"}, "'force_N'"),
        ({"kind": "constant", "force_N": "big"}, "'force_N'"),
        ({"kind": "constant", "force_N": True}, "'force_N'"),
        ({"kind": "constant", "force_N": math.inf}, "'force_N'"),
        ({"kind": "constant", "force_N": 1.0, "forse_N": 2.0}, "'forse_N'"),
        ({"kind": "window", "start_s": 7, "end_s": 5, "force_N": 1.0}, "'end_s'"),
        ({"kind": "window", "start_s": 5, "end_s": 7, "force_N": 1.0, "ramp_s": 1.5}, "'ramp_s'"),
        ({"kind": "window", "start_s": 5, "end_s": 7, "force_N": 1.0, "ramp_s": -0.1}, "'ramp_s'"),
        ({"kind": "ramp", "start_s": 1, "end_s": 1, "from_N": 0, "to_N": 1}, "'end_s'"),
        ({"kind": "sinusoid", "mean_N": 0, "amplitude_N": 1, "freq_Hz": -1, "phase_rad": 0}, "'freq_Hz'"),
        ({"kind": "constant", "force_N": 1.0, "noise_std_N": -1.0}, "'noise_std_N'"),
        ({"kind": "constant", "force_N": 1.0, "seed": 1.5}, "'seed'"),
        ({"kind": "constant", "force_N": 1.0, "seed": -1}, "'seed'"),
        ({"kind": "table"}, "'path'"),
        ({"kind": "table", "path": 3}, "'path'"),
    ],
)
def test_bad_specs_name_the_field(spec, field):
    with pytest.raises(ScenarioError) as err:
        make_profile(spec)
    assert field in str(err.value)
    assert "allowed" in str(err.value)


def test_spec_must_be_a_mapping():
    with pytest.raises(ScenarioError, match="mapping"):
        make_profile(["window"])  # type: ignore[arg-type]
