"""docs/parameters.md is the generated reference: it fails when the schema or defaults drift."""

from __future__ import annotations

from pathlib import Path

from ck_contract.params import SCHEMA
from ck_contract.params_doc import render, sources

ROOT = Path(__file__).resolve().parents[3]


def test_parameter_reference_is_current() -> None:
    assert (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8") == render(), (
        "regenerate with: .venv/bin/python -m ck_contract.params_doc > docs/parameters.md"
    )


def test_every_parameter_states_its_source() -> None:
    notes = sources()
    missing = [name for name in SCHEMA if not notes.get(name)]
    assert missing == []
