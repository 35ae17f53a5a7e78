"""The Evans-Fung triangulation (rbcsed.components.mesh): closed, oriented, near-uniform, with the reference A and V.

Reference: Evans & Fung 1972 shape, integrated A = 134.1 um^2, V = 94.1 um^3 (project reference README).
A polyhedron inscribed in the smooth surface has slightly less area/volume, converging as O(l^2).
"""

import json

import numpy as np
import pytest

from rbcsed.cli import main
from rbcsed.components.mesh import biconcave_mesh, dihedrals, edges_of, enclosed_volume, fibonacci_sphere, surface_area
from rbcsed.core.constants import EVANS_FUNG_R0_UM
from rbcsed.core.errors import ParameterError

AREA_UM2 = 134.1
VOLUME_UM3 = 94.1


@pytest.fixture(scope="module")
def meshes():
    return {nv: biconcave_mesh(nv, radius_um=EVANS_FUNG_R0_UM) for nv in (100, 500, 3000)}


@pytest.mark.parametrize("nv", [100, 500, 3000])
def test_topology_closed_and_oriented(meshes, nv):
    m = meshes[nv]
    e, t, q = m.edges, m.triangles, m.dihedrals
    assert m.nv == nv
    assert len(t) == 2 * nv - 4 and len(e) == 3 * nv - 6  # closed genus-0 surface (Euler)
    # each directed edge appears exactly once: consistent orientation
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)
    assert len(q) == len(e)
    # the middle pair of each quadruple is an edge, the wings are distinct from it
    assert set(map(tuple, np.sort(q[:, 1:3], axis=1))) == set(map(tuple, e))
    assert np.all(q[:, 0] != q[:, 3])
    assert m.volume_um3 > 0  # outward orientation


@pytest.mark.parametrize("nv, tol", [(100, 0.1), (500, 0.025), (3000, 0.005)])
def test_area_volume_converge_to_evans_fung(meshes, nv, tol):
    m = meshes[nv]
    assert m.area_um2 == pytest.approx(AREA_UM2, rel=tol)
    assert m.volume_um3 == pytest.approx(VOLUME_UM3, rel=tol)
    assert m.area_um2 < AREA_UM2 * 1.001  # inscribed polyhedron


@pytest.mark.parametrize("nv", [100, 500, 3000])
def test_quality(meshes, nv):
    q = meshes[nv].quality()
    assert q.min_angle_deg > 35.0
    assert q.edge_cv < 0.12
    assert 0.7 < q.edge_min_over_mean and q.edge_max_over_mean < 1.4


def test_shape_dimensions(meshes):
    x = meshes[3000].vertices_um
    diameter = np.ptp(x[:, 0])
    assert diameter == pytest.approx(2 * 3.91, rel=0.01)  # 2 R0
    assert np.ptp(x[:, 2]) == pytest.approx(2.57, rel=0.03)  # max thickness (reference README)


def test_sphere_geometry_helpers():
    from scipy.spatial import ConvexHull

    p = fibonacci_sphere(2000)
    from rbcsed.components.mesh import orient_outward

    t = orient_outward(p, ConvexHull(p).simplices)
    assert surface_area(p, t) == pytest.approx(4 * np.pi, rel=2e-3)
    assert enclosed_volume(p, t) == pytest.approx(4 * np.pi / 3, rel=3e-3)
    assert len(dihedrals(t)) == len(edges_of(t))


@pytest.mark.parametrize("nv", [3, 10**6, 500.5])
def test_bad_vertex_count(nv):
    with pytest.raises(ParameterError):
        biconcave_mesh(nv, radius_um=EVANS_FUNG_R0_UM)


def test_cli_mesh(tmp_path, capsys):
    assert main(["mesh", "--nv", "200", "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nv"] == 200 and out["min_angle_deg"] > 35
    assert (tmp_path / "mesh.off").exists() and (tmp_path / "topology.npz").exists()
    assert main(["mesh", "--nv", "5", "--out", str(tmp_path)]) == 2
