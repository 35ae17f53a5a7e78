"""The demo's tables, rebuilt from its stored per-run artifacts by the commands the workflow runs, reproduce the
stored demo tables: the post-processing (artifact readers, tables, the Carman-Kozeny fit, the comparison with the
papers) gives the same numbers as before the package was reorganised.

Inputs: tests/data/demo_artifacts (a fresh `make run`, its README says which); expected: tests/data/demo_tables
(the demo of commit 637d58e). The simulations themselves are not rerun here: `make run` compares its own tables
with the stored ones at its end (`rbcsed report compare-tables`).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rbcsed.cli import main
from rbcsed.pipeline.table_check import compare_table

DATA = Path(__file__).resolve().parent / "data"
ARTIFACTS = DATA / "demo_artifacts"
STORED = DATA / "demo_tables"
RUNS = sorted(p.parent for p in ARTIFACTS.glob("runs/kind~*/phi~*/epsilon_kBT~*/seed~*/health_ok.json"))


def _table(name, inputs, out: Path, *options) -> Path:
    csv = out / f"{name}.csv"
    argv = ["report", "table", name, *map(str, inputs), "--csv", str(csv), "--md", str(out / f"{name}.md"), *options]
    assert main(argv) == 0
    return csv


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory) -> Path:
    """The tables percolation, permeability, carman_kozeny, time_scales and paper_comparison, rebuilt."""
    assert len(RUNS) == 8, RUNS
    out = tmp_path_factory.mktemp("tables")
    perc = [r / "percolation.json" for r in RUNS]
    perm = [r / "permeability.json" for r in RUNS if (r / "permeability.json").exists()]
    _table("percolation", perc, out, "--simulate")
    perm_csv = _table("permeability", perm, out, "--simulate")
    ck_in, fit = out / "ck_input.csv", out / "fits" / "carman_kozeny" / "epsilon_kBT~2.5.json"  # the workflow's place
    fit.parent.mkdir(parents=True)
    assert main(["fit", "ck-input", str(perm_csv), "--epsilon-kBT", "2.5", "--out", str(ck_in)]) == 0
    assert main(["fit", "carman-kozeny", str(ck_in), "--out", str(fit)]) == 0
    _table("carman_kozeny", [fit], out, "--simulate")
    _table("time_scales", [r / "health_ok.json" for r in RUNS], out)
    _table("paper_comparison", perc + [fit] + perm, out)
    return out


@pytest.mark.parametrize("name", ["percolation", "permeability", "carman_kozeny", "time_scales", "paper_comparison"])
def test_rebuilt_table_reproduces_the_stored_demo_table(rebuilt, name):
    diffs = compare_table(rebuilt / f"{name}.csv", STORED / f"{name}.csv")
    assert not diffs, "\n".join(map(str, diffs))
