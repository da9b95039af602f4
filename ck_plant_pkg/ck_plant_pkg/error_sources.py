"""Error sources of the feed axis: rack pitch error, thermal growth, elastic deflection, scale quantisation.

Signs: every error is a length along +x (m). The pitch error shifts the rack tooth flanks and
enters the branch deflection; the thermal growth and the elastic deflection enter the scale
reading ``x_scale = quantise(x - e_thermal + e_elastic)`` (docs/architecture.md).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def pitch_error_m(
    position_m: float, pitch_m: float, amplitude_m: float, cumulative_m_per_m: float
) -> tuple[float, float]:
    """Rack pitch error ``e = A sin(2 pi x / p) + c x`` (m) at ``position_m`` and its slope ``de/dx`` (m/m).

    Parameters
    ----------
    position_m : position along the rack (m).
    pitch_m : rack pitch ``p`` (m), period of the single-pitch deviation.
    amplitude_m : amplitude ``A`` of the single-pitch deviation (m).
    cumulative_m_per_m : cumulative pitch error ``c`` per metre of rack (m/m).
    """
    wavenumber_per_m = 2.0 * math.pi / pitch_m
    angle_rad = wavenumber_per_m * position_m
    error_m = amplitude_m * math.sin(angle_rad) + cumulative_m_per_m * position_m
    slope = amplitude_m * wavenumber_per_m * math.cos(angle_rad) + cumulative_m_per_m
    return error_m, slope


def temperature_rise_K(t_s: float, final_rise_K: float, rise_time_s: float) -> float:
    """Temperature rise (K) at ``t_s``: linear from 0 at t = 0 to ``final_rise_K`` at ``rise_time_s``, then held."""
    return final_rise_K * min(max(t_s / rise_time_s, 0.0), 1.0)


def thermal_error_m(
    position_m: float,
    t_s: float,
    expansion_per_K: float,
    reference_position_m: float,
    final_rise_K: float,
    rise_time_s: float,
) -> float:
    """Thermal growth of the scale (m): ``alpha (x - x0) dT(t)``, zero at the scale reference ``x0``."""
    rise_K = temperature_rise_K(t_s, final_rise_K, rise_time_s)
    return expansion_per_K * (position_m - reference_position_m) * rise_K


def elastic_error_m(cutting_force_N: float, structure_stiffness_N_per_m: float) -> float:
    """Tool-side elastic deflection (m) the scale does not see: ``-F_cut / k_structure``."""
    return -cutting_force_N / structure_stiffness_N_per_m


def quantise_m(value_m: float, resolution_m: float) -> float:
    """Round ``value_m`` to the nearest multiple of ``resolution_m`` (halves upward); 0 resolution keeps it."""
    if resolution_m == 0.0:
        return value_m
    return math.floor(value_m / resolution_m + 0.5) * resolution_m
