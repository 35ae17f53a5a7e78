"""Clusters of cells in contact in a periodic box, and whether the largest cluster percolates.

Darras et al. 2022 (PRL 128:088101), Fig. 1e: the percolation probability p(phi) is the fraction of snapshots in
which the largest cluster of RBCs percolates in both x and y (the plane normal to gravity z).

Definitions used here
---------------------
* **Contact.** Two cells are in contact when any vertex of one is closer than ``cutoff`` to any vertex of the other
  (minimum-image distance in the periodic, orthorhombic box). "Cells" are arbitrary point sets labelled by
  ``cell_ids``; a cell may be a single point.
* **Clusters** are the connected components of the contact graph.
* **Wrapping** (the standard unwrapping test for percolation under periodic boundaries, e.g. Stauffer & Aharony,
  "Introduction to percolation theory", and Livraghi et al. 2021, J. Chem. Theory Comput. 17:6759): every contact
  carries the periodic image shift ``s`` (an integer 3-vector) under which the two cells touch. Going round a closed
  loop of contacts, the shifts add up to a net image vector ``w``. If ``w != 0``, the cluster touches its own periodic
  image displaced by ``w L``: in the infinitely repeated system it is infinite along every axis where ``w`` has a
  non-zero component. ``wraps[axis]`` is True when some loop of the largest cluster has a non-zero net shift along
  ``axis``. A cluster that only wraps along a diagonal (e.g. w = (1, 1, 0)) thus wraps in x and in y, which is also
  what the paper's extent criterion says (below). The stricter notion, "the cluster contains a loop running straight
  along the axis" (the real span of the loop shifts contains the axis), is reported as ``wraps_strict``, and the
  dimension of that span (1: strands, 2: sheets, 3: space-filling) as ``wrap_dimension``.
* **Extent criterion of the paper** ("we employ periodic images of the box in the x- and y-directions and measure the
  cluster size ... If the cluster is percolating, the cluster size is equal to 2L ... otherwise smaller than L"):
  along each axis the system is doubled (two copies, open at the ends, the other axes still periodic), and the
  extent of the component holding the largest cluster is measured. A wrapping cluster joins its two copies and
  spans about 2L; a finite one keeps its own extent, normally < L. ``extent_percolates[axis]`` is
  ``extent >= L``; ``criteria_disagree`` flags a frame where this and ``wraps`` differ along the percolation axes
  (e.g. a finite but elongated cluster longer than L).

Algorithm (linear in the number of vertices): vertices are binned on a periodic grid of voxels no smaller than the
cutoff; vertex pairs are formed only between (voxel, cell) entries of *different* cells in neighbouring voxels, so the
many intra-cell pairs are never built; the surviving pairs are reduced at once to unique cell-cell contacts with
their image shifts (entry pairs are bounded by their bounding boxes first; a cell pair leaves the search at its first
confirmed vertex pair). Each cell is first made whole: minimum image to its first vertex, or, for a cell spanning
half the box or more (large cells in small boxes), unwrapping along the minimum spanning tree of its vertices; a
cell must stay farther than the cutoff from its own periodic image. Clusters, loop shifts and extents are then
computed on the contact graph of cells with scipy's sparse graph routines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.analysis.results import ResultsGroup
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from rbcsed.core.artifact import Artifact
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.geometry import image_shift, wrap
from rbcsed.core.stats import (
    HalfDrift,
    binomial_interval,
    block_average,
    half_drift,
    integrated_autocorrelation_time,
    mean_stderr,
)
from rbcsed.pipeline.analysis.structure import (
    cluster_size_fractions,
    rms_displacement_series_um,
    weight_average_cluster_size,
)

AXES = ("x", "y", "z")

_SHIFT_OFFSET = 8  # image shifts are small integers; encode s + 8 in base 16 for unique keys
_SHIFT_BASE = 16
_MAX_GRID_VOXELS = 1 << 24
_VOXEL_SPACINGS = 2.0
"""Voxels of the cell list are at least this many mean point spacings wide (fewer, fuller voxels: less work per
voxel; measured optimum 1.5-2.5 on 500 RBCs x 500 vertices)."""


# --- input -----------------------------------------------------------------------------------------------------


def box_lengths(box) -> np.ndarray:
    """Edge lengths (3,) of an orthorhombic periodic box.

    Parameters
    ----------
    box : array_like
        (Lx, Ly, Lz), or MDAnalysis dimensions (Lx, Ly, Lz, alpha, beta, gamma) with all angles 90 degrees.

    Returns
    -------
    numpy.ndarray
        (Lx, Ly, Lz) as floats, shape (3,).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If an angle is not 90 degrees, or the box is not 3 (or 6) values with 3 finite, positive edges.
    """
    b = np.asarray(box, dtype=float).ravel()
    if b.size == 6:
        if not np.allclose(b[3:], 90.0):
            raise ParameterError("box angles", tuple(b[3:]), "must be 90 degrees (orthorhombic box only)")
        b = b[:3]
    if b.size != 3 or not np.all(np.isfinite(b)) or np.any(b <= 0):
        raise ParameterError("box", tuple(np.asarray(box).ravel()), "must be 3 positive edge lengths")
    return b


def _compact_ids(cell_ids, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct cell labels (sorted) and each point's index 0..C-1 into them."""
    ids = np.asarray(cell_ids).ravel()
    if ids.size != n_points:
        raise ParameterError("cell_ids", f"{ids.size} labels", f"must give one label per point ({n_points})")
    if ids.dtype.kind in "iu" and np.all(ids[1:] >= ids[:-1]):  # the usual case: points ordered by cell
        new = np.r_[True, ids[1:] != ids[:-1]]
        return ids[new], np.cumsum(new, dtype=np.int64) - 1
    labels, index = np.unique(ids, return_inverse=True)
    return labels, index.astype(np.int64).ravel()


