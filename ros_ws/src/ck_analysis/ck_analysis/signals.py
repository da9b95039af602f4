"""Named signals of a recorded run, taken from a :class:`ck_analysis.bag.BagData`.

Topics are found by suffix: a bag's topic keys carry the run namespace
(``/ck_<id>/plant/joint_states``), so the key that ends with ``/`` + the contract name (or
equals it) is the topic. Joints are found by name in each message's ``names``. Every signal is
put on the stamps that all present topics share, so a truncated bag yields the steps that are
complete on every topic. Parameters and the scenario come from the bag's metadata records.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ck_contract import topics as t
from ck_contract.errors import BagError, ScenarioError
from ck_contract.params import RENAMED, SCHEMA, Params, default_values, parse_params_text, validate
from ck_contract.timebase import period_ns
from ck_contract.topics import find_topic
from ck_master_ctrl_pkg.thermal_compensation import ThermalCompensation
from ck_master_ctrl_pkg.trajectory import RefSample

if TYPE_CHECKING:
    from ck_analysis.bag import BagData

@dataclass(frozen=True)
class RunSignals:
    """A run's signals on common stamps (SI units). Optional topics absent from the bag are ``None``."""

    time_s: np.ndarray
    reference_m: np.ndarray
    reference_velocity_m_s: np.ndarray
    reference_accel_m_s2: np.ndarray
    carriage_m: np.ndarray
    scale_m: np.ndarray
    master_angle_rad: np.ndarray
    slave_angle_rad: np.ndarray
    thermal_m: np.ndarray
    geometric_m: np.ndarray
    elastic_m: np.ndarray
    quantisation_m: np.ndarray
    master_mesh_force_N: np.ndarray | None
    slave_mesh_force_N: np.ndarray | None
    cutting_force_N: np.ndarray | None
    dob_estimate_N: np.ndarray | None
    preload_command_N: np.ndarray | None
    carriage_velocity_m_s: np.ndarray
    master_torque_Nm: np.ndarray
    slave_torque_Nm: np.ndarray
    scale_error_m: np.ndarray | None = None
    """The scale's own error (grade + interpolation, m) the plant added to the reading; ``None``
    in a recording whose error sources do not carry it (a scale without error)."""
    scale_noise_m: np.ndarray | None = None
    """The reading noise (m) the plant added; ``None`` as for :attr:`scale_error_m`."""
    bed_temperature_C: np.ndarray | None = None
    """The bed thermometer's reading (°C); ``None`` when the bag has no such topic."""

    @property
    def steps(self) -> int:
        """Number of complete control steps."""
        return int(self.time_s.size)


def _column(series: Any, field: str, joint: str, topic: str) -> np.ndarray:
    names = tuple(series.names)
    if len(series.stamp_ns) == 0:
        return np.empty(0)  # no message: no joint names to find it by, and no row to read
    if joint not in names:
        raise BagError(f"topic {topic!r} has no joint {joint!r}; joints: {', '.join(names) or 'none'}")
    values = _rows_checked(getattr(series, field), series, topic, field)
    if values.ndim != 2 or values.shape[1] != len(names):
        raise BagError(f"topic {topic!r} carries no {field} for joint {joint!r}")
    return values[:, names.index(joint)]


