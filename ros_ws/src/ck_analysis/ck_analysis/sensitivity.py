"""Sensitivity of the positioning error to each error source, one source at a time (paper Table 1).

The nominal run is the ``accuracy_10s`` scenario on the dual drive (50 kN cut, 12 m/min rapid,
5 K rise: the paper's Table 1 conditions). Each physical source is scaled alone from its nominal
value (level 1) down to absent (level 0), every other parameter unchanged:

- thermal: ``thermal.temperature_rise_K`` × level;
- geometric: both rack pitch errors (``rack.pitch_error_amplitude_m``,
  ``rack.cumulative_pitch_error_m_per_m``) and the linear scale's own errors (``scale.accuracy_grade_m``,
  ``scale.interpolation_error_m``) × level: what the error budget's geometric part holds;
- elastic: the structure's compliance × level (``carriage.structure_stiffness_N_per_m`` / level,
  at level 0 the largest stiffness the schema allows);
- vibration: the time-varying mesh stiffness, on (the nominal model) or off
  (``gear.stiffness_model = mean``), no intermediate level.

The control error cannot be switched off in a simulation, so its run is the other way round:
every physical source absent at once ("ideal mechanics"), which leaves the control error alone,
against zero error for ideal control.

Definitions (docs/metrics.md, "sensitivity"): ``Δmax_i = max|e_nominal| − max|e_i absent|``
(``max|e_control only|`` for control), ``Δtrace_i = max_t |e_nominal(t) − e_i absent(t)|``;
``share_i = 100 · max(Δ_i, 0) / Σ_j max(Δ_j, 0)`` for either Δ.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ck_analysis import metrics as m
from ck_analysis.budget import SOURCES
from ck_contract import params as params_mod
from ck_contract.errors import BagError, ParameterError
from ck_contract.params import Params
from ck_contract.scenarios import builtin_scenario

SCENARIO = "accuracy_10s"
DRIVE = "dual"
PHYSICAL_SOURCES = tuple(s for s in SOURCES if s != "control")
"""The sources a parameter switches off; the control error has no such switch."""
SCALED_LEVELS = (0.0, 0.5)
"""Levels run for the scaled sources besides the nominal run (level 1)."""
RIGID_STRUCTURE_N_PER_M = float(params_mod.SCHEMA["carriage.structure_stiffness_N_per_m"].hi or math.inf)
"""Stiffness standing for a rigid structure: the schema's upper bound (N/m)."""
ABSENT_MESH_MODEL = "mean"
GEOMETRIC_PARAMETERS = ("rack.pitch_error_amplitude_m", "rack.cumulative_pitch_error_m_per_m",
                        "scale.accuracy_grade_m", "scale.interpolation_error_m")
"""The geometric source: the rack's pitch errors and the scale's grade and interpolation error, the
error budget's geometric part (:mod:`ck_analysis.budget`)."""


@dataclass(frozen=True)
class Variant:
    """One sensitivity run: ``source`` at ``level`` (share of nominal), as parameter overrides."""

    name: str
    source: str
    level: float
    overrides: Mapping[str, Any] = field(default_factory=dict)


def nominal_params() -> Params:
    """The nominal run's parameters: defaults plus the scenario's overrides."""
    return params_mod.load(overrides={**builtin_scenario(SCENARIO)["overrides"], "control.drive": DRIVE})


def source_overrides(source: str, level: float, nominal: Params) -> dict[str, Any]:
    """Overrides that put physical ``source`` at ``level`` (0 = absent, 1 = nominal) of ``nominal``.

    Raises :class:`ParameterError` for an unknown source or a level outside [0, 1] (vibration:
    0 or 1 only).
    """
    if source not in PHYSICAL_SOURCES or not 0.0 <= level <= 1.0:
        raise ParameterError(f"sensitivity of {source!r} at level {level!r}; allowed: one of "
                           f"{', '.join(PHYSICAL_SOURCES)} at a level in [0, 1]")
    if source == "thermal":
        return {"thermal.temperature_rise_K": level * float(nominal["thermal.temperature_rise_K"])}
    if source == "geometric":
        return {name: level * float(nominal[name]) for name in GEOMETRIC_PARAMETERS}
    if source == "elastic":
        stiffness = float(nominal["carriage.structure_stiffness_N_per_m"])
        return {"carriage.structure_stiffness_N_per_m":
                min(stiffness / level, RIGID_STRUCTURE_N_PER_M) if level > 0.0 else RIGID_STRUCTURE_N_PER_M}
    if level not in (0.0, 1.0):
        raise ParameterError(f"vibration sensitivity at level {level!r}; allowed: 0 (mean mesh stiffness) or 1")
    return {"gear.stiffness_model": ABSENT_MESH_MODEL if level == 0.0 else nominal["gear.stiffness_model"]}


