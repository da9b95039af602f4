"""The parameter file's gains: every loop stable, targets met, margins the same two ways."""

from __future__ import annotations

import pytest

from ck_analysis.design.disturbance import rejection_table
from ck_analysis.design.loops import closed_loop, loop_transfer, spectral_radius
from ck_analysis.design.margins import bandwidth_Hz, complementary, margins_control, margins_grid
from ck_analysis.design.tuning import TuningTargets, check_targets
from ck_contract.params import load

TARGETS = TuningTargets()
LOOPS = ("position", "scale", "speed", "force", "dob", "sync")


@pytest.fixture(scope="module")
def params():
    return load()


@pytest.fixture(scope="module")
def loops(params):
    out = {name: loop_transfer(params, name) for name in LOOPS}
    out["baseline"] = loop_transfer({**params, "control.drive": "single"}, "baseline")
    return out


def test_every_loop_is_stable(params) -> None:
    assert spectral_radius(params) < 1.0
    assert spectral_radius({**params, "control.drive": "single"}) < 1.0
    for sign in (-1, 1):  # the reducer losses of a steady feed either way
        assert spectral_radius(params, feed_sign=sign) < 1.0


def test_default_gains_meet_their_targets(loops) -> None:
    assert margins_grid(loops["position"]).phase_margin_deg == pytest.approx(TARGETS.position_phase_margin_deg, abs=2.0)
    assert bandwidth_Hz(complementary(loops["force"])) == pytest.approx(TARGETS.force_bandwidth_Hz, rel=0.1)
    assert margins_grid(loops["baseline"]).phase_margin_deg == pytest.approx(TARGETS.baseline_phase_margin_deg, abs=2.0)


def test_every_loop_keeps_gain_margin(loops) -> None:
    for name, loop in loops.items():
        m = margins_grid(loop)
        assert m.gain_margin_dB > 5.0, name
        assert abs(m.phase_margin_deg) > 30.0, name


@pytest.mark.parametrize("name", [*LOOPS, "baseline"])
def test_margins_agree_two_ways(loops, name: str) -> None:
    own, ref = margins_grid(loops[name]), margins_control(loops[name])
    assert own.phase_margin_deg == pytest.approx(ref.phase_margin_deg, abs=0.1)
    assert own.gain_margin_dB == pytest.approx(ref.gain_margin_dB, abs=0.1)
    assert own.crossover_Hz == pytest.approx(ref.crossover_Hz, rel=1e-3, nan_ok=True)


def test_bandwidth_of_the_loop_equals_the_closed_loop_reference_response(params, loops) -> None:
    # e = x_ref - x: the position loop's L / (1 + L) is the response x / x_ref
    direct = closed_loop(params, ["x_ref"], ["x"])
    assert bandwidth_Hz(direct) == pytest.approx(bandwidth_Hz(complementary(loops["position"])), rel=1e-3)


def test_dob_rejects_low_frequency_cutting_force(params) -> None:
    rows = rejection_table(params)
    assert [r.freq_Hz for r in rows] == [0.5, 1.0, 5.0, 10.0]
    assert all(r.rejection_ratio > 1.0 for r in rows)
    assert rows[0].rejection_ratio > rows[-1].rejection_ratio
    assert all(r.rejection_ratio < r.ideal_ratio for r in rows)  # delays and the flexible plant cost some


def test_force_bandwidth_target_is_flagged_against_the_first_mode(params) -> None:
    (warning,) = check_targets(params)
    assert "first mode / 2" in warning
