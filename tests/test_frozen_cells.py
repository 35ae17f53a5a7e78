"""rbcsed.validation.frozen_cells (k of any frozen configuration) and the lbmpy reference
rbcsed.validation.lbm_reference (its exact Stokes k), fast parts.

- Bad meshes are refused before any run, with a reason naming the cell: open, inconsistently oriented,
  self-intersecting, overlapping or nested cells, a cell larger than the box; bad box / axis / spacing values.
- A cell crossing the periodic boundary, written wrapped to PLY and OBJ, reads back whole: its volume is the
  template's to rounding.
- The voxeliser (winding number) gives the mesh volume fraction to 1e-3 at 0.25 um voxels.
- The lattice-Boltzmann reference: one sphere in a periodic cube (SC array) against Zick & Homsy (1982, J. Fluid
  Mech. 115:13, Table 2), within 6 % at a = 7.4 voxels (the staircase surface; measured -4.2 %), and plane
  Poiseuille flow between voxel walls exact to 1e-6 at two omegas (the velocity readout,
  rbcsed.validation.lbm_reference).
The SPH-against-LBM bar itself is the slow test tests/test_frozen_cells_slow.py.
"""

from __future__ import annotations

import math
import shlex

import numpy as np
import pytest

from rbcsed.cli import main
from rbcsed.components.cellshape import cell_template
from rbcsed.core.constants import FLUID_SPACING_UM, RANDOM_CELLS_MIN_GAP_UM, SCENE_DT_US
from rbcsed.core.errors import ParameterError
from rbcsed.validation import frozen_cells as fc


@pytest.fixture(scope="module")
def cell():
    m = cell_template(162)
    return m.vertices_um.copy(), m.triangles.copy(), m.volume_um3


def test_cell_across_the_boundary_reads_back_whole(cell, tmp_path):
    v, t, vol = cell
    box = np.array([12.0, 13.0, 14.0])
    shifted = v + np.array([0.5, 6.5, 13.8])  # crosses x = 0 and z = L_z
    cells = fc.check_cells([(shifted, t)], box)
    for suffix in (".ply", ".obj"):
        path = fc.write_cells(tmp_path / f"c{suffix}", cells)
        back = fc.read_cells(path, box)
        assert back.n_cells == 1
        assert back.phi_mesh == pytest.approx(vol / box.prod(), rel=1e-6)
        assert np.all(back.cells[0][0].max(axis=0) - back.cells[0][0].min(axis=0) < 8.0)


def two_cells(v, t, gap_um):
    """Two parallel discs stacked along z, ``gap_um`` between their rims' bounding planes."""
    h = v[:, 2].max() - v[:, 2].min()
    return [(v + [6.0, 6.0, 4.0], t), (v + [6.0, 6.0, 4.0 + h + gap_um], t)]


@pytest.mark.parametrize("case, reason", [
    ("open", "cell 0 is open"),
    ("flipped", "cell 0 is not consistently oriented"),
    ("self", "cell 0 is self-intersecting"),
    ("overlap", "cells 0 and 1 overlap"),
    ("nested", "cell 1 lies inside cell 0"),
    ("large", "cell 0 is larger than the box"),
])
def test_bad_meshes_are_refused_with_the_reason(cell, case, reason):
    v, t, _ = cell
    box = [14.0, 14.0, 14.0]
    if case == "open":
        comps = [(v + 7.0, t[1:])]
    elif case == "flipped":
        t2 = t.copy()
        t2[0] = t2[0, [0, 2, 1]]
        comps = [(v + 7.0, t2)]
    elif case == "self":
        w = v.copy()
        top = int(np.argmax(w[:, 0]))  # push the rim vertex at +x through the opposite side of the disc
        w[top, 0] -= 2.0 * w[top, 0] + 0.5
        comps = [(w + 7.0, t)]
        box = [20.0, 20.0, 20.0]  # its new edges (~8 um) stay below L/2
    elif case == "overlap":
        comps = two_cells(v, t, -1.0)
    elif case == "nested":
        comps = [(v + 7.0, t), (0.1 * v + 7.0 + np.array([2.8, 0.0, 0.0]), t)]
    else:
        comps = [(v + 4.0, t)]
        box = [7.0, 14.0, 14.0]
    with pytest.raises(ParameterError) as err:
        fc.check_cells(comps, box)
    assert reason in str(err.value)


