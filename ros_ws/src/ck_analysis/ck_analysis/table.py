"""One table of a recorded run: a row per control step, a column per recorded value, units in names.

Every topic of the bag (or the ones asked for) contributes its values: a JointState topic one
column per joint and field (``position``, ``velocity``, ``effort``), a WrenchStamped topic one
column per force and torque axis, a Temperature topic its reading and variance; ``/clock``
carries nothing but the step. A column is named ``<topic>/<joint or axis>_<unit>`` with the
topic's run namespace removed, e.g. ``plant/joint_states/carriage/position_m``,
``plant/mesh_force/master/force_x_N`` or ``plant/bed_temperature/temperature_C``; the units
are those of the message contents (ck_contract.records). A field that no message of a topic
fills (the error sources carry positions only) gives no column.

Rows are the union of every selected topic's steps (``k = stamp_ns // period_ns``), in order;
the first two columns are ``step`` and ``time_s`` (``k * period_s``). A value a topic did not
record at a step (a run cut short) is NaN.

The bag's metadata records (``ckdrive``: parameters, scenario, executor, version, the run's wall
clock start; ``run_status``) go along: a Parquet file holds each as a schema metadata entry, its
name the record's and its value the record as JSON (CSV has no place for them).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ck_analysis.bag import BagData, ClockSeries, JointStateSeries, TemperatureSeries, WrenchSeries
from ck_analysis.signals import run_params
from ck_contract import topics as t
from ck_contract.errors import BagError
from ck_contract.timebase import period_ns
from ck_contract.topics import find_topic

STEP = "step"
TIME = "time_s"
JOINT_UNITS: dict[str, tuple[str, str, str]] = {
    t.MASTER_MOTOR: ("rad", "rad_s", "Nm"),
    t.SLAVE_MOTOR: ("rad", "rad_s", "Nm"),
    t.CARRIAGE: ("m", "m_s", "N"),
    t.CARRIAGE_SCALE: ("m", "m_s", "N"),
    t.CARRIAGE_REFERENCE: ("m", "m_s", "m_s2"),
    **{source: ("m", "m_s", "N") for source in t.ERROR_SOURCES},
    t.BED_THERMOMETER: ("C", "C_s", "C"),
}
"""Units of (position, velocity, effort) of each joint: motors rad, rad/s, N·m (torque); carriage
and scale m, m/s, N (friction force); reference m, m/s, m/s² (acceleration in ``effort``); the
bed thermometer °C (its reading in ``position``, in bags of a version that sent it as a JointState)."""
FIELDS = ("position", "velocity", "effort")
AXES = ("x", "y", "z")
FORMATS = ("csv", "parquet")


@dataclass(frozen=True)
class Table:
    """Columns of equal length by name (``step`` int64, every other float64), and the bag's
    metadata records (record name -> key -> value); see the module doc."""

    columns: dict[str, np.ndarray]
    metadata: dict[str, dict[str, str]] = dataclasses.field(default_factory=dict)

    @property
    def rows(self) -> int:
        """Number of rows (steps)."""
        return int(self.columns[STEP].size)

    def to_arrow(self):  # -> pyarrow.Table
        """The table as a ``pyarrow.Table`` (``.to_pandas()`` on it needs pandas), each metadata
        record a schema metadata entry (its JSON)."""
        import pyarrow as pa

        return pa.table(self.columns, metadata={name: json.dumps(record, sort_keys=True)
                                                for name, record in self.metadata.items()})

    def write(self, path: str | Path, fmt: str) -> Path:
        """Write the table as ``csv`` (comma-separated, header row, NaN as an empty cell) or
        ``parquet`` to ``path``, which ends in ``.csv`` or ``.parquet`` as ``fmt`` says (a file
        there is replaced); returns the path. The file is written as ``<path>.part`` and renamed
        when complete, so a failed write leaves nothing. Raises :class:`BagError` naming ``path``
        when it cannot be written."""
        path = check_export_path(path, fmt)
        part = path.with_name(path.name + ".part")
        try:
            if fmt == "parquet":
                import pyarrow.parquet as pq

                pq.write_table(self.to_arrow(), part)
            else:
                import pyarrow.csv as pcsv

                pcsv.write_csv(self.to_arrow(), part)
            part.replace(path)
        except OSError as exc:
            part.unlink(missing_ok=True)
            reason = exc.strerror or str(exc).replace(str(part), str(path))
            raise BagError(f"cannot write {str(path)!r}: {reason}") from None
        return path


def check_export_path(path: str | Path, fmt: str) -> Path:
    """``path`` as a Path; BagError unless ``fmt`` is a format of :data:`FORMATS`, ``path`` ends in
    its suffix and lies in an existing folder."""
    if fmt not in FORMATS:
        raise BagError(f"export format {fmt!r}; allowed: {', '.join(FORMATS)}")
    path = Path(path)
    if path.suffix != f".{fmt}":
        raise BagError(f"export to {str(path)!r} as {fmt}; allowed: a path ending in .{fmt}")
    if not path.parent.is_dir() or path.is_dir():
        raise BagError(f"export to {str(path)!r}: {'it is a folder' if path.is_dir() else 'no such folder'}; "
                       "allowed: a file path in an existing folder")
    return path


def _short(key: str, name: str) -> str:
    """The contract name of bag topic ``key`` (namespace removed) when it has one, else the key."""
    return name if name else key.lstrip("/")


def _contract_name(key: str) -> str:
    return next((spec.name for spec in t.TOPICS if key == spec.name or key.endswith("/" + spec.name)), "")


def _select(bag: BagData, topics: Sequence[str] | None) -> dict[str, str]:
    """Bag key -> column prefix of the topics to export (every topic when ``topics`` is None)."""
    if topics is None:
        return {key: _short(key, _contract_name(key)) for key in sorted(bag.topics)}
    chosen: dict[str, str] = {}
    for name in topics:
        key = find_topic(bag.topics, name.lstrip("/")) or find_topic(bag.topics, name)
        if key is None:
            available = ", ".join(sorted(_short(k, _contract_name(k)) for k in bag.topics)) or "none"
            raise BagError(f"topic {name!r} is not in the bag; topics: {available}")
        chosen[key] = _short(key, _contract_name(key))
    return chosen


def _series_columns(prefix: str, series: object) -> dict[str, np.ndarray]:
    """Columns of one topic, one value per message."""
    out: dict[str, np.ndarray] = {}
    if isinstance(series, JointStateSeries):
        for j, joint in enumerate(series.names):
            units = JOINT_UNITS.get(joint)
            for f, field in enumerate(FIELDS):
                values = np.asarray(getattr(series, field), dtype=float)
                if values.ndim != 2 or values.shape[1] <= j or np.isnan(values[:, j]).all():
                    continue
                out[f"{prefix}/{joint}/{field}" + (f"_{units[f]}" if units else "")] = values[:, j]
    elif isinstance(series, WrenchSeries):
        for field, unit in (("force", "N"), ("torque", "Nm")):
            values = np.asarray(getattr(series, field), dtype=float).reshape(len(series.stamp_ns), -1)
            for a, axis in enumerate(AXES[:values.shape[1]]):
                out[f"{prefix}/{field}_{axis}_{unit}"] = values[:, a]
    elif isinstance(series, TemperatureSeries):
        out[f"{prefix}/temperature_C"] = np.asarray(series.temperature_C, dtype=float)
        out[f"{prefix}/variance_K2"] = np.asarray(series.variance_K2, dtype=float)
    return out


def bag_table(bag: BagData, topics: Sequence[str] | None = None) -> Table:
    """The table of ``bag`` (see the module doc); ``topics`` (contract names such as
    ``plant/joint_states``) restricts it. Raises :class:`BagError` for a topic the bag lacks."""
    period_s = float(run_params(bag)["control.period_s"])
    per_ns = period_ns(period_s)
    chosen = _select(bag, topics)
    per_topic: list[tuple[np.ndarray, Mapping[str, np.ndarray]]] = []
    for key, prefix in chosen.items():
        series = bag.topics[key]
        steps = np.asarray(series.stamp_ns, dtype=np.int64) // per_ns
        per_topic.append((steps, {} if isinstance(series, ClockSeries) else _series_columns(prefix, series)))
    all_steps = np.unique(np.concatenate([s for s, _ in per_topic])) if per_topic else np.zeros(0, np.int64)
    columns: dict[str, np.ndarray] = {STEP: all_steps.astype(np.int64), TIME: all_steps * period_s}
    for steps, values in per_topic:
        rows = np.searchsorted(all_steps, steps)
        for name, column in values.items():
            full = np.full(all_steps.size, np.nan)
            full[rows] = column
            columns[name] = full
    return Table(columns, {name: dict(record) for name, record in bag.metadata.items()})
