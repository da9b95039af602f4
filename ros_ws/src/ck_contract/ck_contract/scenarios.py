"""Built-in scenarios: reference trajectory, cutting-force profile, parameter overrides, and
what analysis each supports. Pure data plus the ISO 230-2 test-cycle builder.

A scenario is a JSON-compatible dict (so a run stores it in its bag and a user can write one):
``name``, ``summary``, ``duration_s``, ``trajectory`` (ck_master_ctrl_pkg.trajectory spec),
``force`` (ck_plant_pkg.injector spec), ``overrides`` (parameter values), ``analysis``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SCENARIO_NAMES = ("step", "step_ideal", "sine", "reversal_disturbance", "accuracy_10s", "iso230_2", "friction_id")
COMMISSIONING_SCENARIOS = ("friction_id",)
"""Scenarios that measure the axis for its commissioning rather than test it: the paper report
and the preload strategies leave them out unless named."""
PAPER_SCENARIOS = tuple(name for name in SCENARIO_NAMES if name not in COMMISSIONING_SCENARIOS)
"""The scenarios the paper report and the strategies run by default."""
DEFAULT_SCENARIO = "reversal_disturbance"
RAPID_M_S = 0.2  # 12 m/min
FEED_M_S = 0.5 / 60.0  # 0.5 m/min: a heavy-turning feed (about 1 mm/rev at 8 rpm on a 2.5 m swing)
# The preload must exceed the carriage's acceleration force (REFERENCE §4): 10 t at 0.3 m/s² is
# 3 kN against the 5 kN preload floor, so neither pinion leaves its flank while accelerating.
ACCEL_M_S2 = 0.3
JERK_M_S3 = 5.0
DESIGN_THRUST_N = 50_000.0
# The cutting force builds up while the tool enters the cut: over an engagement length
# a_p / tan(kappa_r) = 10 mm / tan(75 deg) = 2.7 mm of feed, i.e. about 0.3 s at 0.5 m/min.
ENGAGEMENT_M = 0.010 / math.tan(math.radians(75.0))
CUT_RAMP_S = round(ENGAGEMENT_M / FEED_M_S, 3)
# The master pushes on the +x flank: loads are taken pushing +x, so a cut is made feeding +x and
# its feed force on the carriage is -x (negative), resisting the feed.

Scenario = dict[str, Any]


def _moves(start_m: float, moves: list[dict[str, float]], v_m_s: float) -> dict[str, Any]:
    return {
        "kind": "moves",
        "start_m": start_m,
        "profile": "jerk_limited",
        "v_max_m_s": v_m_s,
        "a_max_m_s2": ACCEL_M_S2,
        "j_max_m_s3": JERK_M_S3,
        "moves": moves,
    }


def iso230_2_targets_m(length_m: float = 2.0, per_metre: int = 5, start_m: float = 0.0) -> list[float]:
    """ISO 230-2 target positions P_i = (i-1) p + r_i over ``length_m``.

    ``p = length / (n-1)`` with ``n = per_metre * length + 1`` targets; the irregular offsets
    ``r_i`` (a fixed fraction of the 25.13 mm rack pitch, alternating in sign and size) keep the
    targets from aliasing with the rack pitch, and the end targets stay inside the travel.
    """
    n = round(per_metre * length_m) + 1
    spacing = length_m / (n - 1)
    pitch = math.pi * 0.008
    offsets = [0.0] + [((-1) ** i) * pitch * (0.13 + 0.07 * (i % 3)) for i in range(1, n - 1)] + [0.0]
    return [round(start_m + i * spacing + offsets[i], 6) for i in range(n)]


def iso230_2_cycle(
    targets_m: list[float], runs: int = 5, dwell_s: float = 1.0, overshoot_m: float = 0.01,
    measure_s: float = 0.0, v_m_s: float = RAPID_M_S,
) -> tuple[dict[str, Any], list[dict[str, Any]], float]:
    """The ISO 230-2 linear standard test cycle as a trajectory spec, its measurements and duration.

    Each run approaches every target upwards, overshoots the last one by ``overshoot_m``, then
    approaches every target downwards and overshoots the first one, ``runs`` times. A
    measurement is the single reading at the end of each dwell (``measure_s = 0``, as the standard
    reads at rest); a ``measure_s > 0`` averages the last ``measure_s`` of the dwell instead, a
    departure from the standard (at most 0.1 s, said where it is used).
    """
    from_m = targets_m[0] - overshoot_m
    moves: list[dict[str, float]] = []
    plan: list[tuple[int, str, int]] = []
    for j in range(runs):
        for i in range(len(targets_m)):
            moves.append({"to_m": targets_m[i], "dwell_s": dwell_s})
            plan.append((i, "up", j))
        moves.append({"to_m": targets_m[-1] + overshoot_m, "dwell_s": 0.2})
        plan.append((-1, "", j))
        for i in reversed(range(len(targets_m))):
            moves.append({"to_m": targets_m[i], "dwell_s": dwell_s})
            plan.append((i, "down", j))
        moves.append({"to_m": from_m, "dwell_s": 0.2})
        plan.append((-1, "", j))
    spec = _moves(from_m, moves, v_m_s)
    # Move end times follow from the trajectory module; measurements refer to moves by index.
    measurements = [
        {"move": n, "target": i, "direction": d, "run": j, "measure_s": measure_s}
        for n, (i, d, j) in enumerate(plan)
        if i >= 0
    ]
    duration_s = _moves_duration_bound_s(from_m, moves, v_m_s)
    return spec, measurements, duration_s


FRICTION_SPEEDS_M_S = (0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
"""The constant speeds of the friction characteristic (m/s): 0.2 mm/s to the 12 m/min rapid, ten
points, logarithmic about the Stribeck breakaway (1 mm/s) as a drive's friction-characteristic
recording spaces them."""
FRICTION_HOLD_S = 0.6
"""Each constant-speed phase lasts at least this long (s)."""
FRICTION_SETTLE_S = 0.3
"""The first part of each constant-speed phase the identification leaves out (s): the position
loop settles in about seven of its time constants 1/Kp after the acceleration (0.1 s at
Kp = 67/s); 0.3 s is three times that, and the half of the phase that is left is averaged."""


def friction_id_cycle(speeds_m_s: tuple[float, ...] = FRICTION_SPEEDS_M_S, hold_s: float = FRICTION_HOLD_S,
                      dwell_s: float = 0.2) -> tuple[dict[str, Any], float]:
    """Constant-speed runs both ways, as a trajectory spec and its duration bound (s): for each
    speed ``v`` a move out from 0 and one back, each long enough (``v (hold_s + v/a + a/j)``, the
    speed-up time bounded by ``v/a + a/j``) to cruise at ``v`` for at least ``hold_s``."""
    moves: list[dict[str, float]] = []
    for v_m_s in speeds_m_s:
        distance_m = round(v_m_s * (hold_s + v_m_s / ACCEL_M_S2 + ACCEL_M_S2 / JERK_M_S3), 9)
        moves.append({"to_m": distance_m, "dwell_s": dwell_s, "v_max_m_s": v_m_s})
        moves.append({"to_m": 0.0, "dwell_s": dwell_s, "v_max_m_s": v_m_s})
    return _moves(0.0, moves, RAPID_M_S), _moves_duration_bound_s(0.0, moves, RAPID_M_S)


def _moves_duration_bound_s(start_m: float, moves: list[dict[str, float]], v_m_s: float) -> float:
    """Upper bound of a move sequence's duration (s): per move ``d/v + v/a + a/j`` (the exact time of
    a jerk-limited move that reaches ``v``, the move's own ``v_max_m_s`` or ``v_m_s``; a shorter
    move needs at most 2 ms more) + dwell, + 0.5 s."""
    t = 0.5
    x = start_m
    for mv in moves:
        v = mv.get("v_max_m_s", v_m_s)
        t += abs(mv["to_m"] - x) / v + v / ACCEL_M_S2 + ACCEL_M_S2 / JERK_M_S3 + mv["dwell_s"]
        x = mv["to_m"]
    return math.ceil(t)


def _builtin(name: str) -> Scenario:
    if name == "step":
        # A CNC commands a step through its interpolator: the 0.1 mm move is jerk-limited (rest to
        # rest in 86 ms at 0.11 m/s² peak), so neither flank is asked for more than the preload.
        return {
            "name": "step",
            "summary": "0.1 mm positioning step from 0.1 s through the jerk-limited interpolator, held to 0.6 s "
                       "(paper Table 3, Fig. 6, as a CNC commands it)",
            "duration_s": 0.6,
            "trajectory": {**_moves(0.0, [{"to_m": 1e-4, "dwell_s": 1.0}], RAPID_M_S), "start_s": 0.1},
            "force": {"kind": "constant", "force_N": 0.0},
            "overrides": {},
            "analysis": {"groups": ["tracking", "preload"],
                         "step": {"time_s": 0.1, "amplitude_m": 1e-4}},
        }
    if name == "step_ideal":
        return {
            "name": "step_ideal",
            "summary": "0.1 mm ideal position step at 0.1 s, held 0.4 s (paper Table 3, Fig. 6 as the paper "
                       "applies it): the one scenario whose flanks may open",
            "duration_s": 0.5,
            "trajectory": {"kind": "step", "at_s": 0.1, "from_m": 0.0, "to_m": 1e-4},
            "force": {"kind": "constant", "force_N": 0.0},
            "overrides": {},
            "analysis": {"groups": ["tracking", "preload"], "step": {"time_s": 0.1, "amplitude_m": 1e-4}},
        }
    if name == "sine":
        return {
            "name": "sine",
            "summary": "2 mm, 1 Hz sine tracking over 3 s (paper Table 3, Fig. 6)",
            "duration_s": 3.0,
            # Peak acceleration 2 mm (2 pi 1 Hz)^2 = 0.08 m/s², inside what the preload holds.
            "trajectory": {"kind": "sine", "offset_m": 0.0, "amplitude_m": 0.002, "freq_Hz": 1.0,
                           "start_s": 0.0, "ramp_cycles": 1},
            "force": {"kind": "constant", "force_N": 0.0},
            "overrides": {},
            "analysis": {"groups": ["tracking", "reversal", "preload"], "sine": {"freq_Hz": 1.0, "start_s": 1.0}},
        }
    if name == "reversal_disturbance":
        return {
            "name": "reversal_disturbance",
            "summary": "0.5 m/min feed with reversals near 2 s and 8 s, 50 kN cutting force during 5-7 s "
                       "(paper Tables 4-5, Figs. 7-8)",
            "duration_s": 10.0,
            "trajectory": _moves(0.0, [{"to_m": -2.0 * FEED_M_S, "dwell_s": 0.0},
                                       {"to_m": 4.0 * FEED_M_S, "dwell_s": 0.0},
                                       {"to_m": 2.0 * FEED_M_S, "dwell_s": 10.0}], FEED_M_S),
            # The carriage feeds +x during 5-7 s; the cutting force resists it (-x). It builds up
            # while the tool enters the cut (CUT_RAMP_S) and falls as it leaves.
            "force": {"kind": "window", "start_s": 5.0, "end_s": 7.0, "force_N": -DESIGN_THRUST_N,
                      "ramp_s": CUT_RAMP_S},
            "overrides": {},
            "analysis": {"groups": ["tracking", "reversal", "disturbance", "preload"],
                         "disturbance": {"start_s": 5.0, "end_s": 7.0}},
        }
    if name == "accuracy_10s":
        return {
            "name": "accuracy_10s",
            "summary": "10 s heavy-cutting cycle: 12 m/min rapid, 50 kN cut at 0.5 m/min, 5 K temperature "
                       "rise, all five error sources on (paper Table 6, Fig. 9)",
            "duration_s": 10.0,
            "trajectory": {
                "kind": "moves", "start_m": 0.4, "profile": "jerk_limited", "v_max_m_s": RAPID_M_S,
                "a_max_m_s2": ACCEL_M_S2, "j_max_m_s3": JERK_M_S3,
                "moves": [{"to_m": -0.4, "dwell_s": 0.3},
                          {"to_m": -0.36, "dwell_s": 10.0, "v_max_m_s": 0.5 / 60.0}],
            },
            # Rapid to -0.4 m (about 4.7 s), then cut feeding +x at 0.5 m/min: the force resists
            # the feed (-x) and builds up while the tool enters the cut (CUT_RAMP_S).
            "force": {"kind": "window", "start_s": 5.5, "end_s": 9.5, "force_N": -DESIGN_THRUST_N,
                      "ramp_s": CUT_RAMP_S},
            "overrides": {"thermal.temperature_rise_K": 5.0, "thermal.rise_time_s": 10.0},
            "analysis": {"groups": ["tracking", "disturbance", "preload", "positioning"],
                         "disturbance": {"start_s": 5.5, "end_s": 9.5}},
        }
    if name == "iso230_2":
        targets = iso230_2_targets_m()
        spec, measurements, duration_s = iso230_2_cycle(targets)
        return {
            "name": "iso230_2",
            "summary": f"ISO 230-2 standard test cycle over 2 m: {len(targets)} targets, 5 approaches each way, "
                       "1 s dwell, 12 m/min",
            "duration_s": duration_s,
            "trajectory": spec,
            "force": {"kind": "constant", "force_N": 0.0},
            "overrides": {},
            "analysis": {"groups": ["iso230_2", "preload"],
                         "iso230_2": {"targets_m": targets, "measurements": measurements}},
        }
    if name == "friction_id":
        spec, duration_s = friction_id_cycle()
        return {
            "name": "friction_id",
            "summary": f"friction characteristic: constant-speed runs both ways at {len(FRICTION_SPEEDS_M_S)} speeds "
                       f"from {FRICTION_SPEEDS_M_S[0] * 1e3:g} mm/s to 12 m/min, each held {FRICTION_HOLD_S:g} s "
                       "(commissioning the friction feedforward)",
            "duration_s": duration_s,
            "trajectory": spec,
            "force": {"kind": "constant", "force_N": 0.0},
            "overrides": {},
            "analysis": {"groups": ["friction", "preload"], "friction": {"settle_s": FRICTION_SETTLE_S}},
        }
    from ck_contract.errors import ScenarioError

    raise ScenarioError(f"unknown scenario {name!r}; allowed: {', '.join(SCENARIO_NAMES)}")


def initial_position_m(scenario: Mapping[str, Any]) -> float:
    """Carriage position the run starts at: where the reference trajectory starts (m)."""
    traj = scenario["trajectory"]
    key = {"moves": "start_m", "step": "from_m", "sine": "offset_m"}.get(traj.get("kind", ""), "start_m")
    return float(traj.get(key, 0.0))


def builtin_scenario(name: str) -> Scenario:
    """A deep copy of the built-in scenario ``name``; raises ScenarioError for an unknown name."""
    return copy.deepcopy(_builtin(name))


FORCE_TABLE_DIGEST = "force_table_sha256"
"""Key of a bag's ``scenario`` metadata record: SHA-256 (hex) of the force table its run read."""


