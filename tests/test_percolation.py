"""Cluster percolation under periodic boundaries, on constructed cases with known answers.

References: the answers of straight / diagonal / L-shaped chains and of lattices at a spacing just below or above
the cutoff follow from geometry; random configurations are checked against an independent brute-force method
(all pairs by minimum image, cluster labels on a replicated supercell: a cluster wraps along an axis iff copies of
one cell merge when the box is doubled along that axis; Stauffer & Aharony, "Introduction to percolation theory").
"""

import numpy as np
import pytest

from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.analysis.percolation import wrapping


def chain(n, spacing, direction, start=(0.5, 0.5, 0.5)):
    d = np.asarray(direction, float)
    return np.asarray(start) + spacing * np.arange(n)[:, None] * d


def test_straight_chain_wraps_only_when_closed():
    L = 10.0
    pts = chain(10, 1.0, (1, 0, 0), start=(0.5, 5, 5))
    r = wrapping(pts, np.arange(10), (L, L, L), 1.1)
    assert r["wraps"] == {"x": True, "y": False, "z": False}
    assert r["largest_cluster_cells"] == 10 and r["n_clusters"] == 1
    assert r["wrap_dimension"] == 1 and r["wraps_strict"]["x"]
    # paper's extent: two copies along x joined: 20 points at spacing 1 span 19 = 2L - spacing
    assert r["extent"]["x"] == pytest.approx(19.0)
    assert not r["percolating"]  # x only, not y
    open_chain = wrapping(pts[:-1], np.arange(9), (L, L, L), 1.1)
    assert open_chain["wraps"] == {"x": False, "y": False, "z": False}
    assert open_chain["extent"]["x"] == pytest.approx(8.0)
    assert not open_chain["criteria_disagree"]


def test_chain_with_one_gap_just_above_cutoff():
    L = 10.0
    pts = chain(10, 1.0, (1, 0, 0), start=(0.5, 5, 5))
    pts[5:, 0] += 0.05  # gap of 1.05 between points 4 and 5, and 0.95 across the boundary
    assert not wrapping(pts, np.arange(10), (L, L, L), 1.02)["wraps"]["x"]
    assert wrapping(pts, np.arange(10), (L, L, L), 1.06)["wraps"]["x"]


def test_diagonal_chain_wraps_in_x_and_y():
    L = 10.0
    pts = chain(10, 1.0, (1, 1, 0), start=(0.5, 0.5, 5))  # neighbours at sqrt(2)
    r = wrapping(pts, np.arange(10), (L, L, L), 1.5)
    assert r["wraps"] == {"x": True, "y": True, "z": False}
    assert r["percolating"] and r["wrap_dimension"] == 1
    assert r["wraps_strict"] == {"x": False, "y": False, "z": False}  # a strand along (1,1,0) only
    assert r["percolating_extent"] and not r["criteria_disagree"]
    assert not wrapping(pts, np.arange(10), (L, L, L), 1.3)["wraps"]["x"]


def test_L_shape_and_cross_shape():
    L = 10.0
    arm_x = chain(10, 1.0, (1, 0, 0), start=(0.5, 0.5, 5))
    arm_y = chain(5, 1.0, (0, 1, 0), start=(0.5, 1.5, 5))  # an open arm along y from the x chain
    pts = np.vstack([arm_x, arm_y])
    r = wrapping(pts, np.arange(len(pts)), (L, L, L), 1.1)
    assert r["wraps"] == {"x": True, "y": False, "z": False} and r["largest_cluster_cells"] == 15
    assert r["extent"]["y"] == pytest.approx(5.0)
    full_y = chain(9, 1.0, (0, 1, 0), start=(0.5, 1.5, 5))  # now the y arm closes through the boundary
    pts = np.vstack([arm_x, full_y])
    r = wrapping(pts, np.arange(len(pts)), (L, L, L), 1.1)
    assert r["wraps"] == {"x": True, "y": True, "z": False}
    assert r["wrap_dimension"] == 2 and r["wraps_strict"]["x"] and r["wraps_strict"]["y"]
    assert r["percolating"]


