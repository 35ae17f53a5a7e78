"""Compare a results folder's report tables with stored ones: the regression check of a refactoring or a rerun.

The stored demo tables (``tests/data/demo_tables/``, with their source commit in its README) are the tables of
``make run``. A rerun of the same code on the same machine reproduces them to the digit; the check allows a relative
difference ``rtol`` in every number, ignores the columns that measure the machine (wall and CPU time), and compares
text cells exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

MACHINE_COLUMNS = frozenset({"wall_s", "cpu_s"})
"""Columns that measure the machine, not the physics: not compared."""

DEFAULT_RTOL = 1e-6
"""Relative tolerance of a number: the tables print 4-6 significant digits, so a rounding-level change of the
computation stays far below it, while any change of the physics is far above."""


@dataclass(frozen=True)
class TableDifference:
    """One cell (or a whole table) that differs between two folders of tables."""

    table: str
    row: int | None
    column: str | None
    new: str
    stored: str

    def __str__(self) -> str:
        where = self.table if self.row is None else f"{self.table}[{self.row}, {self.column}]"
        return f"{where}: {self.new} (stored {self.stored})"


def compare_table(new_csv: Path, stored_csv: Path, rtol: float = DEFAULT_RTOL) -> list[TableDifference]:
    """Differences between two CSV tables of the report.

    Parameters
    ----------
    new_csv : Path
        The table just made.
    stored_csv : Path
        The stored table it must reproduce.
    rtol : float
        Relative tolerance of a numeric cell.

    Returns
    -------
    list of TableDifference
        Empty if the tables agree: same columns (machine columns aside), same number of rows, numbers within
        ``rtol``, text cells equal.
    """
    name = stored_csv.stem
    if not new_csv.exists():
        return [TableDifference(name, None, None, "missing", "present")]
    new, stored = pd.read_csv(new_csv), pd.read_csv(stored_csv)
    cols_new = [c for c in new.columns if c not in MACHINE_COLUMNS]
    cols_stored = [c for c in stored.columns if c not in MACHINE_COLUMNS]
    if cols_new != cols_stored:
        return [TableDifference(name, None, None, f"columns {cols_new}", f"columns {cols_stored}")]
    if len(new) != len(stored):
        return [TableDifference(name, None, None, f"{len(new)} rows", f"{len(stored)} rows")]
    out = []
    for col in cols_stored:
        numeric = pd.api.types.is_numeric_dtype(stored[col]) and pd.api.types.is_numeric_dtype(new[col])
        for i, (a, b) in enumerate(zip(new[col].tolist(), stored[col].tolist(), strict=True)):
            if pd.isna(a) and pd.isna(b):
                continue
            both = numeric and not (pd.isna(a) or pd.isna(b))
            same = math.isclose(float(a), float(b), rel_tol=rtol) if both else str(a) == str(b)
            if not same:
                out.append(TableDifference(name, i, col, str(a), str(b)))
    return out


def compare_folders(new_dir: Path, stored_dir: Path, rtol: float = DEFAULT_RTOL) -> list[TableDifference]:
    """Differences between every stored table and the table of the same name in ``new_dir``.

    Parameters
    ----------
    new_dir : Path
        A results folder's ``report/tables``.
    stored_dir : Path
        The folder of stored tables (``*.csv``).
    rtol : float
        Relative tolerance of a numeric cell.

    Returns
    -------
    list of TableDifference
        Empty if every stored table is reproduced.

    Raises
    ------
    FileNotFoundError
        ``stored_dir`` holds no CSV table.
    """
    stored = sorted(Path(stored_dir).glob("*.csv"))
    if not stored:
        raise FileNotFoundError(f"no stored tables (*.csv) in {stored_dir}")
    out = []
    for path in stored:
        out += compare_table(Path(new_dir) / path.name, path, rtol)
    return out
