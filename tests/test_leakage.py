"""Point-in-closed-surface test (generalized winding number) and leakage counting, on meshes built here.

References: a point is inside a sphere/ellipsoid iff (x/a)^2 + (y/b)^2 + (z/c)^2 < 1 (exact geometry); the
winding number of a closed outward-oriented mesh is 1 inside and 0 outside (Jacobson et al. 2013).
"""

import numpy as np
import pytest

from rbcsed.components.coupling import (
    count_near_membranes,
    leakage_counts,
    normalised_leakage,
    viscous_time_us,
)
from rbcsed.core.geometry import inside_any_cell, inside_closed_surface, winding_number


def icosphere(subdivisions: int = 2):
    """Unit icosphere with outward (counter-clockwise seen from outside) triangles."""
    t = (1.0 + 5**0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = list(f)
    for _ in range(subdivisions):
        cache, new_faces = {}, []

        def mid(i, j, cache=cache):
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    return np.array(verts), np.array(faces)


def test_icosphere_is_outward_oriented():
    v, f = icosphere(1)
    tri = v[f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(np.einsum("ij,ij->i", normals, tri.mean(axis=1)) > 0)


def test_winding_number_is_one_inside_zero_outside():
    v, f = icosphere(2)
    w = winding_number(np.array([[0, 0, 0], [0.3, -0.2, 0.1], [2, 0, 0], [0, 0, -5]]), v, f)
    np.testing.assert_allclose(w, [1, 1, 0, 0], atol=1e-10)


def test_inside_matches_exact_ellipsoid():
    # an ellipsoid (axes 3, 2, 1 um, flattened like a cell) built by stretching the icosphere; the mesh is a
    # polyhedron inscribed in the ellipsoid, so compare with the exact test away from the surface (shell 3 %).
    v, f = icosphere(3)
    axes = np.array([3.0, 2.0, 1.0])
    verts = v * axes + np.array([10.0, 10.0, 10.0])
    rng = np.random.default_rng(7)
    pts = rng.uniform([6, 7, 8.5], [14, 13, 11.5], size=(6000, 3))
    r = np.sqrt((((pts - 10.0) / axes) ** 2).sum(axis=1))
    inside = inside_closed_surface(pts, verts, f)
    clear = np.abs(r - 1.0) > 0.03
    assert clear.sum() > 4500
    assert np.array_equal(inside[clear], r[clear] < 1.0)


def test_concave_surface_is_handled():
    # a non-convex closed mesh: an icosphere with a deep dimple pushed in along +z (biconcave-like); the dimple's
    # inner point is outside although it lies within the convex hull.
    v, f = icosphere(3)
    dimpled = v.copy()
    top = v[:, 2] > 0.5
    dimpled[top, 2] = 1.0 - 1.2 * (v[top, 2] - 0.5) * 2  # top cap folded down to z = -0.2 at the pole
    w = winding_number(np.array([[0, 0, 0.5], [0, 0, -0.5]]), dimpled, f)
    np.testing.assert_allclose(w, [0, 1], atol=1e-9)


def test_periodic_images():
    v, f = icosphere(2)
    verts = v + np.array([0.5, 5.0, 5.0])  # cell straddles x = 0 of a 10 um box (unwrapped vertices)
    pts = np.array([[9.8, 5.0, 5.0], [0.3, 5.0, 5.0], [5.0, 5.0, 5.0]])
    assert inside_closed_surface(pts, verts, f, box_um=10.0).tolist() == [True, True, False]


def test_leakage_counts_between_frames():
    v, f = icosphere(2)
    cells = [(v * 2 + 5, f), (v * 2 + 12, f)]
    before = np.array([[5, 5, 5], [0, 0, 0], [12, 12, 12], [20, 20, 20], [5.5, 5, 5]], float)
    after = np.array([[0, 0, 0], [5, 5, 5], [5, 5, 5], [20, 20, 20], [5.5, 5, 5]], float)
    counts = leakage_counts(inside_any_cell(before, cells), inside_any_cell(after, cells))
    # particle 0 left cell 0, particle 1 entered cell 0, particle 2 went from cell 1 into cell 0 (both ways)
    assert (counts.outside_to_inside, counts.inside_to_outside) == (2, 2)
    assert counts.n_inside_before == 3 and counts.n_outside_before == 2


def test_normalised_leakage_figure():
    # 3 of 600 near-membrane particles crossed in 50 us; box 20 um of plasma: t_visc = 400 * 1.0205 / 1.2 us
    t_visc = viscous_time_us(20.0, 1.0205, 1.2)
    assert t_visc == pytest.approx(340.1667, rel=1e-6)
    assert normalised_leakage(3, 600, 50.0, t_visc) == pytest.approx(3 / 600 * t_visc / 50.0)


def test_count_near_membranes_periodic():
    verts = np.array([[0.2, 5.0, 5.0]])
    pts = np.array([[9.9, 5.0, 5.0], [3.0, 5.0, 5.0], [0.2, 5.0, 7.9]])
    assert count_near_membranes(pts, verts, 1.0, box_um=10.0) == 1
    assert count_near_membranes(pts, verts, 3.0, box_um=10.0) == 3
