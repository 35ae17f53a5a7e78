"""Permeability of any frozen configuration of cells: ``rbcsed permeability frozen-cells``.

Input: closed triangulated cell surfaces (OBJ or PLY, um, one connected component per cell) in a periodic box
L_x x L_y x L_z. Vertices outside [0, L) are wrapped; a cell may cross the periodic boundary (each cell is made
whole by walking its edges with the minimum image, :func:`unwrap_cell`).

Checks, before any run (:func:`check_cells`; each refusal is a :class:`rbcsed.core.errors.ParameterError` naming the
cell and the reason): a cell surface must be closed and consistently oriented (every edge shared by exactly two
triangles, in opposite directions), have no degenerate triangle, be smaller than the box along every axis, and
not intersect itself; two cells must not intersect or contain one another. Intersections are found as edges that
cross a triangle they do not share a vertex with (two triangles in general position intersect exactly when an
edge of one crosses the other), the segment-triangle test of Moller & Trumbore (1997, J. Graph. Tools 2:21).

Measurement (:func:`measure`), with the scenes' bounce-back coupling (``rbcsed.components.fluid.coupling_parameters(...,
method="bounceback")``, docs/fluid.md "Bounce-back coupling"):

- the membrane vertices are frozen (not integrated, v = 0); the plugin's ``fix rbc/bounceback vertices frozen``
  reflects every fluid particle off the triangles, plus the coupling's thin WCA core and short-range friction
  (``pair rbc/noslip``);
- fluid on the scenes' simple cubic lattice (lattice constant adjusted so that an integer number of sites fits each
  side) minus the sites within ``BOUNCEBACK_LATTICE_GAP_PER_SPACING`` dx of a vertex, triangle centroid or edge
  midpoint (as ``rbcsed.pipeline.scene.compose.fluid_lattice(..., faces=True)``); the sites inside a cell
  (generalised winding number, :func:`rbcsed.core.geometry.inside_any_cell`) are cytoplasm, the others plasma; plasma
  and cytoplasm do not interact by SPH across the membrane;
- every plasma particle gets m g along the flow axis (``blocks/driving.lmp.j2`` mode uniform); the cytoplasm is not
  driven;
- Darcy (:func:`rbcsed.models.darcy.darcy_permeability_um2`): k = nu U / g with U = sum_plasma (m_i / rho_i) v_i / V_box
  the plasma's superficial velocity (its volume flux), sampled every few steps over the whole run; k and its error are
  the block average (:func:`rbcsed.core.stats.block_average`) of the last ``sample`` part of the series, and the
  half-drift test (:func:`rbcsed.core.stats.half_drift`) shows whether that part is stationary.

Run length: the Darcy time T_D = k / ((1 - phi) nu) and the pressure-diffusion time L^2 nu / (4 pi^2 c^2 k)
(:func:`rbcsed.validation.sphere_arrays.flow_relaxation_time_us`, :func:`rbcsed.validation.sphere_arrays.run_length_us`)
from a Kozeny-Carman estimate of k (:func:`kozeny_carman_estimate_um2`: k = (1 - phi)^3 / (5 S_v^2), S_v the
membrane area per box volume), with margins: T_D from 2 x that estimate, T_p from half of it.

``phi_mesh`` = sum of the cells' enclosed volumes / V_box; ``phi_hydrodynamic`` = 1 - V_plasma / V_box with V_plasma
= sum_plasma m_i / rho_i averaged over the sampling window (the volume the plasma actually fills: the mesh volume
plus the lattice gap at the membranes).
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rbcsed.core.constants import (
    BODY_TEMPERATURE_K,
    FLUID_PROBE_VELOCITY_UM_PER_US,
)
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.geometry import image_flags, inside_any_cell, inside_closed_surface, minimum_image, wrap
from rbcsed.pipeline.scene import layout

AXES = ("x", "y", "z")
MESH_SUFFIXES = (".obj", ".ply")
SPACING_RANGE_UM = (0.25, 2.0)
MIN_SITES_PER_SIDE = 8
MAX_SITES = 2_000_000
PLASMA_TYPE, CYTOPLASM_TYPE, MEMBRANE_TYPE = 1, 2, 3
DEFAULT_REYNOLDS = 5e-4
"""Particle Reynolds number k g 2a / nu^2 (Kozeny-Carman k, a the cells' volume radius) that sets the plasma's drive
g. At 0.05 (the sphere arrays' value) the drive was ~300x the demo scenes' gravity drive and, at phi 0.45, pushed
plasma through the membranes (52 leaks on the demo frame, k 0.56 of the reference; 23 leaks still at 0.005). At
5e-4 (acceleration 0.0016 um/us^2, ~3x the demo scenes' 0.00053) the phi 0.45 configurations run with no leak and no
collision at the scenes' timestep, and k does not change when the drive is lowered 3.3x (docs/fluid.md "Frozen
cells": the measured drive check)."""
SAMPLE_EVERY_STEPS = 10
DEGENERATE_AREA_UM2 = 1e-10
STATIONARY_DRIFT_REL = 0.005
"""The sampled k series counts as stationary when the half-drift test (rbcsed.core.stats.half_drift) does not flag it,
or when its halves differ by at most this fraction of k: the deterministic (Morris) fluid has almost no noise, so the
test flags the last 0.1 % of the start-up transient, far below the 10 % bar the command serves."""
WCA_STEPS_RULE = 0.25
"""Cap of dt c0 / sigma_WCA when the sound speed is raised: the coupling's WCA epsilon is rho c0^2 dx^3, so its core's
time scale is sigma / c0. The demo scenes run at dt c0 / sigma ~0.2 (c0 0.79 um/us, dt 0.051 us, sigma 0.2 um); the
free sound speed of the sphere arrays (c0 8.6 um/us, dt c0 / sigma 1.25) lost atoms on the demo's phi 0.45 frame."""


# --- geometry: cells in a periodic box ------------------------------------------------------------------------------

def check_box(box_um) -> np.ndarray:
    """The box lengths (3,) in um, each > 0 and finite.

    Parameters
    ----------
    box_um : array_like, shape (3,)
        Box lengths L_x, L_y, L_z (um).

    Returns
    -------
    numpy.ndarray, shape (3,)
        The lengths as floats (um).

    Raises
    ------
    ParameterError
        If ``box_um`` is not three values, or a length is not a finite number > 0.
    """
    b = list(np.atleast_1d(np.asarray(box_um, dtype=object)).ravel())
    if len(b) != 3:
        raise ParameterError("box", box_um, "must be three lengths LX LY LZ in um")
    return np.array([check_range(f"box L{ax}", v, 0.0, None, low_inclusive=False, unit="um")
                     for ax, v in zip(AXES, b)])


def check_axis(axis: str) -> str:
    """Check a flow axis name.

    Parameters
    ----------
    axis : str
        "x", "y" or "z".

    Returns
    -------
    str
        ``axis``.

    Raises
    ------
    ParameterError
        If ``axis`` is not x, y or z.
    """
    if axis not in AXES:
        raise ParameterError("axis", axis, f"must be one of {', '.join(AXES)}")
    return axis


def lattice_counts(box_um: np.ndarray, spacing_um: float) -> np.ndarray:
    """Sites per side n_i = round(L_i / dx), checked: >= ``MIN_SITES_PER_SIDE`` each, <= ``MAX_SITES`` in all.

    Parameters
    ----------
    box_um : numpy.ndarray, shape (3,)
        Box lengths (um).
    spacing_um : float
        Lattice spacing dx (um), in ``SPACING_RANGE_UM`` = [0.25, 2.0].

    Returns
    -------
    numpy.ndarray of int, shape (3,)
        Sites per side.

    Raises
    ------
    ParameterError
        If ``spacing_um`` is outside [0.25, 2.0] um, leaves fewer than ``MIN_SITES_PER_SIDE`` (8) sites on a side,
        or gives more than ``MAX_SITES`` (2,000,000) sites.
    """
    spacing_um = check_range("spacing_um", spacing_um, *SPACING_RANGE_UM, unit="um")
    n = np.maximum(1, np.round(box_um / spacing_um)).astype(int)
    if n.min() < MIN_SITES_PER_SIDE:
        raise ParameterError("spacing_um", spacing_um, f"must leave >= {MIN_SITES_PER_SIDE} sites per box side "
                                                       f"(box {box_um.tolist()} um gives {n.tolist()})")
    if int(np.prod(n)) > MAX_SITES:
        raise ParameterError("spacing_um", spacing_um, f"gives {int(np.prod(n))} lattice sites, more than "
                                                       f"{MAX_SITES} (choose a coarser spacing)")
    return n


def mesh_edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges of a triangulation and how many triangles share each.

    Parameters
    ----------
    triangles : array_like of int, shape (t, 3)
        Vertex indices of the triangles.

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray)
        The edges (e, 2), each row sorted (and the rows in lexicographic order), and the count of each (e,).
    """
    t = np.asarray(triangles)
    directed = np.vstack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    und = np.sort(directed, axis=1)
    edges, counts = np.unique(und, axis=0, return_counts=True)
    return edges, counts


def split_components(vertices: np.ndarray, triangles: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split a triangulation into its connected components (connected through shared vertices).

    One (vertices, triangles re-indexed from 0) per connected component. Vertices referenced by no triangle are
    refused.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
        Vertex positions (um).
    triangles : array_like of int, shape (t, 3)
        Vertex indices of the triangles.

    Returns
    -------
    list of tuple of (numpy.ndarray, numpy.ndarray)
        Per component: its vertices (in their original order) and its triangles indexing them.

    Raises
    ------
    ParameterError
        If ``triangles`` is not a non-empty (t, 3) array, an index is out of range, or a vertex is in no triangle.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise ParameterError("mesh", f"{t.shape} faces", "must hold triangles (faces of 3 vertices)")
    if t.min() < 0 or t.max() >= len(v):
        raise ParameterError("mesh", "a face index out of range", f"must index the {len(v)} vertices")
    used = np.zeros(len(v), bool)
    used[t.ravel()] = True
    if not used.all():
        raise ParameterError("mesh", f"{int(np.sum(~used))} vertices in no triangle",
                             "must be closed cell surfaces only (every vertex in a triangle)")
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(v), len(v)))
    n, label = connected_components(graph, directed=False)
    out = []
    tri_label = label[t[:, 0]]
    for c in range(n):
        idx = np.nonzero(label == c)[0]
        remap = np.full(len(v), -1, np.int64)
        remap[idx] = np.arange(len(idx))
        out.append((v[idx], remap[t[tri_label == c]]))
    return out


def unwrap_cell(vertices: np.ndarray, triangles: np.ndarray, box_um: np.ndarray) -> np.ndarray:
    """Make a cell whole across the periodic boundaries.

    Walk its edges breadth-first from vertex 0 and place each vertex at the minimum image of its parent's neighbour,
    i.e. at its parent plus the minimum-image edge vector (valid while every edge is shorter than half the box).

    Parameters
    ----------
    vertices : numpy.ndarray, shape (n, 3)
        Vertex positions (um), wrapped or not.
    triangles : numpy.ndarray of int, shape (t, 3)
        The cell's triangles (one connected surface).
    box_um : numpy.ndarray, shape (3,)
        Box lengths (um).

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        Unwrapped vertices (um), with the cell's centroid in [0, L).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    x = wrap(np.asarray(vertices, dtype=float), box_um)
    t = triangles
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(x), len(x))).tocsr()
    order, pred = breadth_first_order(graph, 0, directed=False, return_predecessors=True)
    u = x.copy()
    for i in order[1:]:
        p = pred[i]
        u[i] = u[p] + minimum_image(x[i] - x[p], box_um)
    return u - image_flags(u.mean(axis=0), box_um) * box_um  # the image whose centroid is in the box


