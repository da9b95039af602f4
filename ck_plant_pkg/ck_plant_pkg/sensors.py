"""The sensors as they are: the linear scale's own error and the bed thermometer.

Linear scale (signs: a length along +x, m, added to the reading; the loop holds the reading, so
the carriage ends up off by minus the error):

- **accuracy grade** ``e_g(x)``: a smooth long-wave error of the graduation. The vendors' definition
  (Heidenhain): over any section of at most 1 m the extreme values of the error, about their mean
  in that section, lie within ``±a``. Here a sum of :data:`GRADE_HARMONICS` sines of wavelength
  ``GRADE_BASE_WAVELENGTH_M / n`` with seeded phases and weights ``1/n``, scaled so that its
  worst 1 m section reaches exactly ``±a`` (a scale at the edge of its grade);
- **interpolation error** ``e_i(x) = u sin(2 pi x / P + phi)``: periodic in the signal period ``P``,
  amplitude ``u`` (the error within one signal period), seeded phase;
- **noise** ``n_k``: Gaussian, standard deviation ``sigma``, a pure function of ``(seed, k)``.

The scale is referenced at its fixed point ``x0`` (homing to the reference mark there sets the
reading): grade and interpolation error are given relative to their value at ``x0``.

Bed thermometer: a first-order lag of time constant ``tau`` behind the bed temperature, plus
Gaussian noise, rounded to its resolution.

Every random number is a pure function of the seed and the step index (:class:`StepNoise`), so
every executor, calling the plant in whatever order, publishes the same values.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ck_plant_pkg.error_sources import quantise_m

GRADE_BASE_WAVELENGTH_M = 2.0
"""Longest wavelength of the grade error (m): the error repeats every 2 m of scale."""
GRADE_HARMONICS = 4
"""Number of sines of the grade error (wavelengths 2, 1, 0.67 and 0.5 m)."""
GRADE_SECTION_M = 1.0
"""Length of the section the accuracy grade holds over (m), per the vendors' definition."""
GRADE_GRID_M = 1e-3
"""Grid (m) on which the grade error is scaled to its grade."""
NOISE_BLOCK_STEPS = 4096
"""Noise samples drawn at once (one generator per block, keyed by the seed, stream and block)."""

STREAM_GRADE = 0
STREAM_INTERPOLATION = 1
STREAM_SCALE_NOISE = 2
STREAM_TEMPERATURE_NOISE = 3


class StepNoise:
    """Standard normal samples indexed by step: ``sample(k)`` is a pure function of ``(seed, stream, k)``."""

    def __init__(self, seed: int, stream: int) -> None:
        self._key = (int(seed), int(stream))
        self._block = -1
        self._values: list[float] = []

    def sample(self, k: int) -> float:
        """The standard normal sample of step ``k`` (>= 0)."""
        block, index = divmod(k, NOISE_BLOCK_STEPS)
        if block != self._block:
            rng = np.random.default_rng((*self._key, block))
            self._values = rng.standard_normal(NOISE_BLOCK_STEPS).tolist()
            self._block = block
        return self._values[index]


def worst_section_deviation(values: np.ndarray, section_points: int) -> float:
    """Largest ``|value - mean of its section|`` over every section of ``section_points`` consecutive
    samples of the periodic sequence ``values`` (its last samples wrap to its first)."""
    wrapped = np.concatenate([values, values[: section_points - 1]])
    sections = np.lib.stride_tricks.sliding_window_view(wrapped, section_points)[: values.size]
    means = sections.mean(axis=1, keepdims=True)
    return float(np.max(np.abs(sections - means)))


_WAVENUMBERS_PER_M = tuple(2.0 * math.pi * n / GRADE_BASE_WAVELENGTH_M for n in range(1, GRADE_HARMONICS + 1))


