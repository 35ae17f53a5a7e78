"""The rest shape of one RBC as the scene needs it: the membrane model's mesh, cached, and its edge length.

The mesh is the Evans & Fung (1972) biconcave disc triangulated by :func:`rbcsed.components.mesh.biconcave_mesh` (issue 3),
centred on its vertex centroid, symmetry axis z.
"""

from __future__ import annotations

import functools
import numpy as np

@functools.lru_cache(maxsize=8)
def cell_template(vertices_per_cell: int):
    """The RBC rest mesh (:class:`rbcsed.components.mesh.CellMesh`, issue 3) at ``vertices_per_cell`` vertices, centred.

    Cached: the mesh relaxation takes ~1 s per resolution and every scene of a sweep shares it.
    """
    from rbcsed.components.mesh import biconcave_mesh

    m = biconcave_mesh(int(vertices_per_cell))
    centroid = m.vertices_um.mean(axis=0)
    if np.linalg.norm(centroid) > 1e-9:
        m.vertices_um = m.vertices_um - centroid
    return m


def mean_edge_um(mesh) -> float:
    """Mean edge length of a cell mesh (um)."""
    v, e = mesh.vertices_um, mesh.edges
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())
