"""The preload rules of the design check: closed forms, and verdicts that follow the preload."""

from __future__ import annotations

import pytest

from ck_analysis.design.preload_check import preload_rules
from ck_contract.derived import derive
from ck_contract.params import load
from ck_contract.scenarios import ACCEL_M_S2, DESIGN_THRUST_N


def _rules(**overrides: object) -> dict:
    return {rule.name: rule for rule in preload_rules(load(overrides={f"slave.{k}": v for k, v in overrides.items()}))}


def test_the_bounds_are_their_closed_forms_and_the_defaults_meet_every_rule() -> None:
    p = load()
    friction = 0.003 * 10_000.0 * 9.80665 + 500.0  # μ m g + drag, standard gravity as in the plant
    rules = _rules()
    assert rules["friction"].bound_N == pytest.approx(friction)
    assert rules["acceleration"].bound_N == pytest.approx(10_000.0 * ACCEL_M_S2 + friction)
    assert rules["contact_margin"].bound_N == 500.0
    assert rules["motor_force"].bound_N == pytest.approx(derive(p).motor_force_limit_N)
    # adaptive: 15 % of the 50 kN cut (7.5 kN) over the 5 kN floor, in the cut
    assert rules["motor_force"].value_N == pytest.approx(0.15 * DESIGN_THRUST_N + DESIGN_THRUST_N + friction)
    assert all(rule.met for rule in rules.values())


def test_a_preload_below_the_contact_margin_fails_the_three_floor_rules() -> None:
    rules = _rules(preload_min_N=300.0, preload_ratio=0.0)
    assert [name for name, rule in rules.items() if not rule.met] == ["contact_margin", "friction", "acceleration"]


def test_a_preload_the_master_cannot_push_with_the_cut_fails_the_motor_rule() -> None:
    rules = _rules(preload_min_N=25_000.0)
    assert not rules["motor_force"].met and rules["acceleration"].met
    assert rules["motor_force"].value_N == pytest.approx(25_000.0 + DESIGN_THRUST_N + rules["friction"].bound_N)


def test_the_acceleration_aware_floor_carries_friction_only_and_fixed_holds_its_own_value() -> None:
    aware = _rules(preload_strategy="acceleration_aware", preload_min_N=2_000.0)
    assert aware["acceleration"].met and aware["acceleration"].bound_N == aware["friction"].bound_N
    fixed = _rules(preload_strategy="fixed", preload_fixed_N=3_000.0, preload_min_N=9_000.0)
    assert fixed["acceleration"].value_N == 3_000.0 and not fixed["acceleration"].met