@dataclass(frozen=True)
class FrozenCells:
    """Closed cell surfaces (unwrapped, outward oriented) in a periodic box."""

    box_um: np.ndarray
    cells: list = field(repr=False)  # [(vertices_um (nv, 3) unwrapped, triangles (nt, 3)), ...]

    @property
    def n_cells(self) -> int:
        return len(self.cells)

    @property
    def box_volume_um3(self) -> float:
        return float(np.prod(self.box_um))

    @property
    def cell_volumes_um3(self) -> np.ndarray:
        from rbcsed.components.mesh import enclosed_volume

        return np.array([enclosed_volume(v, t) for v, t in self.cells])

    @property
    def phi_mesh(self) -> float:
        """Sum of the enclosed volumes of the cells over the box volume."""
        return float(self.cell_volumes_um3.sum() / self.box_volume_um3)

    @property
    def area_um2(self) -> float:
        from rbcsed.components.mesh import surface_area

        return float(sum(surface_area(v, t) for v, t in self.cells))

    @property
    def mean_edge_um(self) -> float:
        lengths = []
        for v, t in self.cells:
            e, _ = mesh_edges(t)
            lengths.append(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1))
        return float(np.concatenate(lengths).mean())

    def all_vertices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All cells' vertices and triangles in one numbering.

        Returns
        -------
        tuple of (numpy.ndarray, numpy.ndarray, numpy.ndarray)
            Unwrapped vertices (N, 3) (um), the triangles (T, 3) indexing them, and the cell id of each vertex (N,).
        """
        verts, tris, ids, off = [], [], [], 0
        for i, (v, t) in enumerate(self.cells):
            verts.append(v)
            tris.append(t + off)
            ids.append(np.full(len(v), i))
            off += len(v)
        return np.vstack(verts), np.vstack(tris), np.concatenate(ids)


def _segment_hits_triangle(p0, p1, a, b, c, eps=1e-12) -> np.ndarray:
    """Does segment p0-p1 cross triangle abc (rows)? Moller & Trumbore (1997), vectorised; touching within
    ``eps`` (barycentric/parametric) does not count."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-14 * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) * np.linalg.norm(d, axis=1)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = p0 - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    w = np.einsum("ij,ij->i", d, qv) * inv
    s = np.einsum("ij,ij->i", e2, qv) * inv
    return ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (s > eps) & (s < 1 - eps)


