"""The results table of a study: one row per run, kept as one Parquet file (pyarrow).

Columns come in a fixed order whatever order the runs finish in: the identity columns
(:data:`IDENTITY`), the varied parameters in spec order, the run's outcome (:data:`OUTCOME`),
then every ``GROUP.METRIC`` sorted by name, then the timing columns. Rows are sorted by
``run``. The file is rewritten whole (to ``<path>.tmp``, then renamed), so ``<path>`` is always
a complete table; the spec's YAML is kept in the schema metadata (``ckdrive.study_spec``).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ck_analysis.study.worker import TIMING_COLUMNS
from ck_contract.errors import BagError

IDENTITY = ("run", "hash", "scenario", "drive", "strategy", "sample")
OUTCOME = ("complete", "reason", "steps", "notes", "bag")
SPEC_KEY = b"ckdrive.study_spec"


def columns(rows: Iterable[dict[str, Any]], parameters: Sequence[str]) -> list[str]:
    """Every column of ``rows`` in table order (see the module docstring)."""
    seen: set[str] = set()
    for row in rows:
        seen.update(row)
    fixed = [*IDENTITY, *parameters, *OUTCOME]
    rest = sorted(seen - set(fixed) - set(TIMING_COLUMNS))
    return [c for c in fixed if c in seen or c in IDENTITY or c in OUTCOME] + rest + [
        c for c in TIMING_COLUMNS if c in seen
    ]


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of the table at ``path`` (none when there is no file)."""
    import pyarrow.parquet as pq

    if not path.exists():
        return []
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:  # pyarrow's errors derive from these
        raise BagError(f"results table {str(path)!r} cannot be read: {exc}; allowed: a table a study wrote, "
                       "or a new output folder") from None
    missing = [name for name in (*IDENTITY, *OUTCOME) if name not in table.column_names]
    if missing:
        raise BagError(f"results table {str(path)!r} is not a study's: it has no {missing[0]!r} column; allowed: a "
                       "table a study wrote, or a new output folder")
    return table.to_pylist()


def write_rows(path: Path, rows: Sequence[dict[str, Any]], parameters: Sequence[str], spec_text: str) -> None:
    """Write ``rows`` (sorted by ``run``) as the table at ``path``, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    ordered = sorted(rows, key=lambda row: (row["run"], row["hash"]))
    names = columns(ordered, parameters)
    table = pa.table({name: [row.get(name) for row in ordered] for name in names})
    table = table.replace_schema_metadata({SPEC_KEY: spec_text.encode()})
    tmp = path.with_name(path.name + ".tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise BagError(f"cannot write the results table {str(path)!r}: {exc}") from None
