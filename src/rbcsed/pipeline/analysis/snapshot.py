"""A rendered picture of one frame of a scene: the cells as shaded triangulated surfaces coloured by cluster,
inside the outline of the periodic box (the analogue of Darras et al. 2022, Fig. 1b/1c/1f).

Rendering is matplotlib's mplot3d (``Poly3DCollection``, Agg backend: headless, no OpenGL), with the shading
computed here: each triangle gets the Lambert term of a fixed light, two-sided (the light direction is taken on
whichever side of the triangle faces it, so the orientation of the triangles does not matter),

    I = k_a + k_d |n_t . l|,    k_a = 0.35, k_d = 0.65,

applied to its cluster's colour (n_t the unit normal of the triangle, l the unit light direction). mplot3d sorts the
triangles by depth (painter's algorithm); for closed, non-intersecting membranes this is what one sees. The largest
cluster is red, the other clusters of two or more cells take the colours of the ``tab10`` cycle (red left out),
single cells are grey.

Triangles: the membrane topology (``topology.data``) holds the bonds (mesh edges) of every cell; the faces of a
closed triangulated surface are the 3-cycles of its edge graph. A genus-0 cell of V vertices has 2V - 4 of them
(Euler); a mesh with a non-face 3-cycle (a vertex of degree 3 makes none; icosphere-like meshes have none) would get
an extra, hidden triangle, which does not change the picture.

Cells are drawn whole (made whole as in :mod:`rbcsed.pipeline.analysis.percolation`) and put at the periodic image
whose centroid lies in the box, so cells crossing a face of the box stick out of the outline.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from rbcsed.core.errors import ParameterError
from rbcsed.core.geometry import image_flags, unwrap, wrap

LIGHT_DIRECTION = np.array([0.4, -0.5, 0.77])
AMBIENT = 0.35
DIFFUSE = 0.65
LARGEST_COLOUR = (0.84, 0.15, 0.16)
SINGLE_COLOUR = (0.72, 0.72, 0.72)


def triangles_from_bonds(bonds, n_atoms: int) -> np.ndarray:
    """The 3-cycles (i < j < k) of the undirected graph with edges ``bonds`` (m, 2).

    The faces of closed triangulated surfaces given by their edges (module docstring). Returns (t, 3) int64.
    Self-loops and repeated edges are ignored.

    Parameters
    ----------
    bonds : array_like of int
        Edges as 0-based atom index pairs, shape (m, 2).
    n_atoms : int
        Number of atoms (every index must be below it).

    Returns
    -------
    numpy.ndarray
        The triangles, shape (t, 3), int64, each row sorted (i < j < k); (0, 3) without edges.

    Raises
    ------
    ParameterError
        A bond names an atom index >= ``n_atoms``.
    """
    e = np.sort(np.asarray(bonds, dtype=np.int64).reshape(-1, 2), axis=1)
    e = np.unique(e[e[:, 0] != e[:, 1]], axis=0)
    if e.size == 0:
        return np.empty((0, 3), dtype=np.int64)
    if e.max() >= n_atoms:
        raise ParameterError("bond atom index", int(e.max()), f"must be < the number of atoms {n_atoms}")
    order = np.lexsort((e[:, 1], e[:, 0]))
    e = e[order]
    start = np.searchsorted(e[:, 0], np.arange(n_atoms + 1))  # upper neighbours of i: e[start[i]:start[i+1], 1]
    key = e[:, 0] * n_atoms + e[:, 1]
    cnt = start[e[:, 0] + 1] - start[e[:, 0]]  # for edge (i, j): candidates k among the upper neighbours of i
    rep = np.repeat(np.arange(e.shape[0]), cnt)
    within = np.arange(rep.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    k = e[start[e[rep, 0]] + within, 1]
    i, j = e[rep, 0], e[rep, 1]
    keep = k > j
    i, j, k = i[keep], j[keep], k[keep]
    closed = np.isin(j * n_atoms + k, key)
    return np.column_stack([i[closed], j[closed], k[closed]])


def _cluster_colours(rank: np.ndarray, sizes_by_rank: np.ndarray) -> np.ndarray:
    import matplotlib

    cycle = [c for k, c in enumerate(matplotlib.colormaps["tab10"].colors) if k != 3]  # tab10 red is index 3
    out = np.empty((rank.size, 3))
    for c, r in enumerate(rank):
        if r == 0 and sizes_by_rank[0] > 1:
            out[c] = LARGEST_COLOUR
        elif sizes_by_rank[r] == 1:
            out[c] = SINGLE_COLOUR
        else:
            out[c] = cycle[(r - 1) % len(cycle)]
    return out


def box_edges(L) -> list[np.ndarray]:
    """The 12 edges of the box [0, Lx] x [0, Ly] x [0, Lz] as (2, 3) arrays.

    Parameters
    ----------
    L : array_like of float
        Edge lengths (Lx, Ly, Lz), um.

    Returns
    -------
    list of numpy.ndarray
        12 arrays of shape (2, 3): the two end points of each edge.
    """
    L = np.asarray(L, dtype=float)
    corners = np.array(list(np.ndindex(2, 2, 2)), dtype=float)
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.sum(corners[a] != corners[b]) == 1:
                edges.append(np.vstack([corners[a], corners[b]]) * L)
    return edges


def render_frame(points, cell_ids, triangles, box, out_png, *, cutoff_um: float, title: str = "",
                 elevation_deg: float = 22.0, azimuth_deg: float = -58.0, size_in: float = 6.0,
                 dpi: int = 110, edge_width: float = 0.15) -> dict:
    """Draw one frame as a PNG (module docstring).

    ``points`` (N, 3) vertex positions, ``cell_ids`` (N,) cell of each vertex, ``triangles`` (t, 3) vertex indices
    (all three of one cell), ``box`` the orthorhombic box, ``cutoff_um`` the contact distance of the clusters.
    Returns what was drawn (cells, triangles, clusters, the largest cluster's size) and the wall time ``render_s``.
    The clusters come from :func:`rbcsed.pipeline.analysis.percolation.wrapping`; the PNG is written atomically.

    Parameters
    ----------
    points : array_like
        Vertex positions, shape (N, 3), um (wrapped or not).
    cell_ids : array_like
        Cell label of each vertex, shape (N,).
    triangles : array_like of int
        Vertex indices of the triangles, shape (t, 3).
    box : array_like
        Orthorhombic box: (Lx, Ly, Lz) or MDAnalysis dimensions with 90 degree angles, um.
    out_png : str or pathlib.Path
        Image file to write (parent folders created).
    cutoff_um : float
        Contact distance of the clusters, um.
    title : str, optional
        First line of the picture's title (above the caption); default none.
    elevation_deg : float, optional
        Camera elevation, degrees; default 22.
    azimuth_deg : float, optional
        Camera azimuth, degrees; default -58.
    size_in : float, optional
        Figure edge, inches; default 6.
    dpi : int, optional
        Resolution, dots per inch; default 110.
    edge_width : float, optional
        Line width of the triangle edges, points; default 0.15.

    Returns
    -------
    dict
        ``out`` (path), ``n_cells``, ``n_triangles``, ``n_clusters``, ``largest_cluster_cells``, ``percolating``
        (in x and y), ``mean_contacts`` (contacting cells per cell) and ``render_s`` (wall time, s).

    Raises
    ------
    ParameterError
        No triangles, a triangle index out of range, a triangle joining two cells, or points, cell labels, box or
        cutoff refused by :func:`rbcsed.pipeline.analysis.percolation.wrapping`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from rbcsed.pipeline.analysis.percolation import _compact_ids, _whole_cells, box_lengths, wrapping

    t0 = time.perf_counter()
    x = np.asarray(points, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if tri.size == 0:
        raise ParameterError("triangles", 0, "must be at least one (the topology needs the bonds of the mesh)")
    if tri.max() >= x.shape[0] or tri.min() < 0:
        raise ParameterError("triangle vertex index", int(tri.max()), f"must be in 0..{x.shape[0] - 1}")
    L = box_lengths(box)
    res = wrapping(x, cell_ids, L, cutoff_um)
    _, cell = _compact_ids(cell_ids, x.shape[0])
    if np.any(cell[tri[:, 0]] != cell[tri[:, 1]]) or np.any(cell[tri[:, 0]] != cell[tri[:, 2]]):
        raise ParameterError("triangles", "a triangle joining two cells", "must have its 3 vertices in one cell")
    xw = wrap(x, L)
    n, _, _ = _whole_cells(xw, cell, res["n_cells"], L, cutoff_um)
    u = unwrap(xw, n, L)
    centres = res["centres"]
    u -= (image_flags(centres, L) * L)[cell]  # the image whose centroid is in the box

    rank = res["cell_cluster"]
    sizes = np.asarray(res["cluster_sizes"])
    base = _cluster_colours(rank, sizes)[cell[tri[:, 0]]]
    v = u[tri]
    normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    light = LIGHT_DIRECTION / np.linalg.norm(LIGHT_DIRECTION)
    shade = AMBIENT + DIFFUSE * np.abs(normal @ light)
    faces = np.clip(base * shade[:, None], 0.0, 1.0)

    fig = plt.figure(figsize=(size_in, size_in))
    ax = fig.add_subplot(projection="3d")
    coll = Poly3DCollection(v, facecolors=faces, edgecolors=np.clip(faces * 0.75, 0, 1), linewidths=edge_width)
    ax.add_collection3d(coll)
    for edge in box_edges(L):
        ax.plot(edge[:, 0], edge[:, 1], edge[:, 2], color="k", lw=0.8)
    lo = np.minimum(u.min(axis=0), 0.0)
    hi = np.maximum(u.max(axis=0), L)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=elevation_deg, azim=azimuth_deg)
    ax.set_axis_off()
    big = int(res["largest_cluster_cells"])
    plural = "s" if res["n_clusters"] != 1 else ""
    caption = (f"{res['n_cells']} cells, {res['n_clusters']} cluster{plural}; largest (red) {big} cells, "
               f"{'percolating' if res['percolating'] else 'not percolating'} in x and y; "
               f"z = {res['mean_contacts']:.2f} contacts per cell; box {L[0]:.3g} um")
    ax.set_title((title + "\n" if title else "") + caption, fontsize=8)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.93)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_png.with_name(f".{out_png.stem}.{os.getpid()}.tmp.png")  # atomic: a killed job leaves no PNG
    fig.savefig(tmp, dpi=dpi, metadata={"Software": None})
    os.replace(tmp, out_png)
    plt.close(fig)
    return {"out": str(out_png), "n_cells": int(res["n_cells"]), "n_triangles": int(tri.shape[0]),
            "n_clusters": int(res["n_clusters"]), "largest_cluster_cells": big,
            "percolating": bool(res["percolating"]), "mean_contacts": float(res["mean_contacts"]),
            "render_s": float(time.perf_counter() - t0)}


