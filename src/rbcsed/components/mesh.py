"""Triangulated red-blood-cell membrane: the Evans-Fung biconcave shape at a chosen vertex count.

Shape (Evans & Fung 1972, Microvasc. Res. 4:335; coefficients as in the project's reference README):

    r = R0 sin(eta),   z = (R0/2) cos(eta) (C0 + C2 sin^2 eta + C4 sin^4 eta),
    R0 = 3.91 um, C0 = 0.207161, C2 = 2.002558, C4 = -1.122762   (A ~ 134.1 um^2, V ~ 94.1 um^3).

With a unit-sphere point p = (sin eta cos phi, sin eta sin phi, cos eta) the shape is the smooth map

    M(p) = (R0 px, R0 py, (R0/2) pz f(px^2 + py^2)),   f(s) = C0 + C2 s + C4 s^2  (> 0 on [0, 1]),

whose Jacobian determinant (R0^3/2) f is positive, so a sphere triangulation oriented outward maps to an outward
oriented cell. Construction (one module, no external mesher):

1. ``nv`` points on the sphere by the Fibonacci (golden-angle) spiral; their convex hull is a Delaunay
   triangulation of the sphere (closed, genus 0, 2 nv - 4 triangles).
2. Relaxation toward uniform edges *in the mapped shape*: each vertex moves along the spring force
   sum_j (l_ij - l_target) e_ij computed on M(p), pulled back to the sphere through the tangent-plane Jacobian of
   M (least squares), then renormalised onto the sphere; l_target is the edge of an equilateral triangle of area
   A/Nt. Edge flips (Delaunay criterion in the mapped shape: flip when the two opposite angles sum above pi)
   alternate with relaxation, which removes the thin triangles a sphere Delaunay mesh gets near the rim.
3. Topology: edges (bonds), oriented triangles, and one dihedral quadruple per edge, ordered (c, a, b, d) for
   the triangles (a, b, c) and (b, a, d) sharing edge a-b (see :func:`dihedrals`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from rbcsed.core.errors import ParameterError

# the shape's coefficients; its radius R0 is rbcsed.core.constants.EVANS_FUNG_R0_UM (3.91 um), passed by the callers
EVANS_FUNG_C0 = 0.207161
EVANS_FUNG_C2 = 2.002558
EVANS_FUNG_C4 = -1.122762

NV_MIN = 50
NV_MAX = 20000


# ----------------------------------------------------------------------------------------------------------- shape
def _f(s):
    return EVANS_FUNG_C0 + EVANS_FUNG_C2 * s + EVANS_FUNG_C4 * s * s


def _df(s):
    return EVANS_FUNG_C2 + 2.0 * EVANS_FUNG_C4 * s


def evans_fung_map(p: np.ndarray, *, radius_um: float) -> np.ndarray:
    """Map unit-sphere points ``p`` (n, 3) to the Evans-Fung biconcave surface (um), Evans & Fung 1972.

    M(p) = (R0 px, R0 py, (R0/2) pz f(px^2 + py^2)) with f(s) = C0 + C2 s + C4 s^2 (module docstring).

    Parameters
    ----------
    p : numpy.ndarray
        Unit vectors, shape (n, 3).
    radius_um : float
        R0 (um); 3.91 um (:data:`rbcsed.core.constants.EVANS_FUNG_R0_UM`) is the Evans-Fung cell.

    Returns
    -------
    numpy.ndarray
        Points of the surface (um), shape (n, 3).
    """
    s = p[:, 0] ** 2 + p[:, 1] ** 2
    out = np.empty_like(p)
    out[:, 0] = radius_um * p[:, 0]
    out[:, 1] = radius_um * p[:, 1]
    out[:, 2] = 0.5 * radius_um * p[:, 2] * _f(s)
    return out


def _map_jacobian(p: np.ndarray, radius_um: float) -> np.ndarray:
    """dM/dp, shape (n, 3, 3): rows are the components of M, columns the components of p."""
    s = p[:, 0] ** 2 + p[:, 1] ** 2
    n = len(p)
    jac = np.zeros((n, 3, 3))
    jac[:, 0, 0] = radius_um
    jac[:, 1, 1] = radius_um
    dz = 0.5 * radius_um * p[:, 2] * _df(s) * 2.0
    jac[:, 2, 0] = dz * p[:, 0]
    jac[:, 2, 1] = dz * p[:, 1]
    jac[:, 2, 2] = 0.5 * radius_um * _f(s)
    return jac


def fibonacci_sphere(nv: int) -> np.ndarray:
    """``nv`` nearly uniform unit vectors on the golden-angle spiral (Gonzalez 2010, Math. Geosci. 42:49).

    Parameters
    ----------
    nv : int
        Number of points.

    Returns
    -------
    numpy.ndarray
        Unit vectors, shape (nv, 3), with z = 1 - (2 i + 1) / nv for i = 0 .. nv-1.
    """
    i = np.arange(nv) + 0.5
    z = 1.0 - 2.0 * i / nv
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


# ----------------------------------------------------------------------------------------------------------- geometry
def triangle_areas(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Area of each triangle, A_t = |(x_b - x_a) x (x_c - x_a)| / 2.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3).
    tri : numpy.ndarray
        Triangles (a, b, c) as vertex indices, shape (nt, 3).

    Returns
    -------
    numpy.ndarray
        Areas, shape (nt,), in the square of the unit of ``x`` (um^2 for um).
    """
    n = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
    return 0.5 * np.linalg.norm(n, axis=1)