def test_good_neighbours_pass(cell):
    v, t, _ = cell
    assert fc.check_cells(two_cells(v, t, 0.3), [14.0, 14.0, 14.0]).n_cells == 2


def test_split_components_and_unused_vertices(cell):
    v, t, _ = cell
    comps = fc.split_components(np.vstack([v, v + 8.0]), np.vstack([t, t + len(v)]))
    assert len(comps) == 2 and all(len(c[0]) == len(v) for c in comps)
    with pytest.raises(ParameterError, match="vertices in no triangle"):
        fc.split_components(np.vstack([v, [[0.0, 0.0, 0.0]]]), t)


@pytest.mark.parametrize("args, needle", [
    ("--box 20 20", "--box: expected 3 arguments"),
    ("--box 20 20 -1", "box Lz = '-1' is not allowed"),
    ("--box 20 20 nan", "box Lz"),
    ("--box 20 20 20 --axis w", "axis = 'w' is not allowed"),
    ("--box 20 20 20 --spacing-um 0.1", "spacing-um = '0.1' is not allowed"),
    ("--box 20 20 20 --spacing-um 1.99 --box 5 5 5", "must leave >= 8 sites per box side"),
    ("--box 20 20 20 --reynolds 0", "reynolds = '0' is not allowed"),
    ("--box 20 20 20 --reynolds 2", "reynolds = '2' is not allowed"),
])
def test_cli_refuses_bad_values_in_one_line(cell, tmp_path, capsys, args, needle):
    v, t, _ = cell
    mesh = fc.write_cells(tmp_path / "c.ply", fc.check_cells([(v + 7.0, t)], [14.0] * 3))
    capsys.readouterr()
    try:
        code = main(["permeability", "frozen-cells", str(mesh)] + shlex.split(args) + ["--json"])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert needle in lines[-1], err
    assert "Traceback" not in err


def test_cli_refuses_missing_and_unknown_files(tmp_path, capsys):
    for path, needle in ((tmp_path / "none.ply", "mesh file does not exist"),
                         (tmp_path / "x.stl", "must be a OBJ or PLY file")):
        if path.suffix == ".stl":
            path.write_text("solid x\nendsolid x\n")
        capsys.readouterr()
        code = main(["permeability", "frozen-cells", str(path), "--box", "10", "10", "10"])
        err = capsys.readouterr().err
        assert code == 2 and needle in err, err


def test_voxel_fraction_equals_mesh_fraction():
    from rbcsed.validation.lbm_reference import voxelise

    cells = fc.random_configuration(0.2, 12.0, seed=7, min_gap_um=RANDOM_CELLS_MIN_GAP_UM)
    solid = voxelise(cells, (48, 48, 48))
    assert abs(solid.mean() - cells.phi_mesh) < 1e-3, (solid.mean(), cells.phi_mesh)


def test_lbm_sphere_array_against_zick_homsy():
    from rbcsed.validation.lbm_reference import solve, sphere_mask
    from rbcsed.validation.stokes_flow import zick_homsy_sc_k_over_a2

    n, a = 24, 7.4
    res = solve(sphere_mask(n, a), spacing_um=1.0, rel_tol=1e-6)  # lattice units: k_lattice only
    phi = 4.0 * math.pi * a**3 / (3.0 * n**3)
    rel = res.k_lattice / a**2 / zick_homsy_sc_k_over_a2(phi) - 1.0
    assert res.converged
    assert -0.06 < rel < 0.0, rel  # staircase surface: slightly below (measured -4.2 %; -3.6 % before the velocity fix)


