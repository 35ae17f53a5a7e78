"""The rest shape of one RBC as the scene needs it: the membrane model's mesh, cached, and its edge length.

The mesh is the Evans & Fung (1972) biconcave disc triangulated by :func:`rbcsed.components.mesh.biconcave_mesh`,
centred on its vertex centroid, symmetry axis z.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=8)
def cell_template(vertices_per_cell: int):
    """The RBC rest mesh (:class:`rbcsed.components.mesh.CellMesh`) at ``vertices_per_cell`` vertices, centred.

    Cached: the mesh relaxation takes ~1 s per resolution and every scene of a sweep shares it.

    Parameters
    ----------
    vertices_per_cell : int
        Number of mesh vertices (passed through ``int()``), from 50 to 20000.

    Returns
    -------
    rbcsed.components.mesh.CellMesh
        The mesh (um), centred on its vertex centroid. Every call with the same count returns the same cached
        object, so callers should not modify it in place.

    Raises
    ------
    ParameterError
        From :func:`rbcsed.components.mesh.biconcave_mesh` if the count is out of range.
    """
    from rbcsed.components.mesh import biconcave_mesh
    from rbcsed.core.constants import EVANS_FUNG_R0_UM

    m = biconcave_mesh(int(vertices_per_cell), radius_um=EVANS_FUNG_R0_UM)
    centroid = m.vertices_um.mean(axis=0)
    if np.linalg.norm(centroid) > 1e-9:
        m.vertices_um = m.vertices_um - centroid
    return m


def mean_edge_um(mesh) -> float:
    """Mean edge length of a cell mesh (um).

    Parameters
    ----------
    mesh : rbcsed.components.mesh.CellMesh
        The cell mesh (um).

    Returns
    -------
    float
        Mean length of its edges (um).
    """
    v, e = mesh.vertices_um, mesh.edges
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())
