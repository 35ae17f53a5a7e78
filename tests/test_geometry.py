"""The periodic box and the winding-number inside test (rbcsed.core.geometry).

References: the minimum image in an orthorhombic box is the shortest of the 27 images x + n L, n in {-1, 0, 1}^3,
of a separation wrapped into the box (brute force here; Allen & Tildesley 2017, Sec. 1.6.4); x = wrap(x) + n L with
n the image flags (exact arithmetic); a point is inside a sphere of radius R iff |x - c| < R (exact geometry; the
triangulated sphere, trimesh's icosphere, lies between 0.995 R and R, so points within 2 % of R are not judged).
"""

import itertools

import numpy as np
import pytest
import trimesh

from rbcsed.core.errors import ParameterError
from rbcsed.core.geometry import (
    PeriodicBox,
    image_flags,
    image_shift,
    inside_any_cell,
    inside_closed_surface,
    minimum_image,
    unwrap,
    winding_number,
    wrap,
)

EDGES = (3.0, 4.5, 7.25)  # a non-cubic box (um)
IMAGES = np.array(list(itertools.product((-1, 0, 1), repeat=3)), dtype=float)


def brute_force_minimum_image(d, edges):
    """The shortest of the 27 images of each separation, after wrapping it into [0, L)."""
    L = np.asarray(edges)
    base = d - L * np.floor(d / L)
    candidates = base[:, None, :] + IMAGES[None, :, :] * L  # (n, 27, 3)
    best = np.argmin(np.einsum("nki,nki->nk", candidates, candidates), axis=1)
    return candidates[np.arange(len(d)), best]


def test_minimum_image_is_the_shortest_of_the_27_images():
    rng = np.random.default_rng(11)
    L = np.array(EDGES)
    d = rng.uniform(-3.0, 3.0, (5000, 3)) * L  # separations spanning several boxes
    ref = brute_force_minimum_image(d, EDGES)
    box = PeriodicBox.from_edges(EDGES)
    for got in (minimum_image(d, EDGES), box.minimum_image(d), minimum_image(d, L)):
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert np.all(np.abs(box.minimum_image(d)) <= 0.5 * L + 1e-12)
    # the image shift is the integer number of box edges removed
    np.testing.assert_allclose(d - box.image_shift(d) * L, ref, rtol=0, atol=1e-12)
    assert box.image_shift(d).dtype == np.int64


def test_minimum_image_broadcasts_over_frames_with_their_own_box():
    rng = np.random.default_rng(12)
    boxes = np.array(EDGES) * rng.uniform(0.9, 1.1, (6, 1))  # (T, 3): the box changes from frame to frame
    d = rng.uniform(-10, 10, (6, 20, 3))
    got = minimum_image(d, boxes[:, None, :])
    for t in range(6):
        np.testing.assert_allclose(got[t], brute_force_minimum_image(d[t], boxes[t]), rtol=0, atol=1e-12)