def surface_area(x: np.ndarray, tri: np.ndarray) -> float:
    """Total area of the triangulated surface (um^2 if x in um).

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3).
    tri : numpy.ndarray
        Triangles as vertex indices, shape (nt, 3).

    Returns
    -------
    float
        Sum of the triangle areas (:func:`triangle_areas`).
    """
    return float(triangle_areas(x, tri).sum())


def enclosed_volume(x: np.ndarray, tri: np.ndarray) -> float:
    """Volume enclosed by an outward-oriented closed triangulation.

    V = sum_t x_a . (x_b x x_c) / 6 (divergence theorem); positive for outward orientation.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3).
    tri : numpy.ndarray
        Triangles (a, b, c) as vertex indices, shape (nt, 3), closed surface.

    Returns
    -------
    float
        V, in the cube of the unit of ``x`` (um^3 for um); negative for an inward-oriented mesh.
    """
    return float(np.einsum("ij,ij->i", x[tri[:, 0]], np.cross(x[tri[:, 1]], x[tri[:, 2]])).sum() / 6.0)


def triangle_angles(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Interior angles (rad), shape (nt, 3): the angle at vertex k of each triangle.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3).
    tri : numpy.ndarray
        Triangles as vertex indices, shape (nt, 3).

    Returns
    -------
    numpy.ndarray
        Column k holds the angle at vertex ``tri[:, k]``, in [0, pi].
    """
    out = np.empty((len(tri), 3))
    for k in range(3):
        a, b, c = tri[:, k], tri[:, (k + 1) % 3], tri[:, (k + 2) % 3]
        u, v = x[b] - x[a], x[c] - x[a]
        cosang = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        out[:, k] = np.arccos(np.clip(cosang, -1.0, 1.0))
    return out


# ----------------------------------------------------------------------------------------------------------- topology
def edges_of(tri: np.ndarray) -> np.ndarray:
    """Unique undirected edges (i < j), sorted, of a triangulation.

    Parameters
    ----------
    tri : numpy.ndarray
        Triangles as vertex indices, shape (nt, 3).

    Returns
    -------
    numpy.ndarray
        Edges (i, j) with i < j, shape (ne, 2), in lexicographic order.
    """
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def dihedrals(tri: np.ndarray) -> np.ndarray:
    """One quadruple (c, a, b, d) per edge a-b, for the triangles (a, b, c) and (b, a, d) that share it.

    In a consistently (outward) oriented mesh edge a->b appears in exactly one triangle and b->a in its
    neighbour. The order (c, a, b, d) puts the shared edge in the middle, as LAMMPS dihedrals expect. Its
    signed LAMMPS dihedral angle is phi = theta + 180 deg (mod 360 deg), 180 deg for a flat pair, with theta the
    bending angle between the two outward normals, positive where the surface is convex (measured against the
    analytic energy: rbcsed.components.membrane.LAMMPS_PHASE_SIGN).

    Parameters
    ----------
    tri : numpy.ndarray
        Consistently (outward) oriented triangles of a closed mesh, shape (nt, 3).

    Returns
    -------
    numpy.ndarray
        Quadruples (c, a, b, d), shape (ne, 4), int64, one per edge a-b with a < b.

    Raises
    ------
    ValueError
        If an edge belongs to one triangle only (the mesh is not closed and consistently oriented).
    """
    directed = {}
    for i, j, k in tri:
        for a, b, c in ((i, j, k), (j, k, i), (k, i, j)):
            directed[(a, b)] = c
    out = []
    for (a, b), c in directed.items():
        if a < b:
            d = directed.get((b, a))
            if d is None:
                raise ValueError(f"edge {a}-{b} has one triangle only: the mesh is not closed and oriented")
            out.append((c, a, b, d))
    return np.array(out, dtype=np.int64)


def orient_outward(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Reorder each triangle of a star-shaped closed surface around the origin so its normal points outward.

    A triangle is flipped (its last two vertices swapped) when its normal points towards the origin, as seen from
    its centroid.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3), star-shaped around the origin.
    tri : numpy.ndarray
        Triangles as vertex indices, shape (nt, 3); not modified.

    Returns
    -------
    numpy.ndarray
        The reoriented copy of ``tri``.
    """
    n = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
    centroid = x[tri].mean(axis=1)
    flip = np.einsum("ij,ij->i", n, centroid) < 0
    tri = tri.copy()
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri


