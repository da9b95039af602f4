"""How a study varies one parameter: a list of values (a grid axis) or a distribution (Monte Carlo).

Each kind is checked against the parameter's allowed range (:data:`ck_contract.params.SCHEMA`)
before any run: every grid value, and the whole support of a distribution (a normal
distribution is truncated at ``mean ± TRUNCATION_SIGMAS · std``, the ±3σ tolerance band of a
dimension, so that band is what must lie in the range). Draws take a :class:`numpy.random.Generator`
and are reproducible from its seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ck_contract import params as params_mod
from ck_contract.errors import ParameterError
from ck_contract.params import Value

TRUNCATION_SIGMAS = 3.0
"""A normal draw outside ``mean ± 3 std`` is drawn again: the tolerance band of a normal dimension."""
KINDS = ("values", "uniform", "normal", "triangular")


@dataclass(frozen=True)
class Values:
    """A grid axis: the parameter takes each of ``values`` in turn."""

    values: tuple[Value, ...]


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high]`` (the parameter's unit)."""

    low: float
    high: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))

    @property
    def support(self) -> tuple[float, float]:
        return self.low, self.high


@dataclass(frozen=True)
class Normal:
    """Normal with ``mean`` and ``std``, truncated at ``mean ± TRUNCATION_SIGMAS · std``."""

    mean: float
    std: float

    def draw(self, rng: np.random.Generator) -> float:
        while True:
            x = float(rng.normal(self.mean, self.std))
            if abs(x - self.mean) <= TRUNCATION_SIGMAS * self.std:
                return x

    @property
    def support(self) -> tuple[float, float]:
        half = TRUNCATION_SIGMAS * self.std
        return self.mean - half, self.mean + half


@dataclass(frozen=True)
class Triangular:
    """Triangular on ``[low, high]`` with its peak at ``mode``."""

    low: float
    mode: float
    high: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.triangular(self.low, self.mode, self.high))

    @property
    def support(self) -> tuple[float, float]:
        return self.low, self.high


Distribution = Uniform | Normal | Triangular
Variation = Values | Distribution


def _number(name: str, kind: str, field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"study parameter {name!r}: {kind}.{field} = {value!r}; allowed: a finite number")
    return float(value)


def _fields(name: str, kind: str, body: Any, fields: tuple[str, ...]) -> list[float]:
    if not isinstance(body, Mapping) or set(body) != set(fields):
        got = sorted(body) if isinstance(body, Mapping) else body
        raise ParameterError(f"study parameter {name!r}: {kind} = {got!r}; allowed: a mapping with exactly "
                             f"{', '.join(fields)}")
    return [_number(name, kind, field, body[field]) for field in fields]


def _check_support(name: str, kind: str, dist: Distribution) -> None:
    """Both ends of the support must be allowed values of the parameter."""
    spec = params_mod.SCHEMA[name]
    if spec.kind is not float:
        raise ParameterError(f"study parameter {name!r} is a {spec.kind.__name__}: a {kind} distribution draws "
                             "floats; allowed: 'values' for it")
    for end in dist.support:
        try:
            params_mod.check_value(name, end)
        except ParameterError:
            low, high = dist.support
            raise ParameterError(
                f"study parameter {name!r}: {kind} spans [{low:g}, {high:g}], outside its range; allowed: "
                f"{spec.allowed()}"
            ) from None


def parse_variation(name: str, entry: Any) -> Variation:
    """The variation of parameter ``name`` from its spec entry ``{KIND: BODY}``.

    ``{values: [v, ...]}`` (a non-empty list), ``{uniform: {low, high}}``,
    ``{normal: {mean, std}}``, ``{triangular: {low, mode, high}}``. Raises
    :class:`ParameterError` naming the parameter for an unknown name or kind, an empty grid, a
    value or a support outside the parameter's range.
    """
    if name not in params_mod.SCHEMA:
        params_mod.check_value(name, None)  # the unknown-parameter message, with the closest names
    if not isinstance(entry, Mapping) or len(entry) != 1 or next(iter(entry)) not in KINDS:
        raise ParameterError(f"study parameter {name!r}: {entry!r}; allowed: one of "
                             f"{', '.join(f'{{{k}: ...}}' for k in KINDS)}")
    kind, body = next(iter(entry.items()))
    if kind == "values":
        if not isinstance(body, list) or not body:
            raise ParameterError(f"study parameter {name!r}: values = {body!r}; allowed: a non-empty list")
        checked = []
        for value in body:
            try:
                checked.append(params_mod.check_value(name, value))
            except ParameterError as exc:
                raise ParameterError(f"study parameter {name!r}: {exc}") from None
        if len(set(checked)) != len(checked):
            raise ParameterError(f"study parameter {name!r}: values = {body!r} repeat a value; "
                                 "allowed: distinct values")
        return Values(tuple(checked))
    dist: Distribution
    if kind == "uniform":
        low, high = _fields(name, kind, body, ("low", "high"))
        if not low < high:
            raise ParameterError(f"study parameter {name!r}: uniform low = {low:g}, high = {high:g}; "
                                 "allowed: low < high")
        dist = Uniform(low, high)
    elif kind == "normal":
        mean, std = _fields(name, kind, body, ("mean", "std"))
        if not std > 0:
            raise ParameterError(f"study parameter {name!r}: normal std = {std:g}; allowed: std > 0")
        dist = Normal(mean, std)
    else:
        low, mode, high = _fields(name, kind, body, ("low", "mode", "high"))
        if not low <= mode <= high or not low < high:
            raise ParameterError(f"study parameter {name!r}: triangular low = {low:g}, mode = {mode:g}, high = "
                                 f"{high:g}; allowed: low <= mode <= high, low < high")
        dist = Triangular(low, mode, high)
    _check_support(name, kind, dist)
    return dist
