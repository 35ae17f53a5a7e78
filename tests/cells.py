"""Constructed biconcave cells for the analysis tests: the Evans-Fung shape (Evans & Fung 1972; radius 3.91 um,
thickness 2.6 um at the rim, ~0.8 um at the centre) on a Fibonacci sphere, triangulated by the convex hull of the
sphere points, rotated so that its symmetry axis is ``axis`` and centred at ``centre``."""

import numpy as np
from scipy.spatial import ConvexHull

from rbcsed.components.mesh import evans_fung_map, fibonacci_sphere
from rbcsed.core.constants import EVANS_FUNG_R0_UM

RIM_THICKNESS_UM = 2.6  # about; the exact maximum of the template is template_extent()[2]


def template(nv=162):
    p = fibonacci_sphere(nv)
    return evans_fung_map(p, radius_um=EVANS_FUNG_R0_UM), ConvexHull(p).simplices.astype(np.int64)


def template_extent(nv=162):
    x, _ = template(nv)
    return x.max(axis=0) - x.min(axis=0)  # (diameter, diameter, thickness)


def rotation_to(axis):
    """A rotation matrix taking z onto the unit vector ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, a)
    c = float(z @ a)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def cell(centre, axis=(0, 0, 1), nv=162):
    x, tri = template(nv)
    return x @ rotation_to(axis).T + np.asarray(centre, float), tri


def scene(centres, axes, nv=162):
    """(points (N, 3), cell ids 1..C (N,), triangles (t, 3), bonds (m, 2)) of cells at ``centres`` with ``axes``."""
    pts, ids, tris = [], [], []
    for k, (c, a) in enumerate(zip(centres, axes)):
        x, tri = cell(c, a, nv)
        tris.append(tri + k * nv)
        pts.append(x)
        ids.append(np.full(nv, k + 1))
    tri = np.concatenate(tris)
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1), axis=0)
    return np.concatenate(pts), np.concatenate(ids), tri, edges