def find_intersections(cells: FrozenCells, max_report: int = 1) -> list[tuple[int, int]]:
    """Edge-triangle crossings between or within cells (periodic minimum image).

    Pairs (cell of the edge, cell of the triangle) where an edge crosses a triangle it does not share a vertex with
    (segment-triangle test of Moller & Trumbore 1997, J. Graph. Tools 2:21; touching does not count). Same cell:
    self-intersection; different cells: overlap.

    Parameters
    ----------
    cells : FrozenCells
        The cells.
    max_report : int, default 1
        Stop when this many crossings are found.

    Returns
    -------
    list of tuple of (int, int)
        Up to ``max_report`` (cell of the edge, cell of the triangle) pairs; empty if no edge crosses a triangle.
    """
    from scipy.spatial import cKDTree

    x, tri, cid = cells.all_vertices()
    box = cells.box_um
    edges_list = []
    for _v, t in cells.cells:
        e, _ = mesh_edges(t)
        edges_list.append(e)
    off = np.cumsum([0] + [len(v) for v, _ in cells.cells])[:-1]
    edges = np.vstack([e + o for e, o in zip(edges_list, off)])
    tv = x[tri]
    centroid = tv.mean(axis=1)
    t_radius = np.linalg.norm(tv - centroid[:, None, :], axis=2).max()
    mid = 0.5 * (x[edges[:, 0]] + x[edges[:, 1]])
    e_half = 0.5 * np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1).max()
    t_tree = cKDTree(wrap(centroid, box), boxsize=box)
    e_tree = cKDTree(wrap(mid, box), boxsize=box)
    pairs = e_tree.query_ball_tree(t_tree, r=t_radius + e_half + 1e-9)
    ei = np.repeat(np.arange(len(edges)), [len(p) for p in pairs])
    ti = np.fromiter((j for p in pairs for j in p), dtype=np.int64, count=len(ei))
    share = np.zeros(len(ei), bool)
    for k in range(3):
        share |= (tri[ti, k] == edges[ei, 0]) | (tri[ti, k] == edges[ei, 1])
    ei, ti = ei[~share], ti[~share]
    found = []
    for s in range(0, len(ei), 200_000):
        e_s, t_s = ei[s:s + 200_000], ti[s:s + 200_000]
        p0, p1 = x[edges[e_s, 0]], x[edges[e_s, 1]]
        shift = minimum_image(centroid[t_s] - mid[e_s], box) - (centroid[t_s] - mid[e_s])
        a, b, c = (tv[t_s, k] + shift for k in range(3))
        hit = _segment_hits_triangle(p0, p1, a, b, c)
        for j in np.nonzero(hit)[0]:
            found.append((int(cid[edges[e_s[j], 0]]), int(cid[tri[t_s[j], 0]])))
            if len(found) >= max_report:
                return found
    return found