def _rows_checked(values: Any, series: Any, topic: str, field: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim == 0 or array.shape[0] != len(series.stamp_ns):
        raise BagError(f"topic {topic!r}: {field} has {array.shape[:1]} rows for {len(series.stamp_ns)} stamps")
    return array


def _rows_of(series_stamps_ns: np.ndarray, stamps_ns: np.ndarray) -> np.ndarray:
    """Row of each of ``stamps_ns`` (all present) in a series whose stamps may be out of order."""
    order = np.argsort(series_stamps_ns, kind="stable")
    return order[np.searchsorted(series_stamps_ns[order], stamps_ns)]


_REQUIRED = (t.PLANT_STATE, t.ERROR_SOURCES_TOPIC, t.MASTER_REFERENCE)
OPTIONAL_TOPICS = (
    t.MASTER_MESH_FORCE, t.SLAVE_MESH_FORCE, t.CUTTING_FORCE, t.DOB_ESTIMATE, t.PRELOAD_COMMAND, t.BED_TEMPERATURE,
)


def extract_signals(bag: BagData, period_s: float) -> RunSignals:
    """All named signals of ``bag`` on the stamps every present topic shares.

    Times are ``t_k = k * period_s`` with ``k = stamp_ns // period_ns`` (ck_contract.timebase),
    bit for bit the times the run's components used.

    Raises :class:`BagError` when a required topic (plant state, error sources, reference) or
    joint is missing.
    """
    keys = {name: find_topic(bag.topics, name) for name in (*_REQUIRED, *OPTIONAL_TOPICS)}
    missing = [name for name in _REQUIRED if keys[name] is None]
    if missing:
        raise BagError(f"bag has no topic {missing[0]!r} (topics: {', '.join(sorted(bag.topics)) or 'none'})")
    present = {name: bag.topics[key] for name, key in keys.items() if key is not None}
    series_stamps = {name: np.asarray(series.stamp_ns, dtype=np.int64) for name, series in present.items()}
    stamps = series_stamps[t.PLANT_STATE]
    if np.all(np.diff(stamps) > 0) and all(np.array_equal(s, stamps) for s in series_stamps.values()):
        rows = dict.fromkeys(present, np.arange(stamps.size))  # every topic on the same increasing stamps
    else:
        for other in series_stamps.values():
            stamps = np.intersect1d(stamps, other)
        rows = {name: _rows_of(other, stamps) for name, other in series_stamps.items()}

    def joint(name: str, field: str, joint_name: str) -> np.ndarray:
        return _column(present[name], field, joint_name, keys[name] or name)[rows[name]]

    def optional_source(*names: str) -> np.ndarray | None:
        """The sum of error-source joints ``names``; ``None`` when the recording has none of them."""
        have = [n for n in names if n in tuple(present[t.ERROR_SOURCES_TOPIC].names)]
        if not have:
            return None
        return sum(joint(t.ERROR_SOURCES_TOPIC, "position", n) for n in have)

    def bed_temperature() -> np.ndarray | None:
        """The bed thermometer's readings (°C); a bag of a version that sent them as a JointState
        (``position`` of joint ``bed_thermometer``) reads as well."""
        series = present.get(t.BED_TEMPERATURE)
        if series is None:
            return None
        if not hasattr(series, "temperature_C"):
            return joint(t.BED_TEMPERATURE, "position", t.BED_THERMOMETER)
        return np.asarray(series.temperature_C, dtype=float)[rows[t.BED_TEMPERATURE]]

    def force_x(name: str) -> np.ndarray | None:
        if name not in present:
            return None
        force = _rows_checked(present[name].force, present[name], keys[name] or name, "force")
        if force.shape[0] == 0:
            return np.empty(0)
        return force.reshape(force.shape[0], -1)[rows[name], 0]

    return RunSignals(
        time_s=(stamps // period_ns(period_s)) * period_s,
        reference_m=joint(t.MASTER_REFERENCE, "position", t.CARRIAGE_REFERENCE),
        reference_velocity_m_s=joint(t.MASTER_REFERENCE, "velocity", t.CARRIAGE_REFERENCE),
        reference_accel_m_s2=joint(t.MASTER_REFERENCE, "effort", t.CARRIAGE_REFERENCE),
        carriage_m=joint(t.PLANT_STATE, "position", t.CARRIAGE),
        scale_m=joint(t.PLANT_STATE, "position", t.CARRIAGE_SCALE),
        master_angle_rad=joint(t.PLANT_STATE, "position", t.MASTER_MOTOR),
        slave_angle_rad=joint(t.PLANT_STATE, "position", t.SLAVE_MOTOR),
        thermal_m=joint(t.ERROR_SOURCES_TOPIC, "position", "thermal"),
        geometric_m=joint(t.ERROR_SOURCES_TOPIC, "position", "geometric"),
        elastic_m=joint(t.ERROR_SOURCES_TOPIC, "position", "elastic"),
        quantisation_m=joint(t.ERROR_SOURCES_TOPIC, "position", "scale_quantisation"),
        master_mesh_force_N=force_x(t.MASTER_MESH_FORCE),
        slave_mesh_force_N=force_x(t.SLAVE_MESH_FORCE),
        cutting_force_N=force_x(t.CUTTING_FORCE),
        dob_estimate_N=force_x(t.DOB_ESTIMATE),
        preload_command_N=force_x(t.PRELOAD_COMMAND),
        carriage_velocity_m_s=joint(t.PLANT_STATE, "velocity", t.CARRIAGE),
        master_torque_Nm=joint(t.PLANT_STATE, "effort", t.MASTER_MOTOR),
        slave_torque_Nm=joint(t.PLANT_STATE, "effort", t.SLAVE_MOTOR),
        scale_error_m=optional_source("scale_grade", "scale_interpolation"),
        scale_noise_m=optional_source("scale_noise"),
        bed_temperature_C=bed_temperature(),
    )


def followed_reference_m(signals: RunSignals, params: Params) -> np.ndarray:
    """The reference the servo followed (m): the programmed one, shifted by the temperature
    compensation the master applied from the recorded bed temperature (smoothed by the same filter,
    from the first recorded step on, and changed in steps of ``master.thermal_rest_step_m`` while
    the reference rests) when ``master.thermal_compensation`` is on
    (:mod:`ck_master_ctrl_pkg.thermal_compensation`).

    Raises :class:`BagError` when the run compensated but the bag has no bed temperature.
    """
    reference_m = np.asarray(signals.reference_m, dtype=float)
    if not params.get("master.thermal_compensation", False):
        return reference_m
    if signals.bed_temperature_C is None:
        raise BagError(f"the run compensated the temperature but the bag has no {t.BED_TEMPERATURE!r} topic")
    compensation = ThermalCompensation(params)
    rows = zip(reference_m.tolist(), np.asarray(signals.reference_velocity_m_s).tolist(),
               np.asarray(signals.reference_accel_m_s2).tolist(), np.asarray(signals.bed_temperature_C).tolist(),
               strict=True)
    applied_C = np.array([compensation.applied_C(RefSample(x, v, a), reading) for x, v, a, reading in rows])
    return reference_m + compensation.offset_m(reference_m, applied_C)


def _record(bag: BagData, record: str, key: str) -> str:
    try:
        return str(bag.metadata[record][key])
    except (KeyError, TypeError):
        raise BagError(f"bag has no metadata record {record!r} with key {key!r}") from None


def plotted_signals(bag: BagData) -> RunSignals:
    """The signals of ``bag`` as figures draw them: those of a single-motor drive without its slave
    mesh force and preload command (``None``: it has no slave, and records zeros for them)."""
    params = run_params(bag)
    signals = extract_signals(bag, float(params["control.period_s"]))
    if params["control.drive"] == "dual":
        return signals
    return replace(signals, slave_mesh_force_N=None, preload_command_N=None)


def run_params(bag: BagData, notes: list[str] | None = None, strict: bool = False) -> Params:
    """The run's validated parameters, from metadata ``ckdrive.params_yaml``.

    A bag recorded by an earlier ckdrive may carry a parameter renamed or removed since, or lack one
    added since. Unless ``strict``, a renamed one is read under its new name, a removed one is left
    out and a missing one takes its CK61250 default, and a note appended to ``notes`` names them
    (the run itself had no such parameter: the analysis reads it, the recording does not follow
    from it). ``strict`` (a rerun, which must be the recorded run) refuses such a bag naming what
    it lacks or what is no longer a parameter.
    """
    raw = parse_params_text(_record(bag, "ckdrive", "params_yaml"), source="in the bag's metadata")
    renamed = sorted(name for name in raw if name in RENAMED)
    removed = sorted(name for name in raw if name not in SCHEMA and name not in RENAMED)
    missing = sorted(set(SCHEMA) - set(raw) - {RENAMED[name] for name in renamed})
    if strict and (renamed or missing or removed):
        lacks = ", ".join(missing + [RENAMED[n] for n in renamed]) or "nothing"
        raise BagError(f"the bag's parameters (recorded by an earlier ckdrive) lack {lacks} and hold "
                       f"{', '.join(removed + renamed) or 'no parameter'} no longer known; allowed: a bag of "
                       "this version, whose run can be repeated")
    if renamed or missing or removed:
        raw = {RENAMED.get(name, name): value for name, value in raw.items() if name not in removed}
        defaults = default_values()
        raw.update({name: defaults[name] for name in missing})
        parts = [f"renamed {n} -> {RENAMED[n]}" for n in renamed]
        parts += [f"no longer parameters, left out: {', '.join(removed)}"] if removed else []
        parts += [f"not recorded, read as their defaults: {', '.join(missing)}"] if missing else []
        if notes is not None:
            notes.append(f"parameters of an earlier ckdrive: {'; '.join(parts)}")
    return validate(raw)


def run_info(bag: BagData) -> dict[str, str]:
    """``scenario``, ``drive`` and ``executor`` of the run (empty string when not recorded)."""
    ckdrive = bag.metadata.get("ckdrive", {})
    scenario = bag.metadata.get("scenario", {})
    return {
        "scenario": str(scenario.get("name", ckdrive.get("scenario", ""))),
        "drive": str(ckdrive.get("drive", "")),
        "executor": str(ckdrive.get("executor", "")),
    }


def scenario_analysis(bag: BagData) -> dict[str, Any]:
    """The ``analysis`` entry of the scenario recorded in metadata ``scenario.json``.

    Raises :class:`ScenarioError` when the JSON is malformed or ``analysis`` is not an object;
    a scenario without ``analysis`` gives ``{}``.
    """
    text = _record(bag, "scenario", "json")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"the bag's scenario metadata is not valid JSON: {exc}") from None
    analysis = doc.get("analysis", {}) if isinstance(doc, dict) else None
    if not isinstance(analysis, dict):
        raise ScenarioError(f"the bag's scenario 'analysis' = {analysis!r}; allowed: a JSON object")
    return analysis
