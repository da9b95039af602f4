"""The step table of a bag (ck_analysis.table): one row per step, units in the names, values as recorded."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import ckdrive
from ck_analysis.bag import read_bag
from ck_analysis.table import bag_table
from ck_contract.errors import BagError
from ck_contract.scenarios import builtin_scenario

STEP_STEPS = round(builtin_scenario("step")["duration_s"] * 1000)
"""Steps of the step scenario at the default 1 kHz."""


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("table") / "step.mcap"
    ckdrive.run("step", bag=path, check=True)
    return path


def test_one_row_per_step_and_every_value_as_the_signals_read_it(bag: Path):
    analysis = ckdrive.analyze(bag)
    table = analysis.table()
    s = analysis.signals
    assert table.rows == s.steps == STEP_STEPS
    assert np.array_equal(table.columns["step"], np.arange(STEP_STEPS))
    assert np.array_equal(table.columns["time_s"], s.time_s)
    assert np.array_equal(table.columns["plant/joint_states/carriage/position_m"], s.carriage_m)
    assert np.array_equal(table.columns["plant/joint_states/master_motor/position_rad"], s.master_angle_rad)
    assert np.array_equal(table.columns["master/reference/carriage_reference/velocity_m_s"], s.reference_velocity_m_s)
    assert np.array_equal(table.columns["plant/mesh_force/slave/force_x_N"], s.slave_mesh_force_N)
    assert np.array_equal(table.columns["plant/error_sources/elastic/position_m"], s.elastic_m)
    assert np.array_equal(table.columns["plant/bed_temperature/temperature_C"], s.bed_temperature_C)
    assert np.all(table.columns["plant/bed_temperature/variance_K2"] > 0)  # the default thermometer is noisy
    # Fields no message fills give no column; every other column name ends in a unit.
    assert not any(name.startswith("plant/error_sources/") and "/velocity" in name for name in table.columns)
    units = ("_m", "_m_s", "_m_s2", "_rad", "_rad_s", "_N", "_Nm", "_s", "_C", "_K2")
    assert all(name == "step" or name.endswith(units) for name in table.columns), sorted(table.columns)


def test_topics_restrict_the_table_and_an_unknown_topic_is_named(bag: Path):
    data = read_bag(bag)
    table = bag_table(data, ["master/torque_command", "/clock"])
    assert set(table.columns) == {"step", "time_s", "master/torque_command/master_motor/effort_Nm"}
    with pytest.raises(BagError, match=r"topic 'no/such' is not in the bag; topics: .*plant/joint_states"):
        bag_table(data, ["no/such"])


def test_csv_and_parquet_hold_the_same_table(bag: Path, tmp_path: Path):
    table = ckdrive.analyze(bag).table(["plant/joint_states"])
    parquet = pq.read_table(table.write(tmp_path / "t.parquet", "parquet")).to_pydict()
    assert list(parquet) == list(table.columns)
    for name, column in table.columns.items():
        assert np.array_equal(np.asarray(parquet[name]), column)
    with open(table.write(tmp_path / "t.csv", "csv"), newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(table.columns) and len(rows) == table.rows + 1
    carriage = rows[0].index("plant/joint_states/carriage/position_m")
    assert np.allclose([float(r[carriage]) for r in rows[1:]], table.columns[rows[0][carriage]], rtol=1e-15, atol=0)
    with pytest.raises(BagError, match="export format 'xlsx'; allowed: csv, parquet"):
        table.write(tmp_path / "t.xlsx", "xlsx")


def test_a_step_a_topic_did_not_record_is_nan(bag: Path):
    data = read_bag(bag)
    key = next(k for k in data.topics if k.endswith("master/reference"))
    ref = data.topics[key]
    cut = dataclasses.replace(ref, stamp_ns=ref.stamp_ns[:100], position=ref.position[:100],
                              velocity=ref.velocity[:100], effort=ref.effort[:100])
    table = bag_table(dataclasses.replace(data, topics={**data.topics, key: cut}))
    full = bag_table(data)
    assert table.rows == full.rows == STEP_STEPS
    column = "master/reference/carriage_reference/position_m"
    assert np.array_equal(table.columns[column][:100], full.columns[column][:100])
    assert np.isnan(table.columns[column][100:]).all()
    other = "plant/joint_states/carriage/position_m"
    assert np.array_equal(table.columns[other], full.columns[other])


def test_a_parquet_export_carries_the_runs_parameters_and_status(bag: Path, tmp_path: Path):
    """The exported file says what run it is: the bag's metadata records, each as JSON."""
    import json

    import yaml

    data = read_bag(bag)
    written = bag_table(data).write(tmp_path / "t.parquet", "parquet")
    metadata = {k.decode(): json.loads(v) for k, v in pq.read_schema(written).metadata.items()
                if not k.startswith(b"ARROW")}
    assert metadata["ckdrive"] == data.metadata["ckdrive"] and metadata["run_status"]["complete"] == "true"
    params = yaml.safe_load(metadata["ckdrive"]["params_yaml"])
    assert params["/**"]["ros__parameters"]["run"]["scenario"] == "step"
