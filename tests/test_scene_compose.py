"""Scene composition: a component that is off leaves no line and no particles; header lists components;
the membrane topology opens in MDAnalysis with one residue per cell; the timestep guard is enforced."""

import json
import re
import warnings

import numpy as np
import pytest

from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.scene.compose import TOPOLOGY_ATOM_STYLE, compose
from rbcsed.pipeline.scene.packing import pack
from rbcsed.pipeline.scene.spec import SceneSpec

BASE = {"box": {"L_um": 14.0, "phi": 0.2}, "cells": {"vertices_per_cell": 162}, "seed": 3,
        "run": {"n_steps": 200, "pack_steps": 1000},
        "output": {"thermo_every": 50, "trajectory_every": 50, "series_every": 10, "restart_every": 100}}


@pytest.fixture(scope="module")
def packing():
    mesh = cell_template(162)
    return pack(mesh, 0.2, 14.0, 3, sigma_um=0.75 * mean_edge_um(mesh), temperature_K=310.0,
                compress_steps=1000)


def _scene(packing, **over):
    return compose(SceneSpec.from_json(BASE).with_overrides(over), packing=packing)


def _header_components(text):
    return re.search(r"^# components: (.*)$", text, re.M).group(1).split(", ")


def test_implicit_equilibrium_without_attraction_holds_only_its_components(packing, tmp_path):
    scene = _scene(packing, attraction={"epsilon_kBT": 0.0})
    text = scene.input_text()
    assert _header_components(text) == ["membrane", "contact", "thermostat", "outputs", "restart"]
    assert "morse" not in text and "sph" not in text and "dpd" not in text and "addforce" not in text
    assert "fix             thermostat membrane langevin" in text
    assert re.search(r"^atom_style\s+molecular$", text, re.M)
    scene.write(tmp_path)
    data = (tmp_path / "scene.data").read_text()
    assert f"{scene.derived['n_membrane_atoms']} atoms" in data and "1 atom types" in data


def test_attraction_gravity_and_fluid_add_their_blocks_and_particles(packing, tmp_path):
    scene = _scene(packing, kind="sedimentation", fluid={"kind": "morris"},
                   gravity={"enabled": True, "amplification": 1000.0})
    text = scene.input_text()
    assert _header_components(text) == ["membrane", "contact", "fluid", "coupling", "attraction", "gravity",
                                        "outputs", "restart"]
    # the Morris fluid is the plugin's rbc/morris, its coupling the plugin's rbc/noslip (no random numbers); the
    # contact has its own lj/cut
    assert re.search(r"^pair_style\s+hybrid/overlay rbc/morris rbc/noslip \S+ lj/cut \S+ morse \S+$", text,
                     re.M)
    assert text.index("plugin load") < text.index("pair_style      hybrid/overlay") and "dpd/tstat" not in text
    assert "langevin" not in text  # the thermostat is the implicit-solvent component only
    assert "fix             permeability" in text and "v_vrel_z" in text and "v_fbody_z" in text
    d = scene.derived
    assert d["n_fluid_atoms"] > 0 and d["atom_style"] == "hybrid sph molecular"
    # gravity: 1000 x drho g V = 1000 x 80 kg/m^3 x 9.81 m/s^2 x V (paper, Eq. 2), in pN
    assert d["gravity_force_per_cell_pN"] == pytest.approx(1000 * 80 * 9.81 * d["cell_volume_um3"] * 1e-18 * 1e12)
    # net zero force: the plasma's total upward force equals the cells' total weight
    drive = scene.params["drive"]
    n_plasma = int(np.sum(scene.data.types == 1))
    fluid_total = drive["acceleration_um_per_us2"] * n_plasma * scene.params["fluid"]["particle_mass_pg"]
    assert fluid_total == pytest.approx(d["n_cells"] * scene.params["gravity"]["force_per_cell_micro"], rel=1e-12)
    scene.write(tmp_path)
    assert "3 atom types" in (tmp_path / "scene.data").read_text()


def test_topology_opens_in_mdanalysis_with_cells_as_residues(packing, tmp_path):
    import MDAnalysis as mda

    scene = _scene(packing)
    resolved = scene.write(tmp_path)
    assert resolved.topology_atom_style == TOPOLOGY_ATOM_STYLE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = mda.Universe(str(tmp_path / "topology.data"), format="DATA", atom_style=TOPOLOGY_ATOM_STYLE)
    assert u.atoms.n_atoms == scene.derived["n_membrane_atoms"]
    assert len(u.residues) == scene.derived["n_cells"]
    assert len(u.bonds) == scene.derived["n_cells"] * len(cell_template(162).edges)
    np.testing.assert_allclose(u.atoms.positions, scene.data.positions[:u.atoms.n_atoms], atol=1e-4)
    spec_json = json.loads((tmp_path / "scene.json").read_text())
    assert spec_json["derived"]["dt_limited_by"] == "membrane_guard"


def test_timestep_above_the_guard_is_refused_before_any_run(packing):
    scene = _scene(packing)
    guard = scene.derived["dt_us"]
    with pytest.raises(ParameterError) as exc:
        _scene(packing, run={"dt_us": 2.0 * guard})
    assert "run.dt_us" in str(exc.value) and "membrane guard limit" in str(exc.value)
    ok = _scene(packing, run={"dt_us": 0.5 * guard})
    assert ok.derived["dt_us"] == 0.5 * guard and ok.derived["dt_limited_by"].startswith("user")
