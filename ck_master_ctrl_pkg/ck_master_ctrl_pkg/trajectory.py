"""Reference trajectories of the carriage: step, sine and point-to-point moves.

A trajectory maps time ``t_s`` (s) to a :class:`RefSample` (position m, velocity m/s,
acceleration m/s²). Kinds, built by :func:`make_trajectory` from a scenario mapping:

- ``step``: ``from_m`` before ``at_s``, ``to_m`` from ``at_s`` on;
- ``sine``: ``offset_m + amplitude_m sin(2 pi freq_Hz (t - start_s))`` from ``start_s``, optionally
  faded in over ``ramp_cycles`` periods by a quintic envelope (position, velocity and
  acceleration then start continuously);
- ``moves``: from ``start_m`` at ``start_s``, a sequence of point-to-point moves, each
  ``{to_m, dwell_s}`` with shared or per-move limits ``v_max_m_s`` (at most the 12 m/min rapid
  traverse), ``a_max_m_s2`` and, for the ``jerk_limited`` profile, ``j_max_m_s3``. Profiles:
  ``trapezoidal`` (acceleration-limited, three phases) or ``jerk_limited`` (seven-phase S-curve;
  a short move that cannot reach ``v_max`` or ``a_max`` gets a lower peak). Each move ends at
  exactly ``to_m`` and holds it for ``dwell_s``.

Moves are precomputed as constant-jerk pieces; :meth:`Trajectory.sample` finds the piece by
bisection (O(log n)) and evaluates one cubic.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ck_contract.errors import ScenarioError

RAPID_TRAVERSE_M_S = 0.2  # 12 m/min, the drive's rapid traverse (paper spec)


@dataclass(frozen=True, slots=True)
class RefSample:
    """Reference at one instant: position (m), velocity (m/s), acceleration (m/s²)."""

    position_m: float
    velocity_m_s: float
    accel_m_s2: float


def rests(ref: RefSample, last_position_m: float | None) -> bool:
    """Whether the reference rests at this step: no velocity, no acceleration, and the position
    ``last_position_m`` (m) of the step before (None before the first step: not resting)."""
    return ref.velocity_m_s == 0.0 and ref.accel_m_s2 == 0.0 and ref.position_m == last_position_m


class Trajectory(ABC):
    """A reference trajectory: :meth:`sample` at any time, constant from :attr:`duration_s` on."""

    @abstractmethod
    def sample(self, t_s: float) -> RefSample:
        """Reference at time ``t_s`` (s)."""

    @property
    @abstractmethod
    def duration_s(self) -> float:
        """End of the programme (s): the reference is constant from here on (``math.inf`` if never)."""


class StepTrajectory(Trajectory):
    """Position step from ``from_m`` to ``to_m`` at ``at_s`` (velocity and acceleration 0)."""

    def __init__(self, at_s: float, from_m: float, to_m: float) -> None:
        self._at_s = at_s
        self._before = RefSample(from_m, 0.0, 0.0)
        self._after = RefSample(to_m, 0.0, 0.0)

    def sample(self, t_s: float) -> RefSample:
        return self._before if t_s < self._at_s else self._after

    @property
    def duration_s(self) -> float:
        return self._at_s


class SineTrajectory(Trajectory):
    """``offset + A e(tau) sin(w tau)``, ``tau = t - start_s``, ``w = 2 pi freq_Hz``.

    ``e`` is the quintic fade-in ``10 x³ - 15 x⁴ + 6 x⁵``, ``x = tau / (ramp_cycles / freq_Hz)``
    (``e = 1`` once ``x >= 1`` or when ``ramp_cycles == 0``); its value, slope and curvature vanish
    at both ends, so the fade-in adds no velocity or acceleration jump. Before ``start_s`` the
    reference rests at ``offset_m``.
    """

    def __init__(self, offset_m: float, amplitude_m: float, freq_Hz: float, start_s: float, ramp_cycles: float) -> None:
        self._offset_m = offset_m
        self._amplitude_m = amplitude_m
        self._w_rad_s = 2.0 * math.pi * freq_Hz
        self._start_s = start_s
        self._ramp_s = ramp_cycles / freq_Hz
        self._rest = RefSample(offset_m, 0.0, 0.0)

    def sample(self, t_s: float) -> RefSample:
        tau = t_s - self._start_s
        if tau < 0.0:
            return self._rest
        w = self._w_rad_s
        s = math.sin(w * tau)
        c = math.cos(w * tau)
        if tau < self._ramp_s:
            x = tau / self._ramp_s
            e = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
            de = 30.0 * x * x * (1.0 - x) ** 2 / self._ramp_s
            dde = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / self._ramp_s**2
        else:
            e, de, dde = 1.0, 0.0, 0.0
        a = self._amplitude_m
        return RefSample(
            self._offset_m + a * e * s,
            a * (de * s + e * w * c),
            a * (dde * s + 2.0 * de * w * c - e * w * w * s),
        )

    @property
    def duration_s(self) -> float:
        return math.inf


@dataclass(frozen=True)
class MoveLimits:
    """Limits of one move: speed (m/s), acceleration (m/s²), jerk (m/s³; unused when trapezoidal)."""

    v_max_m_s: float
    a_max_m_s2: float
    j_max_m_s3: float


@dataclass(frozen=True)
class Move:
    """One point-to-point move: target (m), hold time at the target (s), limits."""

    to_m: float
    dwell_s: float
    limits: MoveLimits


Phase = tuple[float, float, float]  # (duration_s, accel at phase start m/s², jerk m/s³) of a rest-to-rest move


def trapezoidal_phases(distance_m: float, lim: MoveLimits) -> list[Phase]:
    """Accelerate at ``a_max``, cruise at ``v_max``, decelerate: rest to rest over ``distance_m`` > 0.

    A move shorter than ``v_max² / a_max`` has no cruise and peaks at ``sqrt(distance a_max)``.
    """
    v, a = lim.v_max_m_s, lim.a_max_m_s2
    if distance_m >= v * v / a:
        t_acc, t_cruise = v / a, distance_m / v - v / a
    else:
        t_acc, t_cruise = math.sqrt(distance_m / a), 0.0
    return [(t_acc, a, 0.0), (t_cruise, 0.0, 0.0), (t_acc, -a, 0.0)]


def jerk_limited_phases(distance_m: float, lim: MoveLimits) -> list[Phase]:
    """Seven-phase S-curve, rest to rest over ``distance_m`` > 0.

    Phases: jerk up, constant acceleration, jerk down, cruise, and the mirror image. With
    ``a_p`` the peak acceleration, ``T_j = a_p / j`` and ``T_a`` the constant-acceleration time,
    the speed-up covers ``v_p (2 T_j + T_a) / 2``. Three cases:
    ``v_max`` reached (``a_p = min(a_max, sqrt(v_max j))``, cruise fills the rest);
    ``a_max`` reached but not ``v_max`` (``v_p`` solves ``v_p² / a + v_p a / j = distance``);
    neither (``T_j = (distance / (2 j))^(1/3)``, ``T_a = 0``).
    """
    v, a, j = lim.v_max_m_s, lim.a_max_m_s2, lim.j_max_m_s3
    a_peak = min(a, math.sqrt(v * j))
    t_jerk = a_peak / j
    t_const = max(v / a_peak - t_jerk, 0.0)
    speed_up_time_s = 2.0 * t_jerk + t_const
    if distance_m >= v * speed_up_time_s:
        t_cruise = distance_m / v - speed_up_time_s
    elif distance_m >= 2.0 * a**3 / j**2:
        a_peak, t_jerk, t_cruise = a, a / j, 0.0
        v_peak = 0.5 * (-a * a / j + math.sqrt((a * a / j) ** 2 + 4.0 * distance_m * a))
        t_const = max(v_peak / a - t_jerk, 0.0)
    else:
        t_jerk = (distance_m / (2.0 * j)) ** (1.0 / 3.0)
        a_peak, t_const, t_cruise = j * t_jerk, 0.0, 0.0
    return [
        (t_jerk, 0.0, j),
        (t_const, a_peak, 0.0),
        (t_jerk, a_peak, -j),
        (t_cruise, 0.0, 0.0),
        (t_jerk, 0.0, -j),
        (t_const, -a_peak, 0.0),
        (t_jerk, -a_peak, j),
    ]


PROFILES: dict[str, Callable[[float, MoveLimits], list[Phase]]] = {
    "trapezoidal": trapezoidal_phases,
    "jerk_limited": jerk_limited_phases,
}


class MoveTrajectory(Trajectory):
    """Point-to-point moves with dwells, stored as constant-jerk pieces.

    Piece ``n`` starts at ``t0[n]`` with position ``p0``, velocity ``v0``, acceleration ``a0`` and
    constant jerk ``j``; every dwell is a piece at exactly the move's target.
    :attr:`dwell_windows_s` holds, per move, its arrival time at the target and the end of its
    dwell (s).
    """

    def __init__(self, start_m: float, start_s: float, profile: str, moves: Sequence[Move]) -> None:
        phases_of = PROFILES[profile]
        t0: list[float] = []
        pieces: list[tuple[float, float, float, float]] = []
        windows: list[tuple[float, float]] = []
        t_s, position_m = start_s, start_m
        for move in moves:
            distance_m = abs(move.to_m - position_m)
            if distance_m > 0.0:
                sign = math.copysign(1.0, move.to_m - position_m)
                s_m = v_m_s = 0.0
                for duration_s, accel, jerk in phases_of(distance_m, move.limits):
                    if duration_s > 0.0:
                        t0.append(t_s)
                        pieces.append((position_m + sign * s_m, sign * v_m_s, sign * accel, sign * jerk))
                        s_m += duration_s * (v_m_s + duration_s * (accel / 2.0 + duration_s * jerk / 6.0))
                        v_m_s += duration_s * (accel + duration_s * jerk / 2.0)
                        t_s += duration_s
            t0.append(t_s)
            pieces.append((move.to_m, 0.0, 0.0, 0.0))
            windows.append((t_s, t_s + move.dwell_s))
            t_s += move.dwell_s
            position_m = move.to_m
        self._t0 = tuple(t0)
        self._pieces = tuple(pieces)
        self._rest = RefSample(start_m, 0.0, 0.0)
        self._end_s = t_s
        self.dwell_windows_s = tuple(windows)

    def sample(self, t_s: float) -> RefSample:
        n = bisect_right(self._t0, t_s) - 1
        if n < 0:
            return self._rest
        p, v, a, j = self._pieces[n]
        tau = t_s - self._t0[n]
        return RefSample(
            p + tau * (v + tau * (a / 2.0 + tau * j / 6.0)),
            v + tau * (a + tau * j / 2.0),
            a + tau * j,
        )

    @property
    def duration_s(self) -> float:
        return self._end_s


_REQUIRED = object()


def _interval(lo: float, lo_open: bool, hi: float) -> str:
    """``lo..hi`` written as an interval, open at infinite ends."""
    return f"{'(' if lo_open or lo == -math.inf else '['}{lo:g}, {hi:g}{']' if hi < math.inf else ')'}"


class _Fields:
    """Reads the fields of one spec mapping, naming ``where`` in every error."""

    def __init__(self, spec: Any, where: str, known: Sequence[str]) -> None:
        if not isinstance(spec, Mapping):
            raise ScenarioError(f"trajectory field {where.rstrip('.')!r} = {spec!r} is not allowed; allowed: a mapping")
        unknown = sorted(str(k) for k in spec if k not in known)
        if unknown:
            raise ScenarioError(
                f"trajectory field {where + unknown[0]!r} is unknown; allowed: " + ", ".join(repr(k) for k in known)
            )
        self._spec = spec
        self._where = where

    def name(self, field: str) -> str:
        return f"{self._where}{field}"

    def has(self, field: str) -> bool:
        return field in self._spec

    def get(self, field: str) -> Any:
        """The raw value of ``field`` (``None`` when absent)."""
        return self._spec.get(field)

    def number(self, field: str, default: Any = _REQUIRED, lo: float = -math.inf, lo_open: bool = False,
               hi: float = math.inf) -> float:
        """A finite number in ``lo..hi`` (``lo`` excluded when ``lo_open``); ``default`` when absent."""
        allowed = f"a finite number in {_interval(lo, lo_open, hi)}"
        if field not in self._spec:
            if default is _REQUIRED:
                raise ScenarioError(f"trajectory field {self.name(field)!r} is missing; allowed: {allowed}")
            return float(default)
        value = self._spec[field]
        is_number = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if not (is_number and (lo < value if lo_open else lo <= value) and value <= hi):
            raise ScenarioError(f"trajectory field {self.name(field)!r} = {value!r} is not allowed; allowed: {allowed}")
        return float(value)

    def choice(self, field: str, choices: Sequence[str]) -> str:
        """A required string among ``choices``."""
        value = self._spec.get(field)
        if value not in choices:
            state = "is missing" if field not in self._spec else f"= {value!r} is not allowed"
            allowed = "one of " + ", ".join(repr(c) for c in choices)
            raise ScenarioError(f"trajectory field {self.name(field)!r} {state}; allowed: {allowed}")
        return str(value)


_LIMIT_FIELDS = ("v_max_m_s", "a_max_m_s2", "j_max_m_s3")
_MOVE_FIELDS = ("to_m", "dwell_s", *_LIMIT_FIELDS)
_KIND_FIELDS = {
    "step": ("kind", "at_s", "from_m", "to_m"),
    "sine": ("kind", "offset_m", "amplitude_m", "freq_Hz", "start_s", "ramp_cycles"),
    "moves": ("kind", "start_m", "start_s", "profile", "moves", *_LIMIT_FIELDS),
}


def _limit(move: _Fields, shared: _Fields, field: str, hi: float = math.inf) -> float:
    """A per-move limit, else the shared one."""
    if not (move.has(field) or shared.has(field)):
        raise ScenarioError(
            f"trajectory field {move.name(field)!r} is missing and there is no shared {field!r}; "
            f"allowed: a number in {_interval(0.0, True, hi)} in the move or shared by all moves"
        )
    return (move if move.has(field) else shared).number(field, lo=0.0, lo_open=True, hi=hi)


def _moves(spec: _Fields, profile: str) -> list[Move]:
    raw = spec.get("moves")
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence) or not raw:
        state = "is missing" if not spec.has("moves") else f"= {raw!r} is not allowed"
        allowed = "a non-empty list of {to_m, dwell_s} mappings"
        raise ScenarioError(f"trajectory field 'moves' {state}; allowed: {allowed}")
    moves = []
    for n, item in enumerate(raw):
        move = _Fields(item, f"moves[{n}].", _MOVE_FIELDS)
        limits = MoveLimits(
            _limit(move, spec, "v_max_m_s", hi=RAPID_TRAVERSE_M_S),
            _limit(move, spec, "a_max_m_s2"),
            _limit(move, spec, "j_max_m_s3") if profile == "jerk_limited" else math.inf,
        )
        moves.append(Move(move.number("to_m"), move.number("dwell_s", default=0.0, lo=0.0), limits))
    return moves


def make_trajectory(spec: Mapping[str, Any]) -> Trajectory:
    """Build a trajectory from a scenario mapping (fields in the module docstring).

    Raises :class:`ScenarioError` naming the field, its value and what is allowed.
    """
    kind = spec.get("kind") if isinstance(spec, Mapping) else None
    if kind not in _KIND_FIELDS:
        allowed = "one of " + ", ".join(repr(k) for k in _KIND_FIELDS)
        raise ScenarioError(f"trajectory field 'kind' = {kind!r} is not allowed; allowed: {allowed}")
    f = _Fields(spec, "", _KIND_FIELDS[kind])
    if kind == "step":
        return StepTrajectory(f.number("at_s", default=0.0, lo=0.0), f.number("from_m", default=0.0), f.number("to_m"))
    if kind == "sine":
        return SineTrajectory(
            f.number("offset_m", default=0.0),
            f.number("amplitude_m"),
            f.number("freq_Hz", lo=0.0, lo_open=True),
            f.number("start_s", default=0.0, lo=0.0),
            f.number("ramp_cycles", default=0.0, lo=0.0),
        )
    profile = f.choice("profile", tuple(PROFILES))
    start_m, start_s = f.number("start_m", default=0.0), f.number("start_s", default=0.0, lo=0.0)
    return MoveTrajectory(start_m, start_s, profile, _moves(f, profile))
