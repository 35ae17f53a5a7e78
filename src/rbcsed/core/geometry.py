"""Geometry of a scene: the periodic orthorhombic box and the inside of a closed triangulated surface.

Periodic box (:class:`PeriodicBox`, edges L = (L_x, L_y, L_z) in um, origin at 0; the functions below take the edges
as plain arrays where a box changes from frame to frame or a hot loop wants no object):

- minimum image of a separation d: d - L rint(d / L), the image of d nearest to 0, each component in [-L/2, L/2]
  (Allen & Tildesley, "Computer Simulation of Liquids", 2nd ed. 2017, Sec. 1.6.4) [:func:`minimum_image`];
- wrapping a position into the box, x mod L in [0, L) [:func:`wrap`];
- image flags n, the integers with x = wrap(x) + n L (the convention of LAMMPS data files and dumps: an unwrapped
  position is x + n L) [:func:`image_flags`, :func:`unwrap`].

Everything broadcasts: a separation or position array of shape (..., 3) against edges of shape (3,) or (..., 3).

Inside test: the generalized winding number (Jacobson, Kavan & Sorkine-Hornung 2013, ACM Trans. Graph. 32:33),

    w(p) = (1 / 4 pi) sum_triangles Omega_t(p),

Omega_t the signed solid angle of triangle t seen from p, by the formula of Van Oosterom & Strackee (1983), IEEE
Trans. Biomed. Eng. 30:125: with a, b, c the triangle's vertices relative to p,

    tan(Omega / 2) = a . (b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|).

For a closed, consistently (outward) oriented surface w = 1 inside and 0 outside, exactly up to rounding, however
concave the cell (a biconcave RBC is fine); points are inside when w > 1/2. Everything is vectorised over points
(and chunked to bound memory).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbcsed.core.errors import ParameterError

_CHUNK = 4096


# --- the periodic box -----------------------------------------------------------------------------------------------

def _edges(edges_um):
    """Edges as given when they are a number or an array (so that a float32 separation against a Python float edge
    keeps numpy's own promotion), else as a float array."""
    if isinstance(edges_um, PeriodicBox):
        return edges_um.lengths_um
    if np.isscalar(edges_um) or isinstance(edges_um, np.ndarray):
        return edges_um
    return np.asarray(edges_um, dtype=float)


def minimum_image(d_um, edges_um):
    """Minimum image of separations in a periodic orthorhombic box: d - L rint(d / L).

    Parameters
    ----------
    d_um : array_like, shape (..., k)
        Separations (um), e.g. x_j - x_i.
    edges_um : float or array_like, shape (k,) or broadcastable to ``d_um``
        Box edges L (um); a number for a cube, (L_x, L_y, L_z), or per-row edges such as (T, 1, 3) for a box that
        changes from frame to frame.

    Returns
    -------
    numpy.ndarray
        The image of each separation nearest to 0 (each component in [-L/2, L/2]; a component at exactly +-L/2 goes
        to the even multiple, numpy's round half to even), same shape as ``d_um``.

    Notes
    -----
    The minimum-image convention (Allen & Tildesley, "Computer Simulation of Liquids", 2nd ed. 2017, Sec. 1.6.4):
    valid for distances below half the smallest edge.
    """
    d = np.asarray(d_um)
    L = _edges(edges_um)
    return d - L * np.rint(d / L)


def image_shift(d_um, edges_um) -> np.ndarray:
    """Whole box edges in separations: n = rint(d / L), so that d - n L is :func:`minimum_image` of d.

    Parameters
    ----------
    d_um : array_like, shape (..., k)
        Separations (um).
    edges_um : float or array_like
        Box edges L (um), broadcastable to ``d_um`` (see :func:`minimum_image`).

    Returns
    -------
    numpy.ndarray of int64
        The integer image counts, same shape as ``d_um``.
    """
    d = np.asarray(d_um)
    return np.rint(d / _edges(edges_um)).astype(np.int64)


def wrap(x_um, edges_um) -> np.ndarray:
    """Positions wrapped into the box: x mod L, in [0, L).

    Parameters
    ----------
    x_um : array_like, shape (..., k)
        Positions (um), anywhere.
    edges_um : float or array_like
        Box edges L (um), broadcastable to ``x_um``; the box spans [0, L) along each axis.

    Returns
    -------
    numpy.ndarray
        numpy's floored modulo ``np.mod(x, L)`` (exact: fmod, then + L for a negative remainder), with the one value
        that rounding can leave at L (a negative x a hair below a multiple of L) mapped to 0, so every component is
        in [0, L) (as periodic k-d trees, ``scipy.spatial.cKDTree(boxsize=L)``, require).
    """
    L = _edges(edges_um)
    w = np.mod(x_um, L)
    return np.where(w >= L, 0.0, w) if np.any(w >= L) else w


def image_flags(x_um, edges_um) -> np.ndarray:
    """Image flags n of positions: the integers with x = wrap(x) + n L.

    Parameters
    ----------
    x_um : array_like, shape (..., k)
        Positions (um), e.g. unwrapped coordinates of a cell.
    edges_um : float or array_like
        Box edges L (um), broadcastable to ``x_um``.

    Returns
    -------
    numpy.ndarray of int64
        n = rint((x - wrap(x)) / L): floor(x / L), consistent with :func:`wrap` also where x / L rounds onto an
        integer, so that ``unwrap(wrap(x), image_flags(x))`` gives back x (to rounding). LAMMPS's convention for
        the ``ix iy iz`` of data files and dumps.
    """
    x = np.asarray(x_um)
    L = _edges(edges_um)
    return np.rint((x - wrap(x, L)) / L).astype(np.int64)


def unwrap(x_um, flags, edges_um) -> np.ndarray:
    """Unwrapped positions from wrapped ones and their image flags: x + n L.

    Parameters
    ----------
    x_um : array_like, shape (..., k)
        Positions (um), normally wrapped into the box.
    flags : array_like of int, broadcastable to ``x_um``
        Image flags n (:func:`image_flags`; LAMMPS's ``ix iy iz``).
    edges_um : float or array_like
        Box edges L (um), broadcastable to ``x_um``.

    Returns
    -------
    numpy.ndarray
        x + n L.
    """
    return np.asarray(x_um) + np.asarray(flags) * _edges(edges_um)


@dataclass(frozen=True)
class PeriodicBox:
    """A periodic orthorhombic box [0, L_x) x [0, L_y) x [0, L_z), edges in um.

    Build it with :meth:`cube` (one edge), :meth:`from_edges` (three) or :meth:`of` (either, or a box). Its methods
    are :func:`minimum_image`, :func:`image_shift`, :func:`wrap`, :func:`image_flags` and :func:`unwrap` with this
    box's edges; each broadcasts over arrays of shape (..., 3).
    """

    edges_um: tuple[float, float, float]

    def __post_init__(self):
        edges = tuple(float(e) for e in np.asarray(self.edges_um, dtype=float).ravel())
        if len(edges) != 3 or not all(np.isfinite(e) and e > 0 for e in edges):
            raise ParameterError("box edges", tuple(np.asarray(self.edges_um).ravel().tolist()),
                                 "must be 3 finite lengths > 0 um")
        object.__setattr__(self, "edges_um", edges)

    @classmethod
    def cube(cls, edge_um: float) -> PeriodicBox:
        """A cubic box of edge ``edge_um`` (um).

        Parameters
        ----------
        edge_um : float
            The edge L (um), > 0.

        Returns
        -------
        PeriodicBox

        Raises
        ------
        ParameterError
            If the edge is not finite and > 0.
        """
        return cls((edge_um, edge_um, edge_um))

    @classmethod
    def from_edges(cls, edges_um) -> PeriodicBox:
        """A box of edges (L_x, L_y, L_z) (um).

        Parameters
        ----------
        edges_um : array_like, shape (3,)

        Returns
        -------
        PeriodicBox

        Raises
        ------
        ParameterError
            If there are not 3 edges, each finite and > 0.
        """
        return cls(tuple(np.asarray(edges_um, dtype=float).ravel()))

    @classmethod
    def of(cls, box) -> PeriodicBox:
        """``box`` itself if it is a :class:`PeriodicBox`, else the cube of a number or the box of 3 edges.

        Parameters
        ----------
        box : PeriodicBox, float or array_like of shape (3,)

        Returns
        -------
        PeriodicBox

        Raises
        ------
        ParameterError
            If the edges are not 1 or 3 finite lengths > 0.
        """
        if isinstance(box, PeriodicBox):
            return box
        edges = np.asarray(box, dtype=float).ravel()
        return cls.cube(edges[0]) if edges.size == 1 else cls.from_edges(edges)

    @property
    def lengths_um(self) -> np.ndarray:
        """The edges as a float array (3,) (um)."""
        return np.array(self.edges_um)

    @property
    def volume_um3(self) -> float:
        """L_x L_y L_z (um^3)."""
        lx, ly, lz = self.edges_um
        return lx * ly * lz

    def minimum_image(self, d_um) -> np.ndarray:
        """Minimum image of separations in this box (:func:`minimum_image`).

        Parameters
        ----------
        d_um : array_like, shape (..., 3)
            Separations (um).

        Returns
        -------
        numpy.ndarray
            d - L rint(d / L), same shape.
        """
        return minimum_image(d_um, self.lengths_um)

    def image_shift(self, d_um) -> np.ndarray:
        """Whole box edges in separations (:func:`image_shift`).

        Parameters
        ----------
        d_um : array_like, shape (..., 3)
            Separations (um).

        Returns
        -------
        numpy.ndarray of int64
            rint(d / L), same shape.
        """
        return image_shift(d_um, self.lengths_um)

    def wrap(self, x_um) -> np.ndarray:
        """Positions wrapped into this box, [0, L) (:func:`wrap`).

        Parameters
        ----------
        x_um : array_like, shape (..., 3)
            Positions (um).

        Returns
        -------
        numpy.ndarray
            x mod L, same shape.
        """
        return wrap(x_um, self.lengths_um)

    def image_flags(self, x_um) -> np.ndarray:
        """Image flags of positions in this box (:func:`image_flags`).

        Parameters
        ----------
        x_um : array_like, shape (..., 3)
            Positions (um).

        Returns
        -------
        numpy.ndarray of int64
            n with x = wrap(x) + n L, same shape.
        """
        return image_flags(x_um, self.lengths_um)

    def unwrap(self, x_um, flags) -> np.ndarray:
        """Positions moved by their image flags (:func:`unwrap`).

        Parameters
        ----------
        x_um : array_like, shape (..., 3)
            Positions (um), normally wrapped.
        flags : array_like of int, broadcastable to ``x_um``
            Image flags n.

        Returns
        -------
        numpy.ndarray
            x + n L.
        """
        return unwrap(x_um, flags, self.lengths_um)

    def wrap_with_image_flags(self, x_um) -> tuple[np.ndarray, np.ndarray]:
        """(x - n L, n) with n = :meth:`image_flags`: the wrapped positions and image flags a LAMMPS data file holds.

        Parameters
        ----------
        x_um : array_like, shape (..., 3)
            Unwrapped positions (um).

        Returns
        -------
        wrapped : numpy.ndarray
            x - n L, which is :meth:`wrap` of x to rounding (subtracting n L rather than taking the remainder), so
            that ``unwrap(wrapped, n)`` is x to rounding.
        flags : numpy.ndarray of int64
            n.
        """
        x = np.asarray(x_um)
        n = self.image_flags(x)
        return x - n * self.lengths_um, n


# --- inside a closed triangulated surface ---------------------------------------------------------------------------

def solid_angles(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed solid angle of every triangle seen from every point.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
    vertices : array_like, shape (n_vertices, 3)
    triangles : array_like of int, shape (n_triangles, 3)
        Vertex indices, counter-clockwise seen from outside for an outward-oriented surface.

    Returns
    -------
    numpy.ndarray, shape (n_points, n_triangles)
        Omega (sr) = 2 atan2(a.(b x c), |a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|), a, b, c the vertices relative
        to the point (Van Oosterom & Strackee 1983, IEEE Trans. Biomed. Eng. 30:125). Positive when the triangle
        faces away from the point, i.e. for points inside an outward-oriented surface.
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
    """Generalized winding number of a triangulated surface at each point.

    Parameters
    ----------
    points : array_like, shape (n_points, 3) or (3,)
    vertices : array_like, shape (n_vertices, 3)
    triangles : array_like of int, shape (n_triangles, 3)

    Returns
    -------
    numpy.ndarray, shape (n_points,)
        w(p) = sum_t Omega_t(p) / (4 pi) (Jacobson, Kavan & Sorkine-Hornung 2013, ACM Trans. Graph. 32:33), with the
        solid angles of :func:`solid_angles`: 1 inside and 0 outside a closed, outward-oriented surface.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.empty(len(points))
    for s in range(0, len(points), _CHUNK):
        out[s : s + _CHUNK] = solid_angles(points[s : s + _CHUNK], vertices, triangles).sum(axis=1) / (4.0 * np.pi)
    return out


def inside_closed_surface(points, vertices, triangles, *, box_um=None) -> np.ndarray:
    """Which points lie inside a closed, outward-oriented triangulated surface (winding number w > 1/2).

    Parameters
    ----------
    points : array_like, shape (n_points, 3) or (3,)
    vertices : array_like, shape (n_vertices, 3)
        The surface, unwrapped (contiguous in space), as a cell is after unwrapping its molecule.
    triangles : array_like of int, shape (n_triangles, 3)
    box_um : float, array_like of shape (3,) or PeriodicBox, optional
        The periodic box (cube edge, three edges, or a box). With it each point is first moved to its periodic image
        nearest to the surface's centroid (:func:`minimum_image`).

    Returns
    -------
    numpy.ndarray of bool, shape (n_points,)
        True inside. Only points within the surface's bounding sphere (about the vertex centroid) get the full
        :func:`winding_number` test.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    vertices = np.asarray(vertices, dtype=float)
    if box_um is not None:
        box = PeriodicBox.of(box_um)
        centre = vertices.mean(axis=0)
        d = points - centre
        points = centre + d - box.image_shift(d) * box.lengths_um  # centre + minimum_image(d)
    # cheap rejection: only points within the surface's bounding sphere need the full test
    centre = vertices.mean(axis=0)
    radius = np.linalg.norm(vertices - centre, axis=1).max()
    near = np.linalg.norm(points - centre, axis=1) <= radius * (1.0 + 1e-9)
    inside = np.zeros(len(points), dtype=bool)
    if near.any():
        inside[near] = winding_number(points[near], vertices, triangles) > 0.5
    return inside


def inside_any_cell(points, cells, *, box_um=None) -> np.ndarray:
    """The cell containing each point.

    Parameters
    ----------
    points : array_like, shape (n_points, 3) or (3,)
    cells : sequence of (vertices, triangles)
        Closed, outward-oriented, unwrapped cell surfaces (:func:`inside_closed_surface`).
    box_um : float, array_like of shape (3,) or PeriodicBox, optional
        The periodic box (:func:`inside_closed_surface`).

    Returns
    -------
    numpy.ndarray of int, shape (n_points,)
        Index of the cell holding each point (the last one, should cells overlap), -1 if none.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    owner = np.full(len(points), -1, dtype=int)
    for i, (vertices, triangles) in enumerate(cells):
        owner[inside_closed_surface(points, vertices, triangles, box_um=box_um)] = i
    return owner