# ----------------------------------------------------------------------------------------------------------- quality
@dataclass
class MeshQuality:
    """Triangle quality of a mesh: angles in degrees, edge lengths in um."""

    min_angle_deg: float
    mean_edge_um: float
    edge_cv: float  # std / mean of the edge lengths
    edge_min_over_mean: float
    edge_max_over_mean: float

    def to_json(self) -> dict:
        """The quality numbers as a dict ready for :func:`json.dump`.

        Returns
        -------
        dict
        """
        return dict(self.__dict__)


def mesh_quality(x: np.ndarray, tri: np.ndarray) -> MeshQuality:
    """Minimum interior angle and edge-length spread of a triangulation.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions (um), shape (nv, 3).
    tri : numpy.ndarray
        Triangles as vertex indices, shape (nt, 3).

    Returns
    -------
    MeshQuality
        Minimum angle (deg), mean edge (um), and the coefficient of variation, minimum and maximum of the edge
        lengths relative to their mean.
    """
    e = edges_of(tri)
    lengths = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    mean = float(lengths.mean())
    return MeshQuality(
        min_angle_deg=float(np.degrees(triangle_angles(x, tri).min())),
        mean_edge_um=mean,
        edge_cv=float(lengths.std() / mean),
        edge_min_over_mean=float(lengths.min() / mean),
        edge_max_over_mean=float(lengths.max() / mean),
    )


