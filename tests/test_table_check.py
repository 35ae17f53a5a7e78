"""The regression check of the report tables: it passes on identical tables and catches a changed number, a
changed text cell, a missing row and a missing table, while ignoring the machine's wall-time columns."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd

from rbcsed.pipeline.table_check import compare_folders

STORED = Path(__file__).resolve().parent / "data" / "demo_tables"


def _copy(tmp_path) -> Path:
    out = tmp_path / "tables"
    shutil.copytree(STORED, out)
    return out


def test_identical_tables_agree(tmp_path):
    assert compare_folders(_copy(tmp_path), STORED) == []


def test_wall_time_is_ignored_but_a_changed_k_is_caught(tmp_path):
    out = _copy(tmp_path)
    table = pd.read_csv(out / "permeability.csv")
    table["wall_s"] *= 3.0
    table.to_csv(out / "permeability.csv", index=False)
    assert compare_folders(out, STORED) == []
    table.loc[1, "k_um2"] *= 1.0 + 1e-4
    table.to_csv(out / "permeability.csv", index=False)
    (diff,) = compare_folders(out, STORED)
    assert (diff.table, diff.row, diff.column) == ("permeability", 1, "k_um2")


def test_text_rows_and_missing_tables_are_caught(tmp_path):
    out = _copy(tmp_path)
    table = pd.read_csv(out / "paper_comparison.csv")
    table.loc[0, "verdict"] = "agrees" if table.loc[0, "verdict"] != "agrees" else "does not agree"
    table.to_csv(out / "paper_comparison.csv", index=False)
    pd.read_csv(out / "percolation.csv").iloc[:-1].to_csv(out / "percolation.csv", index=False)
    (out / "carman_kozeny.csv").unlink()
    found = {(d.table, d.column) for d in compare_folders(out, STORED)}
    assert found == {("paper_comparison", "verdict"), ("percolation", None), ("carman_kozeny", None)}
