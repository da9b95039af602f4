"""Temperature compensation of the position reference, as a CNC's temperature-compensation table does.

The scale grows with the bed: at a bed temperature ``T`` it reads ``x - alpha (x - x0) (T - T_ref)``.
A CNC that knows ``alpha`` and ``x0`` (its compensation table, commissioned on the machine) and reads
the bed temperature ``T_m`` asks the scale for

    x_followed = x_ref - alpha (x_ref - x0) (T_m - T_ref)

so that the carriage reaches ``x_ref`` when ``T_m = T``. At a constant temperature the offset is a
scaling about ``x0``; the velocity and acceleration the law feeds forward are scaled by the same
``1 - alpha (T_m - T_ref)`` (the temperature's own rate is not differentiated: it is slow and
noisy). The reading is smoothed first by a first-order filter of ``master.thermal_filter_time_s``
(0: none), as a CNC changes a compensation value gradually rather than at every servo cycle: the
thermometer's noise and its resolution steps (0.01 K is 0.23 µm at 2 m) would otherwise kick the
axis at rest. What the thermometer's lag, the filter's and the noise leave is the residual
``alpha (x - x0) (T - T_f)``.

While the programmed reference rests (zero velocity and acceleration, the same position as the
step before: the standstill rule's test) the temperature applied is updated only when the offset
it would move differs from the applied one by ``master.thermal_rest_step_m`` or more; while the
reference moves it follows the smoothed reading at every step. A changing offset at rest asks the
carriage to creep at nm/s, and the guide's pre-sliding friction turns that into stick-slip jumps;
in steps, it rests between them. 0: the offset follows the reading at rest too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ck_master_ctrl_pkg.trajectory import RefSample, rests


class ThermalCompensation:
    """The reference the master follows, from the programmed one and the bed temperature reading.

    Parameters
    ----------
    params : ``master.thermal_expansion_per_K`` (alpha, 1/K), ``master.thermal_reference_position_m``
        (x0, m), ``master.thermal_reference_temperature_C`` (T_ref, °C),
        ``master.thermal_filter_time_s`` (s), ``master.thermal_rest_step_m`` (m) and ``control.period_s`` (s).
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        self._alpha_per_K = float(params["master.thermal_expansion_per_K"])
        self._x0_m = float(params["master.thermal_reference_position_m"])
        self._reference_C = float(params["master.thermal_reference_temperature_C"])
        filter_s = float(params["master.thermal_filter_time_s"])
        self._decay = math.exp(-float(params["control.period_s"]) / filter_s) if filter_s > 0.0 else 0.0
        self._rest_step_m = float(params["master.thermal_rest_step_m"])
        self._filtered_C: float | None = None
        self._applied_C = 0.0
        self._last_position_m: float | None = None

    def filtered_C(self, temperature_C: float) -> float:
        """The smoothed temperature (°C) after this step's reading ``temperature_C``; call once per step
        (the filter starts at the first reading)."""
        previous = temperature_C if self._filtered_C is None else self._filtered_C
        self._filtered_C = temperature_C + (previous - temperature_C) * self._decay
        return self._filtered_C

    def applied_C(self, ref: RefSample, temperature_C: float) -> float:
        """The temperature (°C) the compensation applies at this step, from the programmed reference
        sample ``ref`` and this step's reading ``temperature_C``: the smoothed reading, updated in
        steps of ``master.thermal_rest_step_m`` of offset while the reference rests; call once per step."""
        filtered = self.filtered_C(temperature_C)
        resting = rests(ref, self._last_position_m)
        self._last_position_m = ref.position_m
        # the change is computed only at rest, where it decides
        if not resting or self._rest_step_m <= abs(
                self.offset_m(ref.position_m, filtered) - self.offset_m(ref.position_m, self._applied_C)):
            self._applied_C = filtered
        return self._applied_C

    def offset_m(self, position_m: float, temperature_C: float) -> float:
        """The compensation ``-alpha (x - x0) (T_m - T_ref)`` (m) at ``position_m`` and reading ``temperature_C``."""
        return -self._alpha_per_K * (position_m - self._x0_m) * (temperature_C - self._reference_C)

    def shifted(self, ref: RefSample, temperature_C: float) -> RefSample:
        """``ref`` with the compensation applied at the smoothed temperature ``temperature_C`` (°C)."""
        factor = 1.0 - self._alpha_per_K * (temperature_C - self._reference_C)
        return RefSample(
            ref.position_m + self.offset_m(ref.position_m, temperature_C), ref.velocity_m_s * factor,
            ref.accel_m_s2 * factor,
        )
