"""A study spec (YAML) and the runs it asks for, checked and resolved before any run starts.

A spec (docs/studies.md)::

    seed: 20261217                # int >= 0: the Monte Carlo draws follow from it
    samples: 100                  # draws per grid point (only with a distribution)
    scenarios: [reversal_disturbance]
    drives: [dual, single]
    strategies: [fixed, adaptive] # slave.preload_strategy of the dual drive's cases (optional)
    fixed: {plant.substeps: 10}   # parameter overrides of every run
    parameters:
      gear.backlash_m: {values: [1.0e-4, 2.0e-4]}          # a grid axis
      carriage.mass_kg: {normal: {mean: 10000, std: 500}}  # a distribution
    metrics: [tracking.max_abs_error_um]                  # the summary's key metrics

The runs are the product of the case axes (:data:`CASE_AXES`: scenario, drive, strategy), the grid (every
combination of the ``values`` parameters, in spec order; ``parameters`` may be left out when the
case axes are the study) and ``samples`` draws. A preload strategy is a case of the dual drive
only: a one-motor drive has no slave, so its cases run once whatever ``strategies`` lists (their
``strategy`` column is empty, as it is for every case without the axis). Draw ``i``
takes its values from ``numpy.random.default_rng([seed, i])``, one per distributed parameter in
spec order, so the same draw ``i`` meets every case and grid point (common random numbers) and
a larger ``samples`` keeps the draws a smaller one made. Each run is resolved with
:func:`ck_drive.run_spec.prepare` (every parameter and its cross-checks) before any run starts;
its content hash is that of what its bag records as its inputs (version, scenario, drive,
executor, period, steps, every parameter).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ck_analysis.metric_names import METRIC_NAMES, unknown_metric
from ck_analysis.study.distributions import Values, Variation, parse_variation
from ck_contract import params as params_mod
from ck_contract.errors import CkDriveError, ParameterError, ScenarioError
from ck_contract.params import Value
from ck_contract.scenarios import DEFAULT_SCENARIO, SCENARIO_NAMES
from ck_drive.leftovers import temporary_folder
from ck_drive.run_spec import DRIVES, RunSpec, prepare

CASE_AXES = {"scenarios": "scenario", "drives": "drive", "strategies": "strategy"}
"""Spec keys of the case axes and the row column each fills (:func:`_case_overrides` sets them)."""
STRATEGY = "slave.preload_strategy"
"""The parameter the ``strategies`` axis sets."""
KEYS = ("seed", "samples", *CASE_AXES, "fixed", "parameters", "metrics")
DEFAULT_METRICS = ("tracking.max_abs_error_um", "tracking.rms_error_um", "reversal.max_error_um",
                   "disturbance.max_error_um")
"""Key metrics of the summary when the spec names none (those a run reports)."""
RESERVED = ("control.drive", "run.scenario", "run.scenario_file")
"""Parameters a case axis sets: not for ``fixed`` or ``parameters``."""
EXECUTOR = "direct"
"""Studies run on the ``direct`` executor: the numerical reference, the same trajectories as the graph's."""


@dataclass(frozen=True)
class StudySpec:
    """A checked spec: the case axes, the fixed overrides, each parameter's variation."""

    source: str
    seed: int | None
    samples: int
    scenarios: tuple[str, ...]
    drives: tuple[str, ...]
    strategies: tuple[str, ...]
    fixed: Mapping[str, Value]
    parameters: Mapping[str, Variation]
    metrics: tuple[str, ...]
    text: str
    metrics_named: bool = True
    """Whether the spec names its ``metrics`` (False: the defaults, of which a case reports those it has)."""

    @property
    def grid(self) -> dict[str, Values]:
        return {name: v for name, v in self.parameters.items() if isinstance(v, Values)}

    @property
    def distributed(self) -> dict[str, Variation]:
        return {name: v for name, v in self.parameters.items() if not isinstance(v, Values)}


@dataclass(frozen=True)
class Case:
    """One run of a study: its place in the plan, what varies, its resolved spec and content hash."""

    run: int
    scenario: str
    drive: str
    strategy: str
    sample: int
    values: Mapping[str, Value]
    spec: RunSpec
    hash: str

    def with_bag(self, bag_path: Path) -> RunSpec:
        """The run's spec recording to ``bag_path``."""
        return dataclasses.replace(self.spec, bag_path=bag_path)