# ----------------------------------------------------------------------------------------------------------- the mesh
@dataclass
class CellMesh:
    """A closed, outward-oriented triangulated cell (coordinates in um, centred at the origin, axis z)."""

    vertices_um: np.ndarray  # (nv, 3)
    triangles: np.ndarray  # (nt, 3), outward oriented
    sphere_points: np.ndarray = field(repr=False, default=None)  # the unit-sphere parameters of the vertices

    @property
    def nv(self) -> int:
        """Number of vertices."""
        return len(self.vertices_um)

    @property
    def edges(self) -> np.ndarray:
        """Unique edges (i < j), shape (ne, 2) (:func:`edges_of`)."""
        return edges_of(self.triangles)

    @property
    def dihedrals(self) -> np.ndarray:
        """One quadruple (c, a, b, d) per edge, shape (ne, 4) (:func:`dihedrals`)."""
        return dihedrals(self.triangles)

    @property
    def area_um2(self) -> float:
        """Surface area (um^2)."""
        return surface_area(self.vertices_um, self.triangles)

    @property
    def volume_um3(self) -> float:
        """Enclosed volume (um^3)."""
        return enclosed_volume(self.vertices_um, self.triangles)

    def quality(self) -> MeshQuality:
        """Triangle quality of the mesh (:func:`mesh_quality`)."""
        return mesh_quality(self.vertices_um, self.triangles)

    def edge_lengths_um(self) -> np.ndarray:
        """Length (um) of every edge, in the order of :attr:`edges`."""
        e = self.edges
        return np.linalg.norm(self.vertices_um[e[:, 0]] - self.vertices_um[e[:, 1]], axis=1)

    def summary(self) -> dict:
        """Counts (vertices, triangles, edges), Euler characteristic (2 for a closed genus-0 mesh), area (um^2),
        volume (um^3) and the fields of :meth:`quality`, as a JSON-ready dict."""
        e = self.edges
        return {
            "nv": self.nv,
            "n_triangles": len(self.triangles),
            "n_edges": len(e),
            "euler_characteristic": self.nv - len(e) + len(self.triangles),
            "area_um2": self.area_um2,
            "volume_um3": self.volume_um3,
            **self.quality().to_json(),
        }

    def write(self, out_dir) -> dict:
        """Write ``mesh.off`` (vertices + triangles), ``topology.npz`` (edges, triangles, dihedrals) and
        ``quality.json`` into ``out_dir``; return the summary.

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder, created if missing; existing files of these names are overwritten.

        Returns
        -------
        dict
            :meth:`summary`, the content of ``quality.json``.
        """
        import json
        from pathlib import Path

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "mesh.off", "w") as fh:
            fh.write(f"OFF\n{self.nv} {len(self.triangles)} {len(self.edges)}\n")
            np.savetxt(fh, self.vertices_um, fmt="%.10f")
            np.savetxt(fh, np.column_stack([np.full(len(self.triangles), 3), self.triangles]), fmt="%d")
        np.savez(out / "topology.npz", vertices_um=self.vertices_um, triangles=self.triangles,
                 edges=self.edges, dihedrals=self.dihedrals)
        summary = self.summary()
        (out / "quality.json").write_text(json.dumps(summary, indent=2) + "\n")
        return summary


