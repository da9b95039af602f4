"""``ckdrive study`` as a user runs it: a table row per run from its bag, resumable, the same on
the local pool, without bags and on a 2-worker Dask LocalCluster; a tripped run is a row."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ck_analysis.analyze import analyze_bag
from ck_analysis.study.runner import TABLE_NAME, run_study
from ck_analysis.study.spec import load_spec, plan
from ck_analysis.study.worker import TIMING_COLUMNS, metric_columns

CKDRIVE = str(Path(sys.executable).parent / "ckdrive")
# Six short runs: three trip on a 1 µm following-error limit during the 0.1 mm step, three complete.
SPEC = """
scenarios: [step]
drives: [dual]
parameters:
  protection.following_error_limit_m: {values: [0.005, 1.0e-6]}
  carriage.mass_kg: {values: [9000, 10000, 11000]}
metrics: [tracking.max_abs_error_um, tracking.servo_max_abs_error_um]
"""
RUNS = 6


def _study(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CKDRIVE, "study", *args, "--no-progress"], capture_output=True, text=True, timeout=300,
                          check=False)


def _rows(out: Path) -> list[dict]:
    return pq.read_table(out / TABLE_NAME).to_pylist()


def _comparable(rows: list[dict]) -> list[dict]:
    """Rows without what differs between engines: timings and where the bag went."""
    return [{k: v for k, v in row.items() if k not in (*TIMING_COLUMNS, "bag")} for row in rows]


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "study.yaml"
    path.write_text(SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def with_bags(spec_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("with_bags") / "out"
    done = _study(str(spec_file), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"{RUNS} runs planned, 0 in the table already, {RUNS} run now (3 failed)" in done.stdout
    return out


def test_each_run_is_a_row_from_its_own_bag(with_bags: Path) -> None:
    rows = _rows(with_bags)
    assert [r["run"] for r in rows] == list(range(RUNS))
    assert sorted(p.name for p in (with_bags / "bags").iterdir()) == sorted(f"{r['hash']}.mcap" for r in rows)
    for row in rows:
        result = analyze_bag(row["bag"])
        assert {k: row[k] for k in metric_columns(result)} == metric_columns(result)
        assert row["steps"] == result["steps"]
    tripped = [r for r in rows if r["protection.following_error_limit_m"] == 1e-6]
    assert tripped and all(not r["complete"] and "following-error trip" in r["reason"] for r in tripped)
    assert all(r["steps"] < 500 and r["tracking.max_abs_error_um"] > 0 for r in tripped)  # analysed up to the trip
    assert all(r["complete"] and r["reason"] == "" for r in rows if r not in tripped)
    plots = {p.name for p in (with_bags / "plots").iterdir()}
    assert {"hist_tracking.max_abs_error_um.png", "scatter_tracking.servo_max_abs_error_um.png",
            "tornado_step_dual_tracking.servo_max_abs_error_um.png"} <= plots
    summary = json.loads((with_bags / "summary.json").read_text(encoding="utf-8"))
    assert next(iter(summary)) == "schema_version" and summary["schema_version"] == 2


def test_an_interrupted_study_resumes_with_the_runs_it_lacks(with_bags: Path, spec_file: Path) -> None:
    before = _rows(with_bags)
    again = _study(str(spec_file), "--out", str(with_bags))
    assert again.returncode == 0, again.stderr
    assert f"{RUNS} runs planned, {RUNS} in the table already, 0 run now" in again.stdout
    # As an interruption leaves it: two rows kept, the other runs' bags on disk without a row.
    table = pq.read_table(with_bags / TABLE_NAME)
    pq.write_table(table.slice(0, 2).replace_schema_metadata(table.schema.metadata), with_bags / TABLE_NAME)
    resumed = _study(str(spec_file), "--out", str(with_bags))
    assert resumed.returncode == 0, resumed.stderr
    assert f"{RUNS} runs planned, 2 in the table already, {RUNS - 2} run now" in resumed.stdout
    after = _rows(with_bags)
    assert _comparable(after) == _comparable(before)
    assert after[:2] == before[:2]  # the kept rows are not run again
    assert not list((with_bags / "bags").glob("*.part"))


def test_local_pool_without_bags_and_dask_cluster_give_the_same_table(
    with_bags: Path, spec_file: Path, tmp_path: Path
) -> None:
    from distributed import LocalCluster

    spec = load_spec(spec_file)
    local = run_study(spec, tmp_path / "local", bags=False, workers=2, show_progress=False, plots=False)
    assert local.ran == RUNS and not (tmp_path / "local" / "bags").exists()
    again = run_study(spec, tmp_path / "local", bags=True, workers=2, show_progress=False, plots=False)
    assert again.ran == 0 and f"{RUNS} rows of this plan have no bag" in " ".join(again.summary["notes"])
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        on_dask = run_study(spec, tmp_path / "dask", bags=False, scheduler=cluster.scheduler_address,
                            show_progress=False, plots=False)
    assert on_dask.ran == RUNS
    assert local.engine == "local pool of 2 workers"
    assert on_dask.engine == f"Dask scheduler {cluster.scheduler_address} (2 workers)"
    expected = _comparable(_rows(with_bags))
    assert _comparable(_rows(tmp_path / "local")) == expected
    assert _comparable(_rows(tmp_path / "dask")) == expected
    assert {r["bag"] for r in _rows(tmp_path / "dask")} == {""}


def test_bad_spec_is_refused_before_any_run(tmp_path: Path) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text("parameters:\n  friction.mu: {uniform: {low: 0.001, high: 0.9}}\nseed: 1\nsamples: 3\n",
                    encoding="utf-8")
    done = _study(str(spec), "--out", str(tmp_path / "out"))
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "friction.mu" in lines[0] and "0.9" in lines[0]
    assert str(spec) in lines[0], "the study file is named"
    assert not (tmp_path / "out").exists()


def test_a_study_leaves_no_temporary_folder(tmp_path: Path) -> None:
    spec = tmp_path / "two.yaml"
    spec.write_text("scenarios: [step]\nparameters:\n  carriage.mass_kg: {values: [9000, 11000]}\n", encoding="utf-8")
    temp = tmp_path / "tmp"
    temp.mkdir()
    done = subprocess.run([CKDRIVE, "study", str(spec), "--out", str(tmp_path / "out"), "--no-bags", "--no-progress"],
                          capture_output=True, text=True, timeout=300, env={**os.environ, "TMPDIR": str(temp)})
    assert done.returncode == 0, done.stderr
    assert list(temp.iterdir()) == [], "the pool's fork server folder is removed"


def test_the_in_memory_bag_of_a_killed_worker_is_removed_by_the_next_worker(tmp_path: Path) -> None:
    """A worker killed mid-run cannot remove its bag in /dev/shm; the study stops (a broken
    pool), and the next study's worker removes it before it writes its own."""
    from ck_analysis.study.worker import MEMORY_FOLDER, MEMORY_PREFIX

    spec = tmp_path / "one.yaml"
    spec.write_text("scenarios: [accuracy_10s]\nparameters:\n  carriage.mass_kg: {values: [10000]}\n",
                    encoding="utf-8")
    args = [CKDRIVE, "study", str(spec), "--out", str(tmp_path / "out"), "--no-bags", "--no-progress", "--workers", "1"]
    before = set(MEMORY_FOLDER.glob(f"{MEMORY_PREFIX}*"))
    study = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120.0
        while not (mine := set(MEMORY_FOLDER.glob(f"{MEMORY_PREFIX}*-*")) - before) and time.monotonic() < deadline:
            time.sleep(0.02)
        (folder,) = mine
        os.kill(int(folder.name[len(MEMORY_PREFIX):].split("-", 1)[0]), signal.SIGKILL)
        _out, err = study.communicate(timeout=120)
    finally:
        if study.poll() is None:
            study.kill()
            study.wait()
    assert study.returncode == 1 and "error: " in err, err
    assert folder.exists(), "the killed worker left its folder"
    again = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert not folder.exists()
    assert set(MEMORY_FOLDER.glob(f"{MEMORY_PREFIX}*")) - before == set()


