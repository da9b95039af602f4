"""ISO 230-2 evaluation of a linear axis: the statistics of the measured deviations.

The target positions and the linear test cycle that runs play are built by
``ck_contract.scenarios`` (``iso230_2_targets_m``, ``iso230_2_cycle``); their measurement
windows are resolved by ``ck_drive.run_spec.resolve_measurements``.

Notation (docs/metrics.md): target ``P_i``, run ``j``, approach direction ↑ (increasing x) or
↓; positional deviation ``x_ij = measured − target`` (m). All lengths are in metres.

- ``x̄_i↑ = mean_j x_ij↑`` (same ↓), ``x̄_i = (x̄_i↑ + x̄_i↓) / 2``;
  ``s_i↑`` the sample standard deviation (``n − 1``) over the runs (same ↓).
- Reversal value ``B_i = x̄_i↑ − x̄_i↓``; ``B = max_i |B_i|``; mean reversal ``B̄ = mean_i B_i``.
- Repeatability ``R_i↑ = 4 s_i↑``, ``R_i↓ = 4 s_i↓``,
  ``R_i = max(2 s_i↑ + 2 s_i↓ + |B_i|, R_i↑, R_i↓)``; ``R = max_i R_i``.
- Systematic positioning error ``E = max_i,dir x̄_i − min_i,dir x̄_i`` over both directions' means.
- Mean positioning error ``M = max_i x̄_i − min_i x̄_i``.
- Accuracy ``A = max_i(x̄_i↑ + 2 s_i↑, x̄_i↓ + 2 s_i↓) − min_i(x̄_i↑ − 2 s_i↑, x̄_i↓ − 2 s_i↓)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ck_contract.errors import ScenarioError

UP = "up"
DOWN = "down"


@dataclass(frozen=True)
class TargetStatistics:
    """ISO 230-2 statistics at one target ``P_i`` (all in m)."""

    target_m: float
    mean_up_m: float
    mean_down_m: float
    mean_m: float
    std_up_m: float
    std_down_m: float
    reversal_m: float
    repeatability_up_m: float
    repeatability_down_m: float
    repeatability_m: float


@dataclass(frozen=True)
class Iso230Result:
    """ISO 230-2 axis values (m) and the per-target table."""

    accuracy_A_m: float
    repeatability_R_m: float
    repeatability_up_m: float
    repeatability_down_m: float
    reversal_B_m: float
    mean_reversal_m: float
    systematic_E_m: float
    mean_range_M_m: float
    runs: int
    table: tuple[TargetStatistics, ...]

    def table_rows(self) -> list[dict[str, float]]:
        """The per-target table as plain dicts (JSON-serialisable)."""
        return [asdict(row) for row in self.table]


def evaluate(targets_m: Sequence[float], deviations_up_m: np.ndarray, deviations_down_m: np.ndarray) -> Iso230Result:
    """ISO 230-2 values from the deviations ``x_ij`` (m), arrays of shape [targets, runs] per direction.

    Raises :class:`ScenarioError` when the shapes disagree or there are fewer than 2 runs
    (a sample standard deviation needs two).
    """
    up = np.asarray(deviations_up_m, dtype=float)
    down = np.asarray(deviations_down_m, dtype=float)
    targets = np.asarray(targets_m, dtype=float)
    if up.ndim != 2 or up.shape != down.shape or up.shape[0] != targets.size or up.shape[0] == 0:
        raise ScenarioError(
            f"ISO 230-2 deviations must be [targets, runs] arrays for {targets.size} targets in both directions; "
            f"got up {up.shape}, down {down.shape}"
        )
    if up.shape[1] < 2:
        raise ScenarioError(f"ISO 230-2 needs at least 2 runs per direction; got {up.shape[1]}")
    mean_up, mean_down = up.mean(axis=1), down.mean(axis=1)
    std_up, std_down = up.std(axis=1, ddof=1), down.std(axis=1, ddof=1)
    mean = (mean_up + mean_down) / 2.0
    reversal = mean_up - mean_down
    rep_up, rep_down = 4.0 * std_up, 4.0 * std_down
    rep = np.maximum.reduce([2.0 * std_up + 2.0 * std_down + np.abs(reversal), rep_up, rep_down])
    means = np.concatenate([mean_up, mean_down])
    upper = np.maximum(mean_up + 2.0 * std_up, mean_down + 2.0 * std_down)
    lower = np.minimum(mean_up - 2.0 * std_up, mean_down - 2.0 * std_down)
    columns = (targets, mean_up, mean_down, mean, std_up, std_down, reversal, rep_up, rep_down, rep)
    table = tuple(TargetStatistics(*(float(v) for v in row)) for row in zip(*columns, strict=True))
    return Iso230Result(
        accuracy_A_m=float(upper.max() - lower.min()),
        repeatability_R_m=float(rep.max()),
        repeatability_up_m=float(rep_up.max()),
        repeatability_down_m=float(rep_down.max()),
        reversal_B_m=float(np.abs(reversal).max()),
        mean_reversal_m=float(reversal.mean()),
        systematic_E_m=float(means.max() - means.min()),
        mean_range_M_m=float(mean.max() - mean.min()),
        runs=int(up.shape[1]),
        table=table,
    )


def deviation_arrays(
    targets_m: Sequence[float], measurements: Sequence[dict], measured_m: Sequence[float]
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Arrange measured positions into the deviation arrays ``x_ij = measured − P_i`` (m).

    ``measured_m[k]`` is the position measured in window ``measurements[k]`` (NaN when the
    window is not in the recording). Only runs with a finite value for every target in both
    directions are kept. Returns (up, down) arrays of shape [targets, kept runs] and the kept
    run numbers. Raises :class:`ScenarioError` for a measurement naming an unknown target or
    direction, or a (target, direction, run) given twice.
    """
    n_targets = len(targets_m)
    values: dict[tuple[int, str, int], float] = {}
    for spec, measured in zip(measurements, measured_m, strict=True):
        key = (spec.get("target"), spec.get("direction"), spec.get("run"))
        target, direction, run = key
        known = isinstance(target, int) and 0 <= target < n_targets and direction in (UP, DOWN)
        if not known or not isinstance(run, int) or key in values:
            raise ScenarioError(
                f"ISO 230-2 measurement {spec!r}: target must index targets_m (0..{n_targets - 1}), direction "
                f"must be {UP!r} or {DOWN!r}, run an integer, and each (target, direction, run) may appear once"
            )
        values[key] = float(measured) - float(targets_m[target])
    runs = sorted({run for _, _, run in values})
    kept = [
        run
        for run in runs
        if all(math.isfinite(values.get((i, d, run), math.nan)) for i in range(n_targets) for d in (UP, DOWN))
    ]
    up, down = (
        np.array([[values[(i, d, run)] for run in kept] for i in range(n_targets)]).reshape(n_targets, len(kept))
        for d in (UP, DOWN)
    )
    return up, down, kept