@pytest.mark.parametrize("factor, expect", [(0.98, False), (1.02, True)])
def test_simple_cubic_lattice_just_below_and_above_cutoff(factor, expect):
    a, m = 1.0, 6
    g = (np.arange(m) + 0.5) * a
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    r = wrapping(pts, np.arange(len(pts)), (m * a,) * 3, factor * a)
    assert r["wraps"] == {"x": expect, "y": expect, "z": expect}
    assert r["n_clusters"] == (1 if expect else m**3)
    assert r["largest_cluster_cells"] == (m**3 if expect else 1)
    assert r["wrap_dimension"] == (3 if expect else 0)


def test_multi_point_cells_touching_through_the_boundary():
    # two-point "cells" laid end to end along x; each cell straddles the box edge in turn
    L = 12.0
    pts, ids = [], []
    for k in range(4):
        pts += [[k * 3.0 + 0.4, 6, 6], [k * 3.0 + 2.4, 6, 6]]
        ids += [k, k]
    pts = np.array(pts) - [1.0, 0, 0]  # shift: cell 0 now has a point at x = -0.6 (wrapped to 11.4)
    r = wrapping(pts, np.array(ids), (L, L, L), 1.05)
    assert r["wraps"]["x"] and r["n_clusters"] == 1 and r["n_contacts"] == 4
    r = wrapping(pts, np.array(ids), (L, L, L), 0.95)
    assert not r["wraps"]["x"] and r["n_clusters"] == 4


def test_labels_need_not_be_sorted_or_contiguous():
    L = 10.0
    pts = chain(10, 1.0, (1, 0, 0), start=(0.5, 5, 5))
    ids = np.array([70, 70, 3, 3, 12, 12, 5, 5, 9, 9])  # five two-point cells with arbitrary labels
    perm = np.random.default_rng(0).permutation(10)  # points of a cell not next to each other
    r = wrapping(pts[perm], ids[perm], (L, L, L), 1.1)
    assert r["n_cells"] == 5 and r["largest_cluster_cells"] == 5 and r["wraps"]["x"]
    r = wrapping(pts[perm][:-1], ids[perm][:-1], (L, L, L), 1.1)
    assert r["n_cells"] == 5


# --- against a brute-force reference ---------------------------------------------------------------------------


def brute_force(points, ids, L, cutoff):
    """Largest cluster and its wrapping by an independent method: all pairs (minimum image) on supercells doubled
    and tripled along each axis; a cluster wraps along an axis when two copies of one of its cells are joined."""
    labels, cell = np.unique(ids, return_inverse=True)
    n_cells = labels.size

    def components(x, cell_idx, box):
        d = x[:, None, :] - x[None, :, :]
        d -= box * np.rint(d / box)
        close = (d**2).sum(-1) < cutoff**2
        i, j = np.nonzero(close)
        parent = list(range(cell_idx.max() + 1))

        def find(u):
            while parent[u] != u:
                parent[u] = parent[parent[u]]
                u = parent[u]
            return u

        for a, b in zip(cell_idx[i], cell_idx[j]):
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[ra] = rb
        return np.array([find(u) for u in range(len(parent))])

    x = np.mod(points, L)
    for c in range(n_cells):  # make each cell whole (minimum image to its first point) before replicating it
        idx = np.flatnonzero(cell == c)
        x[idx] -= L * np.rint((x[idx] - x[idx[0]]) / L)
    comp = components(x, cell, np.asarray(L))
    roots, sizes = np.unique(comp, return_counts=True)
    big = roots[np.argmax(sizes)]
    member = int(np.flatnonzero(comp == big)[0])
    wraps = {}
    for k, ax in enumerate("xyz"):
        wrapped = False
        for m in (2, 3):
            shift = np.zeros(3)
            shift[k] = L[k]
            xs = np.vstack([x + c * shift for c in range(m)])
            cs = np.concatenate([cell + c * n_cells for c in range(m)])
            box = np.array(L, float)
            box[k] *= m
            sc = components(xs, cs, box)
            wrapped |= sc[member] == sc[member + n_cells]
        wraps[ax] = bool(wrapped)
    return int(sizes.max()), len(roots), wraps


