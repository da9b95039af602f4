"""Parameter schema, loading and validation for the CK61250 drive.

Parameters are flat dotted names (``group.name_unit``) as ROS 2 flattens nested YAML under
``ros__parameters``. Every value is checked against its :class:`Spec` (type, range, choices)
before any node starts; cross-parameter checks follow in :func:`validate`.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ck_contract.errors import ParameterError
from ck_contract.scenarios import SCENARIO_NAMES

Value = float | int | str | bool
Params = dict[str, Value]


@dataclass(frozen=True)
class Spec:
    """Allowed values of one parameter.

    ``kind`` is ``float``, ``int``, ``str`` or ``bool``; ``lo``/``hi`` bound numbers, with
    ``lo_open`` meaning the bound itself is not allowed; ``choices`` lists allowed strings.
    """

    kind: type
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()

    def allowed(self) -> str:
        """Human-readable statement of what is allowed."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "a string"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        kind = {"int": "an integer", "float": "a float"}.get(self.kind.__name__, f"a {self.kind.__name__}")
        return f"{kind} in {'(' if self.lo_open else '['}{lo}, {hi}]"


def _pos(hi: float | None = None) -> Spec:
    return Spec(float, 0.0, hi, lo_open=True)


def _nonneg(hi: float | None = None) -> Spec:
    return Spec(float, 0.0, hi)


