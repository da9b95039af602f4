"""The ``friction`` group of an analysis: the points of a recording, which of them measure
friction alone, the fit through those, and what the drive's feedforward holds beside it.

:func:`identify` turns a :class:`~ck_analysis.friction_id.Recording` into the group's metrics, the
per-point table (``friction_points``) and the notes; the definitions are in docs/metrics.md
§ friction. :func:`feedforward_of` is the feedforward a run's drive applied, for its figure.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ck_analysis import friction_id as fid

FEEDFORWARD_PARAMETERS = {
    "dual": ("master.friction_ff_N", "master.friction_ff_stribeck_N", "master.friction_ff_stribeck_velocity_m_s",
             "master.friction_ff_viscous_Ns_per_m"),
    "single": ("single.friction_ff_N", "master.friction_ff_stribeck_N", "master.friction_ff_stribeck_velocity_m_s",
               "single.friction_ff_viscous_Ns_per_m"),
}
"""Per drive, the parameters of its friction feedforward matching the identified Coulomb level,
Stribeck rise and breakaway velocity, and viscous coefficient (the one-motor drive has Coulomb and
viscous levels of its own and takes the Stribeck terms from the master's:
``ck_master_ctrl_pkg.master_law.single_cascade_params``); the paper's PID drive has none."""
RESOLVED_SE = 2.0
"""A fitted term is resolved by the points when it lies more than this many standard errors from
zero (about 95 % confidence that it is not zero); an unresolved one is not suggested."""

Row = dict[str, Any]


class NotIdentified(Exception):
    """Too few points measure friction alone; carries the table and the notes made so far."""

    def __init__(self, reason: str, rows: list[Row], notes: list[str]) -> None:
        super().__init__(reason)
        self.rows = rows
        self.notes = notes


@dataclass
class Report:
    """The group's metrics, its per-point table and its notes (each ``friction: …``)."""

    metrics: dict[str, float]
    rows: list[Row]
    notes: list[str] = field(default_factory=list)


def identify(rec: fid.Recording, settle_s: float, params: Mapping[str, Any]) -> Report:
    """The friction characteristic of ``rec`` (``settle_s`` left out at the start of each
    constant-speed phase), with the run's ``params`` for the feedforward beside it; raises
    :class:`NotIdentified` when fewer than :data:`~ck_analysis.friction_id.MIN_POINTS` points
    measure friction alone."""
    points = fid.plateaus(rec, settle_s)
    reasons = [fid.left_out_because(p) for p in points]
    kept = [p for p, (kind, _) in zip(points, reasons, strict=True) if not kind]
    rows = [{"reference_velocity_m_s": p.reference_velocity_m_s, "velocity_m_s": p.velocity_m_s,
             "force_N": p.force_N, "inertial_N": p.inertial_N, "start_s": p.start_s, "end_s": p.end_s,
             "samples": float(p.samples), "flank_changes": float(p.flank_changes),
             "left_out": f"{kind} ({detail})" if kind else ""}
            for p, (kind, detail) in zip(points, reasons, strict=True)]
    notes = []
    if len(points) > len(kept):
        notes.append(f"friction: {len(points) - len(kept)} of {len(points)} points left out of the fit, their "
                     f"force not friction alone: {_left_out_summary(reasons)}")
    if len(kept) < fid.MIN_POINTS:
        raise NotIdentified(
            f"{len(kept)} constant-speed phases measure friction alone (of {len(points)} with {fid.MIN_SAMPLES} steps "
            f"or more after settle_s = {settle_s:g} s); the fit needs {fid.MIN_POINTS}", rows, notes)
    velocities = np.array([p.velocity_m_s for p in kept])
    forces = np.array([p.force_N for p in kept])
    commanded = np.array([p.reference_velocity_m_s for p in kept])
    found = fid.fit(velocities, forces, commanded)
    for row, fit_N in zip(rows, found.force_N(np.array([p.velocity_m_s for p in points])), strict=True):
        row["fit_N"] = float(fit_N)
    up, down = velocities > 0.0, velocities < 0.0
    metrics = {
        "points": float(len(kept)),
        "coulomb_N": found.coulomb_N,
        "stribeck_N": found.stribeck_N,
        "stribeck_velocity_m_s": found.stribeck_velocity_m_s,
        "viscous_Ns_per_m": found.viscous_Ns_per_m,
        "coulomb_se_N": found.coulomb_se_N,
        "stribeck_se_N": found.stribeck_se_N,
        "viscous_se_Ns_per_m": found.viscous_se_Ns_per_m,
        "fit_rms_N": found.rms_residual_N,
        "up_mean_N": float(np.mean(forces[up])) if up.any() else math.nan,
        "down_mean_N": float(np.mean(-forces[down])) if down.any() else math.nan,
    }
    if not math.isfinite(found.stribeck_velocity_m_s):
        del metrics["stribeck_velocity_m_s"]  # no term, no velocity: the note says why
        notes.append(f"friction: no Stribeck term: {_why_no_stribeck(commanded)}")
    unphysical = found.unphysical(RESOLVED_SE)
    if unphysical:
        notes.append(f"friction: the fit is no friction characteristic: its {' and '.join(unphysical)} "
                     f"term{'s are' if len(unphysical) > 1 else ' is'} negative; no feedforward is suggested")
    else:
        notes.extend(_feedforward_notes(found, params))
    return Report(metrics, rows, notes)


