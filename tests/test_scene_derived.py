"""One owner of a scene's derived quantities: compose builds one frozen SceneDerived, and the
rendered input, scene.json and the analysis metadata carry its numbers, not their own; k comes from the plasma's
volume flux.

References: the drive F = N_cells A drho g V_cell (Darras et al. 2022, Eq. 2) from the spec's numbers, the plasma
volume from the data file's own atom count and mass, phi from the unwrapped vertices of the data file (divergence
theorem), all computed here independently of rbcsed.pipeline.scene.derived; the flux of a plasma moving rigidly at v0
relative to cells at w is exactly V_plasma (v0 - w) / V_box at step 0 (every density is rho0)."""

import dataclasses
import json
import re

import numpy as np
import pytest

from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.pipeline.scene.compose import compose
from rbcsed.pipeline.scene.derived import SceneDerived
from rbcsed.pipeline.scene.packing import pack
from rbcsed.pipeline.scene.run import load_resolved, permeability_metadata
from rbcsed.pipeline.scene.spec import SceneSpec

BASE = {"box": {"L_um": 14.0, "phi": 0.2}, "cells": {"vertices_per_cell": 162}, "seed": 3,
        "run": {"n_steps": 200, "pack_steps": 1000}, "kind": "sedimentation",
        "gravity": {"enabled": True, "amplification": 1000.0}, "fluid": {"kind": "morris"},
        "output": {"thermo_every": 50, "trajectory_every": 50, "series_every": 10, "restart_every": 1000}}
PLASMA_DENSITY_PG_PER_UM3 = 1.0205  # plasma SG 1.0205 (Trudnowski & Rico 1974), docs/fluid.md


@pytest.fixture(scope="module")
def packing():
    mesh = cell_template(162)
    return pack(mesh, 0.2, 14.0, 3, sigma_um=0.75 * mean_edge_um(mesh), temperature_K=310.0,
                compress_steps=1000)


def _read_data(path):
    """(box edge, masses by type, atom rows) of a 'hybrid sph molecular' data file (rbcsed.lammps.datafile)."""
    text = path.read_text()
    lo, hi = map(float, re.search(r"^(\S+) (\S+) xlo xhi", text, re.M).groups())
    masses = {int(t): float(m) for t, m in re.findall(r"^(\d+) (\S+)\s*$",
                                                       text.split("Masses")[1].split("Atoms")[0], re.M)}
    body = text.split("Atoms")[1].split("\n\n", 2)[1]
    rows = np.array([ln.split() for ln in body.strip().splitlines()], dtype=float)
    return hi - lo, masses, rows


@pytest.mark.parametrize("coupling", ["bounceback", "skin"])
def test_scene_derived_is_the_one_source_of_template_scene_json_and_analysis(packing, tmp_path, coupling):
    spec = SceneSpec.from_json(BASE).with_overrides({"fluid": {"coupling": coupling}})
    scene = compose(spec, packing=packing)
    q = scene.quantities
    assert isinstance(q, SceneDerived)
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.dt_us = 1.0
    scene.write(tmp_path)
    resolved = load_resolved(tmp_path)
    derived = resolved.derived
    # scene.json holds exactly the dataclass's numbers
    for key, value in q.to_json().items():
        assert derived[key] == value, key

    # ... and they are right: independent evaluation from the spec and the written data file
    L, masses, atoms = _read_data(tmp_path / "scene.data")
    style = atoms.shape[1]  # id type x y z rho e cv mol (+ images): find columns from the known types
    types = atoms[:, 1].astype(int)
    n_plasma = int(np.sum(types == 1))
    assert n_plasma == q.n_plasma and int(np.sum(types == 2)) == q.n_cytoplasm and style >= 9
    a = L / round(L / 1.0)  # the fluid's lattice constant
    assert masses[1] == pytest.approx(PLASMA_DENSITY_PG_PER_UM3 * a**3, rel=1e-12)
    v_plasma = n_plasma * masses[1] / PLASMA_DENSITY_PG_PER_UM3
    assert q.plasma_volume_um3 == pytest.approx(v_plasma, rel=1e-12)
    assert q.phi_hydrodynamic == pytest.approx(1.0 - v_plasma / L**3, rel=1e-12)
    v_cell = cell_template(162).volume_um3
    f_total = q.n_cells * 1000.0 * 80.0 * 9.81 * v_cell * 1e-9  # nN = pg um/us^2 (A drho g V, Eq. 2)
    assert q.drive_force_total_micro == pytest.approx(f_total, rel=1e-12)
    assert q.pressure_gradient_micro == pytest.approx(f_total / v_plasma, rel=1e-12)
    assert q.plasma_acceleration_um_per_us2 == pytest.approx(f_total / (n_plasma * masses[1]), rel=1e-12)
    x = scene.packing.positions_um.reshape(q.n_cells, 162, 3)
    t = x[:, cell_template(162).triangles]
    v_mesh = np.einsum("cti,cti->c", t[:, :, 0], np.cross(t[:, :, 1], t[:, :, 2])) / 6.0
    assert q.phi_mesh == pytest.approx(v_mesh.sum() / L**3, rel=1e-9)
    if coupling == "bounceback":  # the plasma reaches the membranes: only the lattice gap separates the two
        assert q.phi_mesh < q.phi_hydrodynamic < q.phi_mesh + 0.12  # measured 0.296 at phi 0.2 (0.35 dx gap)
    else:  # the skin: ~1 sigma of plasma-free shell around every cell (docs/fluid.md, point 3)
        assert q.phi_hydrodynamic > 2.0 * q.phi_mesh

    # the template: the drive, the pressure-gradient column and the timestep are the dataclass's numbers
    text = scene.input_text()
    assert re.search(rf"^variable\s+drive_g equal {re.escape(repr(q.plasma_acceleration_um_per_us2))}$", text, re.M)
    assert re.search(rf"^variable\s+fbody_z equal {re.escape(repr(q.pressure_gradient_micro))}$", text, re.M)
    assert set(re.findall(r"^timestep\s+(\S+)$", text, re.M)) == {repr(q.dt_us)}
    assert derived["fluid"]["dt_us"] == q.dt_us  # the fluid record's timestep is the scene's, not the fluid's own
    assert f"mass            1*2 {masses[1]!r}" in text
    assert "gplasma" not in text and "1.0 - phi" not in text

    # the analysis metadata: the same G, phi and plasma volume
    meta = permeability_metadata(resolved, wall_s=1.0).to_json()
    assert meta["body_force_density_micro"] == q.pressure_gradient_micro
    assert meta["phi"] == q.phi_mesh and meta["phi_hydrodynamic"] == q.phi_hydrodynamic
    assert meta["plasma_volume_um3"] == q.plasma_volume_um3 and meta["coupling"] == coupling
    assert meta["dt_us"] == pytest.approx(q.dt_us * spec.fluid.time_mapping_S, rel=1e-12)


