"""Signals from a bag: topics by namespace suffix, joints by name, common stamps, metadata."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ck_analysis.bag import TemperatureSeries
from ck_analysis.signals import extract_signals, run_info, run_params, scenario_analysis
from ck_contract import topics as t
from ck_contract.errors import BagError, ScenarioError
from ck_contract.topics import find_topic

from .synthetic import PERIOD_S, THERMAL_M, FakeJointSeries, fake_bag, run_arrays


def test_topics_are_found_by_suffix_and_ambiguity_is_an_error():
    topics = {"/ck_7/plant/joint_states": 1, "/ck_7/master/reference": 2}
    assert find_topic(topics, t.PLANT_STATE) == "/ck_7/plant/joint_states"
    assert find_topic(topics, t.DOB_ESTIMATE) is None
    with pytest.raises(BagError, match="several namespaces"):
        find_topic({"/a/plant/joint_states": 1, "/b/plant/joint_states": 2}, t.PLANT_STATE)


def test_signals_carry_each_joint_and_force_of_the_run():
    a = run_arrays()
    s = extract_signals(fake_bag(a), PERIOD_S)
    assert s.steps == a["time_s"].size
    np.testing.assert_allclose(s.time_s, a["time_s"], atol=1e-12)
    np.testing.assert_array_equal(s.carriage_m, a["carriage_m"])
    np.testing.assert_array_equal(s.scale_m, a["scale_m"])
    np.testing.assert_array_equal(s.reference_velocity_m_s, a["velocity_m_s"])
    np.testing.assert_array_equal(s.master_angle_rad, a["master_angle_rad"])
    np.testing.assert_array_equal(s.elastic_m, a["elastic_m"])
    assert np.all(s.thermal_m == THERMAL_M)
    np.testing.assert_array_equal(s.slave_mesh_force_N, a["slave_mesh_force_N"])
    np.testing.assert_array_equal(s.dob_estimate_N, a["dob_estimate_N"])


def test_a_topic_cut_short_limits_every_signal_to_the_common_steps():
    bag = fake_bag()
    key = "/ck_test/" + t.DOB_ESTIMATE
    series = bag.topics[key]
    bag.topics[key] = type(series)(series.stamp_ns[:1234], series.force[:1234], series.torque[:1234])
    s = extract_signals(bag, PERIOD_S)
    assert s.steps == 1234
    assert s.time_s[-1] == pytest.approx(1233 * PERIOD_S)


def test_stamps_out_of_order_are_matched_by_stamp():
    a = run_arrays(0.05)
    bag = fake_bag(a)
    key = "/ck_test/" + t.CUTTING_FORCE
    series = bag.topics[key]
    order = np.arange(series.stamp_ns.size)[::-1]
    bag.topics[key] = type(series)(series.stamp_ns[order], series.force[order], series.torque[order])
    np.testing.assert_array_equal(extract_signals(bag, PERIOD_S).cutting_force_N, a["cutting_force_N"])


def test_optional_topics_may_be_absent_and_required_ones_may_not():
    bag = fake_bag()
    del bag.topics["/ck_test/" + t.SLAVE_MESH_FORCE]
    assert extract_signals(bag, PERIOD_S).slave_mesh_force_N is None
    del bag.topics["/ck_test/" + t.MASTER_REFERENCE]
    with pytest.raises(BagError, match="master/reference"):
        extract_signals(bag, PERIOD_S)


def test_the_bed_temperature_is_read_as_a_temperature_and_as_the_joint_state_of_older_bags():
    bag = fake_bag()
    stamps = bag.topics["/ck_test/" + t.PLANT_STATE].stamp_ns
    readings_C = 20.0 + np.linspace(0.0, 1.0, stamps.size)
    assert extract_signals(bag, PERIOD_S).bed_temperature_C is None
    bag.topics["/ck_test/" + t.BED_TEMPERATURE] = TemperatureSeries(stamps, t.BED_THERMOMETER, readings_C,
                                                                    np.full(stamps.size, 1e-4))
    np.testing.assert_array_equal(extract_signals(bag, PERIOD_S).bed_temperature_C, readings_C)
    empty = np.full((stamps.size, 0), np.nan)
    bag.topics["/ck_test/" + t.BED_TEMPERATURE] = FakeJointSeries(stamps, (t.BED_THERMOMETER,), readings_C[:, None],
                                                                  empty, empty)
    np.testing.assert_array_equal(extract_signals(bag, PERIOD_S).bed_temperature_C, readings_C)


def test_missing_joint_is_a_bag_error():
    bag = fake_bag()
    series = bag.topics["/ck_test/" + t.ERROR_SOURCES_TOPIC]
    bag.topics["/ck_test/" + t.ERROR_SOURCES_TOPIC] = type(series)(
        series.stamp_ns, ("thermal",), series.position[:, :1], series.velocity[:, :1], series.effort[:, :1]
    )
    with pytest.raises(BagError, match="no joint 'geometric'"):
        extract_signals(bag, PERIOD_S)


def test_metadata_gives_params_run_info_and_analysis():
    bag = fake_bag()
    assert run_params(bag)["control.drive"] == "dual"
    assert run_info(bag) == {"scenario": "synthetic", "drive": "dual", "executor": "direct"}
    assert scenario_analysis(bag)["groups"] == ["tracking", "reversal", "disturbance", "preload"]


def test_bad_metadata_raises_drive_errors():
    bag = fake_bag()
    bag.metadata["scenario"]["json"] = "{not json"
    with pytest.raises(ScenarioError, match="not valid JSON"):
        scenario_analysis(bag)
    bag.metadata["scenario"]["json"] = json.dumps({"analysis": [1]})
    with pytest.raises(ScenarioError, match="analysis"):
        scenario_analysis(bag)
    del bag.metadata["ckdrive"]
    with pytest.raises(BagError, match="ckdrive"):
        run_params(bag)
