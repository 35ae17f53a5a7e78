"""The analyses on tiny simulated scenes (`rbcsed scene render/run`), end to end through the CLI.

There is no published answer for a 5-cell box; what is checked is that the analyses read the scene's own files
(membrane topology + DCD, permeability.dat + permeability_meta.json), agree with a direct evaluation of their
definitions on the same data, and return physically possible values. Marked slow: each scene is a LAMMPS run.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.slow

BASE = {"seed": 3, "box": {"L_um": 13.0, "phi": 0.2}, "cells": {"vertices_per_cell": 162},
        "run": {"n_steps": 400, "pack_steps": 1000},
        "output": {"thermo_every": 50, "trajectory_every": 20, "series_every": 5, "restart_every": 200}}


def _rbcsed(*args, timeout=900):
    res = subprocess.run([sys.executable, "-m", "rbcsed.cli", *map(str, args)], capture_output=True, text=True,
                         timeout=timeout)
    assert res.returncode == 0, res.stderr
    return res.stdout


def _scene(tmp_path, **over):
    from rbcsed.pipeline.scene.spec import SceneSpec, dump_spec

    spec = SceneSpec.from_json(BASE).with_overrides(over)
    dump_spec(spec, tmp_path / "spec.yaml")
    _rbcsed("scene", "render", tmp_path / "spec.yaml", "--out", tmp_path / "scene")
    _rbcsed("scene", "run", tmp_path / "scene")
    return tmp_path / "scene"


def test_percolation_of_a_tiny_equilibrium_scene(tmp_path):
    from rbcsed.pipeline.analysis.percolation import Percolation, wrapping
    from rbcsed.pipeline.analysis.universe import open_scene

    d = _scene(tmp_path, kind="equilibrium")
    doc = json.loads(_rbcsed("analyze", "percolation", d / "topology.data", d / "traj.dcd", "--spec",
                             d / "scene.json", "--json"))
    assert doc["frames"] == 400 // 20 + 1 and doc["cutoff_um"] == 1.2
    assert 0.0 <= doc["ci_low"] <= doc["p_percolating"] <= doc["ci_high"] <= 1.0
    u = open_scene(d / "topology.data", d / "traj.dcd")
    n_cells = len(np.unique(u.atoms.resids))
    res = Percolation(u, cutoff_um=1.2).run().results
    assert res.p_percolating == doc["p_percolating"]
    assert np.all(res.largest_cluster_cells <= n_cells) and np.all(res.largest_cluster_cells >= 1)
    # independent reference for the last frame: cells made whole along their mesh bonds (MDAnalysis make_whole),
    # all vertex pairs on a supercell doubled along each axis; wraps <=> the two copies of a cell are joined
    from MDAnalysis.lib.mdamath import make_whole
    from scipy.sparse.csgraph import connected_components

    u.trajectory[-1]
    r = wrapping(u.atoms.positions, u.atoms.resids, u.dimensions, 1.2)
    assert r["percolating"] == bool(res.percolating[-1])
    for residue in u.residues:
        make_whole(residue.atoms)
    x, L = u.atoms.positions.astype(float), u.dimensions[:3].astype(float)
    cell = np.unique(u.atoms.resids, return_inverse=True)[1]
    labels0 = connected_components(_contact_graph(x, cell, L, n_cells), directed=False)[1]
    big = np.bincount(labels0).argmax()
    member = int(np.flatnonzero(labels0 == big)[0])
    for k, ax in enumerate("xyz"):
        shift, box = np.zeros(3), L.copy()
        shift[k], box[k] = L[k], 2 * L[k]
        lab = connected_components(_contact_graph(np.vstack([x, x + shift]), np.r_[cell, cell + n_cells], box,
                                                  2 * n_cells), directed=False)[1]
        assert r["wraps"][ax] == bool(lab[member] == lab[member + n_cells]), ax


def _contact_graph(x, cell, box, n):
    from scipy.sparse import coo_matrix

    d = x[:, None, :] - x[None, :, :]
    d -= box * np.rint(d / box)
    i, j = np.nonzero((d**2).sum(-1) < 1.2**2)
    keep = cell[i] != cell[j]
    return coo_matrix((np.ones(keep.sum()), (cell[i][keep], cell[j][keep])), shape=(n, n))


def test_permeability_of_a_tiny_sedimentation_scene(tmp_path):
    from rbcsed.core.inputs import read_ave_time

    d = _scene(tmp_path, kind="sedimentation", fluid={"kind": "morris"},
               gravity={"enabled": True, "amplification": 1000.0})
    doc = json.loads(_rbcsed("analyze", "permeability", d / "permeability.dat", d / "permeability_meta.json",
                             "--json"))
    meta = json.loads((d / "permeability_meta.json").read_text())
    cols = read_ave_time(d / "permeability.dat")
    t = (cols["TimeStep"] - cols["TimeStep"][0]) * meta["dt_us"]
    keep = t >= doc["equilibration_us"]
    # Darcy k = U eta / G with U the plasma's volume flux and G the scene's constant pressure gradient
    k_direct = np.mean(cols["v_usup_z"][keep] * meta["viscosity_pg_per_um_us"] / meta["body_force_density_micro"])
    assert doc["k_um2"] == pytest.approx(k_direct, rel=1e-9)
    assert np.isfinite(doc["k_err_um2"]) and doc["k_err_um2"] >= 0
    assert doc["wall_s"] > 0 and doc["gravity_amplification"] == 1000.0
    # the plasma fills the box up to the lattice gap at the membranes (bounce-back, the default coupling)
    assert meta["phi"] < doc["phi_hydrodynamic"] < meta["phi"] + 0.15
    assert 0.0 < doc["reynolds"] < 0.1
