"""Equilibration from two starts, and the effect of the attraction (issue 17, items 5 and 6), on the demo's
equilibrium scene at phi 0.25: the slow validations behind benchmarks/equilibration.py (three runs of one
tau_cell_motion each, 2-4 min each on 2 cores).

Measured (docs/scenes.md section 8): the attraction raises the contact number by 9 standard errors, but at
2.5 kBT a face-to-face contact binds by ~58 kBT, so contacts never break within a run: the structure remembers its
start (an arrested gel) and the two starts do not converge. The tests that encode the issue's bars and fail for that
reason are strict xfails: they turn into failures the day the physics or the protocol makes them pass."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "equilibration.py"
ARRESTED = ("arrested gel: at 2.5 kBT per vertex pair a face-to-face contact binds by ~58 kBT, no contact breaks "
            "within 1 tau_cell_motion, so the structure keeps the memory of its start (measured 37 sigma apart)")


@pytest.fixture(scope="module")
def measured(tmp_path_factory, plugin):
    out = tmp_path_factory.mktemp("equilibration")
    done = subprocess.run([sys.executable, str(BENCH), "--phi", "0.25", "--np", "2", "--out", str(out)],
                          check=True, capture_output=True, text=True, timeout=3600)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=ARRESTED)
def test_dispersed_and_rouleaux_starts_reach_the_same_structure(measured):
    eq = measured["equilibration"]
    for key in ("mean_contacts", "largest_cluster_fraction_mean"):
        assert eq["observables"][key]["sigma"] <= 2.0, eq["observables"][key]


@pytest.mark.slow
def test_the_attraction_raises_the_contact_number_by_more_than_5_standard_errors(measured):
    contacts = measured["attraction"]["observables"]["mean_contacts"]
    assert contacts["b"] > contacts["a"] and contacts["sigma"] > 5.0, contacts


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="no rouleaux form from a dispersed start within 1 tau_cell_motion (face to "
                                       "face 0.017 with attraction, 0.037 without), and at phi 0.25 in a 20 um box "
                                       "every frame is one cluster with or without attraction")
def test_the_attraction_changes_face_to_face_order_and_cluster_sizes(measured):
    att = measured["attraction"]["observables"]
    for key in ("face_to_face_fraction", "weight_average_cluster_size"):
        assert att[key]["sigma"] > 5.0, att[key]


@pytest.mark.slow
def test_the_cells_moved(measured):
    for run in measured["runs"].values():
        assert run["rms_displacement_whole_run_um"] >= 0.5, run
