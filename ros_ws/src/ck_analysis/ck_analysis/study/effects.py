"""Sensitivity of a metric to the varied parameters: linear main effects, for the tornado plot.

Each numeric parameter ``p_i`` that takes more than one value is coded to ``z_i ∈ [−1, 1]``
over the span of the values the study ran (``z = (2p − max − min) / (max − min)``) and the
metric is fitted by least squares, ``y ≈ b_0 + Σ b_i z_i``. The effect of ``p_i`` is ``2 b_i``:
the change of the fitted metric from the lowest to the highest value of ``p_i`` run, every
other parameter at the centre of its span. On a full-factorial grid this is the classical main
effect (the coded columns are orthogonal); on a Monte Carlo sample it is the linear-regression
sensitivity. ``r2`` says how much of the metric's spread the linear model explains: a low value
means the tornado describes the metric poorly. Definition also in docs/studies.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

SAME_VALUE_RELATIVE = 1e-9
"""Values of a metric that differ by no more than this fraction of their magnitude are the same
value: what is left is floating-point noise (a sum taken in another order), not an effect."""


def same_values(values: np.ndarray) -> bool:
    """Whether the finite ``values`` are one value up to :data:`SAME_VALUE_RELATIVE` (NaNs: only if all are)."""
    v = np.asarray(values, dtype=float)
    finite = np.isfinite(v)
    if not finite.all():
        return not finite.any()
    return bool(np.ptp(v) <= SAME_VALUE_RELATIVE * float(np.max(np.abs(v)))) if v.size else True


@dataclass(frozen=True)
class Effect:
    """Fitted metric at the lowest (``low``) and highest (``high``) value run of one parameter,
    the others at their centre; ``effect`` = high − low (the metric's unit)."""

    parameter: str
    span: tuple[float, float]
    low: float
    high: float

    @property
    def effect(self) -> float:
        return self.high - self.low


@dataclass(frozen=True)
class Effects:
    """Main effects sorted by size (largest first), the fitted centre value, ``r2`` and ``n`` runs."""

    effects: tuple[Effect, ...]
    centre: float
    r2: float
    n: int


def main_effects(parameters: Mapping[str, np.ndarray], metric: np.ndarray) -> Effects | None:
    """Main effects of ``parameters`` (name -> values, one per run) on ``metric`` (one per run).

    Runs with a non-finite metric are left out; parameters with a single value are left out.
    None when fewer runs remain than the fit has unknowns plus one, or no parameter varies.
    """
    y = np.asarray(metric, dtype=float)
    keep = np.isfinite(y)
    spans: dict[str, tuple[float, float]] = {}
    coded: list[np.ndarray] = []
    for name, values in parameters.items():
        x = np.asarray(values, dtype=float)[keep]
        low, high = (float(x.min()), float(x.max())) if x.size else (0.0, 0.0)
        if high > low:
            spans[name] = (low, high)
            coded.append((2.0 * x - high - low) / (high - low))
    y = y[keep]
    if not spans or y.size < len(spans) + 2:
        return None
    if same_values(y):  # the same metric in every run: no effect, and no variance for R² to explain
        coef, r2 = np.concatenate([[float(y.mean())], np.zeros(len(coded))]), math.nan
    else:
        design = np.column_stack([np.ones(y.size), *coded])
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        r2 = 1.0 - float(np.sum((y - design @ coef) ** 2)) / float(np.sum((y - y.mean()) ** 2))
        noise = 0.5 * SAME_VALUE_RELATIVE * float(np.max(np.abs(y)))
        coef[1:][np.abs(coef[1:]) <= noise] = 0.0  # an effect of noise's size is none
    centre = float(coef[0])
    effects = [Effect(name, spans[name], centre - float(b), centre + float(b)) for name, b in zip(spans, coef[1:],
                                                                                                  strict=True)]
    effects.sort(key=lambda e: abs(e.effect), reverse=True)
    return Effects(tuple(effects), centre, r2, int(y.size))
