"""run_design: the JSON keys, strict JSON on disk, the plots, and the terminal summary."""

from __future__ import annotations

import json

import pytest

from ck_analysis.design.loops import LOOP_BREAKS
from ck_analysis.design.report import format_design, run_design
from ck_contract.params import load

REQUIRED = ("phase_margin_deg", "gain_margin_dB", "crossover_Hz", "force_loop_bandwidth_Hz", "first_mode_Hz",
            "modes_Hz", "static_stiffness_N_per_um", "contact_ratio", "sigma_F_MPa", "sigma_H_MPa",
            "safety_factor_F", "safety_factor_H", "force_loop_peak_above_target_dB", "speed_crossover_fraction")


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design")
    result = run_design(load(), json_path=folder / "design.json", plots_dir=folder / "plots",
                        tune_gains=False, identification=False)
    return folder, result


def test_required_keys_and_values(design) -> None:
    _, r = design
    for key in REQUIRED:
        assert r[key] is not None, key
    assert r["contact_ratio"] == pytest.approx(1.77, abs=0.005)
    assert r["first_mode_Hz"] == pytest.approx(r["modes_Hz"][0])
    assert r["stability"]["stable"]
    assert {row["quantity"] for row in r["paper_comparison"]} >= {"first structural resonance",
                                                                 "position loop phase margin"}


def test_json_file_is_strict_and_plots_exist(design) -> None:
    folder, r = design

    def reject(constant: str) -> None:
        raise ValueError(constant)

    on_disk = json.loads((folder / "design.json").read_text(encoding="utf-8"), parse_constant=reject)
    assert on_disk["phase_margin_deg"] == pytest.approx(r["phase_margin_deg"])
    names = sorted(p.name for p in (folder / "plots").iterdir())
    assert names == sorted([*(f"bode_{name}.png" for name in LOOP_BREAKS), "disturbance.png"])  # every break


def test_summary_names_the_key_numbers(design) -> None:
    text = format_design(design[1])
    for fragment in ("contact ratio", "N/µm", "position", "force", "baseline", "paper 120 Hz",
                     "Preload (vendor rules", "master's force in the 50 kN cut"):
        assert fragment in text


def test_a_verdict_follows_the_numbers_at_the_defaults(design) -> None:
    """At the defaults: the torque break misses both floors above the modes and says so; the
    force break, 0.01 dB under its floor by the file's rounded gains, is met within the stated
    tolerance and the text says by how much; no loop is called open."""
    r = design[1]
    rows = {row["break"]: row for row in r["break_margins"]}
    torque, force = rows["torque"], rows["force"]
    assert not torque["met"] and torque["reason"].endswith("(at the CK61250 defaults)")
    assert "crossover above the modes" in torque["reason"] and "below the first mode" not in torque["reason"]
    assert torque["lower_gain_margin_dB"] < 0.0
    assert force["met"] and force["gain_margin_dB"] < force["gain_margin_floor_dB"]
    text = format_design(r)
    shortfall = force["gain_margin_floor_dB"] - force["gain_margin_dB"]
    assert f"met within tolerance (GM {shortfall:.2f} dB under the floor" in text
    assert f"lower GM {torque['lower_gain_margin_dB']:.1f} dB" in text
    assert not any(loop["no_feedback"] for loop in r["loops"].values())


@pytest.fixture(scope="module")
def changed():
    """Kp raised to 100 /s and the observer's compensation off."""
    params = load(overrides={"master.position_gain_per_s": 100.0, "master.dob_compensation": False})
    return run_design(params, tune_gains=False, identification=False)


def test_a_verdict_names_where_each_margin_is_read_and_the_parameters_it_follows_from(changed) -> None:
    rows = {row["break"]: row for row in changed["break_margins"]}
    torque = rows["torque"]
    assert torque["crossover_Hz"] < changed["first_mode_Hz"] < torque["crossover_Hz"] * 10  # PM read below the modes
    reason = torque["reason"]
    assert f"at the {torque['crossover_Hz']:.0f} Hz crossover below the first mode" in reason
    assert reason.endswith("differ from the CK61250 defaults in master.position_gain_per_s, "
                           "master.dob_compensation)")
    for row in rows.values():
        assert row["met"] or "default tuning" not in row["reason"]


def test_a_signal_no_law_reads_is_no_loop(changed) -> None:
    assert changed["loops"]["dob"]["no_feedback"]
    assert not changed["loops"]["scale"]["no_feedback"]
    text = format_design(changed)
    assert "dob       no loop: |L| = 0 at every frequency" in text
    assert "(these parameters run without it: master.dob_compensation false" in text


def test_a_force_gain_whose_closed_loop_stays_above_3_dB_past_the_mode_is_not_called_a_bandwidth() -> None:
    r = run_design(load(overrides={"slave.force_gain": 0.5}), tune_gains=False, identification=False)
    assert r["force_loop_bandwidth_Hz"] > r["first_mode_Hz"]
    assert r["force_loop_peak_above_target_dB"] > 0.0
    note = next(row["note"] for row in r["paper_comparison"] if row["quantity"] == "force loop closed-loop bandwidth")
    assert note.startswith("not a bandwidth: |T| stays above -3 dB past our first mode")
    assert "tuner's target" not in note
