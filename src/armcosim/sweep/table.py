"""The results table of a sweep (``DIR/sweep.csv``): one row per run."""
from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..outputs import atomic_write

__all__ = ["BASE_COLUMNS", "SweepResult", "read_table", "sort_rows", "table_columns", "write_table"]

#: Columns every row has, in this order, before the varied variables.
BASE_COLUMNS = ("run", "key", "status", "message", "wall_s", "t_end")
_TEXT_COLUMNS = ("key", "status", "message")
_INT = re.compile(r"^[+-]?\d+$")


@dataclass
class SweepResult:
    """The results table of a sweep (``DIR/sweep.csv``), one row per run, sorted by run.

    Attributes
    ----------
    rows : list of dict
        Column name -> value (floats for numbers, ``nan`` where a run has no value).
    columns : list of str
    path : pathlib.Path or None
        The CSV file (None without ``out``).
    ran, skipped, failed : int
        Runs executed now, runs skipped because ``sweep.csv`` had them, failed rows in the table.
    wall_s : float
        Wall time of this call (s).
    """

    rows: list[dict[str, Any]]
    columns: list[str]
    path: Path | None = None
    ran: int = 0
    skipped: int = 0
    failed: int = 0
    wall_s: float = 0.0
    design_size: int = 0
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rows)

    def to_pandas(self):
        """The table as a :class:`pandas.DataFrame` (one row per run, ``self.columns`` in order).
        Needs the optional extra ``pandas``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SweepResult.to_pandas needs pandas: pip install 'armcosim[pandas]'") from None
        return pd.DataFrame({c: self.column(c) for c in self.columns})

    def column(self, name: str):
        """One column as a numpy array (float, or object for the text columns); a vector's
        base name (``"controller.kv"``, varied as a whole or element by element) gives an
        ``(n_runs, k)`` array of its element columns."""
        import numpy as np

        if name not in self.columns:
            elems = [c for c in self.columns if c.startswith(name + "[") and c.endswith("]")]
            if elems:
                return np.column_stack([self.column(c) for c in elems])
            raise KeyError(f"no column {name!r} in the sweep table; columns: {', '.join(self.columns)}")
        vals = [r.get(name, math.nan) for r in self.rows]
        if name in _TEXT_COLUMNS:
            return np.array(vals, dtype=object)
        return np.array([math.nan if v is None or v == "" else v for v in vals], dtype=float)


def table_columns(rows: Sequence[Mapping[str, Any]], varied: Sequence[str]) -> list[str]:
    """The table's columns: :data:`BASE_COLUMNS`, the varied variables, then every other key in row order."""
    cols = list(BASE_COLUMNS) + [v for v in varied if v not in BASE_COLUMNS]
    seen = set(cols)
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse_cell(col: str, text: str) -> Any:
    if col in _TEXT_COLUMNS:
        return text
    if text == "":
        return math.nan
    if text in ("true", "false"):
        return text == "true"
    if col == "run" or _INT.match(text):
        try:
            return int(text)
        except ValueError:
            pass
    try:
        return float(text)
    except ValueError:
        return text


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of ``sweep.csv`` at ``path`` (``[]`` if there is none), cells parsed back to numbers."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [{k: _parse_cell(k, v if v is not None else "") for k, v in r.items() if k is not None}
                for r in csv.DictReader(f)]


def write_table(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    """Write ``rows`` to ``path`` as CSV, atomically."""
    import io

    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(columns)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in columns])
    atomic_write(path, f.getvalue())


def sort_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows sorted by run index (then key)."""
    return sorted(rows, key=lambda r: (r.get("run") if isinstance(r.get("run"), int) else 1 << 62, str(r.get("key"))))