@pytest.mark.parametrize("width, omega", [(2, 1.0), (4, 1.0), (3, 0.6)])
def test_lbm_plane_poiseuille_is_exact(width, omega):
    """Force-driven flow between voxel walls (a fluid slab of ``width`` voxels in a period of width + 3): TRT with
    Lambda = 3/16 and halfway bounce-back gives the parabola u = f x (W - x) / (2 nu) at the nodes x = j + 1/2 exactly,
    for every omega (Ginzburg, Verhaeghe & d'Humieres 2008), so k_lattice = (W^3 / 12 + W / 24) / N (the node sum).
    Reading lbmpy's velocity getter without subtracting the force (rbcsed.validation.lbm_reference docstring) gave
    1 + 2.5 / W^2 of that at omega 1 and 1 + 5.2 / W^2 at omega 0.6."""
    from rbcsed.validation.lbm_reference import solve

    period = width + 3
    solid = np.zeros((period, 4, 4), dtype=bool)
    solid[width:] = True
    res = solve(solid, spacing_um=1.0, axis="z", omega=omega, rel_tol=1e-10)  # lattice units: k_lattice only
    exact = (width**3 / 12.0 + width / 24.0) / period
    assert res.converged
    assert res.k_lattice == pytest.approx(exact, rel=1e-6)

FROZEN_MEMBRANES_HEAD = """units           micro
atom_style      hybrid sph molecular
dimension       3
boundary        p p p
newton          on
atom_modify     map array
read_data       {data_file}
plugin load     {plugin}
group           plasma type 1
group           cytoplasm type 2
group           fluid type 1 2
group           membrane type 3
angle_style     zero nocoeff
angle_coeff     *
pair_style      hybrid/overlay {pair_styles}
"""
"""The head that the frozen-membrane inputs (rbcsed.validation.coupling_shells' bounce-back checks and
rbcsed.validation.frozen_cells) share after their title line: lammps_inputs/frozen_membranes.lmp.j2, line for line
as the two harnesses wrote it as Python strings."""