def force_table_digest(scenario: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the force table file ``scenario`` reads; ``""`` when its force is no table."""
    from ck_contract.errors import ScenarioError

    force = scenario.get("force", {})
    if force.get("kind") != "table":
        return ""
    try:
        return hashlib.sha256(Path(force["path"]).read_bytes()).hexdigest()
    except OSError as exc:
        raise ScenarioError(f"force table {str(force['path'])!r} cannot be read: {exc.strerror or exc}") from None


def load_scenario(name: str, scenario_file: str = "") -> Scenario:
    """The scenario a run plays: a JSON file (when ``scenario_file`` is set) or a built-in."""
    from ck_contract.errors import ScenarioError

    if not scenario_file:
        return builtin_scenario(name)
    try:
        doc = json.loads(Path(scenario_file).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {scenario_file!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"scenario file {scenario_file!r} cannot be read as JSON: {exc}") from None
    return check_scenario(doc, scenario_file)


_REQUIRED: Mapping[str, type | tuple[type, ...]] = {
    "name": str, "duration_s": (int, float), "trajectory": dict, "force": dict,
}
_OPTIONAL: Mapping[str, type] = {"summary": str, "overrides": dict, "analysis": dict}
_ALLOWED_TYPE = {str: "a string", dict: "an object", (int, float): "a number in (0, 3600]"}
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
ANALYSIS_GROUPS = ("tracking", "reversal", "disturbance", "preload", "iso230_2", "positioning", "friction")
"""The metric groups a scenario may name (docs/metrics.md)."""
DEFAULT_ANALYSIS_GROUPS = ("tracking", "preload")
"""The groups of a scenario that names none."""
ANALYSIS_SECTIONS: Mapping[str, tuple[str, ...]] = {
    "step": ("time_s", "amplitude_m"), "sine": ("freq_Hz", "start_s"), "disturbance": ("start_s", "end_s"),
    "iso230_2": ("targets_m", "measurements"), "friction": ("settle_s",),
}
"""The sections of ``analysis`` the groups read, with their fields."""
ANALYSIS_MINIMA: Mapping[str, float] = {"friction.settle_s": 0.0}
"""Fields of ``analysis`` sections that have a lower bound (inclusive)."""


def below_minimum(name: str, value: float) -> str | None:
    """"analysis field 'friction.settle_s' = -0.1; allowed: a number >= 0" when ``value`` of the
    section field ``name`` (``section.field``) is below its bound; None when it is not, or has none."""
    low = ANALYSIS_MINIMA.get(name)
    if low is None or value >= low:
        return None
    return f"analysis field {name!r} = {value!r}; allowed: a number >= {low:g}"
RUN_CHOICES = ("control.drive", "run.scenario", "run.scenario_file")
"""Parameters a run takes from its own arguments, which a scenario's ``overrides`` may not set."""


def _check_analysis(analysis: Mapping[str, Any], where: str) -> None:
    """ScenarioError unless ``analysis`` names known groups, and known sections of numbers."""
    from ck_contract.errors import ScenarioError

    for key, section in analysis.items():
        if key == "groups":
            if isinstance(section, str) or not isinstance(section, list) or any(
                    g not in ANALYSIS_GROUPS for g in section):
                raise ScenarioError(f"{where}: analysis 'groups' = {section!r}; allowed: a list of "
                                    f"{', '.join(ANALYSIS_GROUPS)}")
            continue
        if key not in ANALYSIS_SECTIONS:
            raise ScenarioError(f"{where}: analysis field {key!r}; allowed: groups, {', '.join(ANALYSIS_SECTIONS)}")
        if not isinstance(section, dict):
            raise ScenarioError(f"{where}: analysis field {key!r} = {section!r}; allowed: an object")
        if key == "iso230_2":
            continue  # its targets and measurements are checked with the trajectory they refer to
        for field, value in section.items():
            if field not in ANALYSIS_SECTIONS[key]:
                raise ScenarioError(f"{where}: analysis field '{key}.{field}'; allowed: "
                                    f"{', '.join(ANALYSIS_SECTIONS[key])}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ScenarioError(f"{where}: analysis field '{key}.{field}' = {value!r}; allowed: a finite number")
            refused = below_minimum(f"{key}.{field}", value)
            if refused is not None:
                raise ScenarioError(f"{where}: {refused}")


def check_scenario(doc: Any, source: str) -> Scenario:
    """Check the top-level fields of a scenario dict and its analysis; fill the optional fields.
    (The trajectory, the force and the overrides' values are checked where they are built.)"""
    from ck_contract.errors import ScenarioError

    where = f"scenario {source!r}"
    if not isinstance(doc, dict):
        raise ScenarioError(f"{where} must be a JSON object")
    for key in doc:
        if key not in _REQUIRED and key not in _OPTIONAL:
            raise ScenarioError(f"{where}: field {key!r}; allowed: {', '.join((*_REQUIRED, *_OPTIONAL))}")
    for key, kind in {**_REQUIRED, **_OPTIONAL}.items():
        if key not in doc:
            if key in _REQUIRED:
                raise ScenarioError(f"{where} has no {key!r}; allowed: an object with {', '.join(_REQUIRED)}")
            continue
        if not isinstance(doc[key], kind) or isinstance(doc[key], bool):
            raise ScenarioError(f"{where}: {key!r} = {doc[key]!r} has the wrong type; allowed: {_ALLOWED_TYPE[kind]}")
    if not _NAME.fullmatch(doc["name"]):
        raise ScenarioError(f"{where}: name = {doc['name']!r}; allowed: letters, digits, '_', '.' and '-', not "
                            "starting with '.' or '-' (it names the bag file)")
    if not 0.0 < float(doc["duration_s"]) <= 3600.0:
        raise ScenarioError(f"{where}: duration_s = {doc['duration_s']!r}; allowed: (0, 3600]")
    for name in doc.get("overrides", {}):
        if name in RUN_CHOICES:
            raise ScenarioError(f"{where}: overrides set {name!r}, which the run takes from its arguments; "
                                "allowed: any other parameter")
    _check_analysis(doc.get("analysis", {}), where)
    doc.setdefault("summary", "")
    doc.setdefault("overrides", {})
    doc.setdefault("analysis", {"groups": list(DEFAULT_ANALYSIS_GROUPS)})
    return doc
