"""Plain-text tables of the command line: columns two spaces apart, each as wide as its widest cell."""

from __future__ import annotations

from collections.abc import Sequence


def text_table(header: Sequence[str], rows: Sequence[Sequence[str]], left_columns: int = 0) -> list[str]:
    """The header line, then one line per row; the first ``left_columns`` columns are aligned
    left (names), the others right (numbers)."""
    lines = [header, *rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return ["  ".join(cell.ljust(widths[i]) if i < left_columns else cell.rjust(widths[i])
                      for i, cell in enumerate(line)).rstrip() for line in lines]
