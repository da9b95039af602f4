"""The Python API of ckdrive (``import ckdrive``): what the command line does, as functions.

- :func:`run`: run a scenario on a drive and an executor, record it, analyse it; a :class:`RunResult`.
- :func:`analyze`: the metrics and the signals of a recorded bag; an :class:`Analysis`.
- :func:`design`: the design checks of a parameter set (gear strength, modes, loop margins).
- :func:`compare`, :func:`export`: several bags side by side; one bag as a CSV or Parquet table.
- ``run(..., executor="composed", nodes={"master": MyMaster})``: a node class of your own in
  place of one of the model nodes (:mod:`ck_drive.user_nodes`).

Every input is checked before a node starts; a bad one raises a
:class:`~ck_contract.errors.CkDriveError` subclass whose message names it (the CLI prints that
message as its one-line error). docs/api.md shows each function at work.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ck_analysis import metrics as m
from ck_analysis.analyze import analyze_data, format_summary, write_plots
from ck_analysis.bag import BagData, read_bag
from ck_analysis.signals import RunSignals, extract_signals, followed_reference_m, run_params
from ck_analysis.table import Table, bag_table, check_export_path
from ck_contract.scenarios import SCENARIO_NAMES, builtin_scenario
from ck_drive.leftovers import temporary_folder
from ck_drive.runner import RunOutcome
from ck_drive.user_nodes import NodeClasses

if TYPE_CHECKING:
    from ck_analysis.study.runner import StudyResult  # a study's imports are only needed by one


@dataclass(frozen=True)
class Analysis:
    """The analysis of one bag.

    ``metrics``: what :func:`ck_analysis.analyze.analyze_bag` returns (identity, one dict of
    floats per metric group, ``notes``; docs/metrics.md). ``signals``: the run's named signals
    as numpy arrays on common steps, SI units in their names (``time_s``, ``reference_m``,
    ``carriage_m`` …).
    """

    metrics: dict[str, Any]
    signals: RunSignals
    bag: BagData = field(repr=False)

    def metric(self, name: str) -> float:
        """One metric by ``group.metric`` (``tracking.max_abs_error_um``); KeyError naming what
        the analysis holds when it has no such metric."""
        group, _, metric = name.partition(".")
        values = self.metrics.get(group)
        if not isinstance(values, Mapping) or metric not in values:
            held = sorted(f"{g}.{k}" for g, v in self.metrics.items() if isinstance(v, Mapping) for k in v)
            raise KeyError(f"no metric {name!r} in this analysis; it holds: {', '.join(held) or 'none'}")
        return float(values[metric])

    @property
    def positioning_error_m(self) -> np.ndarray:
        """Tool position minus reference at every step (m): the error every tracking metric uses."""
        s = self.signals
        return m.positioning_error_m(m.tool_position_m(s.carriage_m, s.elastic_m), s.reference_m)

    @functools.cached_property
    def followed_reference_m(self) -> np.ndarray:
        """The reference the servo followed at every step (m): the programmed one, plus the
        temperature compensation when ``master.thermal_compensation`` is on."""
        return followed_reference_m(self.signals, run_params(self.bag))

    @property
    def servo_error_m(self) -> np.ndarray:
        """Scale reading minus the followed reference at every step (m): the servo error the
        ``servo_*`` and protection metrics use."""
        return m.positioning_error_m(self.signals.scale_m, self.followed_reference_m)

    def table(self, topics: Sequence[str] | None = None) -> Table:
        """Every recorded value, one row per step, units in the column names (:mod:`ck_analysis.table`)."""
        return bag_table(self.bag, topics)

    def summary(self) -> str:
        """The text summary ``ckdrive analyze`` prints."""
        return format_summary(self.metrics)

    def plots(self, plots_dir: str | Path) -> list[Path]:
        """Write the position, error and force figures of ``ckdrive analyze --plots``; their paths."""
        return write_plots(self.bag, self.metrics, plots_dir)


@dataclass(frozen=True)
class RunResult(RunOutcome):
    """What :func:`run` did (the fields of :class:`~ck_drive.runner.RunOutcome`: ``bag_path``,
    ``None`` when the bag was not kept; ``complete``; ``reason``; ``steps``, the complete steps
    recorded, of ``n_steps``; ``wall_s``; ``sim_s``, the simulated time of those steps;
    ``before_first_step_s``; ``real_time_factor``, ``stepping_real_time_factor``), and the analysis
    of what it recorded."""

    analysis: Analysis

    @property
    def metrics(self) -> dict[str, Any]:
        """The summary metrics (:attr:`Analysis.metrics`)."""
        return self.analysis.metrics


def _analysis(bag: BagData, path: str) -> Analysis:
    return Analysis(analyze_data(bag, path), extract_signals(bag, float(run_params(bag)["control.period_s"])), bag)


def analyze(bag: str | Path) -> Analysis:
    """Analyse the MCAP file ``bag`` (a cut or damaged bag up to its last complete step).
    Raises :class:`~ck_contract.errors.BagError` for a file that is no readable bag."""
    return _analysis(read_bag(bag), str(bag))


def run(
    scenario: str | None = None,
    *,
    scenario_file: str | Path | None = None,
    drive: str = "dual",
    executor: str = "direct",
    params_file: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    bag: str | Path | None = None,
    nodes: NodeClasses | None = None,
    progress: bool = False,
    check: bool = False,
) -> RunResult:
    """Run ``scenario`` (a built-in name; ``None``: the default scenario, or the JSON
    ``scenario_file``, which names its scenario itself) and analyse its bag.

    ``drive``: ``dual``, ``single`` (the commissioned one-motor baseline) or ``single_pid`` (the
    paper's PID); ``executor``: ``direct``, ``composed`` or ``processes``; ``params_file`` (ROS 2
    parameter YAML) and ``overrides`` (name -> value) go over the CK61250 defaults in that order.
    ``bag``: where to record (a new ``.mcap`` path in an
    existing folder); ``None`` records to a temporary file that is removed once analysed.
    ``nodes``: role -> a node class of your own (``composed`` only, :mod:`ck_drive.user_nodes`).
    A run that stops early (a protection trip, a failing node) returns with ``complete`` False
    and its ``reason``, analysed up to its last complete step; with ``check`` it raises
    :class:`~ck_drive.runner.RunFailed` instead. Bad input raises a CkDriveError naming it.
    """
    from ck_drive.run_spec import check_one_scenario, prepare
    from ck_drive.runner import RunFailed, execute
    from ck_drive.user_nodes import check_node_classes

    check_node_classes(nodes or {}, executor)
    check_one_scenario(scenario, scenario_file)
    with temporary_folder("api") as tmp:
        path = Path(bag) if bag is not None else Path(tmp) / "run.mcap"
        spec = prepare(scenario, drive=drive, executor=executor,
                       params_file=None if params_file is None else str(params_file), overrides=overrides,
                       scenario_file="" if scenario_file is None else str(scenario_file), bag_path=path)
        try:
            outcome = execute(spec, show_progress=progress, nodes=nodes)
        except RunFailed as exc:
            if check or isinstance(exc.__cause__, KeyboardInterrupt):
                if bag is None:
                    raise RunFailed(exc.outcome, bag_kept=False) from exc.__cause__
                raise
            outcome = exc.outcome
        analysis = _analysis(read_bag(path), str(path) if bag is not None else "")
    steps = int(analysis.metrics["steps"])  # the complete steps the bag holds, also after a failure
    return RunResult(path if bag is not None else None, outcome.complete, outcome.reason, steps, outcome.n_steps,
                     outcome.wall_s, steps * float(spec.params["control.period_s"]), outcome.before_first_step_s,
                     analysis)


def design(
    params_file: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    *,
    plots_dir: str | Path | None = None,
    tune_gains: bool = True,
) -> dict[str, Any]:
    """The design checks ``ckdrive design`` reports, of the defaults with ``params_file`` and
    ``overrides`` over them: margins, modes, gear strength, stability, and (``tune_gains``, about
    20 s) the tuner's gains; figures into ``plots_dir``. Keys: docs/metrics.md § Design quantities."""
    from ck_analysis.design.report import run_design
    from ck_contract import params

    p = params.load(None if params_file is None else str(params_file), overrides)
    if plots_dir is not None:
        Path(plots_dir).mkdir(parents=True, exist_ok=True)
    return run_design(p, plots_dir=plots_dir, tune_gains=tune_gains)