@functools.cache
def _unit_grade_terms(seed: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Amplitudes (per unit of grade, dimensionless) and phases (rad) of the grade error of a
    1 m-grade scale: seeded phases and weights ``U(0.5, 1)/n``, scaled so that the worst section of
    :data:`GRADE_SECTION_M` deviates from its mean by exactly 1."""
    rng = np.random.default_rng((seed, STREAM_GRADE))
    harmonics = np.arange(1, GRADE_HARMONICS + 1)
    phases_rad = rng.uniform(0.0, 2.0 * math.pi, GRADE_HARMONICS)
    weights = rng.uniform(0.5, 1.0, GRADE_HARMONICS) / harmonics
    grid_m = np.arange(0.0, GRADE_BASE_WAVELENGTH_M, GRADE_GRID_M)
    shape = sum(w * np.sin(q * grid_m + p) for w, q, p in zip(weights, _WAVENUMBERS_PER_M, phases_rad, strict=True))
    worst = worst_section_deviation(shape, round(GRADE_SECTION_M / GRADE_GRID_M) + 1)
    return tuple(float(w / worst) for w in weights), tuple(float(p) for p in phases_rad)


class ScaleError:
    """The linear scale's error (m) at a position: grade and interpolation error, and the step's noise.

    Parameters
    ----------
    grade_m : accuracy grade ``a`` (m): the grade error's bound about its mean over any 1 m.
    signal_period_m : signal period ``P`` (m) of the interpolation error.
    interpolation_m : amplitude ``u`` (m) of the interpolation error.
    noise_m : standard deviation ``sigma`` (m) of the reading noise.
    seed : seed of the grade error's phases and weights, of the interpolation phase and of the noise.
    reference_position_m : the fixed point ``x0`` (m) where the reading is set (grade and
        interpolation error zero there).
    """

    def __init__(self, grade_m: float, signal_period_m: float, interpolation_m: float, noise_m: float,
                 seed: int, reference_position_m: float = 0.0) -> None:
        unit_amplitudes, phases_rad = _unit_grade_terms(int(seed))
        self._terms = tuple(
            (float(grade_m) * a, q, p) for a, q, p in zip(unit_amplitudes, _WAVENUMBERS_PER_M, phases_rad, strict=True)
        )
        self._interp_wavenumber_per_m = 2.0 * math.pi / signal_period_m
        self._interp_phase_rad = float(np.random.default_rng((int(seed), STREAM_INTERPOLATION)).uniform(0, 2 * math.pi))
        self._interpolation_m = float(interpolation_m)
        self._noise_m = float(noise_m)
        self._noise = StepNoise(seed, STREAM_SCALE_NOISE)
        self._grade_at_reference_m = 0.0  # zero while the raw errors at x0 are evaluated
        self._interpolation_at_reference_m = 0.0
        self._grade_at_reference_m = self.grade_m(reference_position_m)
        self._interpolation_at_reference_m = self.interpolation_m(reference_position_m)

    def grade_m(self, position_m: float) -> float:
        """Grade error ``e_g(x) - e_g(x0)`` (m) at ``position_m``."""
        return sum(a * math.sin(q * position_m + p) for a, q, p in self._terms) - self._grade_at_reference_m

    def interpolation_m(self, position_m: float) -> float:
        """Interpolation error ``e_i(x) - e_i(x0)`` (m) at ``position_m``."""
        angle_rad = self._interp_wavenumber_per_m * position_m + self._interp_phase_rad
        return self._interpolation_m * math.sin(angle_rad) - self._interpolation_at_reference_m

    def noise_m(self, k: int) -> float:
        """Reading noise ``n_k`` (m) of step ``k``."""
        return self._noise_m * self._noise.sample(k) if self._noise_m else 0.0


class BedThermometer:
    """A bed temperature sensor: first-order lag, noise, resolution.

    Parameters
    ----------
    time_constant_s : time constant ``tau`` (s) of the lag behind the bed temperature.
    noise_K : standard deviation (K) of the reading noise.
    resolution_K : resolution (K) the reading is rounded to (0: not rounded).
    seed : seed of the noise.
    period_s : the step ``h`` (s) the lag advances by.
    """

    def __init__(self, time_constant_s: float, noise_K: float, resolution_K: float, seed: int,
                 period_s: float) -> None:
        self._decay = math.exp(-period_s / time_constant_s)
        self._noise_K = float(noise_K)
        self._resolution_K = float(resolution_K)
        self._noise = StepNoise(seed, STREAM_TEMPERATURE_NOISE)
        self.lagged_C = 0.0
        self.variance_K2 = self._noise_K ** 2 + self._resolution_K ** 2 / 12.0
        """Variance (K²) of a reading about the lagged temperature: the noise's, plus the rounding's
        (that of an error uniform over one resolution step)."""

    def reset(self, temperature_C: float) -> None:
        """The sensor settled at the bed temperature ``temperature_C`` (°C)."""
        self.lagged_C = float(temperature_C)

    def advance(self, temperature_C: float) -> None:
        """Advance the lag by one step with the bed at ``temperature_C`` (°C) over it (held)."""
        self.lagged_C = temperature_C + (self.lagged_C - temperature_C) * self._decay

    def reading_C(self, k: int) -> float:
        """The sensor's reading (°C) at step ``k``: the lagged temperature plus noise, rounded."""
        value_C = self.lagged_C + (self._noise_K * self._noise.sample(k) if self._noise_K else 0.0)
        return quantise_m(value_C, self._resolution_K)  # the rounding rule of the scale, in kelvin