def test_wrap_unwrap_round_trip_with_image_flags():
    rng = np.random.default_rng(13)
    box = PeriodicBox.from_edges(EDGES)
    L = box.lengths_um
    x = rng.uniform(-40.0, 40.0, (5000, 3))
    w, n = box.wrap(x), box.image_flags(x)
    assert np.all((w >= 0.0) & (w < L))
    assert n.dtype == np.int64
    np.testing.assert_array_equal(n, np.floor(x / L).astype(np.int64))
    np.testing.assert_allclose(box.unwrap(w, n), x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(unwrap(w, n, EDGES), x, rtol=0, atol=1e-12)
    ww, nn = box.wrap_with_image_flags(x)
    np.testing.assert_array_equal(nn, n)
    np.testing.assert_allclose(ww, w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(box.unwrap(ww, nn), x, rtol=0, atol=1e-12)
    # a wrapped position moved by whole boxes wraps back to itself, with the flags of the move
    m = rng.integers(-5, 6, x.shape)
    np.testing.assert_allclose(box.wrap(box.unwrap(w, m)), w, rtol=0, atol=1e-11)
    np.testing.assert_array_equal(box.image_flags(box.unwrap(w, m)), m)


def test_wrap_maps_the_rounding_edge_into_the_box_and_keeps_flags_consistent():
    # np.mod(-1e-17, 3.0) rounds up to 3.0 itself; wrap must give 0 (inside [0, L)) and flags that unwrap to x
    L = 3.0
    x = np.array([-1e-17, -0.0, 0.0, 3.0, -3.0, 2.9999999999999996, 6.0 - 1e-15])
    w, n = wrap(x, L), image_flags(x, L)
    assert np.all((w >= 0.0) & (w < L)), w
    np.testing.assert_allclose(unwrap(w, n, L), x, rtol=0, atol=1e-14)
    assert wrap(-1e-17, L) == 0.0 and image_flags(-1e-17, L) == 0


def test_periodic_box_constructors_and_refusals():
    assert PeriodicBox.cube(2.5).edges_um == (2.5, 2.5, 2.5)
    assert PeriodicBox.cube(2.5).volume_um3 == pytest.approx(15.625)
    box = PeriodicBox.from_edges(np.array(EDGES))
    assert box.edges_um == EDGES and isinstance(box.edges_um[0], float)
    assert box.volume_um3 == pytest.approx(3.0 * 4.5 * 7.25)
    assert PeriodicBox.of(box) is box
    assert PeriodicBox.of(4.0) == PeriodicBox.cube(4.0)
    assert PeriodicBox.of(list(EDGES)) == box
    for bad in ((1.0, 2.0), (1.0, -2.0, 3.0), (1.0, float("inf"), 3.0), (0.0, 1.0, 1.0)):
        with pytest.raises(ParameterError, match="box edges"):
            PeriodicBox.from_edges(bad)


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=3, radius=2.0)  # outward-oriented, faces within 0.995 R .. R
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64), 2.0


def _judged(r, radius):
    return np.abs(r - radius) > 0.02 * radius


def test_winding_number_of_a_triangulated_sphere(sphere):
    v, f, radius = sphere
    rng = np.random.default_rng(14)
    p = rng.uniform(-1.5 * radius, 1.5 * radius, (3000, 3))
    r = np.linalg.norm(p, axis=1)
    keep = _judged(r, radius)
    p, r = p[keep], r[keep]
    w = winding_number(p, v, f)
    np.testing.assert_allclose(w, (r < radius).astype(float), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(inside_closed_surface(p, v, f), r < radius)
    assert (r < radius).sum() > 300 and (r > radius).sum() > 300  # both sides tested


def test_inside_test_across_the_periodic_boundary(sphere):
    v, f, radius = sphere
    box = PeriodicBox.from_edges((6.0, 7.0, 8.0))
    centre = np.array([5.5, 0.3, 7.9])  # near a corner: the sphere (unwrapped) crosses three faces of the box
    rng = np.random.default_rng(15)
    p = rng.uniform(0.0, 1.0, (4000, 3)) * box.lengths_um
    r = np.linalg.norm(box.minimum_image(p - centre), axis=1)
    keep = _judged(r, radius)
    p, r = p[keep], r[keep]
    for b in (box, box.edges_um, box.lengths_um):
        np.testing.assert_array_equal(inside_closed_surface(p, v + centre, f, box_um=b), r < radius)
    assert (r < radius).sum() > 100
    # without the box the points on the far side of the boundary are outside
    assert inside_closed_surface(p, v + centre, f).sum() < (r < radius).sum()
    # two cells: each point's owner
    other = np.array([2.0, 3.5, 3.0])
    r2 = np.linalg.norm(box.minimum_image(p - other), axis=1)
    p2 = p[_judged(r2, radius)]
    r1 = np.linalg.norm(box.minimum_image(p2 - centre), axis=1)
    r2 = np.linalg.norm(box.minimum_image(p2 - other), axis=1)
    expected = np.where(r1 < radius, 0, np.where(r2 < radius, 1, -1))
    np.testing.assert_array_equal(inside_any_cell(p2, [(v + centre, f), (v + other, f)], box_um=box), expected)


def test_image_shift_matches_minimum_image():
    rng = np.random.default_rng(16)
    d = rng.uniform(-20, 20, (100, 3))
    np.testing.assert_array_equal(d - image_shift(d, EDGES) * np.array(EDGES), minimum_image(d, EDGES))