def compare(bags: Sequence[str | Path], plots_dir: str | Path | None = None) -> dict[str, Any]:
    """The metrics of two or more bags side by side with differences from the first, and with
    ``plots_dir`` the error, force and preload traces overlaid (:mod:`ck_analysis.compare`)."""
    from ck_analysis.compare import compare_bags

    return compare_bags(bags, plots_dir)


def export(bag: str | Path, path: str | Path, fmt: str = "csv", topics: Sequence[str] | None = None) -> Path:
    """Write the table of ``bag`` (:meth:`Analysis.table`) to ``path`` (ending in ``.csv`` or
    ``.parquet`` as ``fmt`` says; a file there is replaced) as ``csv`` or ``parquet``."""
    check_export_path(path, fmt)
    return bag_table(read_bag(bag), topics).write(path, fmt)


def study(spec: str | Path, out_dir: str | Path, *, bags: bool = True, scheduler: str | None = None,
          workers: int | None = None, progress: bool = False) -> StudyResult:
    """Run the study file ``spec`` (YAML, docs/studies.md) into ``out_dir`` as ``ckdrive study``
    does: the results table, ``summary.json``, the figures and, with ``bags``, a bag per run. On
    the local pool of ``workers`` processes (default: the CPUs) or on the Dask scheduler at
    ``scheduler`` (``tcp://HOST:8786``, or a ``LocalCluster``'s ``scheduler_address``), not both.
    A folder that holds the table already is resumed: only the runs it lacks are run."""
    from ck_analysis.study.runner import run_study
    from ck_analysis.study.spec import load_spec

    return run_study(load_spec(spec), Path(out_dir), bags=bags, scheduler=scheduler, workers=workers,
                     show_progress=progress)


def scenarios() -> dict[str, str]:
    """The built-in scenarios: name -> one-line summary."""
    return {name: str(builtin_scenario(name)["summary"]) for name in SCENARIO_NAMES}
