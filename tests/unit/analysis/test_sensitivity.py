"""Sensitivity runs: which parameters each variant sets, and the shares from known error traces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ck_analysis import sensitivity as sens
from ck_contract.errors import CkDriveError
from ck_contract.params import validate

UM = 1e-6


def test_plan_scales_each_source_alone_and_ends_with_ideal_mechanics():
    nominal = sens.nominal_params()
    assert nominal["thermal.temperature_rise_K"] == 5.0  # the scenario's rise
    variants = {v.name: v for v in sens.plan(nominal)}
    assert set(variants) == {"thermal_0", "thermal_0.5", "geometric_0", "geometric_0.5", "elastic_0", "elastic_0.5",
                             "vibration_0", "control_only"}
    assert variants["thermal_0.5"].overrides == {"thermal.temperature_rise_K": 2.5}
    assert variants["geometric_0"].overrides == {"rack.pitch_error_amplitude_m": 0.0,
                                                 "rack.cumulative_pitch_error_m_per_m": 0.0,
                                                 "scale.accuracy_grade_m": 0.0, "scale.interpolation_error_m": 0.0}
    stiffness = float(nominal["carriage.structure_stiffness_N_per_m"])
    assert variants["elastic_0.5"].overrides == {"carriage.structure_stiffness_N_per_m": 2 * stiffness}
    assert variants["elastic_0"].overrides == {"carriage.structure_stiffness_N_per_m": sens.RIGID_STRUCTURE_N_PER_M}
    assert variants["vibration_0"].overrides == {"gear.stiffness_model": "mean"}
    ideal = variants["control_only"].overrides
    for name in ("thermal_0", "geometric_0", "elastic_0", "vibration_0"):
        assert variants[name].overrides.items() <= ideal.items()
    for v in variants.values():
        validate({**nominal, **v.overrides})  # every variant is a valid parameter set


@pytest.mark.parametrize(("source", "level"), [("thermal", 1.5), ("noise", 0.5), ("vibration", 0.5)])
def test_unknown_source_or_level_is_refused(source, level):
    with pytest.raises(CkDriveError, match="allowed"):
        sens.source_overrides(source, level, sens.nominal_params())


def traces(n: int = 1000) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Nominal error 20 µm at the end (thermal 12 µm of it) with known traces without each source."""
    ramp = np.linspace(0.0, 1.0, n)
    thermal, geometric, vibration = 12 * UM * ramp, 1 * UM * np.sin(40 * ramp), 2 * UM * np.sin(300 * ramp)
    control = 8 * UM * ramp
    nominal = control + thermal + geometric + vibration
    without = {
        "thermal_0": nominal - thermal, "thermal_0.5": nominal - thermal / 2,
        "geometric_0": nominal - geometric, "geometric_0.5": nominal - geometric / 2,
        "elastic_0": nominal, "elastic_0.5": nominal,
        "vibration_0": nominal - vibration,
        "control_only": control,
    }
    return nominal, without


def test_shares_follow_the_stated_normalisation():
    nominal, without = traces()
    result = sens.evaluate(nominal, without, sens.plan(sens.nominal_params()))
    src = result["sources"]
    nominal_max = np.max(np.abs(nominal)) / UM
    assert result["nominal_max_error_um"] == pytest.approx(nominal_max)
    deltas = {s: src[s]["delta_max_um"] for s in sens.SOURCES}
    assert deltas["control"] == pytest.approx(8.0)
    assert deltas["thermal"] == pytest.approx(nominal_max - np.max(np.abs(without["thermal_0"])) / UM)
    assert deltas["elastic"] == 0.0
    positive = {s: max(d, 0.0) for s, d in deltas.items()}
    for s in sens.SOURCES:
        assert src[s]["share_pct"] == pytest.approx(100 * positive[s] / sum(positive.values()))
    assert src["thermal"]["delta_trace_um"] == pytest.approx(12.0)
    assert src["vibration"]["delta_trace_um"] == pytest.approx(2.0, rel=1e-3)
    assert sum(src[s]["trace_share_pct"] for s in sens.SOURCES) == pytest.approx(100.0)
    assert src["thermal"]["levels"] == [0.0, 0.5, 1.0]
    assert src["thermal"]["max_error_um"][-1] == pytest.approx(nominal_max)


def test_a_run_without_samples_has_no_share_and_leaves_the_others_sum():
    nominal, without = traces()
    without["geometric_0"] = np.zeros(0)
    src = sens.evaluate(nominal, without, sens.plan(sens.nominal_params()))["sources"]
    assert math.isnan(src["geometric"]["share_pct"])
    assert sum(src[s]["share_pct"] for s in sens.SOURCES if s != "geometric") == pytest.approx(100.0)


def test_missing_trace_is_an_error():
    nominal, without = traces()
    del without["control_only"]
    with pytest.raises(CkDriveError, match="control_only"):
        sens.evaluate(nominal, without, sens.plan(sens.nominal_params()))
