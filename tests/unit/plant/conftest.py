"""Shared fixtures of the plant tests: parameter variants and plants built from them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import pytest

from ck_contract.params import Params, load
from ck_plant_pkg.plant import DrivePlant

CONSERVATIVE: dict[str, Any] = {
    "friction.mu": 0.0,
    "friction.drag_N": 0.0,
    "friction.viscous_Ns_per_m": 0.0,
    "reducer.damping_ratio": 0.0,
    "motor.viscous_Nms_per_rad": 0.0,
    "reducer.efficiency": 1.0,
    "rack.pitch_error_amplitude_m": 0.0,
    "rack.cumulative_pitch_error_m_per_m": 0.0,
    "gear.stiffness_model": "mean",
}
"""Overrides that remove every loss and every position-dependent term: a linear, lossless chain."""

PRELOAD_N = 8000.0


@pytest.fixture
def make_params() -> Callable[..., Params]:
    """``make_params({"group.name": value, ...})``: the CK61250 defaults with validated overrides."""

    def factory(overrides: Mapping[str, Any] | None = None) -> Params:
        return load(overrides=overrides)

    return factory


@pytest.fixture
def make_plant(make_params: Callable[..., Params]) -> Callable[..., DrivePlant]:
    """``make_plant(overrides)``: a :class:`DrivePlant` of the defaults with validated overrides."""

    def factory(overrides: Mapping[str, Any] | None = None) -> DrivePlant:
        return DrivePlant(make_params(overrides))

    return factory
