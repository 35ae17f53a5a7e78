"""Structural observables of a cell suspension, frame by frame: contacts per cell, face-to-face (rouleau) order,
cluster sizes, and how far the cells moved.

Definitions (docs/analysis.md, "Structure")
-------------------------------------------
* **Cell axis** n_i: the symmetry axis of a biconcave disc is the principal axis of its gyration tensor
  S = < (r - c)(r - c)^T > (over the cell's vertices, whole/unwrapped, c the centroid) with the **smallest**
  eigenvalue: a disc of radius R and thickness h << R has eigenvalues ~R^2/4, R^2/4 along the disc and ~h^2/12
  across it (Theodorou & Suter 1985, Macromolecules 18:1206, for the gyration tensor and its shape descriptors).
  The sign of n is arbitrary, so only |n_i . n_j| is used.
* **Contacts per cell**: z = 2 P / C with P the number of distinct cell pairs in contact (a pair touching through
  two periodic images counts once) and C the number of cells; contact as in
  :mod:`rbcsed.pipeline.analysis.percolation` (two vertices closer than the contact cutoff).
* **Face-to-face fraction** (rouleau order parameter): among the contacting pairs, the fraction that are
  (1) aligned, |n_i . n_j| > 0.9 (axes within 25.8 degrees), and (2) stacked: the line between the two centres
  makes an angle of at most 60 degrees with their mean axis, |d_hat . n_bar| > 0.5 (a lateral offset below about
  sqrt(3) times the centre spacing along the axis, i.e. the faces overlap). Criterion (2) excludes two discs that
  lie side by side in one plane and touch rim to rim: their axes are parallel too, but they form no rouleau (cells
  that settle flat would otherwise look like rouleaux). The axis-only fraction (1) is reported as
  ``aligned_fraction``. A frame without contacts has NaN for both.
* **Cluster-size distribution**: P(s) = s N_s / C, the fraction of cells that belong to a cluster of s cells
  (N_s clusters of size s; sum_s P(s) = 1), and the weight-average cluster size S_w = sum_s s P(s)
  (Stauffer & Aharony, "Introduction to percolation theory", Sec. 2.3: the mean size of the cluster a randomly
  picked cell belongs to).
* **RMS displacement**: each cell's centroid is followed from frame to frame by the minimum image of its step
  (valid while a centroid moves less than half a box edge between analysed frames); its displacement from the first
  to the last frame, minus the displacement of the box's centre of mass (vertex-weighted mean of the cells), RMS
  over the cells.
"""

from __future__ import annotations

import numpy as np

from rbcsed.core.errors import ParameterError
from rbcsed.core.geometry import minimum_image

ALIGN_COS = 0.9
"""|n_i . n_j| above which two cell axes count as aligned."""
STACK_COS = 0.5
"""|d_hat . n_bar| above which the line between two cell centres runs along their mean axis (60 degrees)."""


