"""The version of the layout of every JSON document ckdrive writes (docs/metrics.md § JSON outputs)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

SCHEMA_VERSION = 2
"""Raised when a field of a JSON output is renamed, removed or changes meaning; fields added
later leave it as it is, so a reader ignores the fields it does not know."""


def versioned(document: Mapping[str, Any]) -> dict[str, Any]:
    """``document`` with ``schema_version`` as its first field."""
    return {"schema_version": SCHEMA_VERSION, **{k: v for k, v in document.items() if k != "schema_version"}}