def test_plan_hashes_are_the_table_keys(with_bags: Path, spec_file: Path) -> None:
    assert [c.hash for c in plan(load_spec(spec_file))] == [r["hash"] for r in _rows(with_bags)]
    schema = pq.read_schema(with_bags / TABLE_NAME)
    assert schema.metadata[b"ckdrive.study_spec"].decode() == SPEC
    assert schema.field("complete").type == pa.bool_()


def test_ctrl_c_stops_the_study_and_keeps_every_finished_row(tmp_path: Path) -> None:
    """Interrupted as soon as its first run is done, long before the last of its 16 runs; Ctrl-C
    goes to the study's whole process group, as a terminal sends it."""
    runs, workers = 16, 2
    spec = tmp_path / "mc.yaml"
    spec.write_text(f"seed: 5\nsamples: {runs}\nscenarios: [reversal_disturbance]\n"
                    "parameters:\n  carriage.mass_kg: {uniform: {low: 9500.0, high: 10500.0}}\n", encoding="utf-8")
    out = tmp_path / "out"
    study = subprocess.Popen([CKDRIVE, "study", str(spec), "--out", str(out), "--no-progress", "--workers",
                              str(workers)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 240
        while not list((out / "bags").glob("*.mcap")) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(study.pid, signal.SIGINT)
        _, stderr = study.communicate(timeout=240)
    finally:
        study.kill()
        study.wait()
    assert study.returncode == 128 + signal.SIGINT and stderr.strip().splitlines()[-1] == "error: interrupted by SIGINT"
    kept = _rows(out)
    assert len(kept) < runs and all(r["complete"] and r["reason"] == "" for r in kept)
    # the runs the workers had finished them, and no other run started
    bags = list((out / "bags").glob("*.mcap"))
    assert len(kept) <= len(bags) <= len(kept) + workers, (len(kept), len(bags))
    assert all(analyze_bag(bag)["complete"] for bag in bags), "no run was cut short by Ctrl-C"
    resumed = _study(str(spec), "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert f"{runs} runs planned, {len(kept)} in the table already, {runs - len(kept)} run now (0 failed)" in (
        resumed.stdout)
    assert sorted(r["run"] for r in _rows(out)) == list(range(runs))
    assert len(list((out / "bags").glob("*.mcap"))) == runs and not list((out / "bags").glob("*.part"))


def test_a_table_no_study_wrote_and_workers_with_a_scheduler_are_refused_on_one_line(
    spec_file: Path, tmp_path: Path
) -> None:
    import pyarrow as pa

    out = tmp_path / "foreign"
    out.mkdir()
    pq.write_table(pa.table({"x": [1, 2]}), out / TABLE_NAME)
    before = (out / TABLE_NAME).read_bytes()
    done = _study(str(spec_file), "--out", str(out))
    assert done.returncode == 1 and done.stderr.strip().count("\n") == 0, done.stderr
    assert "is not a study's: it has no 'run' column" in done.stderr
    assert (out / TABLE_NAME).read_bytes() == before and sorted(p.name for p in out.iterdir()) == [TABLE_NAME]
    both = _study(str(spec_file), "--out", str(tmp_path / "both"), "--workers", "2", "--scheduler",
                  "tcp://127.0.0.1:8786")
    assert both.returncode == 1 and both.stderr.strip().count("\n") == 0, both.stderr
    assert "workers = 2 with scheduler 'tcp://127.0.0.1:8786'" in both.stderr
    for address in ("tcp://127.0.0.1:notaport", "127.0.0.1:8786", "tcp://127.0.0.1"):  # no port; no scheme
        bad = _study(str(spec_file), "--out", str(tmp_path / "bad"), "--scheduler", address)
        assert bad.returncode == 1 and "not an address" in bad.stderr and "int()" not in bad.stderr, bad.stderr
    assert not (tmp_path / "both").exists() and not (tmp_path / "bad").exists()


@pytest.mark.parametrize(("address", "said"), [
    ("tcp://127.0.0.1:1", "cannot connect: nothing listens there (connection refused)"),
    ("tcp://no-such-host.invalid:8786", "cannot connect: the host name does not resolve"),
], ids=["refused", "unknown-host"])
def test_a_scheduler_address_nothing_answers_at_is_refused_on_one_line(
        spec_file: Path, tmp_path: Path, address: str, said: str) -> None:
    done = _study(str(spec_file), "--out", str(tmp_path / "out"), "--scheduler", address)
    assert done.returncode == 1 and done.stderr.strip().count("\n") == 0, done.stderr
    assert done.stderr.startswith(f"error: scheduler {address!r}: {said}"), done.stderr
    assert not (tmp_path / "out").exists()


def test_a_scheduler_without_workers_is_said_and_the_study_goes_on_once_one_joins(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]) -> None:
    import threading

    from distributed import LocalCluster

    from ck_analysis.study import engines

    monkeypatch.setattr(engines, "DASK_WORKER_CHECK_S", 0.5)
    spec_path = tmp_path / "one.yaml"
    spec_path.write_text("scenarios: [step]\nparameters: {carriage.mass_kg: {values: [10000]}}\n", encoding="utf-8")
    with LocalCluster(n_workers=0, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        joins = threading.Timer(2.0, cluster.scale, args=(1,))
        joins.start()
        try:
            result = run_study(load_spec(spec_path), tmp_path / "out", bags=False, scheduler=cluster.scheduler_address,
                               show_progress=False, plots=False)
        finally:
            joins.cancel()
    assert result.ran == 1
    said = [line for line in capfd.readouterr().err.splitlines() if line.startswith("study: ")]
    assert said == [f"study: the Dask scheduler {cluster.scheduler_address} has no worker; the 1 run not finished "
                    "waits for one (Ctrl-C stops the study, the finished runs keep their rows)",
                    f"study: 1 worker joined the Dask scheduler {cluster.scheduler_address}; the study goes on"], said


def test_figures_of_an_earlier_plan_are_removed_with_the_new_summary(tmp_path: Path) -> None:
    from ck_analysis.study.plots import write_plots
    from ck_analysis.study.spec import parse_spec
    from ck_analysis.study.summary import summarize

    folder = tmp_path / "plots"
    folder.mkdir()
    (folder / "hist_disturbance.max_error_um.png").write_bytes(b"old")
    (folder / "mine.png").write_bytes(b"the user's")
    spec = parse_spec("parameters: {master.position_gain_per_s: {values: [50, 90, 70]}}\n"
                      "metrics: [tracking.max_abs_error_um]")
    rows = [{"scenario": "step", "drive": "dual", "strategy": "", "complete": True, "run": i,
             "master.position_gain_per_s": g, "tracking.max_abs_error_um": 5.251275187848641 + i * 1e-15}
            for i, g in enumerate((50, 90, 70))]  # equal up to noise: one bar, not a crash
    summary = summarize(spec, rows)
    assert summary["cases"][0]["metrics"]["tracking.max_abs_error_um"]["std"] == 0.0  # not 1e-15: one value
    written = write_plots(spec, rows, summary, folder)
    assert sorted(p.name for p in folder.iterdir()) == sorted([*(p.name for p in written), "mine.png"])
    assert folder / "hist_tracking.max_abs_error_um.png" in written


@pytest.mark.parametrize("delay_s", [0.0, 0.05, 0.2])
def test_ctrl_c_while_the_pool_starts_ends_the_study_on_one_line(tmp_path: Path, delay_s: float, terminal) -> None:
    """Ctrl-C right after the progress bar appears on the terminal, while the fork server imports
    the worker module and the workers start: the study's one line, and no traceback of a dying
    server or worker."""
    spec = tmp_path / "mc.yaml"
    spec.write_text("seed: 5\nsamples: 200\nscenarios: [step]\n"
                    "parameters:\n  carriage.mass_kg: {uniform: {low: 9500.0, high: 10500.0}}\n", encoding="utf-8")
    study = subprocess.Popen([CKDRIVE, "study", str(spec), "--out", str(tmp_path / "out"), "--no-bags", "--workers",
                              "2"], stdout=subprocess.PIPE, stderr=terminal.writer, start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    terminal.hand_over()  # the bar is drawn on a terminal only
    try:
        seen = b""
        while b"study:" not in seen:
            chunk = terminal.read()
            assert chunk, seen
            seen += chunk
        time.sleep(delay_s)
        os.killpg(study.pid, signal.SIGINT)
        study.communicate(timeout=120)
        seen += terminal.read_all()
    finally:
        study.kill()
        study.wait()
    lines = [line for line in seen.decode().replace("\r", "\n").splitlines()
             if line.strip() and not line.startswith(("study:", "planning:"))]
    assert study.returncode == 128 + signal.SIGINT and lines == ["error: interrupted by SIGINT"], lines
