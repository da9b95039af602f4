"""Writing a matplotlib figure as a PNG file: one resolution and one error for every plot of the product."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ck_contract.errors import BagError

if TYPE_CHECKING:  # matplotlib is imported only by what draws
    from matplotlib.figure import Figure

DPI = 120


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG at ``path`` (its folder created); BagError naming it when it cannot."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=DPI)
    except OSError as exc:
        raise BagError(f"cannot write figure {str(path)!r}: {exc}; allowed: a writable folder") from None
    return path
