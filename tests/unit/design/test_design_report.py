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
    for fragment in ("contact ratio", "N/µm", "position", "force", "baseline", "paper 120 Hz"):
        assert fragment in text