def render_snapshot(topology, trajectory, out_png, *, frame: int = -1, cutoff_um: float,
                    atom_style: str | None = None, title: str = "", **kwargs) -> dict:
    """Render frame ``frame`` (default the last) of a scene's membrane trajectory (:func:`render_frame`).

    The triangles come from the topology's bonds (:func:`triangles_from_bonds`); the cell of each vertex is its
    residue ID (the molecule ID of the DATA file).

    Parameters
    ----------
    topology : str or pathlib.Path
        The scene's membrane topology (LAMMPS DATA file with bonds).
    trajectory : str or pathlib.Path or None
        The membrane trajectory (DCD), or None: the topology's coordinates.
    out_png : str or pathlib.Path
        Image file to write.
    frame : int, optional
        Frame index, negative from the end; default -1 (the last).
    cutoff_um : float
        Contact distance of the clusters, um.
    atom_style : str or None, optional
        Atoms-section columns of the DATA file; default None: ``DEFAULT_ATOM_STYLE``.
    title : str, optional
        First line of the title; default none.
    **kwargs
        Further options of :func:`render_frame` (view, size, dpi, edge width).

    Returns
    -------
    dict
        The record of :func:`render_frame` with ``frame`` (the frame index drawn).

    Raises
    ------
    ParameterError
        A file is missing, ``frame`` is out of range, the topology has no bonds, the frame has no box, or
        :func:`render_frame` refuses the frame.
    """
    from rbcsed.pipeline.analysis.universe import DEFAULT_ATOM_STYLE, open_scene

    u = open_scene(topology, trajectory, atom_style=atom_style or DEFAULT_ATOM_STYLE)
    n_frames = len(u.trajectory)
    if not -n_frames <= frame < n_frames:
        raise ParameterError("--frame", frame, f"must be in {-n_frames}..{n_frames - 1} ({n_frames} frames)")
    if not hasattr(u, "bonds") or len(u.bonds) == 0:
        raise ParameterError("topology", str(topology), "must hold the bonds of the membrane mesh")
    tri = triangles_from_bonds(u.bonds.indices, u.atoms.n_atoms)
    ts = u.trajectory[frame]
    if ts.dimensions is None:
        raise ParameterError("box of frame", ts.frame, "must be set (periodic box needed)")
    out = render_frame(u.atoms.positions, u.atoms.resids, tri, ts.dimensions, out_png, cutoff_um=cutoff_um,
                       title=title, **kwargs)
    out["frame"] = int(ts.frame)
    return out
