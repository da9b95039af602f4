"""The identification's phase is drawn as the loop Bode draws it: unwrapped through -180°, the
identified lines on the model's turn, not folded back to +180°."""

from __future__ import annotations

import math

import numpy as np

from ck_analysis.design.identify import Identification
from ck_analysis.design.margins import Margins
from ck_analysis.design.plots import identification_figure


def test_a_phase_past_minus_180_degrees_stays_below_it():
    freqs_Hz = np.arange(1.0, 101.0)
    model = np.exp(-1j * np.radians(90.0 + 1.5 * freqs_Hz))  # -91.5° at 1 Hz to -240° at 100 Hz
    measured = model * np.exp(1j * np.radians(3.0))  # 3° ahead of the model at every line
    nan_margins = Margins(math.nan, math.nan, math.nan, math.nan, math.nan)
    ident = Identification(freqs_Hz, measured, model, nan_margins, nan_margins, 3.0, 0.0, 1.0, -1.0)
    phase_axes = identification_figure(ident).axes[1]
    model_line, measured_line = phase_axes.lines[:2]
    np.testing.assert_allclose(model_line.get_ydata(), -90.0 - 1.5 * freqs_Hz)
    np.testing.assert_allclose(measured_line.get_ydata(), -87.0 - 1.5 * freqs_Hz)