def metric_groups() -> tuple[str, ...]:
    """The metric groups a run's row has columns of (``GROUP.METRIC``)."""
    return tuple(METRIC_NAMES)


def _error(source: str, message: str) -> ParameterError:
    return ParameterError(f"study {source}: {message}")


def _names(source: str, key: str, value: Any, allowed: Sequence[str]) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or any(v not in allowed for v in value):
        raise _error(source, f"{key} = {value!r}; allowed: a non-empty list of {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise _error(source, f"{key} = {value!r} repeats an entry; allowed: distinct entries")
    return tuple(value)


def _int(source: str, key: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _error(source, f"{key} = {value!r}; allowed: an integer >= {low}")
    return value


def parse_spec(text: str, source: str = "spec") -> StudySpec:
    """Check a spec's YAML text; raises :class:`ParameterError` naming the bad entry."""
    try:
        doc = params_mod.yaml_load(text)
    except (yaml.YAMLError, ValueError) as exc:
        raise _error(source, f"not valid YAML: {params_mod.yaml_error(exc)}") from None
    if not isinstance(doc, Mapping):
        raise _error(source, f"must be a mapping of {', '.join(KEYS)}")
    unknown = [k for k in doc if k not in KEYS]
    if unknown:
        raise _error(source, f"unknown entry {unknown[0]!r}; allowed: {', '.join(KEYS)}")
    scenarios = _names(source, "scenarios", doc.get("scenarios", [DEFAULT_SCENARIO]), SCENARIO_NAMES)
    drives = _names(source, "drives", doc.get("drives", ["dual"]), DRIVES)
    strategies = (_names(source, "strategies", doc["strategies"], params_mod.SCHEMA[STRATEGY].choices)
                  if "strategies" in doc else ())
    raw_parameters = doc.get("parameters", {})
    if "parameters" in doc and (not isinstance(raw_parameters, Mapping) or not raw_parameters):
        raise _error(source, f"parameters = {raw_parameters!r}; allowed: a non-empty mapping NAME: {{KIND: ...}}, "
                     "or no entry")
    fixed_raw = doc.get("fixed", {})
    if not isinstance(fixed_raw, Mapping):
        raise _error(source, f"fixed = {fixed_raw!r}; allowed: a mapping NAME: VALUE")
    try:
        parameters = {str(name): parse_variation(str(name), entry) for name, entry in raw_parameters.items()}
        fixed = {str(name): params_mod.check_value(str(name), value) for name, value in fixed_raw.items()}
    except ParameterError as exc:
        raise _error(source, str(exc)) from None
    reserved = [name for name in (*parameters, *fixed) if name in RESERVED or (strategies and name == STRATEGY)]
    if reserved:
        raise _error(source, f"parameter {reserved[0]!r} is set by the case axes; allowed: the scenarios, "
                     "drives and strategies lists for it")
    both = sorted(set(fixed) & set(parameters))
    if both:
        raise _error(source, f"parameter {both[0]!r} is both fixed and varied; allowed: one of the two")
    distributed = [name for name, v in parameters.items() if not isinstance(v, Values)]
    if distributed:
        for key in ("seed", "samples"):
            if key not in doc:
                raise _error(source, f"no {key!r}; allowed: {key} = an integer >= {0 if key == 'seed' else 1}, which "
                             f"a drawn parameter ({distributed[0]}) needs")
        seed = _int(source, "seed", doc.get("seed"), 0)
        samples = _int(source, "samples", doc.get("samples"), 1)
    else:
        if doc.get("samples", 1) != 1:
            raise _error(source, f"samples = {doc['samples']!r} without a distributed parameter; allowed: 1 or none")
        seed = _int(source, "seed", doc["seed"], 0) if "seed" in doc else None
        samples = 1
    metrics = doc.get("metrics", list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not metrics or not all(isinstance(x, str) and "." in x for x in metrics):
        raise _error(source, f"metrics = {metrics!r}; allowed: a non-empty list of GROUP.METRIC names")
    groups = metric_groups()
    for metric in metrics:
        if metric.split(".", 1)[0] not in groups:
            raise _error(source, f"metric {metric!r}: no group {metric.split('.', 1)[0]!r}; allowed: a metric of "
                         f"{', '.join(groups)} (docs/metrics.md)")
        why = unknown_metric(metric)
        if why is not None:
            raise _error(source, f"metrics: {why}; allowed: a GROUP.METRIC of docs/metrics.md")
    return StudySpec(source, seed, samples, scenarios, drives, strategies, fixed, parameters, tuple(metrics), text,
                     "metrics" in doc)


def load_spec(path: str | Path) -> StudySpec:
    """Read and check the spec file ``path``."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"study spec {str(path)!r} cannot be read: {exc}") from None
    return parse_spec(text, repr(str(path)))


def draws(spec: StudySpec, sample: int) -> dict[str, float]:
    """Values of the distributed parameters in draw ``sample`` (spec order)."""
    if not spec.distributed:
        return {}
    rng = np.random.default_rng([int(spec.seed or 0), sample])
    return {name: dist.draw(rng) for name, dist in spec.distributed.items()}


def content_hash(run: RunSpec) -> str:
    """SHA-256 of what the run's bag records as its inputs (:attr:`RunSpec.metadata`)."""
    return hashlib.sha256(json.dumps(run.metadata, sort_keys=True).encode()).hexdigest()


def _case_overrides(scenario: str, drive: str, strategy: str) -> tuple[dict[str, Any], dict[str, Value]]:
    """Arguments of :func:`prepare` and parameter overrides a case sets."""
    return {"scenario_name": scenario, "drive": drive}, ({STRATEGY: strategy} if strategy else {})


def case_axes(spec: StudySpec) -> list[tuple[str, str, str]]:
    """(scenario, drive, strategy) of every case, in plan order; the strategy is ``""`` for the
    one-motor drives and when the spec has no ``strategies``."""
    out = []
    for scenario, drive in itertools.product(spec.scenarios, spec.drives):
        strategies = spec.strategies if spec.strategies and drive == "dual" else ("",)
        out.extend((scenario, drive, strategy) for strategy in strategies)
    return out


MAX_RUNS = 100_000
"""Most runs a study may plan (about a day of the 10 s scenario on 2 workers; a day and more of planning
beyond it): a larger one is refused before anything is planned."""


def run_count(spec: StudySpec) -> int:
    """How many runs ``spec`` plans: the case axes times the grid's points times the samples."""
    return len(case_axes(spec)) * math.prod(len(v.values) for v in spec.grid.values()) * spec.samples


def plan(spec: StudySpec, show_progress: bool = False) -> list[Case]:
    """Every run of ``spec``, resolved and hashed, in plan order (``show_progress``: a progress bar
    on stderr: planning resolves and checks every run, milliseconds each). Raises
    :class:`CkDriveError` naming the run and the values of a run that does not resolve (a failed
    cross-check), and for more runs than :data:`MAX_RUNS`."""
    from tqdm import tqdm

    from ck_drive.progress import bar_disabled

    total = run_count(spec)
    if total > MAX_RUNS:
        raise CkDriveError(f"study {spec.source}: {total} runs ({len(case_axes(spec))} cases x "
                           f"{total // len(case_axes(spec)) // spec.samples} grid points x {spec.samples} samples); "
                           f"allowed: at most {MAX_RUNS}")
    grid = spec.grid
    points = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*(v.values for v in grid.values()))]
    samples = [draws(spec, i) for i in range(spec.samples)]
    cases: list[Case] = []
    bar = tqdm(total=total, unit="run", desc="planning", file=sys.stderr, disable=bar_disabled(show_progress),
               leave=False)
    with bar, temporary_folder("study-plan") as folder:
        stand_in = Path(folder) / "plan.mcap"  # prepare checks a bag path; each run gets its own later
        for scenario, drive, strategy in case_axes(spec):
            arguments, case_values = _case_overrides(scenario, drive, strategy)
            for point, (sample, drawn) in itertools.product(points, enumerate(samples)):
                values = {**point, **drawn}
                try:
                    run = prepare(**arguments, executor=EXECUTOR, overrides={**spec.fixed, **case_values, **values},
                                  bag_path=stand_in)
                except (ParameterError, ScenarioError) as exc:
                    shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
                    where = ", ".join(x for x in (scenario, drive, strategy, shown) if x)
                    raise CkDriveError(f"study {spec.source}: run {len(cases)} ({where}): {exc}") from None
                ordered = {name: values[name] for name in spec.parameters}
                cases.append(Case(len(cases), scenario, drive, strategy, sample, ordered, run, content_hash(run)))
                bar.update(1)
    return cases
