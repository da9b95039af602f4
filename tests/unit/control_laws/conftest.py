"""Shared fixtures of the control-law tests: validated CK61250 parameters with overrides."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import pytest

from ck_contract.params import Params, load

ParamsFactory = Callable[..., Params]


@pytest.fixture
def make_params() -> ParamsFactory:
    """``make_params({"group.name": value, ...})``: the defaults with validated overrides."""

    def factory(overrides: Mapping[str, Any] | None = None) -> Params:
        return load(overrides=overrides)

    return factory