def check_cells(components: list[tuple[np.ndarray, np.ndarray]], box_um) -> FrozenCells:
    """Validate and assemble cells (module docstring).

    Each cell must be closed, oriented, non-degenerate, smaller than the box, with no self-intersection, and no two
    cells may overlap or nest; in detail: finite coordinates, every edge in exactly two triangles and in opposite
    directions, sphere topology (Euler characteristic V - E + F = 2), edges shorter than half the box (so that
    :func:`unwrap_cell` can make the cell whole), an extent below the box along every axis, every triangle area
    above ``DEGENERATE_AREA_UM2``, no edge crossing a triangle (:func:`find_intersections`), no cell inside
    another. Triangles of a cell oriented inward are flipped (outward).

    Parameters
    ----------
    components : list of tuple of (numpy.ndarray, numpy.ndarray)
        Per cell: vertices (n, 3) (um, wrapped or not) and triangles (t, 3) indexing them.
    box_um : array_like, shape (3,)
        Box lengths (um).

    Returns
    -------
    FrozenCells
        The cells, unwrapped (centroids in the box) and outward oriented.

    Raises
    ------
    ParameterError
        If the box is refused (:func:`check_box`), there is no cell, or a cell fails one of the checks above; the
        message names the cell(s) and the reason.
    """
    from rbcsed.components.mesh import enclosed_volume, triangle_areas

    box = check_box(box_um)
    if not components:
        raise ParameterError("mesh", "no triangles", "must hold at least one closed cell surface")
    cells = []
    for i, (v, t) in enumerate(components):
        if not np.all(np.isfinite(v)):
            raise ParameterError("mesh", f"cell {i}: non-finite vertex coordinates", "must be finite numbers in um")
        _, counts = mesh_edges(t)
        if np.any(counts != 2):
            n_open = int(np.sum(counts == 1))
            raise ParameterError("mesh", f"cell {i} is open" if n_open else f"cell {i} is non-manifold",
                                 f"every edge must be shared by exactly 2 triangles ({n_open} boundary edges, "
                                 f"{int(np.sum(counts > 2))} edges in > 2 triangles)")
        directed = np.vstack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        if len(np.unique(directed, axis=0)) != len(directed):
            raise ParameterError("mesh", f"cell {i} is not consistently oriented",
                                 "every edge must run in opposite directions in its two triangles")
        # Euler characteristic of a closed sphere-like surface: V - E + F = 2
        n_e = len(counts)
        if len(v) - n_e + len(t) != 2:
            raise ParameterError("mesh", f"cell {i} has Euler characteristic {len(v) - n_e + len(t)}",
                                 "must be 2 (a closed surface of sphere topology)")
        # minimum-image edges must be shorter than half the box (else the walk cannot make the cell whole)
        u = unwrap_cell(v, t, box)
        e, _ = mesh_edges(t)
        if np.any(np.abs(u[e[:, 0]] - u[e[:, 1]]) >= 0.5 * box):
            raise ParameterError("mesh", f"cell {i} has an edge longer than half the box",
                                 f"edges must be shorter than L/2 = {(0.5 * box).tolist()} um")
        extent = u.max(axis=0) - u.min(axis=0)
        if np.any(extent >= box):
            ax = AXES[int(np.argmax(extent / box))]
            raise ParameterError("mesh", f"cell {i} is larger than the box",
                                 f"its extent {extent.round(3).tolist()} um must be below the box "
                                 f"{box.tolist()} um along every axis ({ax})")
        areas = triangle_areas(u, t)
        if np.any(areas <= DEGENERATE_AREA_UM2):
            raise ParameterError("mesh", f"cell {i} has {int(np.sum(areas <= DEGENERATE_AREA_UM2))} degenerate "
                                         f"triangles", f"every triangle area must exceed {DEGENERATE_AREA_UM2} um^2")
        vol = enclosed_volume(u, t)
        if vol < 0:
            t = t[:, [0, 2, 1]]
        cells.append((u, np.ascontiguousarray(t, dtype=np.int64)))
    fc = FrozenCells(box_um=box, cells=cells)
    hits = find_intersections(fc)
    if hits:
        a, b = hits[0]
        if a == b:
            raise ParameterError("mesh", f"cell {a} is self-intersecting",
                                 "a cell surface must not cross itself (an edge crosses one of its triangles)")
        raise ParameterError("mesh", f"cells {min(a, b)} and {max(a, b)} overlap",
                             "cells must not intersect (an edge of one crosses a triangle of the other)")
    # nesting: a cell wholly inside another (no crossing) -- test one vertex of each against the others
    centres = np.array([v.mean(axis=0) for v, _ in cells])
    radii = np.array([np.linalg.norm(v - v.mean(axis=0), axis=1).max() for v, _ in cells])
    for i in range(len(cells)):
        d = np.linalg.norm(minimum_image(centres - centres[i], box), axis=1)
        for j in np.nonzero((d < radii + radii[i]) & (np.arange(len(cells)) != i))[0]:
            if inside_closed_surface(cells[i][0][:1], cells[j][0], cells[j][1], box_um=box)[0]:
                raise ParameterError("mesh", f"cell {i} lies inside cell {j}",
                                     "cells must not overlap (one is enclosed by the other)")
    return fc


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of an OBJ or PLY file.

    Read with trimesh (no processing: vertices are neither merged nor reordered).

    Parameters
    ----------
    path : str or pathlib.Path
        The mesh file, suffix ``.obj`` or ``.ply`` (any case).

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray)
        Vertices (n, 3) (um) and triangles (t, 3) (int64 vertex indices).

    Raises
    ------
    ParameterError
        If the suffix is neither OBJ nor PLY, trimesh cannot read the file as a triangle mesh, or it holds no
        vertices or no faces.
    InputError
        If the file does not exist, is not a readable regular file, or is empty
        (:func:`rbcsed.core.inputs.existing_file`).
    """
    from rbcsed.core.inputs import existing_file

    p = existing_file(path, "mesh file")
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ParameterError("MESH", str(p), f"must be a {' or '.join(s[1:].upper() for s in MESH_SUFFIXES)} file "
                                             f"(suffix {', '.join(MESH_SUFFIXES)})")
    import trimesh

    try:
        m = trimesh.load(str(p), file_type=p.suffix.lower()[1:], force="mesh", process=False, maintain_order=True)
    except Exception as exc:  # noqa: BLE001 (any parser failure is one line naming the file)
        raise ParameterError(
            "MESH", str(p), f"must be a readable {p.suffix[1:].upper()} triangle mesh "
            f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    v = np.asarray(getattr(m, "vertices", np.zeros((0, 3))), dtype=float)
    f = np.asarray(getattr(m, "faces", np.zeros((0, 3))), dtype=np.int64)
    if len(v) == 0 or len(f) == 0:
        raise ParameterError("MESH", str(p), "must hold vertices and triangular faces")
    return v, f


def read_cells(path, box_um) -> FrozenCells:
    """Read and check a MESH file (module docstring).

    Each connected component of the mesh (:func:`split_components`) is one cell, checked by :func:`check_cells`.

    Parameters
    ----------
    path : str or pathlib.Path
        The OBJ or PLY file (um).
    box_um : array_like, shape (3,)
        Box lengths (um).

    Returns
    -------
    FrozenCells
        The checked cells.

    Raises
    ------
    ParameterError
        If the box, the file (:func:`read_mesh`, including its :class:`rbcsed.core.inputs.InputError`) or a cell
        (:func:`split_components`, :func:`check_cells`) is refused.
    """
    box = check_box(box_um)
    v, f = read_mesh(path)
    return check_cells(split_components(v, f), box)


def write_cells(path, cells: FrozenCells) -> Path:
    """Write the cells (wrapped into [0, L), one component per cell) as PLY or OBJ, by the suffix of ``path``.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write, suffix ``.obj`` or ``.ply``; its folder is created.
    cells : FrozenCells
        The cells.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ParameterError
        If the suffix is neither ``.obj`` nor ``.ply``.
    """
    import trimesh

    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ParameterError("out", str(path), f"must end in {' or '.join(MESH_SUFFIXES)}")
    x, tri, _ = cells.all_vertices()
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.Trimesh(vertices=wrap(x, cells.box_um), faces=tri, process=False).export(str(path))
    return path


# --- fluid ---------------------------------------------------------------------------------------------------------

def kozeny_carman_estimate_um2(phi: float, area_um2: float, box_volume_um3: float) -> float:
    """Kozeny-Carman estimate k ~ (1 - phi)^3 / (5 S_v^2) of the permeability.

    S_v = wetted area per total volume (Carman 1937, Kozeny constant 5): only to size the drive and the run length.

    Parameters
    ----------
    phi : float
        Solid volume fraction.
    area_um2 : float
        Wetted (membrane) area (um^2).
    box_volume_um3 : float
        Total (box) volume (um^3).

    Returns
    -------
    float
        k (um^2).
    """
    s_v = area_um2 / box_volume_um3
    return (1.0 - phi) ** 3 / (5.0 * s_v * s_v)


def fluid_sites(cells: FrozenCells, n_sites: np.ndarray, exclusion_um: float) -> tuple[np.ndarray, np.ndarray]:
    """Fluid lattice sites around the cells, and which of them lie inside a cell.

    Lattice sites ((i + 1/2) a_x, ...) with a_i = L_i / n_i, minus those within ``exclusion_um`` of a vertex,
    triangle centroid or edge midpoint (``rbcsed.pipeline.scene.compose.fluid_lattice`` with faces; periodic
    distances). Inside a cell: generalised winding number (:func:`rbcsed.core.geometry.inside_any_cell`).

    Parameters
    ----------
    cells : FrozenCells
        The cells.
    n_sites : numpy.ndarray of int, shape (3,)
        Sites per side (:func:`lattice_counts`).
    exclusion_um : float
        Exclusion distance (um).

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray)
        The sites (N, 3) (um) and a bool mask (N,), True inside a cell (cytoplasm).
    """
    from scipy.spatial import cKDTree

    box = cells.box_um
    a = box / n_sites
    g = [(np.arange(n) + 0.5) * ai for n, ai in zip(n_sites, a)]
    sites = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = []
    for v, t in cells.cells:
        tv = v[t]
        pts += [v, tv.mean(axis=1), 0.5 * (tv[:, 0] + tv[:, 1]), 0.5 * (tv[:, 1] + tv[:, 2]),
                0.5 * (tv[:, 2] + tv[:, 0])]
    tree = cKDTree(wrap(np.vstack(pts), box), boxsize=box)
    d, _ = tree.query(sites, k=1)
    sites = sites[d > exclusion_um]
    inside = inside_any_cell(sites, cells.cells, box_um=box) >= 0
    return sites, inside


@dataclass(frozen=True)
class FrozenCellsResult:
    k_um2: float
    k_err_um2: float
    phi_mesh: float
    phi_hydrodynamic: float
    n_cells: int
    spacing_um: float
    wall_s: float
    axis: str
    phi_lattice: float
    k_drift_rel: float
    k_drift_sigma: float
    stationary: bool
    n_samples: int
    settle_time_us: float
    run_us: float
    steps: int
    dt_us: float
    acceleration_um_per_us2: float
    reynolds: float
    k_estimate_um2: float
    n_plasma: int
    n_cytoplasm: int
    leak_plasma_in: int
    leak_cytoplasm_out: int
    collisions_per_step: float
    k_series_um2: list = field(repr=False, default_factory=list)
    times_us: list = field(repr=False, default_factory=list)

    def to_json(self, series: bool = False) -> dict:
        """The result as a dict ready for :func:`json.dump` (the one serialiser name of the package).

        Parameters
        ----------
        series : bool
            Also the k series and its times.

        Returns
        -------
        dict
            One entry per field (without the two series unless ``series``).
        """
        d = dict(self.__dict__)
        if not series:
            d.pop("k_series_um2")
            d.pop("times_us")
        return d


INPUT_TITLE = "permeability of frozen cells (rbcsed.validation.frozen_cells), bounce-back coupling of the scenes"
"""The title line of a frozen-cell run's input."""
INPUT_TAIL = """variable        vol_atom atom mass/c_rho_atom
variable        vol_v atom mass/c_rho_atom*v{axis}
compute         flux plasma reduce sum v_vol_v
compute         vplasma plasma reduce sum v_vol_atom
variable        u_sup equal c_flux/vol
variable        v_plasma equal c_vplasma
thermo_style    custom step time v_u_sup v_v_plasma f_rbc_bounceback[2] f_rbc_bounceback[7]
thermo          {thermo}
thermo_modify   norm no flush yes
fix             flux_series all ave/time {every} 1 {every} v_u_sup v_v_plasma file flux.dat
run             {steps}
write_dump      fluid custom final.dump id type x y z modify sort id
"""
"""A frozen-cell run's plasma flux and volume, thermo and run, after the shared head
``lammps_inputs/frozen_membranes.lmp.j2``."""


