"""Equilibration from two starts, and the effect of the attraction (issue 17, items 5 and 6), on the demo's
equilibrium scene at phi 0.25: the slow validations behind benchmarks/equilibration.py (three runs of one
tau_cell_motion each, ~2 min each on 2 idle cores)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "equilibration.py"


@pytest.fixture(scope="module")
def measured(tmp_path_factory, plugin):
    out = tmp_path_factory.mktemp("equilibration")
    done = subprocess.run([sys.executable, str(BENCH), "--phi", "0.25", "--np", "2", "--out", str(out)],
                          check=True, capture_output=True, text=True, timeout=3600)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_dispersed_and_rouleaux_starts_reach_the_same_structure(measured):
    eq = measured["equilibration"]
    for key in ("mean_contacts", "largest_cluster_fraction_mean"):
        assert eq["observables"][key]["sigma"] <= 2.0, eq["observables"][key]


@pytest.mark.slow
def test_the_attraction_changes_the_structure_by_more_than_5_standard_errors(measured):
    att = measured["attraction"]
    for key in ("mean_contacts", "face_to_face_fraction", "weight_average_cluster_size"):
        assert att["observables"][key]["sigma"] > 5.0, att["observables"][key]


@pytest.mark.slow
def test_the_cells_moved(measured):
    for run in measured["runs"].values():
        assert run["rms_displacement_whole_run_um"] >= 0.5, run