def centres_and_axes(u, cell, n_cells):
    """Centroid, symmetry axis and gyration eigenvalues of each cell.

    Centroid (C, 3), symmetry axis (C, 3, unit, smallest-eigenvalue eigenvector of the gyration tensor) and the
    three gyration eigenvalues (C, 3, ascending, length^2) of each cell from whole coordinates ``u`` (N, 3) and
    the cell index 0..C-1 of every vertex.

    Parameters
    ----------
    u : array_like, shape (N, 3)
        Vertex positions, each cell whole (unwrapped), in any length unit (um in the package).
    cell : array_like of int, shape (N,)
        Cell index 0..C-1 of every vertex.
    n_cells : int
        Number of cells C.

    Returns
    -------
    centres : numpy.ndarray, shape (C, 3)
        Vertex centroid of each cell (unit of ``u``).
    axes : numpy.ndarray, shape (C, 3)
        Unit symmetry axis of each cell (sign arbitrary).
    eigenvalues : numpy.ndarray, shape (C, 3)
        Gyration-tensor eigenvalues, ascending (unit of ``u`` squared).

    Raises
    ------
    ParameterError
        If a cell index in 0..C-1 has no vertex.
    """
    u = np.asarray(u, dtype=float)
    cell = np.asarray(cell, dtype=np.int64)
    count = np.bincount(cell, minlength=n_cells).astype(float)
    if np.any(count == 0):
        raise ParameterError("cells", int(np.sum(count == 0)), "must each have at least one vertex")
    c = np.stack([np.bincount(cell, weights=u[:, k], minlength=n_cells) for k in range(3)], axis=1) / count[:, None]
    d = u - c[cell]
    s = np.empty((n_cells, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            s[:, i, j] = s[:, j, i] = np.bincount(cell, weights=d[:, i] * d[:, j], minlength=n_cells) / count
    w, v = np.linalg.eigh(s)
    return c, v[:, :, 0], w


def distinct_pairs(a, b, s):
    """The distinct cell pairs (A < B) of a contact list with image shifts, and the first listed shift of each.

    A pair touching through two periodic images counts once.

    Parameters
    ----------
    a, b : array_like of int, shape (K,)
        Cell indices of each contact, A < B as listed by
        :func:`rbcsed.pipeline.analysis.percolation.cell_contacts`.
    s : array_like of int, shape (K, 3)
        Image shift of each contact (cell B touches cell A shifted by ``s`` box edges).

    Returns
    -------
    a, b : numpy.ndarray of int64, shape (P,)
        The distinct pairs, sorted by (A, B).
    s : numpy.ndarray of int64, shape (P, 3)
        The first listed shift of each pair.
    """
    a, b, s = np.asarray(a, np.int64), np.asarray(b, np.int64), np.asarray(s, np.int64).reshape(-1, 3)
    if a.size == 0:
        return a, b, s
    key = a * (max(int(b.max()), int(a.max())) + 1) + b
    _, first = np.unique(key, return_index=True)
    return a[first], b[first], s[first]


def pair_alignment(axes, centres, a, b, s, box_um):
    """|n_A . n_B| and |d_hat . n_bar| of each contact pair.

    d = c_B + s L - c_A (the separation under which the two cells touch), n_bar = unit(n_A + sign(n_A . n_B) n_B).

    Parameters
    ----------
    axes : numpy.ndarray, shape (C, 3)
        Unit symmetry axis n of each cell (:func:`centres_and_axes`).
    centres : numpy.ndarray, shape (C, 3)
        Centroid c of each cell (um).
    a, b : numpy.ndarray of int, shape (P,)
        Cell indices of each contact pair.
    s : numpy.ndarray of int, shape (P, 3)
        Image shift of each pair, in box edges.
    box_um : float or array_like, shape (3,)
        Box edge(s) L (um).

    Returns
    -------
    cos_axes : numpy.ndarray, shape (P,)
        |n_A . n_B|.
    cos_stack : numpy.ndarray, shape (P,)
        |d_hat . n_bar|; 0 for a pair at zero separation.
    """
    L = np.asarray(box_um, dtype=float)
    na, nb = axes[a], axes[b]
    dot = np.einsum("ij,ij->i", na, nb)
    nbar = na + np.sign(dot + (dot == 0))[:, None] * nb
    nbar /= np.linalg.norm(nbar, axis=1, keepdims=True)
    d = centres[b] + s * L - centres[a]
    dn = np.linalg.norm(d, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.abs(np.einsum("ij,ij->i", d, nbar)) / dn
    return np.abs(dot), np.where(dn > 0, along, 0.0)


def contact_structure(axes, centres, a, b, s, box_um, n_cells, align_cos=ALIGN_COS, stack_cos=STACK_COS) -> dict:
    """Contacts per cell and face-to-face (rouleau) order of one frame (module docstring).

    ``mean_contacts`` (2 P / C), ``n_contact_pairs`` P, ``face_to_face_fraction`` (aligned and stacked pairs
    over P), ``aligned_fraction`` (aligned pairs over P; NaN without contacts).

    Parameters
    ----------
    axes : numpy.ndarray, shape (C, 3)
        Unit symmetry axis of each cell (:func:`centres_and_axes`).
    centres : numpy.ndarray, shape (C, 3)
        Centroid of each cell (um).
    a, b : array_like of int, shape (K,)
        Cell indices of each contact (A < B), possibly repeated for contacts through several images.
    s : array_like of int, shape (K, 3)
        Image shift of each contact, in box edges.
    box_um : float or array_like, shape (3,)
        Box edge(s) L (um).
    n_cells : int
        Number of cells C.
    align_cos : float, default ALIGN_COS
        |n_i . n_j| above which two axes count as aligned (0.9).
    stack_cos : float, default STACK_COS
        |d_hat . n_bar| above which an aligned pair counts as stacked (0.5, 60 degrees).

    Returns
    -------
    dict
        ``n_contact_pairs`` (int P), ``mean_contacts`` (2 P / C; NaN for C = 0), ``face_to_face_fraction`` and
        ``aligned_fraction`` (NaN both when P = 0).
    """
    a, b, s = distinct_pairs(a, b, s)
    p = int(a.size)
    out = {"n_contact_pairs": p, "mean_contacts": 2.0 * p / n_cells if n_cells else float("nan")}
    if p == 0:
        out.update(face_to_face_fraction=float("nan"), aligned_fraction=float("nan"))
        return out
    cos_nn, cos_dn = pair_alignment(axes, centres, a, b, s, box_um)
    aligned = cos_nn > align_cos
    out.update(face_to_face_fraction=float(np.mean(aligned & (cos_dn > stack_cos))),
               aligned_fraction=float(np.mean(aligned)))
    return out


def cluster_size_fractions(cluster_sizes, n_cells) -> np.ndarray:
    """P(s), s = 0..C: the fraction of cells in clusters of s cells (P(0) = 0), from one frame's cluster sizes.

    P(s) = s N_s / C (module docstring).

    Parameters
    ----------
    cluster_sizes : array_like of int
        The size (number of cells) of every cluster of the frame.
    n_cells : int
        Number of cells C.

    Returns
    -------
    numpy.ndarray, shape (C + 1,)
        P(s) for s = 0..C; sums to 1 when the sizes add up to C.
    """
    sizes = np.asarray(cluster_sizes, dtype=np.int64)
    n_s = np.bincount(sizes, minlength=n_cells + 1)[: n_cells + 1]
    return np.arange(n_cells + 1) * n_s / float(n_cells)


def weight_average_cluster_size(fractions) -> float:
    """S_w = sum_s s P(s): the mean size of the cluster a randomly picked cell belongs to.

    Parameters
    ----------
    fractions : array_like, shape (C + 1,)
        P(s), s = 0..C (:func:`cluster_size_fractions`).

    Returns
    -------
    float
        The weight-average cluster size S_w (cells).
    """
    f = np.asarray(fractions, dtype=float)
    return float(np.sum(np.arange(f.size) * f))


def unwrapped_centres(centres, boxes_um):
    """Centroids (T, C, 3) followed through the periodic box: each step is taken as its minimum image.

    Valid while a centroid moves less than half a box edge between frames.

    Parameters
    ----------
    centres : array_like, shape (T, C, 3)
        Cell centroids (um) of T frames.
    boxes_um : array_like, shape (T, 3) or (3,)
        Box edges (um) of each frame, or one box for all.

    Returns
    -------
    numpy.ndarray, shape (T, C, 3)
        The unwrapped centroids (um); the first frame as given.

    Raises
    ------
    ParameterError
        If ``centres`` is not a (frames, cells, 3) array.
    """
    x = np.asarray(centres, dtype=float)
    if x.ndim != 3 or x.shape[2] != 3:
        raise ParameterError("centres", f"shape {x.shape}", "must be (frames, cells, 3)")
    L = np.broadcast_to(np.asarray(boxes_um, dtype=float).reshape(-1, 3), (x.shape[0], 3))
    if x.shape[0] == 0:
        return x.copy()
    step = minimum_image(np.diff(x, axis=0), L[1:, None, :])
    return np.concatenate([x[:1], x[:1] + np.cumsum(step, axis=0)], axis=0)


def rms_displacement_series_um(centres, boxes_um, weights=None) -> np.ndarray:
    """RMS over cells of each cell's displacement from the first frame, relative to the box centre of mass.

    The centre of mass is weighted by ``weights`` per cell (e.g. vertex counts; equal by default); the result is an
    array (T,) whose last entry is the first-to-last-frame RMS displacement, in the length unit of the input (um).

    Parameters
    ----------
    centres : array_like, shape (T, C, 3)
        Cell centroids (um) of T frames, wrapped or not (:func:`unwrapped_centres`).
    boxes_um : array_like, shape (T, 3) or (3,)
        Box edges (um) of each frame, or one box for all.
    weights : array_like, shape (C,), optional
        Weight of each cell in the centre of mass; default equal weights.

    Returns
    -------
    numpy.ndarray, shape (T,)
        RMS displacement (um) of frame t from frame 0; 0 at t = 0, empty for T = 0.

    Raises
    ------
    ParameterError
        If ``centres`` is not a (frames, cells, 3) array.
    """
    u = unwrapped_centres(centres, boxes_um)
    if u.shape[0] == 0:
        return np.zeros(0)
    w = np.ones(u.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    disp = u - u[:1]
    disp -= (np.tensordot(disp, w, axes=([1], [0])) / w.sum())[:, None, :]
    return np.sqrt(np.mean(np.sum(disp * disp, axis=2), axis=1))


COMPARED = (("mean_contacts", "mean_contacts_err"), ("face_to_face_fraction", "face_to_face_fraction_err"),
            ("weight_average_cluster_size", "weight_average_cluster_size_err"),
            ("largest_cluster_fraction_mean", "largest_cluster_fraction_err"))
"""(value, error) fields of a percolation record compared by :func:`structure_difference`: contacts, face-to-face
fraction and the cluster-size distribution, the latter by its weight average S_w and its largest cluster."""


def structure_difference(a, b) -> dict:
    """The difference of two runs' structure, in standard errors.

    difference = b - a, its error sqrt(err_a^2 + err_b^2) (independent runs), sigma = |difference| / error (inf
    when both errors are zero and the values differ). An observable not determined in either run (NaN) is left
    out; an error not determined counts as zero.

    Parameters
    ----------
    a, b : rbcsed.pipeline.analysis.percolation.PercolationRecord
        The two runs' percolation records (``rbcsed analyze percolation --json``).

    Returns
    -------
    dict
        ``{observable: {a, a_err, b, b_err, difference, difference_err, sigma}}`` for the fields of
        :data:`COMPARED`.
    """
    import math

    def err_of(record, name):
        e = float(getattr(record, name))
        return e if math.isfinite(e) else 0.0

    out = {}
    for key, err_key in COMPARED:
        va, vb = float(getattr(a, key)), float(getattr(b, key))
        if not (math.isfinite(va) and math.isfinite(vb)):
            continue
        ea, eb = err_of(a, err_key), err_of(b, err_key)
        diff, err = vb - va, math.hypot(ea, eb)
        sigma = abs(diff) / err if err > 0 else (0.0 if diff == 0 else math.inf)
        out[key] = {"a": va, "a_err": ea, "b": vb, "b_err": eb, "difference": diff,
                    "difference_err": err, "sigma": sigma}
    return out
