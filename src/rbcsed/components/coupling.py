"""Leakage of fluid through membranes: fluid particles that changed side of a closed triangulated cell surface.

Which side a particle is on comes from the winding-number inside test of :mod:`rbcsed.core.geometry`
(:func:`rbcsed.core.geometry.inside_any_cell`).

Leakage between two frames: outside -> inside and inside -> outside transitions of fluid particles
(:func:`leakage_counts`). The normalised figure (:func:`normalised_leakage`): the number of particles that crossed,
divided by the number of fluid particles within one cell diameter of a membrane, per viscous time L^2 rho / eta
(L the box edge); bar: <= 0.5 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbcsed.core.geometry import PeriodicBox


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
    """Count the fluid particles that changed side of the membranes between two frames.

    Compares per-particle cell ownership (:func:`rbcsed.core.geometry.inside_any_cell`, -1 = outside) of the same
    fluid particles in two frames (same order). A particle that moved straight from one cell into another counts in
    both directions.

    Parameters
    ----------
    owner_before : array_like of int
        Owning cell index of every fluid particle in the first frame, -1 for a particle outside all cells.
    owner_after : array_like of int
        The same for the second frame, same particles in the same order (same shape as ``owner_before``).

    Returns
    -------
    LeakageCounts
        Outside -> inside and inside -> outside transitions (each including the cell-to-cell moves), and the
        numbers of particles inside and outside in the first frame.

    Raises
    ------
    ValueError
        If the two frames hold different particle counts (different shapes).
    """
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

    Uses a k-d tree (scipy.spatial.cKDTree, periodic via ``boxsize``).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Particle positions (um).
    membrane_vertices : array_like, shape (M, 3)
        Membrane vertex positions (um).
    distance_um : float
        Distance (um) within which a point counts as near a membrane, e.g. one cell diameter.
    box_um : float or array_like, optional
        Periodic box edge(s) (um), anything :meth:`rbcsed.core.geometry.PeriodicBox.of` accepts; points and
        vertices are wrapped into the box and distances taken as minimum images. Default None: no periodicity.

    Returns
    -------
    int
        The number of points whose nearest vertex lies within ``distance_um``.
    """
    from scipy.spatial import cKDTree

    points = np.atleast_2d(np.asarray(points, dtype=float))
    verts = np.atleast_2d(np.asarray(membrane_vertices, dtype=float))
    if box_um is not None:
        box = PeriodicBox.of(box_um)
        points = box.wrap(points)
        verts = box.wrap(verts)
        tree = cKDTree(verts, boxsize=box.lengths_um)
    else:
        tree = cKDTree(verts)
    dist, _ = tree.query(points, k=1, distance_upper_bound=distance_um)
    return int(np.sum(np.isfinite(dist)))


def viscous_time_us(length_um: float, density_pg_per_um3: float, viscosity_pg_per_um_us: float) -> float:
    """Viscous (vorticity diffusion) time over a length L, t_visc = L^2 rho / eta = L^2 / nu: over the box edge the
    normalisation of leakage, over a cell radius the scene's ``tau_viscous_us``
    (:func:`rbcsed.pipeline.scene.timescales.viscous_time_us`).

    Parameters
    ----------
    length_um : float
        The length L (um): the box edge, or a cell radius.
    density_pg_per_um3 : float
        Fluid mass density rho (pg/um^3).
    viscosity_pg_per_um_us : float
        Dynamic viscosity eta (pg/(um us)).

    Returns
    -------
    float
        t_visc (us).
    """
    return length_um**2 * density_pg_per_um3 / viscosity_pg_per_um_us


def normalised_leakage(crossed: int, n_near_membrane: int, elapsed_us: float, viscous_time: float) -> float:
    """Leakage per viscous time as a fraction of the fluid near membranes.

    The fraction of the fluid within one cell diameter of a membrane that crossed it, per viscous time
    L^2 rho / eta (bar <= 0.005)::

        leak = (crossed / n_near) * (t_visc / elapsed)

    Parameters
    ----------
    crossed : int
        Number of fluid particles that changed side (:attr:`LeakageCounts.crossed`).
    n_near_membrane : int
        Number of fluid particles near the membranes (:func:`count_near_membranes`), > 0.
    elapsed_us : float
        Time between the two frames (us), > 0.
    viscous_time : float
        The viscous time t_visc (us, :func:`viscous_time_us`).

    Returns
    -------
    float
        The normalised leakage (dimensionless fraction per viscous time).

    Raises
    ------
    ValueError
        If ``n_near_membrane`` <= 0 or ``elapsed_us`` <= 0.
    """
    if n_near_membrane <= 0 or elapsed_us <= 0:
        raise ValueError("normalised_leakage needs particles near membranes and a positive elapsed time")
    return crossed / n_near_membrane * viscous_time / elapsed_us