def _relax(p, tri, radius_um, n_iter, step=0.15):
    """Move sphere points so that the mapped edges approach the equilateral length (see module docstring)."""
    e = edges_of(tri)
    for _ in range(n_iter):
        x = evans_fung_map(p, radius_um=radius_um)
        area = surface_area(x, tri)
        l_target = np.sqrt(4.0 * area / (np.sqrt(3.0) * len(tri)))
        d = x[e[:, 1]] - x[e[:, 0]]
        length = np.linalg.norm(d, axis=1)
        fvec = ((length - l_target) / length)[:, None] * d  # pulls a toward b when the edge is too long
        force = np.zeros_like(x)
        np.add.at(force, e[:, 0], fvec)
        np.add.at(force, e[:, 1], -fvec)
        dx = step * force
        # tangent basis of the sphere at p and the Jacobian of the map restricted to it
        ref = np.where(np.abs(p[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
        t1 = np.cross(p, ref)
        t1 /= np.linalg.norm(t1, axis=1)[:, None]
        t2 = np.cross(p, t1)
        jac = _map_jacobian(p, radius_um)
        jt = np.stack([np.einsum("nij,nj->ni", jac, t1), np.einsum("nij,nj->ni", jac, t2)], axis=2)  # (n,3,2)
        jtj = np.einsum("nki,nkj->nij", jt, jt)
        rhs = np.einsum("nki,nk->ni", jt, dx)
        du = np.linalg.solve(jtj, rhs[..., None])[..., 0]
        p = p + du[:, 0:1] * t1 + du[:, 1:2] * t2
        p /= np.linalg.norm(p, axis=1)[:, None]
    return p


def _flip_edges(x, tri, max_passes=10):
    """Delaunay edge flips in 3-D: flip edge a-b of triangles (a,b,c), (b,a,d) when angle(c) + angle(d) > pi."""
    tri = [list(t) for t in tri]
    for _ in range(max_passes):
        directed = {}
        for t, (i, j, k) in enumerate(tri):
            directed[(i, j)] = (t, k)
            directed[(j, k)] = (t, i)
            directed[(k, i)] = (t, j)
        edge_set = {tuple(sorted(ab)) for ab in directed}
        flipped = 0
        touched = set()
        for (a, b), (t1, c) in list(directed.items()):
            if a > b or (b, a) not in directed:
                continue
            t2, d = directed[(b, a)]
            if t1 in touched or t2 in touched or tuple(sorted((c, d))) in edge_set:
                continue

            def angle(apex, u, v):
                p, q = x[u] - x[apex], x[v] - x[apex]
                return np.arccos(np.clip(p @ q / (np.linalg.norm(p) * np.linalg.norm(q)), -1, 1))

            if angle(c, a, b) + angle(d, a, b) > np.pi + 1e-9:
                tri[t1] = [c, a, d]
                tri[t2] = [d, b, c]
                edge_set.discard(tuple(sorted((a, b))))
                edge_set.add(tuple(sorted((c, d))))
                touched.update((t1, t2))
                flipped += 1
        if not flipped:
            break
    return np.array(tri, dtype=np.int64)


def biconcave_mesh(nv: int = 500, *, radius_um: float, n_relax: int = 300) -> CellMesh:
    """Triangulate the Evans-Fung biconcave RBC with ``nv`` vertices (see the module docstring for the method).

    ``radius_um`` scales the shape (R0 of Evans & Fung, :data:`rbcsed.core.constants.EVANS_FUNG_R0_UM`: 3.91 um gives
    A ~ 134.1 um^2, V ~ 94.1 um^3).

    Parameters
    ----------
    nv : int, default 500
        Number of vertices, an integer from ``NV_MIN`` = 50 to ``NV_MAX`` = 20000.
    radius_um : float
        R0 (um), > 0.
    n_relax : int, default 300
        Relaxation budget: five relaxation stages of ``n_relax // 4`` iterations each, alternating with four
        passes of edge flips.

    Returns
    -------
    CellMesh
        The outward-oriented mesh (um), with its unit-sphere parameters in ``sphere_points``.

    Raises
    ------
    ParameterError
        If ``nv`` is not an integer in [NV_MIN, NV_MAX] or ``radius_um`` is not > 0.
    """
    if not isinstance(nv, (int, np.integer)) or not NV_MIN <= nv <= NV_MAX:
        raise ParameterError("nv", nv, f"must be an integer vertex count between {NV_MIN} and {NV_MAX}")
    if not radius_um > 0:
        raise ParameterError("radius_um", radius_um, "must be > 0 um")
    p = fibonacci_sphere(int(nv))
    tri = orient_outward(p, ConvexHull(p).simplices.astype(np.int64))
    for _ in range(4):
        p = _relax(p, tri, radius_um, n_relax // 4)
        tri = _flip_edges(evans_fung_map(p, radius_um=radius_um), tri)
    p = _relax(p, tri, radius_um, n_relax // 4)
    x = evans_fung_map(p, radius_um=radius_um)
    return CellMesh(vertices_um=x, triangles=tri, sphere_points=p)
