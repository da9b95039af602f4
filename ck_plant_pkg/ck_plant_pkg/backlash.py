"""Backlash contact of one branch: the ElastoBacklash law (Modelica MSL form).

The branch has a total gap ``b``; with the deflection ``delta`` centred in the gap, the teeth
touch for ``|delta| > b/2``. In contact the spring force is ``f_c = k (delta -+ b/2)`` and the
damping force ``f_d = c * d(delta)/dt`` is limited to ``|f_d| <= |f_c|``, so the force starts at
zero at first contact (no jump), and the contact never pulls (a separating damper cannot make
the force change sign).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def contact_force_N(
    deflection_m: float,
    deflection_rate_m_s: float,
    half_gap_m: float,
    stiffness_N_per_m: float,
    damping_Ns_per_m: float,
) -> float:
    """Contact force (N) of a backlash spring-damper along the deflection.

    Parameters
    ----------
    deflection_m : branch deflection ``delta`` (m), zero at the centre of the gap.
    deflection_rate_m_s : its rate (m/s).
    half_gap_m : half the total gap ``b/2`` (m).
    stiffness_N_per_m : contact stiffness ``k`` (N/m).
    damping_Ns_per_m : contact damping ``c`` (N s/m).

    Returns
    -------
    float
        Exactly 0.0 inside the gap; ``>= 0`` for ``delta > b/2``; ``<= 0`` for ``delta < -b/2``.
    """
    damping_N = damping_Ns_per_m * deflection_rate_m_s
    if deflection_m > half_gap_m:
        spring_N = stiffness_N_per_m * (deflection_m - half_gap_m)
        if spring_N + damping_N <= 0.0:
            return 0.0
        return spring_N + min(spring_N, damping_N)
    if deflection_m < -half_gap_m:
        spring_N = stiffness_N_per_m * (deflection_m + half_gap_m)
        if spring_N + damping_N >= 0.0:
            return 0.0
        return spring_N + max(spring_N, damping_N)
    return 0.0


@njit(cache=True, error_model="numpy")
def spring_energy_J(deflection_m: float, half_gap_m: float, stiffness_N_per_m: float) -> float:
    """Elastic energy (J) stored in the contact spring: ``k (|delta| - b/2)^2 / 2`` in contact, else 0."""
    penetration_m = abs(deflection_m) - half_gap_m
    if penetration_m <= 0.0:
        return 0.0
    return 0.5 * stiffness_N_per_m * penetration_m * penetration_m
