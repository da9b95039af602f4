"""Property tests of parameter validation: any value of any type, any text, refused by name or accepted."""

from __future__ import annotations

import argparse
import math
from typing import Any

import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ck_analysis.cli import set_item
from ck_contract import params
from ck_contract.errors import ParameterError
from ck_drive.run_spec import parse_set

DEFAULTS = params.read_params_file(params.default_params_path())
NAMES = st.sampled_from(sorted(params.SCHEMA))
FAST = settings(max_examples=300, deadline=None)

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.integers(min_value=10**300, max_value=10**400),
    st.booleans(),
    st.none(),
    st.text(max_size=20),
)
any_value = st.recursive(
    scalars, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=6,
)


def in_range(spec: params.Spec) -> st.SearchStrategy[Any]:
    """Values of the kind ``spec`` asks for, within its bounds or among its choices."""
    if spec.choices:
        return st.sampled_from(spec.choices)
    if spec.kind is bool:
        return st.booleans()
    if spec.kind is str:
        return st.text(max_size=20)
    lo = -1e6 if spec.lo is None else spec.lo
    hi = 1e6 if spec.hi is None else spec.hi
    if spec.kind is int:
        return st.integers(math.ceil(lo), math.floor(hi))
    return st.floats(lo, hi, exclude_min=spec.lo_open)


def allowed(spec: params.Spec, value: Any) -> bool:
    """What the schema entry allows, stated independently of ``params.check_value``."""
    if spec.kind is bool:
        return isinstance(value, bool)
    if spec.kind is str:
        return isinstance(value, str) and (not spec.choices or value in spec.choices)
    numeric = (int,) if spec.kind is int else (int, float)
    if isinstance(value, bool) or not isinstance(value, numeric):
        return False
    if spec.kind is float and not -1e308 < value < 1e308:
        return False
    above = spec.lo is None or (value > spec.lo if spec.lo_open else value >= spec.lo)
    return above and (spec.hi is None or value <= spec.hi)


def outcome(name: str, value: Any) -> None:
    """Validate the defaults with ``name`` set to ``value``: accepted only when allowed, else
    refused with a ParameterError naming ``name``."""
    try:
        checked = params.validate({**DEFAULTS, name: value})
    except ParameterError as exc:
        assert name in str(exc), str(exc)
        return
    assert allowed(params.SCHEMA[name], value), f"{name} = {value!r} was accepted"
    assert checked[name] == value


@FAST
@given(NAMES, any_value)
def test_any_value_is_accepted_when_allowed_or_refused_by_name(name: str, value: Any) -> None:
    outcome(name, value)


@FAST
@given(st.data())
def test_a_value_of_the_right_kind_is_accepted_or_refused_by_name(data: st.DataObject) -> None:
    name = data.draw(NAMES)
    outcome(name, data.draw(in_range(params.SCHEMA[name])))


@FAST
@given(NAMES, st.text(max_size=30))
@example("carriage.mass_kg", "2001-02-30")
@example("plant.substeps", "1" * 5000)
@example("carriage.mass_kg", "[" * 3000)
def test_set_text_is_accepted_or_refused_by_name(name: str, text: str) -> None:
    item = f"{name}={text}"
    try:
        set_item(item)
    except argparse.ArgumentTypeError as exc:  # the command line's usage error
        assert not text.strip() and "NAME=VALUE" in str(exc), str(exc)
        return
    outcome(name, parse_set([item])[name])


yaml_tokens = st.sampled_from([
    "/**:", "ros__parameters:", "carriage:", "mass_kg:", "  ", "    ", "\n", "- ", ": ", "{", "}", "[", "]", ",",
    "&a ", "*a", "<<: ", "!!str ", "!!python/object ", "? ", "|", ">", "'", '"', "#", "1e8", ".nan", "-.inf",
    "2001-02-30", "0x1F", "1" * 5000, "~", "null", "true", "on", "%YAML 1.2\n", "---\n", "...\n", "\t", "\x00",
])
yaml_garbage = st.one_of(
    st.text(max_size=200),
    st.lists(yaml_tokens, max_size=40).map("".join),
    st.builds(lambda tree: yaml.safe_dump({"/**": {"ros__parameters": tree}}),
              st.dictionaries(st.sampled_from([*params.SCHEMA, "carriage", "x.y", ""]), any_value, max_size=4)),
)


@FAST
@given(yaml_garbage)
@example("/**:\n  ros__parameters: &a\n    carriage: *a\n")
@example("/**: &a\n  ros__parameters: *a\n")
@example("[" * 3000)
@example("/**:\n  ros__parameters:\n    carriage:\n      mass_kg: 0000-00-00\n")
def test_parameter_text_is_refused_with_a_parameter_error_or_accepted_in_full(text: str) -> None:
    try:
        parsed = params.parse_params_text(text)
        params.validate({**DEFAULTS, **parsed})
    except ParameterError:
        return
    assert set(parsed) <= set(params.SCHEMA)