SCHEMA: dict[str, Spec] = {
    "control.period_s": Spec(float, 1e-5, 0.01),
    "control.drive": Spec(str, choices=("dual", "single", "single_pid")),
    "plant.substeps": Spec(int, 1, 1000),
    "motor.inertia_kgm2": _pos(10.0),
    "motor.viscous_Nms_per_rad": _nonneg(100.0),
    "motor.torque_limit_Nm": _pos(1e4),
    "motor.rated_torque_Nm": _pos(1e4),
    "motor.max_speed_rad_s": _pos(2e4),
    "motor.torque_constant_Nm_per_A": _pos(1e3),
    "motor.phase_resistance_ohm": _pos(1e3),
    "servo.natural_freq_Hz": _pos(2e4),
    "servo.damping_ratio": _pos(10.0),
    "servo.setpoint_filter_Hz": _nonneg(1e4),
    "servo.setpoint_filter_damping": _pos(10.0),
    "servo.setpoint_filter_depth": _nonneg(1.0),
    "reducer.ratio": Spec(float, 1.0, 1000.0),
    "reducer.efficiency": Spec(float, 0.0, 1.0, lo_open=True),
    "reducer.stiffness_Nm_per_rad": _pos(1e12),
    "reducer.damping_ratio": _nonneg(2.0),
    "reducer.backlash_arcmin": _nonneg(60.0),
    "gear.module_m": Spec(float, 1e-4, 0.1),
    "gear.teeth": Spec(int, 12, 200),
    "gear.pressure_angle_deg": Spec(float, 10.0, 30.0),
    "gear.face_width_m": _pos(1.0),
    "gear.helix_angle_deg": Spec(float, 0.0, 45.0),
    "gear.addendum_coef": Spec(float, 0.5, 1.5),
    "gear.single_pair_stiffness_N_per_mm_um": _pos(100.0),
    "gear.stiffness_model": Spec(str, choices=("rectangular", "fourier", "mean")),
    "gear.fourier_harmonics": Spec(int, 1, 50),
    "gear.backlash_m": _nonneg(0.01),
    "gear.pinion_spacing_m": _nonneg(10.0),
    "rack.mount_stiffness_N_per_m": _pos(1e13),
    "rack.pitch_error_amplitude_m": _nonneg(1e-3),
    "rack.cumulative_pitch_error_m_per_m": _nonneg(1e-3),
    "carriage.mass_kg": _pos(1e6),
    "carriage.structure_stiffness_N_per_m": _pos(1e14),
    "friction.mu": _nonneg(0.5),
    "friction.drag_N": _nonneg(1e5),
    "friction.breakaway_ratio": Spec(float, 1.0, 10.0),
    "friction.breakaway_velocity_m_s": _pos(1.0),
    "friction.viscous_Ns_per_m": _nonneg(1e7),
    "thermal.expansion_per_K": _nonneg(1e-4),
    "thermal.temperature_rise_K": Spec(float, -50.0, 50.0),
    "thermal.rise_time_s": _pos(1e6),
    "thermal.reference_position_m": Spec(float, -100.0, 100.0),
    "thermal.initial_temperature_C": Spec(float, -50.0, 100.0),
    "thermal.sensor_time_constant_s": _pos(1e5),
    "thermal.sensor_noise_K": _nonneg(10.0),
    "thermal.sensor_resolution_K": _nonneg(10.0),
    "scale.resolution_m": _nonneg(1e-3),
    "scale.accuracy_grade_m": _nonneg(1e-3),
    "scale.signal_period_m": _pos(0.01),
    "scale.interpolation_error_m": _nonneg(1e-4),
    "scale.noise_m": _nonneg(1e-4),
    "plant.seed": Spec(int, 0, 2**31 - 1),
    "master.position_gain_per_s": _pos(1e4),
    "master.velocity_ff": Spec(float, 0.0, 1.5),
    "master.accel_ff": Spec(float, 0.0, 1.5),
    "master.speed_gain_Nms_per_rad": _pos(1e4),
    "master.speed_integral_time_s": _pos(10.0),
    "master.dob_compensation": Spec(bool),
    "master.friction_ff_N": _nonneg(1e6),
    "master.friction_ff_viscous_Ns_per_m": _nonneg(1e7),
    "master.friction_ff_velocity_m_s": _pos(1.0),
    "master.friction_ff_stribeck_N": _nonneg(1e6),
    "master.friction_ff_stribeck_velocity_m_s": _pos(1.0),
    "master.reversal_pulse_m_s": _nonneg(0.1),
    "master.reversal_pulse_time_s": _pos(1.0),
    "master.rest_window_m": _nonneg(1e-3),
    "master.rest_delay_s": _nonneg(10.0),
    "master.rest_integral_factor": Spec(float, 0.0, 1.0),
    "master.thermal_compensation": Spec(bool),
    "master.thermal_expansion_per_K": _nonneg(1e-4),
    "master.thermal_reference_position_m": Spec(float, -100.0, 100.0),
    "master.thermal_reference_temperature_C": Spec(float, -50.0, 100.0),
    "master.thermal_filter_time_s": _nonneg(1e4),
    "master.thermal_rest_step_m": _nonneg(1e-3),
    "slave.force_gain": _nonneg(100.0),
    "slave.force_integral_time_s": _pos(10.0),
    "slave.speed_sync_gain_Nms_per_rad": _nonneg(1e4),
    "slave.preload_strategy": Spec(str, choices=("fixed", "adaptive", "acceleration_aware", "load_release")),
    "slave.preload_fixed_N": _nonneg(1e6),
    "slave.preload_min_N": _nonneg(1e6),
    "slave.preload_ratio": Spec(float, 0.0, 1.0),
    "slave.preload_rate_N_per_s": _pos(1e9),
    "slave.contact_margin_N": _nonneg(1e6),
    "slave.release_torque_Nm": _pos(1e4),
    "slave.engage_torque_Nm": _nonneg(1e4),
    "dob.cutoff_Hz": _pos(1e4),
    "dob.nominal_mass_scale": Spec(float, 0.1, 10.0),
    "dob.velocity_source": Spec(str, choices=("scale", "motor")),
    "single.position_gain_per_s": _pos(1e4),
    "single.speed_gain_Nms_per_rad": _pos(1e4),
    "single.speed_integral_time_s": _pos(10.0),
    "single.friction_ff_N": _nonneg(1e6),
    "single.friction_ff_viscous_Ns_per_m": _nonneg(1e7),
    "single.dual_feedback_time_s": _pos(10.0),
    "single.backlash_smoothing_time_s": _pos(1.0),
    "baseline.kp_N_per_m": _pos(1e13),
    "baseline.ki_N_per_m_s": _nonneg(1e15),
    "baseline.kd_Ns_per_m": _nonneg(1e12),
    "baseline.derivative_filter_Hz": _pos(1e5),
    "protection.following_error_limit_m": _pos(1.0),
    "protection.state_limit_m": _pos(1e4),
    "protection.angle_limit_rad": _pos(1e8),
    "protection.torque_limit_time_s": _pos(600.0),
    "protection.oscillation_window_s": _pos(60.0),
    "protection.oscillation_reversals": Spec(int, 1, 100000),
    "lockstep.timeout_s": Spec(float, 0.1, 600.0),
    "lockstep.start_timeout_s": Spec(float, 1.0, 86400.0),
    "lockstep.pace": _nonneg(1000.0),
    "lockstep.on_deadline_miss": Spec(str, choices=("wait", "hold")),
    "lockstep.realtime_priority": Spec(int, 0, 99),
    "run.scenario": Spec(str, choices=SCENARIO_NAMES),
    "run.scenario_file": Spec(str),
}