def prepare(cells: FrozenCells, *, spacing_um: float, axis: str = "z", reynolds: float, relax_times: float = 10.0,
            sample_times: float = 2.0, dt_cap_us: float) -> dict:
    """Everything a run needs (fluid and coupling parameters, sites, drive, step counts), checked before any run.

    The drive g gives the particle Reynolds number ``reynolds`` with the Kozeny-Carman estimate of k
    (:func:`kozeny_carman_estimate_um2`) and the cells' volume radius a: g = Re nu^2 / (k 2a). The timestep is
    capped at ``dt_cap_us`` and at the coupling friction's stability limit; the sound speed is raised as in
    :func:`rbcsed.validation.sphere_arrays.setup_run` but at most to dt c0 / sigma_WCA = ``WCA_STEPS_RULE``. The run
    length is :func:`rbcsed.validation.sphere_arrays.run_length_us` of T_D from 2 x the estimate and T_p from half of
    it (module docstring), with at least 100 samples.

    Parameters
    ----------
    cells : FrozenCells
        The cells.
    spacing_um : float
        Fluid lattice spacing dx (um), in [0.25, 2.0]; adjusted so that an integer number of sites fits each side.
    axis : str, default "z"
        Flow direction: "x", "y" or "z".
    reynolds : float
        Particle Reynolds number of the drive (e.g. :data:`DEFAULT_REYNOLDS`, 5e-4), in (0, 1].
    relax_times : float, default 10.0
        Darcy times of relaxation (:func:`rbcsed.validation.sphere_arrays.run_length_us`), > 0.
    sample_times : float, default 2.0
        Sampling time in units of the larger relaxation time, > 0.
    dt_cap_us : float
        Largest timestep (us), > 0; e.g. the scenes' ``rbcsed.core.constants.SCENE_DT_US`` (0.0504 us), so that
        the coupling runs at the scenes' step.

    Returns
    -------
    dict
        ``fluid`` (FluidParameters), ``coupling`` (the bounce-back coupling parameters), ``n_sites`` (sites per
        side), ``spacing_um`` (the lattice's own spacing, um), ``acceleration`` (g, um/us^2), ``k_estimate_um2``,
        ``a_cell_um``, ``every`` (steps per sample), ``n_sample`` (samples of the sampling window), ``steps``,
        ``axis``, ``edge_um`` (mean membrane edge) and ``exclusion_um`` (lattice gap at the membranes).

    Raises
    ------
    ParameterError
        If ``axis``, ``reynolds``, ``spacing_um`` (:func:`lattice_counts`), ``dt_cap_us``, ``relax_times`` or
        ``sample_times`` is refused, phi_mesh >= 0.9, or the fluid or coupling parameters are refused.
    """
    from rbcsed.components.fluid import (
    BODY_PLASMA,
        BOUNCEBACK_LATTICE_GAP_PER_SPACING,
        MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS,
        coupling_friction_rates_per_us,
        coupling_parameters,
        plasma,
    )
    from rbcsed.validation.sphere_arrays import run_length_us

    axis = check_axis(axis)
    reynolds = check_range("reynolds", reynolds, 0.0, 1.0, low_inclusive=False)
    n_sites = lattice_counts(cells.box_um, spacing_um)
    dx = float(np.prod(cells.box_um / n_sites) ** (1.0 / 3.0))  # the lattice's own spacing (volume per site)
    phi = cells.phi_mesh
    if not phi < 0.9:
        raise ParameterError("mesh", f"phi_mesh {phi:.3f}", "must leave room for the plasma (phi_mesh < 0.9)")
    k_est = kozeny_carman_estimate_um2(phi, cells.area_um2, cells.box_volume_um3)
    a_cell = float((3.0 * cells.cell_volumes_um3.mean() / (4.0 * math.pi)) ** (1.0 / 3.0))
    probe = plasma("morris", spacing_um=dx, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA)
    nu = probe.kinematic_viscosity_um2_per_us
    g = reynolds * nu**2 / (k_est * 2.0 * a_cell)
    v_pore = 5.0 * k_est * g / (nu * (1.0 - phi))
    edge = cells.mean_edge_um
    kw = dict(spacing_um=dx, max_velocity_um_per_us=v_pore, length_scale_um=a_cell, body_acceleration_um_per_us2=g)
    # the coupling friction's stability limit on the fluid (frozen vertices: only the fluid's rate matters)
    dt_cap_us = check_range("dt_cap_us", dt_cap_us, 0.0, None, low_inclusive=False, unit="us")
    fluid = plasma("morris", membrane_dt_guard_us=dt_cap_us, **BODY_PLASMA, **kw)
    coupling = coupling_parameters(fluid, fluid_types=f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}",
                                   membrane_types=str(MEMBRANE_TYPE), membrane_edge_um=edge, method="bounceback",
                                   bounceback_group="fluid", separate_fluids=f"{PLASMA_TYPE} {CYTOPLASM_TYPE}")
    rate = coupling_friction_rates_per_us(coupling, fluid, membrane_edge_um=edge, vertex_mass_pg=1.0)["fluid"]
    from rbcsed.components.fluid import COUPLING_STABILITY_FRACTION

    guard = min(dt_cap_us, COUPLING_STABILITY_FRACTION * 2.0 / rate if rate > 0 else math.inf)
    fluid = plasma("morris", membrane_dt_guard_us=guard, **BODY_PLASMA, **kw)
    # sound speed: raised (as rbcsed.validation.sphere_arrays.setup_run) to shorten the pressure transient, but only
    # until the CFL limit meets the other limits and the WCA core stays resolved: its epsilon is rho c^2 dx^3 (the
    # fluid's pressure scale), so its time scale is sigma / c, and dt c / sigma <= WCA_STEPS_RULE
    others = min(v for k, v in fluid.dt_limits_us.items() if k != "cfl")
    c_free = 0.25 * fluid.smoothing_length_um / MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS / others * (1.0 - 1e-9)
    c_free = min(c_free, WCA_STEPS_RULE * coupling.wca_sigma_um / others)
    if c_free > fluid.sound_speed_um_per_us:
        fluid = plasma("morris", membrane_dt_guard_us=guard, sound_speed_um_per_us=c_free,
                       **BODY_PLASMA, **kw)
    coupling = coupling_parameters(fluid, fluid_types=f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}",
                                   membrane_types=str(MEMBRANE_TYPE), membrane_edge_um=edge, method="bounceback",
                                   bounceback_group="fluid", separate_fluids=f"{PLASMA_TYPE} {CYTOPLASM_TYPE}")
    t_darcy = 2.0 * k_est / ((1.0 - phi) * nu)
    L = float(cells.box_um.max())
    t_pressure = L**2 * nu / (4.0 * math.pi**2 * fluid.sound_speed_um_per_us**2 * 0.5 * k_est)
    relax_us, sample_us = run_length_us(t_darcy, t_pressure, relax_times, sample_times)
    every = SAMPLE_EVERY_STEPS
    n_sample = max(100, int(round(sample_us / fluid.dt_us / every)))
    n_relax = int(math.ceil(relax_us / fluid.dt_us / every))
    return {"fluid": fluid, "coupling": coupling, "n_sites": n_sites, "spacing_um": dx, "acceleration": g,
            "k_estimate_um2": k_est, "a_cell_um": a_cell, "every": every, "n_sample": n_sample,
            "steps": (n_relax + n_sample) * every, "axis": axis, "edge_um": edge,
            "exclusion_um": BOUNCEBACK_LATTICE_GAP_PER_SPACING * dx}