def test_k_of_a_known_plasma_flux(packing, tmp_path):
    """The scene's own output: the plasma moved rigidly at v0 = 0.02 um/us, the cells at w = -0.005 um/us; at step 0
    (every density rho0, nothing integrated yet) v_usup_z must be V_plasma (v0 - w) / V_box, and the analysis then
    gives k = U eta / G with the scene's G."""
    from rbcsed.core.inputs import read_ave_time
    from rbcsed.lammps.run import run_lammps
    from rbcsed.pipeline.analysis.permeability import permeability_from_series

    scene = compose(SceneSpec.from_json(BASE), packing=packing)
    q = scene.quantities
    d = tmp_path / "scene"
    scene.write(d)
    (d / "run").mkdir()
    v0, w = 0.02, -0.005
    text = (d / "in.scene").read_text()
    text = text.replace("run             ${n_steps} upto",
                        f"velocity        plasma set 0.0 0.0 {v0}\nvelocity        membrane set 0.0 0.0 {w}\n"
                        "run             ${n_steps} upto", 1)
    (d / "in.known").write_text(text)
    run_lammps(d / "in.known", d, variables={"seg": 0, "resume": 0, "n_steps": 0}, log_name="run/log.known",
               timeout_s=600)
    cols = read_ave_time(d / "run" / "permeability.0.dat")
    assert cols["TimeStep"][0] == 0
    u_expected = q.plasma_volume_um3 * (v0 - w) / q.box_volume_um3
    assert cols["v_usup_z"][0] == pytest.approx(u_expected, rel=1e-8)
    assert cols["v_vplasma"][0] == pytest.approx(q.plasma_volume_um3, rel=1e-8)
    assert cols["v_fbody_z"][0] == pytest.approx(q.pressure_gradient_micro, rel=1e-8)
    # the analysis on a steady series of that flux: k = U eta / G (Darras et al. 2022, Eq. 3)
    n = 64
    eta = 1.2 / 5.0
    r = permeability_from_series(np.arange(n) * 10, np.full(n, v0 - w), np.full(n, q.pressure_gradient_micro),
                                 phi=q.phi_mesh, viscosity_pg_per_um_us=eta, dt_us=q.dt_us, wall_s=1.0,
                                 gravity_amplification=1.0,
                                 superficial_um_per_us=np.full(n, cols["v_usup_z"][0]))
    assert r.k_um2 == pytest.approx(u_expected * eta / q.pressure_gradient_micro, rel=1e-8)
    # the mesh-phi formula of before (1 - phi_mesh) v_rel eta / G: too high by (1 - phi_mesh) / (1 - phi_hydro)
    old = (1.0 - q.phi_mesh) * (v0 - w) * eta / q.pressure_gradient_micro
    assert old / r.k_um2 == pytest.approx((1.0 - q.phi_mesh) / (1.0 - q.phi_hydrodynamic), rel=1e-8)
    assert json.loads((d / "scene.json").read_text())["derived"]["coupling"] == "bounceback"