DEFAULT_FILE_NAME = "ck61250.yaml"


class _Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """YAML loader that reads ``1e8`` as a float, as the ROS 2 parameter parser does (YAML 1.2);
    PyYAML's YAML 1.1 rules would read it as a string. libyaml's parser where PyYAML has it
    (the same documents as ``yaml.SafeLoader``, 8x faster: every analysed bag parses its
    parameters)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?|\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
               r"|[0-9][0-9_]*[eE][-+]?[0-9]+|\.(?:inf|Inf|INF)|[-+]\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."),
)


_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
"""libyaml's safe dumper where PyYAML has it (the same text as ``yaml.SafeDumper``, 5x faster)."""


def yaml_load(text: str) -> Any:
    """Parse YAML text with the ROS 2 number rules (see :class:`_Loader`)."""
    return yaml.load(text, Loader=_Loader)


def yaml_error(exc: Exception) -> str:
    """A YAML parse error on one line: what went wrong and where (line, column, counted from 1)."""
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
        mark = exc.problem_mark
        where = f"{exc.problem} at line {mark.line + 1}, column {mark.column + 1}"
        if exc.context and exc.context_mark is not None:
            where += f" ({exc.context} from line {exc.context_mark.line + 1}, column {exc.context_mark.column + 1})"
        return where
    return " ".join(str(exc).split())


def default_params_path() -> Path:
    """Path of the packaged CK61250 default parameter file."""
    return Path(str(resources.files("ck_contract").joinpath("config", DEFAULT_FILE_NAME)))


def _flatten(tree: Mapping[str, Any], prefix: str = "", above: tuple[int, ...] = ()) -> Params:
    """Dotted names of the leaves of ``tree``; ``above`` holds the ids of the mappings it is in."""
    flat: Params = {}
    path = (*above, id(tree))
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            if id(value) in path:
                raise ParameterError(f"parameter group {name!r} contains itself (a YAML alias loop); allowed: a tree")
            flat.update(_flatten(value, name + ".", path))
        else:
            flat[name] = value
    return flat