def write_data(path, cells: FrozenCells, sites: np.ndarray, inside: np.ndarray, fluid) -> Path:
    """Write the ``atom_style hybrid sph molecular`` data file of a frozen-cell run.

    Fluid (1 plasma, 2 cytoplasm) first, then the vertices (type 3, molecule = cell + 1, image flags of the
    unwrapped cells) with the triangles as angles; the vertex mass is 1 pg (the vertices are frozen).

    Parameters
    ----------
    path : str or pathlib.Path
        The data file to write.
    cells : FrozenCells
        The cells.
    sites : numpy.ndarray, shape (N, 3)
        Fluid positions (um).
    inside : numpy.ndarray of bool, shape (N,)
        True for the cytoplasm sites.
    fluid : FluidParameters
        The fluid (particle mass, density).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from rbcsed.lammps.datafile import LammpsData, Topology

    x, tri, cid = cells.all_vertices()
    box = cells.box_um
    nf = len(sites)
    xw = wrap(x, box)
    img = image_flags(x, box)
    data = LammpsData(
        box=np.column_stack([np.zeros(3), box]), positions=np.vstack([sites, xw]),
        types=np.concatenate([np.where(inside, CYTOPLASM_TYPE, PLASMA_TYPE), np.full(len(x), MEMBRANE_TYPE)]),
        masses=np.array([fluid.particle_mass_pg, fluid.particle_mass_pg, 1.0]), atom_style="hybrid sph molecular",
        molecule_ids=np.concatenate([np.zeros(nf, int), cid + 1]),
        image=np.vstack([np.zeros((nf, 3), int), img]), sph_rho=fluid.density_pg_per_um3, sph_cv=1.0,
        angles=Topology(tri + nf, 1),
        title=f"rbcsed frozen cells: {cells.n_cells} cells, 1 plasma, 2 cytoplasm, 3 frozen membrane vertices")
    return data.write(path)


def render_input(plan: dict) -> str:
    """The LAMMPS input of a frozen-cell run: ``lammps_inputs/frozen_membranes.lmp.j2`` (fluid, coupling and driving
    blocks) followed by :data:`INPUT_TAIL`.

    The coupling's bounce-back fix is rendered with ``vertices frozen``; the plasma is driven along ``plan["axis"]``
    (mode uniform, the membrane the solid group).

    Parameters
    ----------
    plan : dict
        The run plan of :func:`prepare`.

    Returns
    -------
    str
        The input script.

    Raises
    ------
    PluginNotBuilt
        If the rbcsed LAMMPS plugin is missing or stale (:func:`rbcsed.plugin.ensure_plugin`).
    """
    from rbcsed.lammps.render import render
    from rbcsed.plugin import ensure_plugin

    fluid, coupling = plan["fluid"], plan["coupling"]
    fluid_block = render("blocks/fluid.lmp.j2", fluid=fluid.template_params(), fluid_group="fluid",
                         fluid_types=f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}", pair_hybrid=True)
    cp = coupling.template_params()
    cp["bounceback_vertices"] = "frozen"
    coupling_block = render("blocks/coupling.lmp.j2", coupling=cp)
    drive = {"mode": "uniform", "acceleration_um_per_us2": plan["acceleration"], "direction": plan["axis"]}
    drive_block = render("blocks/driving.lmp.j2", drive=drive, fluid_group="plasma", solid_group="membrane")
    tail = INPUT_TAIL.format(axis=plan["axis"], thermo=max(1, plan["steps"] // 10), every=plan["every"],
                             steps=plan["steps"])
    return render("frozen_membranes.lmp.j2", title=INPUT_TITLE, data_file="cells.data", plugin=ensure_plugin(),
                  plasma=PLASMA_TYPE, cyto=CYTOPLASM_TYPE, memb=MEMBRANE_TYPE, fluid_style=fluid.pair_style_args,
                  coupling_style=coupling.pair_style_args, fluid_block=fluid_block, coupling_block=coupling_block,
                  bounceback_fix="", drive_block=drive_block, skin=0.3 * fluid.spacing_um,
                  comm_cutoff=fluid.smoothing_length_um + 1.0, body=tail)


def measure(cells: FrozenCells, *, spacing_um: float, axis: str = "z", reynolds: float, relax_times: float = 10.0,
            sample_times: float = 2.0, dt_cap_us: float, np_ranks: int = 1, workdir: str | Path | None = None,
            timeout_s: float = 7200) -> FrozenCellsResult:
    """Freeze ``cells``, fill plasma and cytoplasm, drive the plasma along ``axis`` and measure k (module docstring).

    ``relax_times`` / ``sample_times``: of :func:`rbcsed.validation.sphere_arrays.run_length_us`. Darcy's
    k = nu U / g (:func:`rbcsed.models.darcy.darcy_permeability_um2`) of the plasma's superficial velocity U, block
    averaged over the last samples; leaks are counted on the final frame (winding number).

    Parameters
    ----------
    cells : FrozenCells
        The cells.
    spacing_um : float
        Fluid lattice spacing dx (um), in [0.25, 2.0].
    axis : str, default "z"
        Flow direction: "x", "y" or "z".
    reynolds : float
        Particle Reynolds number of the drive (e.g. :data:`DEFAULT_REYNOLDS`, 5e-4), in (0, 1].
    relax_times : float, default 10.0
        Darcy times of relaxation, > 0.
    sample_times : float, default 2.0
        Sampling time in units of the larger relaxation time, > 0.
    dt_cap_us : float
        Largest timestep (us), > 0 (e.g. the scenes' ``rbcsed.core.constants.SCENE_DT_US``).
    np_ranks : int, default 1
        MPI ranks.
    workdir : str or pathlib.Path, optional
        Folder kept with the run's files; default a temporary folder.
    timeout_s : float, default 7200
        Wall-time limit of the LAMMPS run (s).

    Returns
    -------
    FrozenCellsResult
        k and its block-averaged standard error (um^2), phi_mesh, phi_hydrodynamic and phi_lattice, the half-drift
        test (relative drift, its sigma, ``stationary``), the settling time (within 1 % of k) and run time (us),
        the steps, timestep (us) and drive (um/us^2), the particle Reynolds number of the measured flow, the
        Kozeny-Carman estimate, the plasma and cytoplasm counts, the leaks at the end (plasma inside a cell,
        cytoplasm outside every cell), the fix's bounces per step, the wall time (s) and the k series with its times.

    Raises
    ------
    ParameterError
        If :func:`prepare` refuses a parameter or the lattice leaves no plasma site.
    PluginNotBuilt
        If the rbcsed LAMMPS plugin is missing or stale.
    SimulationFailed
        If LAMMPS exits with an error (:func:`rbcsed.lammps.run.run_lammps`).
    InputError
        If the flux series is missing or malformed (:func:`rbcsed.core.inputs.read_ave_time`).
    """
    from rbcsed.core.inputs import read_ave_time
    from rbcsed.core.stats import block_average, half_drift
    from rbcsed.lammps.run import run_lammps
    from rbcsed.models.darcy import darcy_permeability_um2, darcy_superficial_velocity_um_per_us
    from rbcsed.validation.coupling_shells import _last_thermo_value, read_dump
    from rbcsed.validation.sphere_arrays import settle_time_us

    t0 = time.perf_counter()
    plan = prepare(cells, spacing_um=spacing_um, axis=axis, reynolds=reynolds, relax_times=relax_times,
                   sample_times=sample_times, dt_cap_us=dt_cap_us)
    fluid = plan["fluid"]
    sites, inside = fluid_sites(cells, plan["n_sites"], plan["exclusion_um"])
    n_plasma, n_cyto = int(np.sum(~inside)), int(np.sum(inside))
    if n_plasma == 0:
        raise ParameterError("mesh", f"phi_mesh {cells.phi_mesh:.3f}", "leaves no plasma site on the lattice")
    with tempfile.TemporaryDirectory(prefix="rbcsed-frozen-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        write_data(wd / "cells.data", cells, sites, inside, fluid)
        (wd / "in.frozen").write_text(render_input(plan))
        res = run_lammps(wd / "in.frozen", wd, np=np_ranks, timeout_s=timeout_s)
        flux = read_ave_time(wd / "flux.dat", "flux series")
        _, types, x_end = read_dump(wd / "final.dump")
        log = res.log_text()
    g = plan["acceleration"]
    k_all = darcy_permeability_um2(flux["v_u_sup"], fluid.viscosity_pg_per_um_us, fluid.density_pg_per_um3 * g)
    times = (np.arange(len(k_all)) + 1) * plan["every"] * fluid.dt_us
    n_sample = min(plan["n_sample"], len(k_all))
    k_series = k_all[-n_sample:]
    est = block_average(k_series)
    hd = half_drift(k_series)
    v_plasma = float(flux["v_v_plasma"][-n_sample:].mean())
    owner = inside_any_cell(x_end, cells.cells, box_um=cells.box_um)
    nu = fluid.kinematic_viscosity_um2_per_us
    collisions = _last_thermo_value(log, "f_rbc_bounceback[2]")
    return FrozenCellsResult(
        k_um2=est.mean, k_err_um2=est.stderr, phi_mesh=cells.phi_mesh,
        phi_hydrodynamic=1.0 - v_plasma / cells.box_volume_um3, n_cells=cells.n_cells, spacing_um=plan["spacing_um"],
        wall_s=time.perf_counter() - t0, axis=plan["axis"],
        phi_lattice=1.0 - n_plasma * plan["spacing_um"] ** 3 / cells.box_volume_um3,
        k_drift_rel=float(hd.drift / hd.mean) if hd.mean else float("nan"), k_drift_sigma=hd.drift_sigma,
        stationary=bool(not hd.flagged or abs(hd.drift / hd.mean) <= STATIONARY_DRIFT_REL), n_samples=int(n_sample),
        settle_time_us=settle_time_us(times, k_all, est.mean, rel_tol=1e-2), run_us=plan["steps"] * fluid.dt_us,
        steps=plan["steps"], dt_us=fluid.dt_us, acceleration_um_per_us2=g,
        reynolds=float(darcy_superficial_velocity_um_per_us(est.mean, nu, g) * 2.0 * plan["a_cell_um"] / nu),
        k_estimate_um2=plan["k_estimate_um2"],
        n_plasma=n_plasma, n_cytoplasm=n_cyto,
        leak_plasma_in=int(np.sum((types == PLASMA_TYPE) & (owner >= 0))),
        leak_cytoplasm_out=int(np.sum((types == CYTOPLASM_TYPE) & (owner < 0))),
        collisions_per_step=float(collisions) / plan["steps"], k_series_um2=k_all.tolist(), times_us=times.tolist())


# --- configurations for validation -------------------------------------------------------------------------------

def random_configuration(phi: float, box_um: float, *, nv: int = 162, seed: int = 1, min_gap_um: float,
                         max_attempts: int = 200_000) -> FrozenCells:
    """Evans-Fung cells at uniformly random positions and orientations (random sequential addition) in a cubic box.

    The cells (:func:`rbcsed.components.mesh.biconcave_mesh`, ``nv`` vertices) are as many as give the mesh
    fraction closest to ``phi``. A trial cell is rejected when one of its vertices comes within ``min_gap_um`` of
    another cell's vertex or lies inside another cell (tested for nearby cells with one vertex each way: the trial's
    first vertex inside the other cell, or the other's inside the trial); the result passes :func:`check_cells`.
    Random sequential addition of these discs jams near phi ~0.35: denser targets raise ParameterError.

    Parameters
    ----------
    phi : float
        Target mesh volume fraction, in [0.01, 0.4].
    box_um : float
        Edge of the cubic periodic box (um), > the cell diameter.
    nv : int, default 162
        Vertices per cell.
    seed : int, default 1
        Seed of the random positions and orientations.
    min_gap_um : float
        Smallest distance between vertices of different cells (um).
    max_attempts : int, default 200_000
        Trial cells allowed before giving up.

    Returns
    -------
    FrozenCells
        The checked cells.

    Raises
    ------
    ParameterError
        If ``phi`` is outside [0.01, 0.4], ``box_um`` is not > 0 or not larger than the cell diameter, the cells
        cannot all be placed within ``max_attempts`` trials, or :func:`check_cells` refuses the result.
    """
    from scipy.spatial import cKDTree
    from scipy.spatial.transform import Rotation

    from rbcsed.components.mesh import biconcave_mesh
    from rbcsed.core.constants import EVANS_FUNG_R0_UM

    phi = check_range("phi", phi, 0.01, 0.4)
    L = check_range("box_um", box_um, 0.0, None, low_inclusive=False, unit="um")
    box = np.full(3, L)
    mesh = biconcave_mesh(nv, radius_um=EVANS_FUNG_R0_UM)
    v0 = mesh.vertices_um - mesh.vertices_um.mean(axis=0)
    n_cells = max(1, int(round(phi * L**3 / mesh.volume_um3)))
    r_cell = float(np.linalg.norm(v0, axis=1).max())
    if 2.0 * r_cell >= L:
        raise ParameterError("box_um", L, f"must exceed the cell diameter {2 * r_cell:.2f} um")
    rng = np.random.default_rng(seed)
    placed: list[np.ndarray] = []
    attempts = 0
    tree = None  # of the placed cells' vertices, rebuilt when a cell is added
    while len(placed) < n_cells:
        attempts += 1
        if attempts > max_attempts:
            raise ParameterError("phi", phi, f"not reached by random sequential addition ({len(placed)} of "
                                             f"{n_cells} cells placed in {max_attempts} attempts)")
        v = Rotation.random(random_state=rng).apply(v0) + rng.uniform(0.0, L, 3)
        ok = True
        if placed:
            d, _ = tree.query(wrap(v, L), k=1, distance_upper_bound=min_gap_um)
            if np.isfinite(d).any():
                continue
            centre = v.mean(axis=0)
            for w in placed:
                dc = minimum_image(w.mean(axis=0) - centre, box)
                if np.linalg.norm(dc) < 2.0 * r_cell:
                    if inside_closed_surface(v[:1], w, mesh.triangles, box_um=box)[0] or \
                            inside_closed_surface(w[:1], v, mesh.triangles, box_um=box)[0]:
                        ok = False
                        break
        if ok:
            placed.append(v)
            tree = cKDTree(wrap(np.vstack(placed), L), boxsize=L)
    return check_cells([(v, mesh.triangles.copy()) for v in placed], box)


def packed_configuration(phi: float, box_um: float, *, nv: int = 162, seed: int = 1) -> FrozenCells:
    """Evans-Fung cells packed as the scenes pack them: dense configurations for validation.

    The packing is that of :func:`rbcsed.pipeline.scene.packing.pack` (random positions and orientations in a dilute
    box, rigid compression to ~0.32, beyond that a deformable compression with the membrane model), with the scenes'
    contact sigma (``CONTACT_SIGMA_PER_EDGE`` mean edges): the dense configurations (phi 0.3-0.45) that random
    sequential addition cannot reach.

    Parameters
    ----------
    phi : float
        Target cell volume fraction, in [0.01, 0.55].
    box_um : float
        Edge of the cubic periodic box (um).
    nv : int, default 162
        Vertices per cell (the cell template).
    seed : int, default 1
        Seed of the packing.

    Returns
    -------
    FrozenCells
        The checked cells, in the packing's box.

    Raises
    ------
    ParameterError
        If ``phi`` is outside [0.01, 0.55], or the packing or :func:`check_cells` refuses the configuration.
    """
    from rbcsed.components.cellshape import cell_template, mean_edge_um
    from rbcsed.pipeline.scene.compose import CONTACT_SIGMA_PER_EDGE
    from rbcsed.pipeline.scene.packing import pack

    phi = check_range("phi", phi, 0.01, 0.55)
    m = cell_template(int(nv))
    p = pack(m, phi, float(box_um), int(seed), sigma_um=CONTACT_SIGMA_PER_EDGE * mean_edge_um(m),
             temperature_K=BODY_TEMPERATURE_K)
    x = p.positions_um
    comps = [(x[i * m.nv:(i + 1) * m.nv], m.triangles.copy()) for i in range(p.n_cells)]
    return check_cells(comps, np.full(3, float(p.box_edge_um)))


def scene_last_frame(scene_dir) -> FrozenCells:
    """The cells of a scene's last trajectory frame (``traj.dcd`` with ``topology.data``, ``scene.json``): the
    membrane vertices of each cell (molecule) with the scene's template triangles (``cells.vertices_per_cell`` of
    the spec, :func:`rbcsed.components.mesh.biconcave_mesh`, the mesh the scene was composed from).

    Parameters
    ----------
    scene_dir : str or Path
        A scene folder that has run (its ``scene.json`` is read as
        :class:`rbcsed.pipeline.scene.compose.SceneRecord`).

    Returns
    -------
    FrozenCells

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If a file is missing or unusable, or the trajectory does not hold whole cells.
    """
    from rbcsed.components.cellshape import cell_template
    from rbcsed.core.inputs import existing_file
    from rbcsed.pipeline.analysis.universe import open_scene
    from rbcsed.pipeline.scene.compose import SceneRecord

    d = Path(scene_dir)
    record = SceneRecord.read(existing_file(d / layout.RENDERED["spec"], "scene.json of the scene"))
    traj = existing_file(d / layout.RESULTS["trajectory"], "trajectory of the scene")
    topo = existing_file(d / record.files["topology"], "topology of the scene")
    u = open_scene(topo, traj, atom_style=record.topology_atom_style)
    u.trajectory[-1]
    x = np.asarray(u.atoms.positions, dtype=float)
    mol = np.asarray(u.atoms.resids)
    box = np.asarray(u.dimensions[:3], dtype=float)  # float32 in the DCD: the scene's own box edge
    edge = float(record.derived["box_edge_um"])
    if np.allclose(box, edge, rtol=1e-5):
        box = np.full(3, edge)
    nv = int(record.spec.cells.vertices_per_cell)
    if len(x) % nv:
        raise ParameterError("scene", str(d), f"trajectory holds {len(x)} vertices, not a multiple of {nv} per cell")
    tri = cell_template(nv).triangles
    comps = []
    for m in np.unique(mol):
        comps.append((x[mol == m], tri.copy()))
    return check_cells(comps, box)