def _segments(sorted_keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start index and length of each run of equal values in a sorted array."""
    start = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    return start, np.diff(np.r_[start, sorted_keys.size])


def _whole_by_spanning_tree(x: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Whole coordinates of one cell larger than half the box: unwrap along the minimum spanning tree of its points
    (minimum-image distances), whose edges are short steps over the cell's surface. Only pairs closer than a
    radius r are considered (r starts at twice the largest nearest-neighbour distance and doubles until the graph
    is connected, at most L/2)."""
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial import cKDTree

    if x.shape[0] == 1:
        return x.copy()
    xw = wrap(x, L)
    tree = cKDTree(xw, boxsize=L)
    r = 2.0 * float(tree.query(xw, k=2)[0][:, 1].max())
    while True:
        r = min(r, 0.5 * float(L.min()))
        graph = tree.sparse_distance_matrix(tree, r, output_type="coo_matrix").tocsr()
        graph.data += 1e-300  # keep coincident points connected
        if connected_components(graph, directed=False)[0] == 1 or r >= 0.5 * float(L.min()):
            break
        r *= 2.0
    order, pred = breadth_first_order(minimum_spanning_tree(graph), 0, directed=False, return_predecessors=True)
    if order.size != x.shape[0]:
        raise ParameterError("cell", f"{x.shape[0]} points", "must form one connected surface to be made whole")
    u = x.copy()
    for node in order[1:]:
        step = x[node] - x[pred[node]]
        u[node] = u[pred[node]] + step - image_shift(step, L) * L  # the minimum image of the step
    return u


def _whole_cells(x: np.ndarray, cell: np.ndarray, n_cells: int, L: np.ndarray, cutoff: float):
    """Make every cell whole: minimum image to its first vertex, or, for a cell that then spans half the box or
    more (large cells in small boxes), unwrapping along the minimum spanning tree of its vertices.

    Returns ``(n, lo, hi)``: integer image counts per vertex and axis such that ``u = x + n L`` are the whole cell's
    coordinates, and each cell's bounding box (lo, hi) in those coordinates. Refuses a cell that reaches to within
    ``cutoff`` of its own periodic image (it could touch itself through the boundary)."""
    if np.all(cell[1:] >= cell[:-1]):
        order = np.arange(cell.size)
    else:
        order = np.argsort(cell, kind="stable")
    start, count = _segments(cell[order])
    anchor = order[start]  # first vertex (lowest index) of each cell, cells in index order
    n = -image_shift(x - x[anchor[cell]], L)
    u = (x + n * L)[order]
    lo = np.minimum.reduceat(u, start, axis=0)
    hi = np.maximum.reduceat(u, start, axis=0)
    for c in np.flatnonzero(np.any(hi - lo >= 0.5 * L, axis=1)):
        idx = order[start[c]:start[c] + count[c]]
        uc = _whole_by_spanning_tree(x[idx], L)
        n[idx] = image_shift(uc - x[idx], L)
        lo[c], hi[c] = uc.min(axis=0), uc.max(axis=0)
    ext = hi - lo
    too_big = ext >= L - cutoff
    if np.any(too_big):
        c, a = np.argwhere(too_big)[0]
        raise ParameterError(f"extent of cell {c} along {AXES[a]}", float(ext[c, a]),
                             f"must be < box edge - cutoff = {L[a] - cutoff:g} (else it may touch its own image)")
    return n, lo, hi


# --- contacts --------------------------------------------------------------------------------------------------


def _pairs_of_blocks(start_a, count_a, start_b, count_b):
    """All index pairs (start_a[k] + p, start_b[k] + q), p < count_a[k], q < count_b[k], and the block k of each."""
    tot = count_a * count_b
    k = np.repeat(np.arange(tot.size), tot)
    within = np.arange(k.size) - np.repeat(np.cumsum(tot) - tot, tot)
    cb = count_b[k]
    return start_a[k] + within // cb, start_b[k] + within % cb, k


def _half_shell_offsets() -> np.ndarray:
    """The 14 voxel offsets: (0,0,0) and one of each +- pair of the 26 neighbours."""
    offs = np.array(list(np.ndindex(3, 3, 3)), dtype=np.int64) - 1
    return np.array([o for o in offs if tuple(o) >= (0, 0, 0)], dtype=np.int64)


def _shift_code(s: np.ndarray) -> np.ndarray:
    return (((s[:, 0] + _SHIFT_OFFSET) * _SHIFT_BASE + (s[:, 1] + _SHIFT_OFFSET)) * _SHIFT_BASE
            + (s[:, 2] + _SHIFT_OFFSET))


def _contact_key(a, b, s, n_cells):
    """One int64 per oriented contact (A < B, shift s) for de-duplication."""
    return (a * n_cells + b) * _SHIFT_BASE**3 + _shift_code(s)


def _normalise(a, b, s):
    swap = a > b
    return np.where(swap, b, a), np.where(swap, a, b), np.where(swap[:, None], -s, s)


class _Entries:
    """Vertices grouped by (voxel, cell, image count): the units the cell list pairs. Each entry has its vertex
    range in ``order``, its cell, its image count n (shared by its vertices) and its bounding box."""

    def __init__(self, x, cell, n, n_cells, L, nv):
        h = L / nv
        v = np.minimum((x / h).astype(np.int64), nv - 1)
        vkey = (v[:, 0] * nv[1] + v[:, 1]) * nv[2] + v[:, 2]
        ncode = (n[:, 0] + 1) * 9 + (n[:, 1] + 1) * 3 + (n[:, 2] + 1)
        ekey = (vkey * n_cells + cell) * 27 + ncode
        self.order = np.argsort(ekey)  # any order within an entry: its vertices share cell and n
        ek = ekey[self.order]
        self.start, self.count = _segments(ek)
        first = self.order[self.start]
        self.cell = cell[first]
        self.n = n[first]
        self.xs = x[self.order]  # coordinates in entry order
        self.lo = np.minimum.reduceat(self.xs, self.start, axis=0)
        self.hi = np.maximum.reduceat(self.xs, self.start, axis=0)
        evox = ek[self.start] // (n_cells * 27)
        self.vstart, self.vcount = _segments(evox)  # entries of each occupied voxel
        self.vkeys = evox[self.vstart]
        single = self.vcount == 1
        # the cell of a voxel holding one cell only (else -1): pairs of such voxels of the same cell are skipped
        vcell = np.where(single, self.cell[self.vstart], -1)
        multi = ~single
        if multi.any():
            idx = np.flatnonzero(multi)
            cmin = np.minimum.reduceat(self.cell, self.vstart)[idx]
            cmax = np.maximum.reduceat(self.cell, self.vstart)[idx]
            vcell[idx] = np.where(cmin == cmax, cmin, -1)
        self.vcell = vcell


def _candidate_entry_pairs(ent: _Entries, L, nv, cutoff):
    """Entry pairs of different cells in the same or neighbouring voxels whose bounding boxes come closer than the
    cutoff; with their image wrap ``w`` (x_b + w L - x_a is the separation) and distance bounds (squared)."""
    grid = np.full(int(np.prod(nv)), -1, dtype=np.int64)
    grid[ent.vkeys] = np.arange(ent.vkeys.size)
    vijk = np.stack(np.unravel_index(ent.vkeys, tuple(nv)), axis=1)
    mixed = np.flatnonzero(ent.vcell < 0)
    c2 = cutoff * cutoff
    parts = []
    for off in _half_shell_offsets():
        if off.any():
            raw = vijk + off
            wrap = (raw >= nv).astype(np.int64) - (raw < 0)
            nb = raw - wrap * nv
            b = grid[(nb[:, 0] * nv[1] + nb[:, 1]) * nv[2] + nb[:, 2]]
            va = ent.vcell
            a = np.flatnonzero((b >= 0) & ((va < 0) | (va != va[np.maximum(b, 0)])))
            b = b[a]
        else:  # same voxel: only voxels holding more than one cell
            a = b = mixed
            wrap = np.zeros_like(vijk)
        if a.size == 0:
            continue
        ea, eb, k = _pairs_of_blocks(ent.vstart[a], ent.vcount[a], ent.vstart[b], ent.vcount[b])
        keep = ent.cell[ea] != ent.cell[eb]
        if not off.any():
            keep &= ea < eb
        ea, eb = ea[keep], eb[keep]
        w = wrap[a[k[keep]]]
        shift = w * L
        loa, hia = ent.lo[ea], ent.hi[ea]
        lob, hib = ent.lo[eb] + shift, ent.hi[eb] + shift
        gap = np.maximum(0.0, np.maximum(lob - hia, loa - hib))
        lb2 = np.einsum("ij,ij->i", gap, gap)
        near = np.flatnonzero(lb2 < c2)
        far = np.maximum(np.abs(hib[near] - loa[near]), np.abs(hia[near] - lob[near]))
        parts.append((ea[near], eb[near], w[near], lb2[near], np.einsum("ij,ij->i", far, far)))
    if not parts:
        e = np.empty(0, np.int64)
        return e, e, np.empty((0, 3), np.int64), np.empty(0), np.empty(0)
    return tuple(np.concatenate(p) for p in zip(*parts))


def _contacts_grid(x, cell, n, n_cells, L, cutoff):
    """Cell-cell contacts by a periodic cell list, reduced to cell pairs as early as possible.

    Entry pairs (see :class:`_Entries`) are grouped by the contact they would give, (A, B, s). A group whose some
    entry pair lies entirely within the cutoff (bounding-box upper bound) is a contact without looking at vertices;
    the others are tested vertex by vertex, nearest entry pairs first, in rounds of growing size, and each group
    leaves the rounds as soon as one vertex pair is closer than the cutoff."""
    spacing = (np.prod(L) / x.shape[0]) ** (1.0 / 3.0)  # mean point spacing
    nv = np.floor(L / max(cutoff, _VOXEL_SPACINGS * spacing)).astype(np.int64)
    nv = np.maximum(nv, 4)
    while np.prod(nv) > _MAX_GRID_VOXELS:
        nv = np.maximum(4, nv // 2)
    ent = _Entries(x, cell, n, n_cells, L, nv)
    ea, eb, w, lb2, ub2 = _candidate_entry_pairs(ent, L, nv, cutoff)
    s = w + ent.n[ea] - ent.n[eb]
    a, b, s = _normalise(ent.cell[ea], ent.cell[eb], s)
    key = _contact_key(a, b, s, n_cells)
    c2 = cutoff * cutoff
    sure = np.unique(key[ub2 < c2])
    todo = ~np.isin(key, sure)
    idx = np.flatnonzero(todo)
    idx = idx[np.lexsort((lb2[idx], key[idx]))]  # by group, nearest first
    gkey = key[idx]
    gstart, gcount = _segments(gkey)
    rank = np.arange(idx.size) - np.repeat(gstart, gcount)
    found = [sure]
    resolved = np.zeros(gstart.size, dtype=bool)
    group_of = np.repeat(np.arange(gstart.size), gcount)
    lo_rank, width = 0, 1
    while lo_rank < (gcount.max() if gcount.size else 0):
        sel = np.flatnonzero((rank >= lo_rank) & (rank < lo_rank + width) & ~resolved[group_of])
        if sel.size == 0:
            break
        pairs = idx[sel]
        hit = _any_close(ent, ea[pairs], eb[pairs], w[pairs] * L, c2)
        resolved[group_of[sel[hit]]] = True
        lo_rank += width
        width *= 4
    found.append(gkey[gstart[resolved]])
    keys = np.unique(np.concatenate(found))
    return _decode(keys, n_cells)


def _expand(start, count):
    """Indices start[k] .. start[k] + count[k] - 1 for every k, and the k of each."""
    k = np.repeat(np.arange(count.size), count)
    return start[k] + np.arange(k.size) - np.repeat(np.cumsum(count) - count, count), k


def _box_gap2(points, lo, hi):
    g = np.maximum(0.0, np.maximum(lo - points, points - hi))
    return np.einsum("ij,ij->i", g, g)


def _any_close(ent, pa, pb, shift, c2):
    """For each entry pair (pa[k], pb[k]), entry b displaced by shift[k]: is some vertex pair closer than the
    cutoff? Vertices farther than the cutoff from the other entry's bounding box are dropped before pairing."""
    m = pa.size
    ia, ka = _expand(ent.start[pa], ent.count[pa])
    ib, kb = _expand(ent.start[pb], ent.count[pb])
    xa = ent.xs[ia]
    xb = ent.xs[ib] + shift[kb]
    keep_a = _box_gap2(xa, ent.lo[pb][ka] + shift[ka], ent.hi[pb][ka] + shift[ka]) < c2
    keep_b = _box_gap2(xb, ent.lo[pa][kb], ent.hi[pa][kb]) < c2
    xa, ka, xb, kb = xa[keep_a], ka[keep_a], xb[keep_b], kb[keep_b]
    ca, cb = np.bincount(ka, minlength=m), np.bincount(kb, minlength=m)
    i, j, k = _pairs_of_blocks(np.cumsum(ca) - ca, ca, np.cumsum(cb) - cb, cb)
    d = xb[j] - xa[i]
    return np.bincount(k[np.einsum("ij,ij->i", d, d) < c2], minlength=m) > 0


def _decode(keys, n_cells):
    code = keys % _SHIFT_BASE**3
    ab = keys // _SHIFT_BASE**3
    s = np.stack([code // _SHIFT_BASE**2, (code // _SHIFT_BASE) % _SHIFT_BASE, code % _SHIFT_BASE], axis=1)
    return ab // n_cells, ab % n_cells, s - _SHIFT_OFFSET


def _contacts_kdtree(x, cell, n, n_cells, L, cutoff):
    """Fallback for boxes shorter than four cutoffs: all vertex pairs from a periodic KD-tree, then reduced."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(x, boxsize=L).query_pairs(cutoff, output_type="ndarray")
    i, j = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
    keep = cell[i] != cell[j]
    i, j = i[keep], j[keep]
    # the minimum image of x_j - x_i is x_j - x_i + w L; in whole frames u = x + n L this is u_j + s L - u_i
    w = -image_shift(x[j] - x[i], L)
    a, b, s = _normalise(cell[i], cell[j], w + n[i] - n[j])
    return _decode(np.unique(_contact_key(a, b, s, n_cells)), n_cells)


def cell_contacts(x, cell, n, n_cells, L, cutoff):
    """Unique cell-cell contacts ``(A, B, s)`` with A < B.

    The image of cell B shifted by ``s L`` (cells in their whole frames ``u = x + n L``) has a vertex closer than
    ``cutoff`` to a vertex of cell A. A periodic cell list is used when every box edge is at least four cutoffs,
    a periodic KD-tree otherwise.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions (N, 3), wrapped into the box.
    cell : numpy.ndarray
        The cell index 0..C-1 of each vertex (N,), int.
    n : numpy.ndarray
        Integer image counts per vertex and axis (N, 3) that make each cell whole (``u = x + n L``).
    n_cells : int
        The number of cells C.
    L : numpy.ndarray
        The box edges (3,), same length unit as ``x``.
    cutoff : float
        The contact distance, same length unit.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, s)``: int arrays of shapes (m,), (m,), (m, 3).
    """
    if np.all(L >= 4 * cutoff):
        return _contacts_grid(x, cell, n, n_cells, L, cutoff)
    return _contacts_kdtree(x, cell, n, n_cells, L, cutoff)


# --- clusters on the contact graph ----------------------------------------------------------------------------


def _graph(n_nodes, a, b):
    data = np.ones(a.size, dtype=np.int8)
    return coo_matrix((data, (a, b)), shape=(n_nodes, n_nodes)).tocsr()


def _image_potentials(n_cells, labels, a, b, s):
    """Integer image vector ``p`` per cell such that, along a spanning tree of each cluster, every tree contact
    satisfies p_B = p_A + s. A contact that closes a loop then has net shift p_A + s - p_B."""
    n_comp = labels.max() + 1 if labels.size else 0
    root = n_cells  # a virtual node joined to the first cell of every cluster: one BFS covers all clusters
    first = np.full(n_comp, n_cells, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n_cells))
    ga = np.r_[a, np.full(n_comp, root)]
    gb = np.r_[b, first]
    g = _graph(n_cells + 1, ga, gb)
    order, pred = breadth_first_order(g, root, directed=False, return_predecessors=True)
    shift_of = {}
    for k in range(a.size - 1, -1, -1):  # keep the first listed shift of each cell pair
        shift_of[(int(a[k]), int(b[k]))] = s[k]
    p = np.zeros((n_cells, 3), dtype=np.int64)
    for node in order[1:]:
        parent = pred[node]
        if parent == root:
            continue
        if (parent, node) in shift_of:
            p[node] = p[parent] + shift_of[(parent, node)]
        else:
            p[node] = p[parent] - shift_of[(node, parent)]
    return p


def _span_rank(vectors: np.ndarray) -> int:
    if vectors.shape[0] == 0:
        return 0
    return int(np.linalg.matrix_rank(vectors.astype(float)))


def _doubled_extent(axis, n_cells, a, b, s, member_seed, lo, hi, L):
    """The paper's extent along ``axis``: two copies of the system along ``axis`` (open ends; other axes periodic);
    extent of the component that holds copy 0 of cell ``member_seed``."""
    nodes_a, nodes_b = [], []
    for c in (0, 1):
        c2 = c + s[:, axis]
        ok = (c2 >= 0) & (c2 <= 1)
        nodes_a.append(a[ok] + c * n_cells)
        nodes_b.append(b[ok] + c2[ok] * n_cells)
    ga, gb = np.concatenate(nodes_a), np.concatenate(nodes_b)
    _, lab = connected_components(_graph(2 * n_cells, ga, gb), directed=False)
    members = np.flatnonzero(lab == lab[member_seed])
    copy = members // n_cells
    cells = members % n_cells
    top = hi[cells, axis] + copy * L[axis]
    bottom = lo[cells, axis] + copy * L[axis]
    return float(top.max() - bottom.min())


def _size_rank(sizes: np.ndarray) -> np.ndarray:
    """Rank of each cluster by size (0 = largest; ties: the lower label first)."""
    rank = np.empty(sizes.size, dtype=np.int64)
    rank[np.argsort(-sizes, kind="stable")] = np.arange(sizes.size)
    return rank


def wrapping(points, cell_ids, box, cutoff, percolation_axes=("x", "y")) -> dict:
    """Clusters of cells in contact and whether the largest one wraps the periodic box (see the module docstring).

    Parameters
    ----------
    points : array_like
        Positions (N, 3), N >= 1, wrapped or not; finite.
    cell_ids : array_like
        A cell label per point (N,).
    box : array_like
        The orthorhombic box: 3 edges, or MDAnalysis dimensions (:func:`box_lengths`).
    cutoff : float
        The contact distance (same length unit as ``points``), in (0, L_min / 2).
    percolation_axes : sequence of str, default ("x", "y")
        The axes along which the largest cluster must wrap to count as percolating (paper: x and y).

    Returns
    -------
    dict
        ``"wraps"`` ({"x","y","z"} bools, largest cluster), ``"largest_cluster_cells"``, ``"n_clusters"``, plus
        ``"n_cells"``, ``"largest_cluster_fraction"``, ``"percolating"`` (wraps along every percolation axis),
        ``"wraps_strict"``, ``"wrap_dimension"``, ``"extent"`` (per axis, same unit as ``points``, the paper's
        doubled-system cluster size), ``"extent_over_L"``, ``"extent_percolates"``, ``"percolating_extent"``,
        ``"criteria_disagree"``, ``"n_contacts"``, ``"cluster_sizes"`` (descending), and the structure of
        :func:`rbcsed.pipeline.analysis.structure.contact_structure`: ``"mean_contacts"`` (distinct contacting cells
        per cell), ``"n_contact_pairs"``, ``"face_to_face_fraction"``, ``"aligned_fraction"``, with
        ``"cell_cluster"`` (C, each cell's cluster by size rank: 0 the largest, ties by lowest cell index),
        ``"centres"`` (C, 3, each cell's centroid, whole cell) and ``"axes"`` (C, 3, its symmetry axis) in the order
        of the sorted cell labels.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If ``points`` is not a finite (N, 3) array with N >= 1, ``cell_ids`` does not give one label per point,
        the box is not orthorhombic with positive edges, ``cutoff`` is outside (0, L_min / 2), a percolation axis
        is not x, y or z, or a cell cannot be made whole or reaches to within ``cutoff`` of its own periodic
        image.
    """
    x = np.asarray(points, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] == 0:
        raise ParameterError("points", f"array of shape {x.shape}", "must be an (N, 3) array with N >= 1")
    if not np.all(np.isfinite(x)):
        raise ParameterError("points", "non-finite values", "must all be finite")
    L = box_lengths(box)
    cutoff = check_range("cutoff", cutoff, 0.0, float(L.min()) / 2, low_inclusive=False,
                         high_inclusive=False)
    axes_idx = []
    for ax in percolation_axes:
        if ax not in AXES:
            raise ParameterError("percolation axis", ax, "must be x, y or z")
        axes_idx.append(AXES.index(ax))
    labels_in, cell = _compact_ids(cell_ids, x.shape[0])
    n_cells = labels_in.size

    x = wrap(x, L)
    n, lo, hi = _whole_cells(x, cell, n_cells, L, cutoff)
    a, b, s = cell_contacts(x, cell, n, n_cells, L, cutoff)

    n_clusters, labels = connected_components(_graph(n_cells, a, b), directed=False)
    sizes = np.bincount(labels, minlength=n_clusters)
    biggest = int(np.argmax(sizes))  # ties: the cluster holding the lowest cell index
    p = _image_potentials(n_cells, labels, a, b, s)
    in_big = labels[a] == biggest
    loops = p[a[in_big]] + s[in_big] - p[b[in_big]]
    loops = loops[np.any(loops != 0, axis=1)]
    wraps = {ax: bool(np.any(loops[:, k] != 0)) for k, ax in enumerate(AXES)}
    dim = _span_rank(loops)
    wraps_strict = {ax: bool(dim > 0 and _span_rank(np.vstack([loops, np.eye(3, dtype=np.int64)[k]])) == dim)
                    for k, ax in enumerate(AXES)}

    from rbcsed.pipeline.analysis.structure import centres_and_axes, contact_structure

    centres, axes, _ = centres_and_axes(x + n * L, cell, n_cells)
    structure = contact_structure(axes, centres, a, b, s, L, n_cells)

    seed = int(np.flatnonzero(labels == biggest)[0])
    extent = {ax: _doubled_extent(k, n_cells, a, b, s, seed, lo, hi, L) for k, ax in enumerate(AXES)}
    extent_over_L = {ax: float(extent[ax] / L[k]) for k, ax in enumerate(AXES)}
    extent_percolates = {ax: bool(extent_over_L[ax] >= 1.0) for ax in AXES}
    perc_axes = [AXES[k] for k in axes_idx]
    percolating = all(wraps[ax] for ax in perc_axes)
    percolating_extent = all(extent_percolates[ax] for ax in perc_axes)
    return {
        "wraps": wraps,
        "largest_cluster_cells": int(sizes[biggest]),
        "n_clusters": int(n_clusters),
        "n_cells": int(n_cells),
        "largest_cluster_fraction": float(sizes[biggest] / n_cells),
        "percolating": bool(percolating),
        "wraps_strict": wraps_strict,
        "wrap_dimension": dim,
        "extent": extent,
        "extent_over_L": extent_over_L,
        "extent_percolates": extent_percolates,
        "percolating_extent": bool(percolating_extent),
        "criteria_disagree": bool(any(wraps[ax] != extent_percolates[ax] for ax in perc_axes)),
        "n_contacts": int(a.size),
        "cluster_sizes": sorted((int(v) for v in sizes), reverse=True),
        **structure,
        "cell_cluster": _size_rank(sizes)[labels],
        "centres": centres,
        "axes": axes,
    }


# --- over a trajectory -----------------------------------------------------------------------------------------

_PER_FRAME = ("wraps", "percolating", "percolating_extent", "criteria_disagree", "largest_cluster_cells",
              "largest_cluster_fraction", "n_clusters", "wrap_dimension", "extent_over_L", "n_contacts",
              "mean_contacts", "n_contact_pairs", "face_to_face_fraction", "aligned_fraction")
_PER_FRAME_ARRAYS = ("centres", "cluster_size_fractions", "box_um")
"""Per-frame arrays of shape (cells, 3), (cells + 1,) and (3,), stacked over frames in ``results``."""
STATIONARITY_OBSERVABLES = ("p_percolating", "mean_contacts", "largest_cluster_fraction", "face_to_face_fraction")


class Percolation(AnalysisBase):
    """Percolation of the largest cell cluster, frame by frame (MDAnalysis ``AnalysisBase``).

    ``Percolation(universe_or_atomgroup, cutoff_um=1.2).run(start, stop, step)``; cells are the atoms' ``resids``
    (molecule IDs of a LAMMPS data file) unless ``cell_attr`` names another per-atom attribute. Per frame,
    ``results`` holds arrays of :func:`wrapping`'s answers (``wraps`` (n, 3) bool for x, y, z, ``percolating``,
    ``percolating_extent``, ``criteria_disagree``, ``largest_cluster_cells``, ``largest_cluster_fraction``,
    ``n_clusters``, ``wrap_dimension``, ``extent_over_L`` (n, 3), ``n_contacts``). Over the run:

    * ``p_percolating``: fraction of frames whose largest cluster wraps along every axis of ``percolation_axes``
      (paper Fig. 1e: x and y);
    * ``tau_int_frames``: integrated autocorrelation time of that 0/1 indicator (Sokal window,
      :func:`rbcsed.core.stats.integrated_autocorrelation_time`), ``n_independent`` = n_frames / (2 tau_int);
    * ``ci_low``, ``ci_high``: Wilson 95 % interval with ``n_independent`` trials
      (:func:`rbcsed.core.stats.binomial_interval`);
    * ``p_percolating_extent``: the same fraction by the paper's extent criterion, ``n_disagree`` frames where the
      two criteria differ;
    * ``largest_cluster_fraction_mean`` and its block-averaged ``largest_cluster_fraction_err``.
    """

    _analysis_algorithm_is_parallelizable = True

    @classmethod
    def get_supported_backends(cls):
        return ("serial", "multiprocessing", "dask")

    def __init__(self, atomgroup, cutoff_um: float, percolation_axes=("x", "y"), cell_attr: str = "resids",
                 confidence: float = 0.95, **kwargs):
        atoms = atomgroup.atoms
        super().__init__(atoms.universe.trajectory, **kwargs)
        self._atoms = atoms
        self.cutoff_um = check_range("cutoff_um", cutoff_um, 0.0, None, low_inclusive=False, unit="um")
        self.percolation_axes = tuple(percolation_axes)
        for ax in self.percolation_axes:
            if ax not in AXES:
                raise ParameterError("percolation axis", ax, "must be x, y or z")
        try:
            self._cells = np.asarray(getattr(atoms, cell_attr))
        except AttributeError:
            raise ParameterError("cell_attr", cell_attr, "must be a per-atom attribute of the atoms") from None
        self.confidence = check_range("confidence", confidence, 0.0, 1.0, low_inclusive=False,
                                      high_inclusive=False)
        _, index = _compact_ids(self._cells, self._cells.size)
        self._cell_weights = np.bincount(index).astype(float)  # vertices per cell: the mass weights of the centroids
        self._n_cells = int(self._cell_weights.size)

    def _prepare(self):
        n = self.n_frames
        for key in _PER_FRAME:
            shape = (n, 3) if key in ("wraps", "extent_over_L") else (n,)
            dtype = bool if key in ("wraps", "percolating", "percolating_extent", "criteria_disagree") else float
            self.results[key] = np.zeros(shape, dtype=dtype)
        c = self._n_cells
        self.results["centres"] = np.zeros((n, c, 3))
        self.results["cluster_size_fractions"] = np.zeros((n, c + 1))
        self.results["box_um"] = np.zeros((n, 3))

    def _single_frame(self):
        box = self._ts.dimensions
        if box is None:
            raise ParameterError("box of frame", self._ts.frame, "must be set (periodic box needed)")
        r = wrapping(self._atoms.positions, self._cells, box, self.cutoff_um, self.percolation_axes)
        i = self._frame_index
        for key in _PER_FRAME:
            value = r[key]
            if isinstance(value, dict):
                value = [value[ax] for ax in AXES]
            self.results[key][i] = value
        self.results["centres"][i] = r["centres"]
        self.results["cluster_size_fractions"][i] = cluster_size_fractions(r["cluster_sizes"], self._n_cells)
        self.results["box_um"][i] = box_lengths(box)

    def _get_aggregator(self):
        lookup = {key: (ResultsGroup.ndarray_vstack if key in ("wraps", "extent_over_L")
                        else ResultsGroup.ndarray_hstack) for key in _PER_FRAME}
        lookup.update({key: ResultsGroup.ndarray_vstack for key in _PER_FRAME_ARRAYS})
        return ResultsGroup(lookup=lookup)

    def _conclude(self):
        res = self.results
        res.update(percolation_summary(res["percolating"], res["percolating_extent"],
                                       res["largest_cluster_fraction"], self.confidence))
        res["n_disagree"] = int(np.sum(res["criteria_disagree"]))
        res.update(structure_summary(res["mean_contacts"], res["face_to_face_fraction"], res["aligned_fraction"],
                                     res["cluster_size_fractions"], res["centres"], res["box_um"],
                                     self._cell_weights))
        res["stationarity"] = stationarity({"p_percolating": res["percolating"],
                                            "mean_contacts": res["mean_contacts"],
                                            "largest_cluster_fraction": res["largest_cluster_fraction"],
                                            "face_to_face_fraction": res["face_to_face_fraction"]})


def percolation_summary(percolating, percolating_extent=None, largest_fraction=None, confidence=0.95) -> dict:
    """p = fraction of percolating frames with a Wilson interval on the number of independent frames.

    n_independent = n / (2 tau_int) with tau_int the integrated autocorrelation time of the 0/1 series (Sokal 1997);
    successes are scaled alike, so p itself is the plain frame fraction (Wilson 1927, via
    :func:`rbcsed.core.stats.binomial_interval`). A constant series (all frames percolating, or none) has no
    measurable autocorrelation (tau_int = 0.5): its interval then counts every frame as independent. The error of
    the mean largest-cluster fraction is block-averaged from 16 frames on, the plain standard error of the mean
    below.

    Parameters
    ----------
    percolating : array_like of bool
        Per frame: does the largest cluster percolate (wrap along every percolation axis)?
    percolating_extent : array_like of bool, optional
        Per frame: does it percolate by the paper's extent criterion? Default None: not summarised.
    largest_fraction : array_like of float, optional
        Per frame: the largest cluster's fraction of the cells. Default None: not summarised.
    confidence : float, default 0.95
        Two-sided confidence level of the Wilson interval.

    Returns
    -------
    dict
        ``frames``, ``p_percolating``, ``ci_low``, ``ci_high``, ``tau_int_frames``, ``n_independent`` (without
        frames: p and tau_int NaN, the interval [0, 1], no independent frame) and, when there are frames and the
        optional series are given, ``p_percolating_extent`` and ``largest_cluster_fraction_mean`` with
        ``largest_cluster_fraction_err`` (NaN for a single frame).
    """
    ind = np.asarray(percolating, dtype=float)
    n = ind.size
    out = {"frames": int(n)}
    if n == 0:
        out.update(p_percolating=float("nan"), ci_low=0.0, ci_high=1.0, tau_int_frames=float("nan"),
                   n_independent=0.0)
        return out
    tau = integrated_autocorrelation_time(ind)
    n_ind = min(float(n), n / (2.0 * tau))
    p = float(ind.mean())
    lo, hi = binomial_interval(p * n_ind, n_ind, confidence)
    out.update(p_percolating=p, ci_low=float(lo), ci_high=float(hi), tau_int_frames=float(tau),
               n_independent=float(n_ind))
    if percolating_extent is not None:
        out["p_percolating_extent"] = float(np.mean(np.asarray(percolating_extent, dtype=float)))
    if largest_fraction is not None:
        f = np.asarray(largest_fraction, dtype=float)
        out["largest_cluster_fraction_mean"] = float(f.mean())
        out["largest_cluster_fraction_err"] = float(block_average(f).stderr) if f.size >= 16 else (
            float(f.std(ddof=1) / np.sqrt(f.size)) if f.size > 1 else float("nan"))
    return out


def structure_summary(mean_contacts, face_to_face, aligned, size_fractions, centres, boxes_um, weights=None) -> dict:
    """Run averages of the structural observables (:mod:`rbcsed.pipeline.analysis.structure`).

    ``mean_contacts_mean`` and ``face_to_face_fraction_mean``/``aligned_fraction_mean`` (frames without contacts
    left out) with standard errors (:func:`rbcsed.core.stats.mean_stderr`), ``cluster_size_distribution`` (P(s)
    averaged over frames, s = 1..C), ``weight_average_cluster_size`` with its error, and ``rms_displacement_um``
    (first to last frame; the series from the first frame is ``rms_displacement_um_t``).

    Parameters
    ----------
    mean_contacts : array_like
        Per frame: distinct contacting cells per cell (NaN in a frame without contacts).
    face_to_face : array_like
        Per frame: the face-to-face fraction of the contacts (NaN without contacts).
    aligned : array_like
        Per frame: the aligned fraction of the contacts (NaN without contacts).
    size_fractions : array_like
        Per frame: P(s), s = 0..C, shape (frames, C + 1)
        (:func:`rbcsed.pipeline.analysis.structure.cluster_size_fractions`).
    centres : array_like
        Cell centroids (frames, C, 3), um.
    boxes_um : array_like
        Box edges (frames, 3) or (3,), um.
    weights : array_like, optional
        Weight of each cell in the centre of mass of the RMS displacement (e.g. vertex counts); default equal.

    Returns
    -------
    dict
        ``<name>_mean`` and ``<name>_err`` for ``mean_contacts``, ``face_to_face_fraction`` and
        ``aligned_fraction`` (NaN mean when no frame has contacts); when there are frames,
        ``cluster_size_distribution`` (C,), ``weight_average_cluster_size`` and its ``_err``; and
        ``rms_displacement_um_t`` (frames,) with its last value ``rms_displacement_um`` (um; NaN without frames).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If ``centres`` is not a (frames, cells, 3) array.
    """
    out = {}
    for name, series in (("mean_contacts", mean_contacts), ("face_to_face_fraction", face_to_face),
                         ("aligned_fraction", aligned)):
        x = np.asarray(series, dtype=float)
        x = x[np.isfinite(x)]
        out[f"{name}_mean"] = float(x.mean()) if x.size else float("nan")
        out[f"{name}_err"] = mean_stderr(x)
    f = np.asarray(size_fractions, dtype=float)
    if f.ndim == 2 and f.shape[0]:
        out["cluster_size_distribution"] = f.mean(axis=0)[1:]
        sw = np.array([weight_average_cluster_size(row) for row in f])
        out["weight_average_cluster_size"] = float(sw.mean())
        out["weight_average_cluster_size_err"] = mean_stderr(sw)
    rms_t = rms_displacement_series_um(centres, boxes_um, weights)
    out["rms_displacement_um_t"] = rms_t
    out["rms_displacement_um"] = float(rms_t[-1]) if rms_t.size else float("nan")
    return out


def stationarity(series: dict, threshold: float = 2.0) -> dict:
    """The half-window drift of each per-frame series: the difference between the second and the first half of the
    sampling window with its standard error (:func:`rbcsed.core.stats.half_drift`; flagged when |drift| >
    ``threshold`` standard errors).

    Parameters
    ----------
    series : dict
        ``{name: per-frame values}``.
    threshold : float
        The flag's bar in standard errors.

    Returns
    -------
    dict
        ``{name: HalfDrift.to_json()}``: mean, first_mean, second_mean, drift, drift_err, drift_sigma, flagged,
        n_samples, threshold (a number that is not finite as None).
    """
    return {name: half_drift(x, threshold).to_json() for name, x in series.items()}


# --- the artifact ----------------------------------------------------------------------------------------------


@dataclass
class PercolationRecord(Artifact):
    """``percolation.json``: what one run's percolation analysis (:class:`Percolation`) concludes, the input of the
    report's percolation table (one dataclass per artifact, :mod:`rbcsed.core.artifact`).

    Numbers not determined (no frame with contacts, too few frames for an error) are NaN (``null`` in the JSON).
    ``cluster_size_distribution`` maps a cluster size s ("1", "2", ...) to P(s), the fraction of cells in clusters
    of s cells averaged over frames (sizes with P = 0 left out); ``stationarity`` maps each observable of
    :data:`STATIONARITY_OBSERVABLES` to the half-window drift of its per-frame series (:func:`stationarity`)."""

    SCHEMA = "percolation.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "percolation record"

    frames: int
    p_percolating: float
    ci_low: float
    ci_high: float
    largest_cluster_fraction_mean: float
    largest_cluster_fraction_err: float
    n_independent: float
    tau_int_frames: float
    p_percolating_extent: float
    n_disagree: int
    cutoff_um: float
    axes: str
    mean_contacts: float
    mean_contacts_err: float
    face_to_face_fraction: float
    face_to_face_fraction_err: float
    aligned_fraction: float
    aligned_fraction_err: float
    weight_average_cluster_size: float
    weight_average_cluster_size_err: float
    cluster_size_distribution: dict
    rms_displacement_um: float
    n_cells: int
    stationarity: dict

    @classmethod
    def from_analysis(cls, perc: Percolation) -> PercolationRecord:
        """The record of a finished analysis.

        Parameters
        ----------
        perc : Percolation
            An analysis after ``run()``.

        Returns
        -------
        PercolationRecord
            Its run averages, errors, structure and stationarity.
        """
        res = perc.results
        nan = float("nan")
        return cls(
            frames=int(res.frames), p_percolating=float(res.p_percolating), ci_low=float(res.ci_low),
            ci_high=float(res.ci_high),
            largest_cluster_fraction_mean=float(res.get("largest_cluster_fraction_mean", nan)),
            largest_cluster_fraction_err=float(res.get("largest_cluster_fraction_err", nan)),
            n_independent=float(res.n_independent), tau_int_frames=float(res.tau_int_frames),
            p_percolating_extent=float(res.get("p_percolating_extent", nan)), n_disagree=int(res.get("n_disagree", 0)),
            cutoff_um=float(perc.cutoff_um), axes="".join(perc.percolation_axes),
            mean_contacts=float(res.mean_contacts_mean), mean_contacts_err=float(res.mean_contacts_err),
            face_to_face_fraction=float(res.face_to_face_fraction_mean),
            face_to_face_fraction_err=float(res.face_to_face_fraction_err),
            aligned_fraction=float(res.aligned_fraction_mean), aligned_fraction_err=float(res.aligned_fraction_err),
            weight_average_cluster_size=float(res.weight_average_cluster_size),
            weight_average_cluster_size_err=float(res.weight_average_cluster_size_err),
            cluster_size_distribution={str(s + 1): float(v) for s, v in enumerate(res.cluster_size_distribution)
                                       if v > 0},
            rms_displacement_um=float(res.rms_displacement_um), n_cells=int(res.centres.shape[1]),
            stationarity={name: HalfDrift.from_json(d) for name, d in res.stationarity.items()})

    @classmethod
    def _fields_from_json(cls, data: dict) -> dict:
        kwargs = super()._fields_from_json(data)
        kwargs["stationarity"] = {name: HalfDrift.from_json(d) for name, d in data["stationarity"].items()}
        return kwargs
