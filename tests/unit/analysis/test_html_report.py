"""report.html: the markdown report as one page, every figure embedded, and the ISO 230-2 axis on its data."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest

from ck_analysis.figures import fit_limits
from ck_analysis.html_report import render_html
from ck_contract.errors import BagError

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(64))


def test_tables_headings_and_embedded_figures(tmp_path: Path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a.png").write_bytes(PNG)
    text = "# Title\n\n| metric | value |\n|---|---|\n| x_um | 1.5 |\n\n![a](figures/a.png)\n"
    page = render_html(text, tmp_path, "A <report>")
    assert page.startswith("<!DOCTYPE html>") and "<title>A &lt;report&gt;</title>" in page
    assert "<h1>Title</h1>" in page and "<td>x_um</td>" in page
    sources = re.findall(r'src="([^"]+)"', page)
    assert sources == ["data:image/png;base64," + base64.b64encode(PNG).decode()]


def test_a_figure_that_cannot_be_read_is_named(tmp_path: Path):
    with pytest.raises(BagError, match=r"cannot embed figure '.*figures/gone.png'"):
        render_html("![gone](figures/gone.png)\n", tmp_path, "r")


def test_fit_limits_hold_every_finite_value_and_no_more_than_the_margin():
    values = np.array([-1.2, 0.3, np.nan, 2.8])
    low, high = fit_limits(values)
    assert low < -1.2 and high > 2.8
    assert low == pytest.approx(-1.2 - 0.4) and high == pytest.approx(2.8 + 0.4)
    assert fit_limits(np.array([np.nan])) is None
    assert fit_limits(np.array([2.0, 2.0])) == pytest.approx((1.8, 2.2))