def plan(nominal: Params) -> list[Variant]:
    """Every sensitivity run besides the nominal one (which is the scenario's own dual run)."""
    variants = [
        Variant(f"{source}_{level:g}", source, level, source_overrides(source, level, nominal))
        for source in PHYSICAL_SOURCES
        for level in (SCALED_LEVELS if source != "vibration" else (0.0,))
    ]
    ideal: dict[str, Any] = {}
    for source in PHYSICAL_SOURCES:
        ideal.update(source_overrides(source, 0.0, nominal))
    variants.append(Variant("control_only", "control", 1.0, ideal))
    return variants


def _share_pct(deltas: Mapping[str, float]) -> dict[str, float]:
    """``100 · max(Δ_i, 0) / Σ max(Δ_j, 0)`` (%); an undefined Δ (a run without samples) has no
    share and leaves the others' sum; all ``nan`` when no Δ is positive."""
    positive = {k: max(v, 0.0) for k, v in deltas.items() if math.isfinite(v)}
    total = sum(positive.values())
    return {k: 100.0 * positive[k] / total if k in positive and total > 0.0 else math.nan for k in deltas}


def _trace_change_um(nominal_m: np.ndarray, other_m: np.ndarray) -> float:
    n = min(nominal_m.size, other_m.size)
    return m.max_abs_error_um(nominal_m[:n] - other_m[:n])


def evaluate(nominal_error_m: np.ndarray, errors_m: Mapping[str, np.ndarray], variants: Sequence[Variant]) -> dict:
    """Shares of the five sources from the error traces (m) of the nominal run and of each variant.

    ``errors_m`` maps variant names to their positioning-error traces on the nominal run's time
    base (a shorter trace, from a run that stopped early, is compared over its length). Returns
    per source: the levels run with their ``max_error_um`` (level 1 is the nominal run),
    ``delta_max_um``, ``delta_trace_um``, ``share_pct`` (from Δmax) and ``trace_share_pct``;
    plus ``nominal_max_error_um``. Raises :class:`BagError` when a variant's trace is missing.
    """
    missing = [v.name for v in variants if v.name not in errors_m]
    if missing:
        raise BagError(f"sensitivity runs without an error trace: {', '.join(missing)}; "
                       "every run of sensitivity.plan() needs one")
    nominal = np.asarray(nominal_error_m, dtype=float)
    nominal_max = m.max_abs_error_um(nominal)
    curves: dict[str, dict[float, float]] = {s: {1.0: nominal_max} for s in PHYSICAL_SOURCES}
    delta_max: dict[str, float] = {}
    delta_trace: dict[str, float] = {}
    for v in variants:
        trace = np.asarray(errors_m[v.name], dtype=float)
        if v.source == "control":
            delta_max["control"] = delta_trace["control"] = m.max_abs_error_um(trace)
            curves["control"] = {1.0: m.max_abs_error_um(trace)}
            continue
        curves[v.source][v.level] = m.max_abs_error_um(trace)
        if v.level == 0.0:
            delta_max[v.source] = nominal_max - m.max_abs_error_um(trace)
            delta_trace[v.source] = _trace_change_um(nominal, trace)
    shares, trace_shares = _share_pct(delta_max), _share_pct(delta_trace)
    sources = {
        s: {
            "levels": sorted(curves[s]),
            "max_error_um": [curves[s][level] for level in sorted(curves[s])],
            "delta_max_um": delta_max[s],
            "delta_trace_um": delta_trace[s],
            "share_pct": shares[s],
            "trace_share_pct": trace_shares[s],
        }
        for s in SOURCES
    }
    return {"scenario": SCENARIO, "drive": DRIVE, "nominal_max_error_um": nominal_max, "sources": sources}