@pytest.mark.parametrize("seed", range(12))
def test_random_clusters_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    L = np.array([12.0, 10.0, 11.0])
    n_cells = int(rng.integers(40, 110))
    centres = rng.uniform(0, 1, size=(n_cells, 3)) * L
    per_cell = rng.integers(1, 6, size=n_cells)
    pts = np.vstack([c + rng.normal(scale=0.6, size=(k, 3)) for c, k in zip(centres, per_cell)])
    ids = np.repeat(np.arange(n_cells) * 7 + 3, per_cell)
    cutoff = float(rng.uniform(0.8, 1.6))
    size, n_clusters, wraps = brute_force(pts, ids, L, cutoff)
    r = wrapping(pts, ids, L, cutoff)
    assert r["largest_cluster_cells"] == size
    assert r["n_clusters"] == n_clusters
    assert r["wraps"] == wraps


def test_grid_and_kdtree_paths_agree():
    from rbcsed.pipeline.analysis import percolation as P

    rng = np.random.default_rng(5)
    L = np.array([20.0, 20.0, 20.0])
    centres = rng.uniform(0, 20, size=(600, 3))
    ids = np.repeat(np.arange(600), 5)
    x = np.mod(np.repeat(centres, 5, axis=0) + rng.normal(scale=0.5, size=(3000, 3)), L)
    n, _, _ = P._whole_cells(x, ids, 600, L, 1.0)
    grid = P._contacts_grid(x, ids, n, 600, L, 1.0)
    tree = P._contacts_kdtree(x, ids, n, 600, L, 1.0)

    def as_set(c):
        return set(zip(c[0].tolist(), c[1].tolist(), map(tuple, c[2].tolist())))

    assert len(as_set(tree)) > 500
    assert as_set(grid) == as_set(tree)


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="cutoff"):
        wrapping(np.zeros((2, 3)), [0, 1], (10, 10, 10), 6.0)
    with pytest.raises(ParameterError, match="box angles"):
        wrapping(np.zeros((2, 3)), [0, 1], (10, 10, 10, 90, 90, 60), 1.0)
    with pytest.raises(ParameterError, match="cell_ids"):
        wrapping(np.zeros((2, 3)), [0], (10, 10, 10), 1.0)
    with pytest.raises(ParameterError, match="extent of cell"):  # a cell nearly touching its own image
        ring = np.stack([np.arange(9) * 1.1, np.zeros(9), np.zeros(9)], 1)  # 8.8 long, 1.2 from its own image
        wrapping(ring, np.ones(9), (10, 10, 10), 1.5)


def test_cells_larger_than_half_the_box():
    # small box (L = 10) with two 'cells' of 7 points along x, 6.6 long, each straddling the boundary; their
    # minimum image to the first point would fold them, the spanning tree keeps them whole
    L = 10.0
    line = np.arange(7) * 1.1
    a = np.stack([np.mod(line + 7.0, L), np.full(7, 2.0), np.full(7, 5.0)], 1)
    b = np.stack([np.mod(line + 7.0, L), np.full(7, 2.9), np.full(7, 5.0)], 1)  # parallel, 0.9 away
    pts, ids = np.vstack([a, b]), np.repeat([1, 2], 7)
    r = wrapping(pts, ids, (L, L, L), 1.0)
    assert r["n_clusters"] == 1 and not any(r["wraps"].values())
    assert r["extent"]["x"] == pytest.approx(6.6)
    # a third cell closing the gap of 3.4 along x makes the cluster wrap
    c = np.stack([np.array([3.85, 4.8, 5.75, 6.7]), np.full(4, 2.45), np.full(4, 5.0)], 1)
    r = wrapping(np.vstack([pts, c]), np.r_[ids, [3] * 4], (L, L, L), 1.0)
    assert r["wraps"]["x"] and r["n_clusters"] == 1
