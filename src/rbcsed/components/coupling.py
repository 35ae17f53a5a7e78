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
    """Compare per-particle cell ownership (:func:`rbcsed.core.geometry.inside_any_cell`, -1 = outside) of the same
    fluid particles in two frames (same order). A particle that moved straight from one cell into another counts in
    both directions."""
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
        box = PeriodicBox.of(box_um)
        points = box.wrap(points)
        verts = box.wrap(verts)
        tree = cKDTree(verts, boxsize=box.lengths_um)
    else:
        tree = cKDTree(verts)
    dist, _ = tree.query(points, k=1, distance_upper_bound=distance_um)
    return int(np.sum(np.isfinite(dist)))


def viscous_time_us(box_um: float, density_pg_per_um3: float, viscosity_pg_per_um_us: float) -> float:
    """Viscous time of the box, t_visc = L^2 rho / eta (the normalisation of leakage)."""
    return box_um**2 * density_pg_per_um3 / viscosity_pg_per_um_us


def normalised_leakage(crossed: int, n_near_membrane: int, elapsed_us: float, viscous_time: float) -> float:
    """Leakage per viscous time as a fraction of the fluid near membranes:

        leak = (crossed / n_near) * (t_visc / elapsed)

    (the fraction of the fluid within one cell diameter of a membrane that crossed it, per viscous time
    L^2 rho / eta; bar <= 0.005)."""
    if n_near_membrane <= 0 or elapsed_us <= 0:
        raise ValueError("normalised_leakage needs particles near membranes and a positive elapsed time")
    return crossed / n_near_membrane * viscous_time / elapsed_us
