"""Structural observables on constructed configurations with known answers (rbcsed.pipeline.analysis.structure, through
rbcsed.pipeline.analysis.percolation.wrapping and the Percolation analysis class).

References: the geometry of the constructions. Evans-Fung cells (tests/cells.py: diameter 7.79 um, rim thickness
2.57 um) stacked along their common axis 2.9 um apart leave a 0.33 um gap at the rim (< cutoff 1.2 um): one contact,
face to face. Laid flat side by side 8.1 um apart, their rims are 0.31 um apart: one contact, aligned axes, not
stacked. A disc standing on edge against the rim of a flat one: one contact, perpendicular axes.
"""

import numpy as np
import pytest

from cells import scene, template_extent
from rbcsed.pipeline.analysis.percolation import Percolation, wrapping
from rbcsed.pipeline.analysis.structure import (
    centres_and_axes,
    cluster_size_fractions,
    rms_displacement_series_um,
    unwrapped_centres,
    weight_average_cluster_size,
)
from rbcsed.pipeline.analysis.universe import open_scene, write_scene

L = 20.0
CUTOFF = 1.2
DIAMETER, _, THICKNESS = template_extent()


def observe(centres, axes, box=L):
    pts, ids, _, _ = scene(centres, axes)
    return wrapping(pts, ids, (box, box, box), CUTOFF)