def test_frozen_membrane_inputs_share_one_head(plugin, cell):
    """Both harnesses render lammps_inputs/frozen_membranes.lmp.j2: the same head line for line, then the same
    membrane, velocity, neighbour and density lines; the shell check's whole input is pinned with stand-in blocks,
    without a skin (no trailing space after the fluid's pair style) and with one."""
    from rbcsed.validation import coupling_shells as cs

    v, t, _ = cell
    plan = fc.prepare(fc.check_cells([(v + 9.0, t)], [10.0] * 3), spacing_um=FLUID_SPACING_UM, axis="x",
                      reynolds=fc.DEFAULT_REYNOLDS, dt_cap_us=SCENE_DT_US)
    fluid, coupling = plan["fluid"], plan["coupling"]
    frozen = fc.render_input(plan)
    assert frozen.startswith(f"# rbcsed: {fc.INPUT_TITLE}\n" + FROZEN_MEMBRANES_HEAD.format(
        data_file="cells.data", plugin=plugin, pair_styles=f"{fluid.pair_style_args} {coupling.pair_style_args}"))
    assert frozen.endswith(fc.INPUT_TAIL.format(axis="x", thermo=max(1, plan["steps"] // 10), every=plan["every"],
                                                steps=plan["steps"]))
    body = cs.BOUNCEBACK_FLUX + "run             0\n"
    for skin_style in ("", "rbc/noslip 2.0"):
        shell = cs.render_bounceback_input(fluid, fluid_block="FLUID", skin_style=skin_style, skin_block="SKIN",
                                           drive_block="DRIVE", skin_um=0.3, body=body)
        styles = fluid.pair_style_args + (f" {skin_style}" if skin_style else "")
        assert shell == (f"# rbcsed: {cs.BOUNCEBACK_TITLE}\n"
                         + FROZEN_MEMBRANES_HEAD.format(data_file="shell.data", plugin=plugin, pair_styles=styles)
                         + "FLUID\npair_coeff      3 3 none\nSKIN\nvelocity        all set 0.0 0.0 0.0\n"
                           "fix             bb fluid rbc/bounceback vertices frozen\nDRIVE\nneighbor        0.3 bin\n"
                           "neigh_modify    every 1 delay 0 check yes\n"
                           f"comm_modify     vel yes cutoff {fluid.smoothing_length_um + 1.0}\n"
                           "compute         rho_atom plasma sph/rho/atom\n" + body)
    shared = ["pair_coeff      3 3 none", "velocity        all set 0.0 0.0 0.0",
              f"neighbor        {0.3 * fluid.spacing_um} bin", "neigh_modify    every 1 delay 0 check yes",
              f"comm_modify     vel yes cutoff {fluid.smoothing_length_um + 1.0}",
              "compute         rho_atom plasma sph/rho/atom"]
    lines = frozen.splitlines()
    assert [ln for ln in lines if ln in shared] == shared
    assert lines.index(shared[0]) > lines.index("angle_coeff     *")



def test_short_run_of_one_cell(plugin, cell):
    """A short SPH run (1 Darcy-time rule unit of relaxation) on one cell across the boundary: it runs, k > 0, no
    leak, the plasma's volume below the mesh's free volume (the lattice gap at the membrane)."""
    v, t, vol = cell
    cells = fc.check_cells([(v + 9.0, t)], [10.0] * 3)
    r = fc.measure(cells, spacing_um=FLUID_SPACING_UM, axis="x", reynolds=fc.DEFAULT_REYNOLDS, relax_times=1.0,
                   sample_times=0.5, dt_cap_us=SCENE_DT_US)
    assert r.k_um2 > 0 and r.n_samples >= 100
    assert r.leak_plasma_in == 0 and r.leak_cytoplasm_out == 0
    assert r.phi_hydrodynamic > r.phi_mesh == pytest.approx(vol / 1000.0, rel=1e-6)


@pytest.mark.slow
def test_cli_runs_a_small_configuration(plugin, cell, tmp_path, capsys):
    """End to end on one cell in a 10 um box (SPH, ~50 s under load): the JSON keys, a positive k, no leak."""
    import json

    v, t, vol = cell
    mesh = fc.write_cells(tmp_path / "one.obj", fc.check_cells([(v + 9.0, t)], [10.0] * 3))  # crosses x, y, z = L
    capsys.readouterr()
    assert main(["permeability", "frozen-cells", str(mesh), "--box", "10", "10", "10", "--axis", "x", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out)[:7] == ["k_um2", "k_err_um2", "phi_mesh", "phi_hydrodynamic", "n_cells", "spacing_um", "wall_s"]
    assert out["n_cells"] == 1 and out["phi_mesh"] == pytest.approx(vol / 1000.0, rel=1e-6)
    assert out["phi_hydrodynamic"] > out["phi_mesh"]  # the lattice gap at the membrane
    assert out["k_um2"] > 0 and out["k_err_um2"] < 0.05 * out["k_um2"]
    assert out["leak_plasma_in"] == 0 and out["leak_cytoplasm_out"] == 0


def test_lbm_reference_refuses_a_run_too_short_to_converge():
    """The exact-Stokes reference refuses run settings that would end before one convergence check."""
    import numpy as np
    import pytest

    from rbcsed.core.errors import ParameterError
    from rbcsed.validation.lbm_reference import solve

    solid = np.zeros((6, 6, 6), dtype=bool)
    solid[2:4, 2:4, 2:4] = True
    with pytest.raises(ParameterError, match="max_steps = 0"):
        solve(solid, spacing_um=0.5, max_steps=0)
    with pytest.raises(ParameterError, match="check_every = 0"):
        solve(solid, spacing_um=0.5, check_every=0)
