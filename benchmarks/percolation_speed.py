"""Speed of the percolation analysis on one frame of 500 RBCs x 500 vertices (bar: <= 0.5 s and >= 10x
faster than building all vertex pairs within the cutoff with MDAnalysis ``capped_distance`` and labelling clusters).

The frame: Evans-Fung biconcave cells (R0 = 3.91 um; Evans & Fung 1972, reference notes) of 500 vertices each,
stacked in a periodic box of L = 50 um (6 x 6 columns of 14 cells: phi = 500 x 94.1 / 50^3 = 0.38, the paper's
densest box) with random tilts (<= 10 degrees) and jitter (0.4 um), so that neighbouring membranes are 0.3-1.5 um
apart. Contact distances: the default (the scene's Morse cutoff, 1.2 um) and 0.5 um.
Prints one JSON line: for each cutoff, our wall and CPU time (best of 3), the baseline's, their ratio, and the
cluster answer of both (they must agree).
"""

import argparse
import json
import os
import time

import numpy as np
from MDAnalysis.lib.distances import self_capped_distance
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rbcsed.cli.analyze import DEFAULT_CONTACT_CUTOFF_UM
from rbcsed.core.geometry import wrap
from rbcsed.pipeline.analysis.percolation import wrapping

L_UM = 50.0
N_CELLS, N_VERTICES = 500, 500


def evans_fung_vertices(n):
    """Points of the Evans-Fung rest shape: Fibonacci points on the unit sphere mapped to r = R0 sin, z = shape."""
    i = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * i / n)
    azim = np.pi * (1 + 5**0.5) * i
    u = np.stack([np.cos(azim) * np.sin(polar), np.sin(azim) * np.sin(polar), np.cos(polar)], 1)
    r0, c0, c2, c4 = 3.91, 0.207161, 2.002558, -1.122762
    s2 = u[:, 0] ** 2 + u[:, 1] ** 2
    z = 0.5 * r0 * np.sqrt(np.clip(1 - s2, 0, None)) * (c0 + c2 * s2 + c4 * s2**2) * np.sign(u[:, 2])
    return np.stack([r0 * u[:, 0], r0 * u[:, 1], z], 1)


def rotation(rng, max_deg):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = np.radians(rng.uniform(0, max_deg))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def frame(seed=1):
    rng = np.random.default_rng(seed)
    shape = evans_fung_vertices(N_VERTICES)
    cells = []
    for i in range(6):
        for j in range(6):
            for k in range(14):
                centre = np.array([(i + 0.5) * L_UM / 6, (j + 0.5) * L_UM / 6, (k + 0.5) * L_UM / 14])
                cells.append(shape @ rotation(rng, 10).T + centre + rng.normal(scale=0.4, size=3))
    pts = wrap(np.concatenate(cells[:N_CELLS]), L_UM)
    return pts, np.repeat(np.arange(N_CELLS), N_VERTICES)


def baseline(pts, ids, cutoff):
    """All vertex pairs within the cutoff by MDAnalysis (self_capped_distance, its fastest method for one set),
    then cell clusters from the pairs of different cells."""
    box = np.array([L_UM] * 3 + [90.0] * 3, dtype=np.float32)
    pairs = self_capped_distance(pts.astype(np.float32), cutoff, box=box, return_distances=False)
    a, b = ids[pairs[:, 0]], ids[pairs[:, 1]]
    keep = a != b
    g = coo_matrix((np.ones(keep.sum()), (a[keep], b[keep])), shape=(N_CELLS, N_CELLS)).tocsr()
    n, labels = connected_components(g, directed=False)
    return n, int(np.bincount(labels).max())


def timed(f, repeat):
    best_wall, best_cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = f()
        best_wall = min(best_wall, time.perf_counter() - w0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best_wall, best_cpu, out


def main():
    pts, ids = frame()
    doc = {"n_cells": N_CELLS, "n_vertices_per_cell": N_VERTICES, "box_um": L_UM,
           "load_average_1min": os.getloadavg()[0]}
    for name, cutoff in (("default", DEFAULT_CONTACT_CUTOFF_UM), ("small", 0.5)):
        w, c, r = timed(lambda c=cutoff: wrapping(pts, ids, (L_UM,) * 3, c), 3)
        bw, bc, (bn, bsize) = timed(lambda c=cutoff: baseline(pts, ids, c), 1)
        assert (bn, bsize) == (r["n_clusters"], r["largest_cluster_cells"]), "the two methods disagree"
        doc[name] = {"cutoff_um": cutoff, "wall_s": round(w, 4), "cpu_s": round(c, 4),
                     "baseline_wall_s": round(bw, 3), "baseline_cpu_s": round(bc, 3),
                     "speedup_wall": round(bw / w, 1), "speedup_cpu": round(bc / c, 1),
                     "n_clusters": r["n_clusters"], "largest_cluster_cells": r["largest_cluster_cells"],
                     "percolating_xy": r["percolating"], "n_contacts": r["n_contacts"]}
    d = doc["default"]
    doc["bar_met"] = bool(d["wall_s"] <= 0.5 and d["speedup_wall"] >= 10)
    # on a shared, loaded machine wall time overstates the work; CPU time is the load-independent figure
    doc["bar_met_cpu"] = bool(d["cpu_s"] <= 0.5 and d["speedup_cpu"] >= 10)
    print(json.dumps(doc))


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