def test_axis_is_the_smallest_gyration_eigenvector():
    rng = np.random.default_rng(4)
    axes = rng.normal(size=(5, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    centres = rng.uniform(0, 10, size=(5, 3))
    pts, ids, _, _ = scene(centres, axes)
    c, n, w = centres_and_axes(pts, ids - 1, 5)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", n, axes)), 1.0, atol=1e-6)
    np.testing.assert_allclose(c, centres, atol=0.05)  # the Fibonacci points are not exactly symmetric
    assert np.all(w[:, 0] < 0.2 * w[:, 1])  # a disc: thin direction clearly separated from the two in-plane ones


def test_two_cells_stacked_face_to_face():
    r = observe([(10, 10, 8.55), (10, 10, 8.55 + 2.9)], [(0, 0, 1), (0, 0, -1)])  # the sign of an axis is free
    assert r["n_contact_pairs"] == 1 and r["mean_contacts"] == pytest.approx(1.0)
    assert r["face_to_face_fraction"] == 1.0 and r["aligned_fraction"] == 1.0


def test_stacked_across_the_periodic_boundary():
    r = observe([(10, 10, 0.5), (10, 10, 0.5 - 2.9 + L)], [(0, 0, 1), (0, 0, 1)])
    assert r["n_contact_pairs"] == 1 and r["face_to_face_fraction"] == 1.0


def test_side_by_side_flat_is_aligned_but_not_face_to_face():
    r = observe([(6, 10, 10), (6 + 8.1, 10, 10)], [(0, 0, 1), (0, 0, 1)])
    assert r["n_contact_pairs"] == 1
    assert r["aligned_fraction"] == 1.0  # the axis-only criterion would call this a rouleau
    assert r["face_to_face_fraction"] == 0.0


def test_edge_on_against_a_rim_is_not_face_to_face():
    x = 6 + DIAMETER / 2 + THICKNESS / 2 + 0.3
    r = observe([(6, 10, 10), (x, 10, 10)], [(0, 0, 1), (1, 0, 0)])
    assert r["n_contact_pairs"] == 1
    assert r["aligned_fraction"] == 0.0 and r["face_to_face_fraction"] == 0.0


def test_no_contacts_and_mixed_fractions():
    far = observe([(5, 5, 5), (15, 15, 15)], [(0, 0, 1), (0, 0, 1)])
    assert far["mean_contacts"] == 0.0 and np.isnan(far["face_to_face_fraction"])
    # a rouleau of three (2 face-to-face pairs) + a flat neighbour of the bottom cell (1 aligned, not stacked)
    mixed = observe([(6, 10, 6), (6, 10, 8.9), (6, 10, 11.8), (6 + 8.1, 10, 6)], [(0, 0, 1)] * 4)
    assert mixed["n_contact_pairs"] == 3 and mixed["mean_contacts"] == pytest.approx(2 * 3 / 4)
    assert mixed["face_to_face_fraction"] == pytest.approx(2 / 3)
    assert mixed["cell_cluster"].tolist() == [0, 0, 0, 0]


def test_cluster_size_distribution():
    # a rouleau of three and a single cell: P(3) = 3/4, P(1) = 1/4, S_w = 3 x 3/4 + 1 x 1/4 = 2.5
    r = observe([(5, 5, 5), (5, 5, 7.9), (5, 5, 10.8), (15, 15, 15)], [(0, 0, 1)] * 4)
    f = cluster_size_fractions(r["cluster_sizes"], r["n_cells"])
    np.testing.assert_allclose(f, [0, 0.25, 0, 0.75, 0])
    assert weight_average_cluster_size(f) == pytest.approx(2.5)
    assert r["cell_cluster"].tolist() == [0, 0, 0, 1]


def test_rms_displacement_of_known_moves_across_the_boundary():
    c0 = np.array([[1.0, 1, 1], [5, 5, 5], [9, 9, 9], [3, 7, 2]])
    d = np.array([[2.0, 0, 0], [0, -3, 0], [0, 0, 4], [-1, 1, 1]])
    common = np.array([0.5, 0.5, -0.5])  # moves the box centre of mass: not a displacement of the cells
    t = np.linspace(0, 1, 6)[:, None, None]
    path = c0 + t * (d + common)
    wrapped = np.mod(path, 10.0)  # cells 0 and 1 cross the periodic boundary
    rel = d - d.mean(axis=0)
    expected = np.sqrt(np.mean(np.sum(rel**2, axis=1)))
    np.testing.assert_allclose(unwrapped_centres(wrapped, (10, 10, 10)), path, atol=1e-12)
    rms = rms_displacement_series_um(wrapped, (10, 10, 10))
    assert rms[0] == 0.0 and rms[-1] == pytest.approx(expected, rel=1e-12)
    assert rms[-1] != pytest.approx(np.sqrt(np.mean(np.sum((d + common) ** 2, axis=1))), rel=1e-3)


def test_percolation_class_reports_structure_and_displacement(tmp_path):
    """Two stacked cells and one far away; over 5 frames the far cell moves 3 um along x through the boundary:
    rms displacement relative to the box centre of mass = sqrt((1 + 1 + 4) / 3) = 1.414 um (the far cell moves
    3 um, the centre of mass 1 um: displacements -1, -1, +2)."""
    centres = np.array([(10, 10, 8.55), (10, 10, 11.45), (18.0, 4, 4)])
    axes = [(0, 0, 1)] * 3
    pts, ids, _, bonds = scene(centres, axes)
    frames = []
    for k in range(5):
        x = pts.copy()
        x[ids == 3, 0] += 3.0 * k / 4
        frames.append(np.mod(x, L))
    data, dcd = tmp_path / "s.data", tmp_path / "s.dcd"
    write_scene(data, dcd, np.array(frames), ids, (L, L, L), bonds=bonds)
    res = Percolation(open_scene(data, dcd), cutoff_um=CUTOFF).run().results
    np.testing.assert_allclose(res.mean_contacts, 2 / 3)
    np.testing.assert_allclose(res.face_to_face_fraction, 1.0)
    assert res.rms_displacement_um == pytest.approx(np.sqrt(2.0), rel=1e-4)  # DCD stores float32
    np.testing.assert_allclose(res.cluster_size_distribution, [1 / 3, 2 / 3, 0])
    st = res.stationarity
    assert not st["mean_contacts"]["flagged"] and st["mean_contacts"]["drift"] == 0.0


def test_structure_difference_in_standard_errors():
    from artifact_docs import percolation
    from rbcsed.pipeline.analysis.structure import structure_difference

    nan = float("nan")
    a = percolation(mean_contacts=1.0, mean_contacts_err=0.03, face_to_face_fraction=0.1,
                    face_to_face_fraction_err=0.02, weight_average_cluster_size=nan)
    b = percolation(mean_contacts=1.5, mean_contacts_err=0.04, face_to_face_fraction=0.1,
                    face_to_face_fraction_err=0.02, weight_average_cluster_size=nan)
    d = structure_difference(a, b)
    assert d["mean_contacts"]["difference"] == pytest.approx(0.5)
    assert d["mean_contacts"]["sigma"] == pytest.approx(0.5 / 0.05)  # errors 0.03 and 0.04 add to 0.05
    assert d["face_to_face_fraction"]["sigma"] == 0.0
    assert "weight_average_cluster_size" not in d  # not determined in either: not compared


def test_percolation_command_writes_structure_columns(tmp_path):
    import json
    import subprocess
    import sys

    import pandas as pd

    centres = [(10, 10, 8.55), (10, 10, 11.45), (18.0, 4, 4)]
    pts, ids, _, bonds = scene(centres, [(0, 0, 1)] * 3)
    data, dcd = tmp_path / "s.data", tmp_path / "s.dcd"
    write_scene(data, dcd, np.array([np.mod(pts, L)] * 4), ids, (L, L, L), bonds=bonds)
    csv = tmp_path / "frames.csv"
    run = subprocess.run([sys.executable, "-m", "rbcsed.cli", "analyze", "percolation", str(data), str(dcd),
                          "--cutoff", "1.2", "--per-frame", str(csv), "--json"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads(run.stdout)
    assert doc["mean_contacts"] == pytest.approx(2 / 3) and doc["face_to_face_fraction"] == 1.0
    assert doc["rms_displacement_um"] == pytest.approx(0.0, abs=1e-5) and doc["n_cells"] == 3
    assert doc["cluster_size_distribution"] == {"1": pytest.approx(1 / 3), "2": pytest.approx(2 / 3)}
    assert set(doc["stationarity"]) == {"p_percolating", "mean_contacts", "largest_cluster_fraction",
                                        "face_to_face_fraction"}
    frames = pd.read_csv(csv)
    assert frames["cluster_sizes"].tolist() == ["2 1"] * 4
    assert np.allclose(frames["mean_contacts"], 2 / 3) and "rms_displacement_um" in frames
