"""The drive's current-setpoint band-stop on the master's torque command (SINAMICS filter type).

``H(s) = (s²/ω² + 2 D_z s/ω + 1) / (s²/ω² + 2 D_p s/ω + 1)``, ``ω = 2π f_n``, ``D_z = depth · D_p``:
unity gain at DC and far above ``f_n``, ``depth`` at ``f_n``, a width set by the damping ``D_p``.
Discretised at ``control.period_s`` by the bilinear transform prewarped at ``f_n`` (the response at
``f_n`` is the continuous one; DC gain exactly 1), and run once per control step on the command the
plant integrates with, in transposed direct form II. It sits in the drive, after every signal a
control law taps: the master publishes, and the DOB reads, the unfiltered command.
``servo.setpoint_filter_Hz = 0`` turns it off (the command passes unchanged, bit for bit).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

Coefficients = tuple[float, float, float, float, float]
"""``(b0, b1, b2, a1, a2)`` of ``(b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)``."""


def band_stop_coefficients(period_s: float, centre_Hz: float, damping: float, depth: float) -> Coefficients:
    """Discrete band-stop of the module text (``period_s`` s, ``centre_Hz`` Hz, below the Nyquist frequency)."""
    w = 2.0 * math.pi * centre_Hz
    c = w / math.tan(w * period_s / 2.0)  # s = c (z - 1) / (z + 1): prewarped at the centre
    k2 = (c / w) ** 2

    def quadratic(d: float) -> tuple[float, float, float]:  # k2 (z-1)² + (2 d c/w)(z²-1) + (z+1)², by z², z, 1
        k1 = 2.0 * d * c / w
        return k2 + k1 + 1.0, 2.0 - 2.0 * k2, k2 - k1 + 1.0

    n0, n1, n2 = quadratic(depth * damping)
    d0, d1, d2 = quadratic(damping)
    return n0 / d0, n1 / d0, n2 / d0, d1 / d0, d2 / d0


@dataclass
class SetpointFilter:
    """One band-stop and its two delay states (Nm)."""

    coefficients: Coefficients
    s1: float = 0.0
    s2: float = 0.0

    @classmethod
    def from_params(cls, params: Mapping[str, float | int | str | bool]) -> SetpointFilter | None:
        """The filter ``params`` set (``servo.setpoint_filter_*``), or None when it is off."""
        centre_Hz = float(params["servo.setpoint_filter_Hz"])
        damping, depth = float(params["servo.setpoint_filter_damping"]), float(params["servo.setpoint_filter_depth"])
        if centre_Hz == 0.0:
            return None
        return cls(band_stop_coefficients(float(params["control.period_s"]), centre_Hz, damping, depth))

    def reset(self, command_Nm: float) -> None:
        """Steady state at a constant command (the output equals it: DC gain 1)."""
        _, b1, b2, a1, a2 = self.coefficients
        self.s2 = (b2 - a2) * command_Nm
        self.s1 = (b1 - a1) * command_Nm + self.s2

    def step(self, command_Nm: float) -> float:
        """The filtered command of one control step (Nm)."""
        b0, b1, b2, a1, a2 = self.coefficients
        out = b0 * command_Nm + self.s1
        self.s1 = b1 * command_Nm - a1 * out + self.s2
        self.s2 = b2 * command_Nm - a2 * out
        return out
