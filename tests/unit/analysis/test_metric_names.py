"""The list of metric names (what a study's ``metrics`` are checked against) is the analysis's own,
and docs/metrics.md defines every name on it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ck_analysis.analyze import METRIC_GROUPS
from ck_analysis.metric_names import ALL_METRICS, METRIC_NAMES, unknown_metric

DOC = (Path(__file__).parents[3] / "docs" / "metrics.md").read_text(encoding="utf-8")
PER_PART = {"master_": ("<motor>_", "<pinion>_"), "slave_": ("<motor>_", "<pinion>_")}
"""A metric of each motor or pinion is defined once, for ``<motor>`` or ``<pinion>``."""


def test_the_groups_are_the_analysis_groups_in_order():
    assert tuple(METRIC_NAMES) == METRIC_GROUPS


@pytest.mark.parametrize("full_name", ALL_METRICS)
def test_docs_define_every_metric(full_name: str):
    name = full_name.split(".", 1)[1]
    spellings = {name}
    for prefix, placeholders in PER_PART.items():
        if name.startswith(prefix):
            spellings |= {placeholder + name[len(prefix):] for placeholder in placeholders}
    assert any(re.search(rf"`{re.escape(s)}[` =]", DOC) for s in spellings), full_name


def test_a_misspelt_metric_gets_the_closest_names():
    assert unknown_metric("tracking.rms_error_um") is None
    assert unknown_metric("tracking.max_abs_eror_um") == (
        "no metric 'tracking.max_abs_eror_um'; closest: tracking.max_abs_error_um, tracking.servo_max_abs_error_um, "
        "tracking.max_abs_error_at_s")
    assert unknown_metric("hold.nothing_like_it") == "no metric 'hold.nothing_like_it'"