def read_params_file(path: str | Path) -> Params:
    """Read a ROS 2 parameter YAML file and return its flat ``ros__parameters``.

    Raises :class:`ParameterError` for a missing, unreadable or malformed file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(
            f"parameter file {str(path)!r} does not exist; allowed: an existing ROS 2 parameter YAML file"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"parameter file {str(path)!r} cannot be read: {exc}") from None
    return parse_params_text(text, source=repr(str(path)))


def parse_params_text(text: str, source: str = "parameter text") -> Params:
    """Parse ROS 2 parameter YAML text; every node section (``/**``, ``plant``, ...) is merged
    in file order into one flat mapping of dotted names."""
    try:
        doc = yaml_load(text)
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: a date or an int the constructors refuse
        raise ParameterError(f"parameter file {source} is not valid YAML: {yaml_error(exc)}") from None
    except RecursionError:
        raise ParameterError(
            f"parameter file {source} is nested too deeply to read; allowed: parameter groups a few levels deep"
        ) from None
    if not isinstance(doc, Mapping):
        raise ParameterError(f"parameter file {source} must map node names to 'ros__parameters' sections")
    flat: Params = {}
    for node, section in doc.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParameterError(
                f"parameter file {source}: section {node!r} has no 'ros__parameters' mapping; "
                "allowed: NODE: {ros__parameters: {GROUP: {NAME: VALUE}}}"
            )
        body = section["ros__parameters"]
        if not isinstance(body, Mapping):
            raise ParameterError(f"parameter file {source}: {node!r}.ros__parameters must be a mapping")
        flat.update(_flatten(body))
    return flat


def _coerce(name: str, value: Any, spec: Spec) -> Value:
    kind = spec.kind
    is_bool = isinstance(value, bool)
    if kind is bool and is_bool:
        return value
    if kind is int and isinstance(value, int) and not is_bool:
        return value
    if kind is float and isinstance(value, (int, float)) and not is_bool:
        try:
            return float(value)
        except OverflowError:  # an int beyond any float
            raise ParameterError(
                f"parameter {name!r} = {value!r} is out of range; allowed: {spec.allowed()}"
            ) from None
    if kind is str and isinstance(value, str):
        return value
    if kind in (int, float) and isinstance(value, str):
        raise ParameterError(
            f"parameter {name!r} = {value!r} is text, not a number (YAML numbers are written 1.5, 2e3, .inf, "
            f".nan); allowed: {spec.allowed()}"
        )
    raise ParameterError(
        f"parameter {name!r} = {value!r} has type {type(value).__name__}; allowed: {spec.allowed()}"
    )


RENAMED: dict[str, str] = {"slave.preload_mode": "slave.preload_strategy"}
"""Parameters that were renamed: the old name, refused naming the new one."""


def check_value(name: str, value: Any) -> Value:
    """Check one value against the schema; return it coerced (int -> float where a float is due)."""
    spec = SCHEMA.get(name)
    if spec is None and name in RENAMED:
        new = RENAMED[name]
        raise ParameterError(f"parameter {name!r} is now {new!r}; allowed: {new} = {SCHEMA[new].allowed()}")
    if spec is None:
        close = difflib.get_close_matches(str(name), SCHEMA, n=3)
        hint = f" (closest: {', '.join(close)})" if close else ""
        raise ParameterError(f"unknown parameter {name!r}; allowed: the names in docs/parameters.md{hint}")
    v = _coerce(name, value, spec)
    if spec.choices and v not in spec.choices:
        raise ParameterError(f"parameter {name!r} = {v!r}; allowed: {spec.allowed()}")
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if isinstance(v, float) and not math.isfinite(v):
            raise ParameterError(f"parameter {name!r} = {v!r} is not finite; allowed: {spec.allowed()}")
        low_bad = spec.lo is not None and (v <= spec.lo if spec.lo_open else v < spec.lo)
        high_bad = spec.hi is not None and v > spec.hi
        if low_bad or high_bad:
            raise ParameterError(f"parameter {name!r} = {v!r} is out of range; allowed: {spec.allowed()}")
    return v


def validate(raw: Mapping[str, Any]) -> Params:
    """Validate a complete flat parameter set: names, types, ranges, then cross-checks.

    Returns the coerced parameters. Raises :class:`ParameterError` naming the first bad input.
    """
    unknown = sorted(set(raw) - set(SCHEMA))
    if unknown:
        check_value(unknown[0], raw[unknown[0]])
    missing = sorted(set(SCHEMA) - set(raw))
    if missing:
        raise ParameterError(f"parameter {missing[0]!r} is missing; allowed: {SCHEMA[missing[0]].allowed()}")
    params: Params = {name: check_value(name, raw[name]) for name in SCHEMA}
    from ck_contract.derived import cross_check  # local import: derived depends on this module

    try:
        cross_check(params)
    except ParameterError as exc:
        raise ParameterError(f"{exc}{_changes_note(params)}") from None
    return params


@functools.cache
def default_values() -> Params:
    """The CK61250 default file's values, read once (shared: copy before changing them)."""
    return read_params_file(default_params_path())


def changed_from_defaults(params: Params) -> list[str]:
    """Names of the drive parameters whose value differs from the CK61250 defaults (the ``run.``
    group only chooses the scenario and never enters one)."""
    defaults = default_values()
    return [name for name in SCHEMA
            if not name.startswith("run.") and name in params and params[name] != defaults.get(name)]


def _changes_note(params: Params) -> str:
    """Which drive parameters differ from the CK61250 defaults: the inputs a failed cross-check
    follows from."""
    changed = changed_from_defaults(params)
    return f" (parameters that differ from the CK61250 defaults: {', '.join(changed)})" if changed else ""


def load(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> Params:
    """Load the default file (or ``path``), merge over the defaults, apply ``overrides``, validate.

    A user file may hold a subset of the parameters: the CK61250 defaults fill the rest.
    """
    merged: dict[str, Any] = dict(default_values())
    if path is not None:
        merged.update(read_params_file(path))
    if overrides:
        merged.update(overrides)
    return validate(merged)


def params_to_yaml(params: Mapping[str, Value]) -> str:
    """Serialise a flat parameter set as a ROS 2 parameter file for every node (``/**``)."""
    tree: dict[str, Any] = {}
    for name, value in params.items():
        node = tree
        *groups, leaf = name.split(".")
        for g in groups:
            node = node.setdefault(g, {})
        node[leaf] = value
    return yaml.dump({"/**": {"ros__parameters": tree}}, Dumper=_DUMPER, sort_keys=True)
