"""Leakage of fluid through membranes: which fluid particles are inside a closed triangulated cell surface.

Inside test: the generalized winding number (Jacobson, Kavan & Sorkine-Hornung 2013, ACM Trans. Graph. 32:33),

    w(p) = (1 / 4 pi) sum_triangles Omega_t(p),

Omega_t the signed solid angle of triangle t seen from p, by the formula of Van Oosterom & Strackee (1983), IEEE
Trans. Biomed. Eng. 30:125: with a, b, c the triangle's vertices relative to p,

    tan(Omega / 2) = a . (b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|).

For a closed, consistently (outward) oriented surface w = 1 inside and 0 outside, exactly up to rounding, however
concave the cell (a biconcave RBC is fine); points are inside when w > 1/2. Everything is vectorised over points
(and chunked to bound memory).

Leakage between two frames: outside -> inside and inside -> outside transitions of fluid particles
(:func:`leakage_counts`). The issue's normalised figure (:func:`normalised_leakage`): the number of particles that
crossed, divided by the number of fluid particles within one cell diameter of a membrane, per viscous time
L^2 rho / eta (L the box length); bar: <= 0.5 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CHUNK = 4096


def solid_angles(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed solid angle (sr) of every triangle seen from every point: shape (n_points, n_triangles).

    Van Oosterom & Strackee (1983): Omega = 2 atan2(a.(b x c), |a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|).
    Positive when the triangle (counter-clockwise vertex order) faces away from the point, i.e. for points inside an
    outward-oriented surface.
    """
    p = np.asarray(points, dtype=float)[:, None, :]
    tri = np.asarray(vertices, dtype=float)[np.asarray(triangles)]
    a = tri[None, :, 0, :] - p
    b = tri[None, :, 1, :] - p
    c = tri[None, :, 2, :] - p
    la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
    det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
    dot_ab = np.einsum("ijk,ijk->ij", a, b)
    dot_bc = np.einsum("ijk,ijk->ij", b, c)
    dot_ca = np.einsum("ijk,ijk->ij", c, a)
    denom = la * lb * lc + dot_ab * lc + dot_bc * la + dot_ca * lb
    return 2.0 * np.arctan2(det, denom)


def winding_number(points, vertices, triangles) -> np.ndarray:
    """Generalized winding number w(p) = sum Omega_t / (4 pi) of a triangulated surface at each point (n_points,)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.empty(len(points))
    for s in range(0, len(points), _CHUNK):
        out[s : s + _CHUNK] = solid_angles(points[s : s + _CHUNK], vertices, triangles).sum(axis=1) / (4.0 * np.pi)
    return out


def inside_closed_surface(points, vertices, triangles, *, box_um=None) -> np.ndarray:
    """Boolean mask: is each point inside the closed, outward-oriented triangulated surface (w > 1/2)?

    With ``box_um`` (cubic periodic box length, or a length-3 array), each point is first moved to its periodic image
    nearest to the surface's centroid, and the surface is assumed unwrapped (vertices contiguous in space), as a
    cell is after unwrapping its molecule.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    vertices = np.asarray(vertices, dtype=float)
    if box_um is not None:
        box = np.broadcast_to(np.asarray(box_um, dtype=float), (3,))
        centre = vertices.mean(axis=0)
        d = points - centre
        points = centre + d - box * np.round(d / box)
    # cheap rejection: only points within the surface's bounding sphere need the full test
    centre = vertices.mean(axis=0)
    radius = np.linalg.norm(vertices - centre, axis=1).max()
    near = np.linalg.norm(points - centre, axis=1) <= radius * (1.0 + 1e-9)
    inside = np.zeros(len(points), dtype=bool)
    if near.any():
        inside[near] = winding_number(points[near], vertices, triangles) > 0.5
    return inside


def inside_any_cell(points, cells, *, box_um=None) -> np.ndarray:
    """Index of the cell containing each point, -1 if none. ``cells`` is a sequence of (vertices, triangles)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    owner = np.full(len(points), -1, dtype=int)
    for i, (vertices, triangles) in enumerate(cells):
        owner[inside_closed_surface(points, vertices, triangles, box_um=box_um)] = i
    return owner


@dataclass(frozen=True)
class LeakageCounts:
    """Fluid particles that changed side between two frames."""

    outside_to_inside: int
    inside_to_outside: int
    n_inside_before: int
    n_outside_before: int

    @property
    def crossed(self) -> int:
        return self.outside_to_inside + self.inside_to_outside


def leakage_counts(owner_before, owner_after) -> LeakageCounts:
    """Compare per-particle cell ownership (:func:`inside_any_cell`, -1 = outside) of the same fluid particles in two
    frames (same order). A particle that moved straight from one cell into another counts in both directions."""
    before = np.asarray(owner_before)
    after = np.asarray(owner_after)
    if before.shape != after.shape:
        raise ValueError(f"frames hold different particle counts: {before.shape} vs {after.shape}")
    out_in = int(np.sum((before < 0) & (after >= 0)))
    in_out = int(np.sum((before >= 0) & (after < 0)))
    swapped = int(np.sum((before >= 0) & (after >= 0) & (before != after)))
    return LeakageCounts(out_in + swapped, in_out + swapped, int(np.sum(before >= 0)), int(np.sum(before < 0)))


def count_near_membranes(points, membrane_vertices, distance_um: float, *, box_um=None) -> int:
    """Number of points within ``distance_um`` of any membrane vertex (periodic minimum image with ``box_um``).
    Uses a k-d tree (scipy.spatial.cKDTree, periodic via ``boxsize``)."""
    from scipy.spatial import cKDTree

    points = np.atleast_2d(np.asarray(points, dtype=float))
    verts = np.atleast_2d(np.asarray(membrane_vertices, dtype=float))
    if box_um is not None:
        box = np.broadcast_to(np.asarray(box_um, dtype=float), (3,))
        points = np.mod(points, box)
        verts = np.mod(verts, box)
        tree = cKDTree(verts, boxsize=box)
    else:
        tree = cKDTree(verts)
    dist, _ = tree.query(points, k=1, distance_upper_bound=distance_um)
    return int(np.sum(np.isfinite(dist)))


def viscous_time_us(box_um: float, density_pg_per_um3: float, viscosity_pg_per_um_us: float) -> float:
    """Viscous time of the box, t_visc = L^2 rho / eta (issue 4's normalisation of leakage)."""
    return box_um**2 * density_pg_per_um3 / viscosity_pg_per_um_us


def normalised_leakage(crossed: int, n_near_membrane: int, elapsed_us: float, viscous_time: float) -> float:
    """Leakage per viscous time as a fraction of the fluid near membranes:

        leak = (crossed / n_near) * (t_visc / elapsed)

    (issue 4: fraction of the fluid within one cell diameter of a membrane that crossed it, per viscous time
    L^2 rho / eta; bar <= 0.005)."""
    if n_near_membrane <= 0 or elapsed_us <= 0:
        raise ValueError("normalised_leakage needs particles near membranes and a positive elapsed time")
    return crossed / n_near_membrane * viscous_time / elapsed_us
