"""The rendered snapshot of a scene's frame (rbcsed analyze snapshot): faces recovered from the mesh bonds, a PNG
of a demo-sized frame (38 cells x 162 vertices, the demo preset's cells, in its 20 um box) within the 10 s bound,
coloured by cluster (the largest in red).

Reference for the faces: a closed genus-0 triangulation of V vertices has 2V - 4 triangles (Euler's formula); the
convex hull of points on a sphere is one, so its faces must come back exactly from its edges.
"""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from cells import scene, template
from rbcsed.pipeline.analysis.snapshot import LARGEST_COLOUR, box_edges, triangles_from_bonds
from rbcsed.pipeline.analysis.universe import write_scene

L = 20.0
RENDER_BOUND_S = 10.0


def test_faces_from_bonds_are_the_mesh_triangles():
    x, tri = template(162)
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1), axis=0)
    found = triangles_from_bonds(edges, 162)
    assert found.shape == (2 * 162 - 4, 3)
    assert {tuple(t) for t in found} == {tuple(sorted(t)) for t in tri}
    assert triangles_from_bonds(edges[:-1], 162).shape[0] == 2 * 162 - 4 - 2  # one edge fewer: its two faces go
    assert len(box_edges((1, 2, 3))) == 12


def demo_frame(tmp_path):
    """38 cells in four rouleaux along z, of 10, 10, 9 and 9 cells, each closing through the periodic boundary in
    z; the columns are 10 um apart, 2.2 um rim to rim: four clusters."""
    centres, axes = [], []
    for (cx, cy), m in (((5, 5), 10), ((15, 5), 10), ((5, 15), 9), ((15, 15), 9)):
        for k in range(m):
            centres.append((cx, cy, 1.1 + k * L / m))
            axes.append((0.05 * k, 0.0, 1.0))
    pts, ids, _, bonds = scene(centres, axes)
    data, dcd = tmp_path / "topology.data", tmp_path / "traj.dcd"
    write_scene(data, dcd, np.array([np.mod(pts, L)] * 2), ids, (L, L, L), bonds=bonds)
    return data, dcd


def test_demo_sized_snapshot_within_the_time_bound(tmp_path):
    data, dcd = demo_frame(tmp_path)
    out = tmp_path / "snapshot.png"
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "rbcsed.cli", "analyze", "snapshot", str(data), str(dcd), "--out",
                          str(out), "--cutoff", "1.2", "--title", "test scene", "--json"],
                         capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - t0
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads(run.stdout)
    assert doc["n_cells"] == 38 and doc["n_triangles"] == 38 * (2 * 162 - 4) and doc["frame"] == 1
    assert doc["n_clusters"] == 4 and doc["largest_cluster_cells"] == 10
    assert doc["render_s"] < RENDER_BOUND_S and wall < 3 * RENDER_BOUND_S  # whole command incl. Python start-up
    import matplotlib.image as mpimg

    img = mpimg.imread(out)[:, :, :3]
    assert img.shape[0] >= 500 and img.shape[1] >= 500
    # shaded red (largest cluster): pixels of the red hue, darker or lighter, cover a visible part of the picture
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = (r > 0.25) & (g < 0.45 * r) & (b < 0.45 * r)
    assert 0.005 < red.mean() < 0.3
    assert LARGEST_COLOUR[0] > 0.8
    # the shading varies over the red cells (a flat fill would have one value)
    assert np.std(r[red]) > 0.03


def test_snapshot_errors_name_the_parameter(tmp_path):
    data, dcd = demo_frame(tmp_path)
    run = subprocess.run([sys.executable, "-m", "rbcsed.cli", "analyze", "snapshot", str(data), str(dcd), "--out",
                          str(tmp_path / "x.png"), "--frame", "5"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--frame" in run.stderr
    pts = np.zeros((4, 3))
    nobonds_data, nobonds_dcd = tmp_path / "n.data", tmp_path / "n.dcd"
    write_scene(nobonds_data, nobonds_dcd, pts + [[1, 1, 1], [1.1, 1, 1], [1, 1.1, 1], [1, 1, 1.1]], [1] * 4,
                (L, L, L))
    run = subprocess.run([sys.executable, "-m", "rbcsed.cli", "analyze", "snapshot", str(nobonds_data),
                          str(nobonds_dcd), "--out", str(tmp_path / "y.png")], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and "bonds" in run.stderr


@pytest.mark.parametrize("frame", [0, -1])
def test_render_frame_function(tmp_path, frame):
    from rbcsed.pipeline.analysis.snapshot import render_snapshot

    data, dcd = demo_frame(tmp_path)
    doc = render_snapshot(data, dcd, tmp_path / "s.png", frame=frame, cutoff_um=1.2, size_in=3, dpi=60)
    assert doc["frame"] == (0 if frame == 0 else 1) and (tmp_path / "s.png").stat().st_size > 5000
