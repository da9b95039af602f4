"""Property tests of the metric functions: no crash on any finite input, and their invariances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ck_analysis import metrics as m

finite = st.floats(-1e-3, 1e-3, allow_nan=False)
signals = arrays(np.float64, st.integers(1, 300), elements=finite)
offsets = st.floats(-10.0, 10.0)
scales = st.floats(1e-3, 1e3)

FAST = settings(max_examples=60, deadline=None)


@FAST
@given(signals, offsets)
def test_error_metrics_ignore_a_common_shift_of_position_and_reference(error, offset):
    reference = np.linspace(-1.0, 1.0, error.size)
    shifted = m.positioning_error_m(reference + error + offset, reference + offset)
    assert m.max_abs_error_um(shifted) == pytest.approx(m.max_abs_error_um(error), abs=1e-6)
    assert m.rms_error_um(shifted) == pytest.approx(m.rms_error_um(error), abs=1e-6)


@FAST
@given(signals, scales)
def test_error_metrics_scale_with_the_error_and_keep_their_order(error, k):
    assert m.max_abs_error_um(k * error) == pytest.approx(k * m.max_abs_error_um(error), rel=1e-9, abs=1e-12)
    assert m.rms_error_um(-k * error) == pytest.approx(k * m.rms_error_um(error), rel=1e-9, abs=1e-12)
    assert m.std_um(error) <= m.rms_error_um(error) * (1 + 1e-9) + 1e-12
    assert m.rms_error_um(error) <= m.max_abs_error_um(error) * (1 + 1e-9) + 1e-12


@FAST
@given(signals, st.floats(-1.0, 1.0), st.floats(0.1, 10.0), offsets)
def test_overshoot_is_invariant_to_an_affine_change_of_units(y, final, a, b):
    assume(abs(final) > 1e-6)
    base = m.overshoot_pct(y, 0.0, final)
    assert base >= 0.0
    assert m.overshoot_pct(a * y + b, b, a * final + b) == pytest.approx(base, rel=1e-6, abs=1e-6)
    assert m.overshoot_pct(-y, 0.0, -final) == pytest.approx(base, rel=1e-9, abs=1e-9)


@FAST
@given(signals, st.floats(0.0, 1e-3), st.floats(0.0, 1.0))
def test_time_to_band_lies_inside_the_record_or_is_undefined(y, band, start):
    t = start + np.arange(y.size) * 1e-3
    ts = m.time_to_band_s(t, y, 0.0, band, start)
    assert math.isnan(ts) or 0.0 <= ts <= t[-1] - start + 1e-12


@FAST
@given(arrays(np.float64, st.integers(1100, 1500), elements=finite), st.floats(1.0, 20.0), scales, offsets)
@example(np.full(1251, -0.00057362), 4.0, 0.001, 10.0)  # a 1 µm fundamental on a 10 m offset
def test_thd_ignores_amplitude_sign_and_offset(noise, f0, k, dc):
    t = np.arange(noise.size) * 1e-3
    e = np.sin(2 * math.pi * f0 * t) * 1e-3 + 0.1 * noise
    base = m.harmonic_fit(t, e, f0)
    other = m.harmonic_fit(t, -k * e + dc, f0)
    # The rounding of -k·e + dc (eps·|dc| a sample) is distortion the scaled signal really holds;
    # beside a fundamental of k·1 mm it sets a floor (10^4 eps: the fit's conditioning and the sum).
    floor_pct = 100 * 1e4 * np.finfo(float).eps * (abs(dc) + k * 1.1e-3) / (k * 1e-3)
    assert base.thd_pct >= 0.0
    assert other.thd_pct == pytest.approx(base.thd_pct, rel=1e-6, abs=max(1e-6, floor_pct))
    assert other.thd_n_pct == pytest.approx(base.thd_n_pct, rel=1e-6, abs=max(1e-6, floor_pct))


@FAST
@given(arrays(np.float64, st.integers(2, 400), elements=st.floats(-0.2, 0.2)), signals, st.floats(0.0, 0.5))
def test_reversal_metrics_never_crash_and_stay_in_range(v, e, window):
    n = min(v.size, e.size)
    t = np.arange(n) * 1e-3
    rev = m.reversal_indices(t, v[:n], window)
    assert np.all(t[rev] + window <= t[-1])
    errors = m.reversal_errors_um(t, e[:n], rev, window)
    assert np.all(errors <= m.max_abs_error_um(e[:n]) + 1e-9)
    lost = m.lost_motion_m(t, np.cumsum(e[:n]), rev, window)
    assert lost.shape == rev.shape and np.all(lost >= 0.0)
    pct = m.clearance_elimination_pct(lost, 1e-4)
    assert math.isnan(pct) or pct <= 100.0
