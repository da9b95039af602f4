"""Is the preload large enough, and small enough? The vendor rules of REFERENCE §5, on one duty.

The duty is the built-in scenarios' worst: the carriage accelerated at
:data:`ck_contract.scenarios.ACCEL_M_S2` and the :data:`ck_contract.scenarios.DESIGN_THRUST_N`
cut. All forces in N, on the carriage along x.

- **Contact margin**: the preload floor (the least preload the strategy holds at rest:
  ``preload_fixed_N`` for ``fixed`` and ``load_release``, ``preload_min_N`` for the adaptive ones)
  above ``slave.contact_margin_N``, or both flanks start below the margin.
- **Friction** (FANUC: preload slightly above friction): the floor above the guides' Coulomb
  force and the way-cover drag, ``μ m g + drag``.
- **Acceleration** (Fagor, Andantex: preload above the largest force an acceleration needs): the
  floor above ``m a + μ m g + drag``, ``m`` the carriage's mass (what the mesh accelerates; each
  rotor is accelerated by its own motor's torque).
  The acceleration-aware strategy adds ``m a`` to its command itself: its floor need carry the
  friction only.
- **Motor force** (never above what a motor can drive): in the cut, at a steady feed, the master
  pushes the preload it holds there plus the cut and the friction; that stays within one motor's
  force limit (``motor.torque_limit_Nm`` through the reducer to the pitch line). The preload in
  the cut is the floor (for ``load_release`` its bias, which it releases under load: a bound on
  the safe side), or for the adaptive strategies ``max(floor, ratio · cut)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ck_contract.derived import derive, initial_preload_N
from ck_contract.scenarios import ACCEL_M_S2, DESIGN_THRUST_N
from ck_plant_pkg.friction_levels import coulomb_force_N

Params = Mapping[str, float | int | str | bool]
ADAPTIVE = ("adaptive", "acceleration_aware")


@dataclass(frozen=True)
class PreloadRule:
    """One rule: ``value_N`` against ``bound_N`` (``value >= bound`` when ``at_least``, else ``<=``)."""

    name: str
    rule: str
    value_N: float
    bound_N: float
    at_least: bool

    @property
    def met(self) -> bool:
        return self.value_N >= self.bound_N if self.at_least else self.value_N <= self.bound_N


def preload_rules(p: Params) -> list[PreloadRule]:
    """The four rules of the module text for the dual drive of ``p``."""
    d = derive(p)
    floor = initial_preload_N(p)  # what the strategy holds at rest, capped as the slave caps it
    friction = coulomb_force_N(p)
    acceleration = float(p["carriage.mass_kg"]) * ACCEL_M_S2  # through the mesh: the carriage's mass only
    strategy = str(p["slave.preload_strategy"])
    in_cut = max(floor, float(p["slave.preload_ratio"]) * DESIGN_THRUST_N) if strategy in ADAPTIVE else floor
    aware = strategy == "acceleration_aware"  # adds m a to its command itself: the floor carries friction only
    return [
        PreloadRule("contact_margin", "preload floor above the contact margin", floor,
                    float(p["slave.contact_margin_N"]), True),
        PreloadRule("friction", "preload floor above friction (guides μ m g + drag; FANUC)", floor, friction, True),
        PreloadRule("acceleration", f"preload floor above the force of a {ACCEL_M_S2:g} m/s² acceleration and "
                    "friction (Fagor, Andantex)" + ("; the acceleration-aware strategy adds m a itself, so friction"
                                                    if aware else ""),
                    floor, friction if aware else acceleration + friction, True),
        PreloadRule("motor_force", f"master's force in the {DESIGN_THRUST_N / 1e3:g} kN cut at a steady feed "
                    f"(preload {in_cut / 1e3:.1f} kN + cut + friction) within one motor's force limit",
                    in_cut + DESIGN_THRUST_N + friction, d.motor_force_limit_N, False),
    ]
