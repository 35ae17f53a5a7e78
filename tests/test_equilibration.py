"""Equilibration from two starts, and the effect of the attraction, on the demo's equilibrium scene at phi 0.25
with the smooth attraction (``attraction.potential: gauss``, opt-in): the slow validations behind
benchmarks/equilibration.py (three runs of the demo's 2 tau_cell_motion each, on 2 ranks).

Measured (docs/scenes.md section 8): the attraction raises the contact number by 11 standard errors. The
registry corrugation is gone (1.2 kBT of 92), but within 1 tau_cell_motion the structure still remembers its start
(dispersed and rouleaux starts 19 standard errors apart in the contact number after 1 tau_cell_motion, 9.5 after
12: the gap closes as a power law of time, an aging gel), no rouleaux form beyond
what the packing's own relaxation gives without attraction (face to face 0.050 against 0.046), and at phi 0.25 in
a 20 um box every frame is one cluster with or without attraction. The tests that encode the target bars and fail
for those reasons are strict xfails: they turn into failures the day the physics or the protocol makes them pass.

The second group (``annealed``) checks the protocol that does forget the start, with the presets' Morse
attraction: each start first melts without attraction for 32 tau_cell_motion, then the attraction (2.5 kBT) is
switched on for 8 (``benchmarks/equilibration.py --anneal-tau``; measured 1.8 standard errors apart in the
contact number, docs/scenes.md section 8). It runs the benchmark's exact command on 1 rank (~50 min idle, 61 min
loaded), so the runs are those of the measurement."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "equilibration.py"
ARRESTED = ("arrested gel: a face-to-face contact binds by ~92 kBT and each cell holds ~7 contacts, so the "
            "structure keeps the memory of its start (19 sigma apart after 1 tau_cell_motion, still 9.5 sigma after "
            "12, the gap closing as a power law of time: an aging gel; docs/scenes.md section 8)")


@pytest.fixture(scope="module")
def measured(tmp_path_factory, plugin):
    out = tmp_path_factory.mktemp("equilibration")
    done = subprocess.run([sys.executable, str(BENCH), "--phi", "0.25", "--np", "2", "--potential", "gauss",
                           "--out", str(out)],
                          check=True, capture_output=True, text=True, timeout=3600)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_runs_use_the_smooth_attraction(measured):
    assert measured["potential"] == "gauss"
    for run in measured["runs"].values():
        assert run["cutoff_um"] > 1.2, run  # gauss contact distance (1.64 um), not the Morse cutoff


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
@pytest.mark.xfail(strict=True, reason="within 1 tau_cell_motion no rouleaux form beyond the packing's own "
                                       "relaxation: face to face 0.050 with attraction, 0.046 without (0.8 sigma)")
def test_the_attraction_raises_the_face_to_face_fraction(measured):
    f2f = measured["attraction"]["observables"]["face_to_face_fraction"]
    assert f2f["b"] > f2f["a"] and f2f["sigma"] > 5.0, f2f


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="at phi 0.25 in a 20 um box (2.5 cell diameters) every frame is one "
                                       "cluster of all 22 cells, with or without attraction")
def test_the_attraction_changes_the_cluster_sizes(measured):
    sizes = measured["attraction"]["observables"]["weight_average_cluster_size"]
    assert sizes["sigma"] > 5.0, sizes


@pytest.mark.slow
def test_no_vertex_enters_another_cell(measured):
    for run in measured["runs"].values():
        assert run["frames_checked"] >= 10 and run["vertices_inside_other_cells_max"] == 0, run


@pytest.mark.slow
def test_the_cells_moved(measured):
    for run in measured["runs"].values():
        assert run["rms_displacement_whole_run_um"] >= 0.5, run


ANNEAL_COMMAND = ("--phi", "0.25", "--np", "1", "--potential", "morse", "--tau", "16", "--continue-tau", "16",
                  "--anneal-tau", "8", "--only", "dispersed_eps0", "rouleaux_eps0")
"""The measured annealing protocol (docs/scenes.md section 8): 32 tau_cell_motion melt, then 8 at 2.5 kBT."""


@pytest.fixture(scope="module")
def annealed(tmp_path_factory, plugin):
    out = tmp_path_factory.mktemp("equilibration_annealed")
    done = subprocess.run([sys.executable, str(BENCH), *ANNEAL_COMMAND, "--out", str(out)],
                          check=True, capture_output=True, text=True, timeout=3 * 3600)
    lines = [json.loads(line) for line in done.stdout.strip().splitlines() if line.startswith("{")]
    return {line["benchmark"]: line for line in lines}


@pytest.mark.slow
def test_without_attraction_the_two_starts_meet(annealed):
    eq = annealed["equilibration_continued"]["equilibration_eps0"]
    for key in ("mean_contacts", "largest_cluster_fraction_mean"):
        assert eq["observables"][key]["sigma"] <= 2.0, eq["observables"][key]


@pytest.mark.slow
def test_melted_then_attracted_the_two_starts_reach_the_same_gel(annealed):
    line = annealed["equilibration_annealed"]
    assert line["anneal_tau"] == 8.0 and line["melt_tau"] == [16.0, 16.0]
    eq = line["equilibration_annealed"]
    for key in ("mean_contacts", "largest_cluster_fraction_mean"):
        assert eq["observables"][key]["sigma"] <= 2.0, eq["observables"][key]
    for run in line["runs"].values():  # the gel did form: the attraction raised the contacts of the melt
        assert run["mean_contacts"] > 3.5 and run["stationarity"]["mean_contacts"]["flagged"] is False, run
        assert run["vertices_inside_other_cells_max"] == 0, run


@pytest.mark.parametrize("box", ["5", "80"])
def test_a_box_out_of_range_is_refused_before_any_run(tmp_path, box):
    done = subprocess.run([sys.executable, str(BENCH), "--box-um", box, "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert f"--box-um: {float(box)} must be in [12, 50] um" in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()  # refused before any scene was composed