def _left_out_summary(reasons: Sequence[tuple[str, str]]) -> str:
    """'speed not held at 5 (first: 0.323 mm/s for 0.2); flanks changing sides at 12 (first: 40
    times)': per kind of reason, how many points and the first one's detail."""
    kinds: dict[str, list[str]] = {}
    for kind, detail in reasons:
        if kind:
            kinds.setdefault(kind, []).append(detail)
    return "; ".join(f"{kind} at {len(details)} (first: {details[0]})" for kind, details in kinds.items())


def _why_no_stribeck(commanded_m_s: np.ndarray) -> str:
    """Why the fit kept no Stribeck term: too few points or speeds run, or it did not explain enough."""
    speeds = np.unique(np.abs(commanded_m_s)).size
    if commanded_m_s.size < fid.MIN_STRIBECK_POINTS:
        return f"{commanded_m_s.size} points, and the term needs {fid.MIN_STRIBECK_POINTS}"
    if speeds < 2 * fid.PEAK_SIDE_SPEEDS:
        return (f"its peak needs {fid.PEAK_SIDE_SPEEDS} speeds below it and {fid.PEAK_SIDE_SPEEDS} above, and the "
                f"points were run at {speeds}")
    return ("with it the fit explains no more than its two unknowns would by chance (Bayesian information "
            "criterion), or its rise comes out negative")


def _feedforward_notes(found: fid.FrictionFit, params: Mapping[str, Any]) -> list[str]:
    """What the drive's friction feedforward holds against what was identified, and the ``--set``
    options that would commission it so (without a Stribeck term: its rise 0); the terms the
    points do not resolve are named and left out."""
    drive = str(params["control.drive"])
    names = FEEDFORWARD_PARAMETERS.get(drive)
    if names is None:
        return [f"friction: the {drive} drive has no friction feedforward to compare"]
    values = (found.coulomb_N, found.stribeck_N, found.stribeck_velocity_m_s, found.viscous_Ns_per_m)
    errors = (found.coulomb_se_N, found.stribeck_se_N, found.stribeck_se_N, found.viscous_se_Ns_per_m)
    pairs, unresolved = [], []
    for name, value, error in zip(names, values, errors, strict=True):
        if not math.isfinite(value):
            continue
        judged = found.stribeck_N if name.endswith("stribeck_velocity_m_s") else value  # it goes with its rise
        (unresolved if error > abs(judged) / RESOLVED_SE else pairs).append((name, value))
    notes = []
    if unresolved:
        notes.append(f"friction: these points do not resolve {', '.join(name for name, _ in unresolved)} (the fitted "
                     f"value lies within {RESOLVED_SE:g} standard errors of zero): no value is suggested for it")
    if not pairs:
        return notes
    held = ", ".join(f"{name} = {float(params[name]):.4g}" for name, _ in pairs)
    if all(f"{value:.4g}" == f"{float(params[name]):.4g}" for name, value in pairs):
        return [*notes, f"friction: the feedforward holds {held}, what this run identifies (to 4 digits)"]
    sets = " ".join(f"--set {name}={value:.4g}" for name, value in pairs)
    return [*notes, f"friction: the feedforward holds {held}; this run suggests: {sets}"]


def feedforward_of(params: Mapping[str, Any]) -> Callable[[float], float] | None:
    """Speed (m/s) -> the friction feedforward (N) the run's drive applied; None for a drive without one."""
    drive = str(params.get("control.drive", "dual"))
    if drive not in FEEDFORWARD_PARAMETERS:
        return None
    from ck_master_ctrl_pkg.friction_ff import FrictionFeedforward
    from ck_master_ctrl_pkg.master_law import single_cascade_params

    law = FrictionFeedforward(params if drive == "dual" else single_cascade_params(params))
    return law.force_N
