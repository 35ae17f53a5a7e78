"""The membrane plugin is MPI-correct: the same scene on 1 and 2 ranks gives the same energies and forces to
<= 1e-10 relative, also when the cell straddles the periodic boundary (and the processor boundary).
"""

import re

import numpy as np
import pytest

from rbcsed.components.membrane import MembraneModuli, membrane_coefficients
from rbcsed.components.mesh import biconcave_mesh
from rbcsed.core.constants import (
    EVANS_FUNG_R0_UM,
    SINGLE_CELL_BOX_HALF_UM,
    SINGLE_CELL_DT_US,
    SINGLE_CELL_VERTEX_MASS_PG,
)
from rbcsed.lammps.run import run_lammps
from rbcsed.validation.stretch import write_cell_input

BODY = """atom_modify sort 0 0.0
thermo_style custom step pe ebond edihed f_rbc_av f_rbc_av[4] f_rbc_av[5] press
run 0
write_dump all custom forces.dump id fx fy fz modify sort id format float %.17g
"""


@pytest.fixture(scope="module")
def cell():
    mesh = biconcave_mesh(162, radius_um=EVANS_FUNG_R0_UM)
    coeffs = membrane_coefficients(mesh, MembraneModuli())
    x = mesh.vertices_um + np.random.default_rng(11).normal(scale=0.04, size=mesh.vertices_um.shape)
    return mesh, coeffs, x


def run(tmp, mesh, coeffs, x, np_ranks):
    inp = write_cell_input(tmp, mesh, coeffs, positions=x, body=BODY, vertex_mass_pg=SINGLE_CELL_VERTEX_MASS_PG,
                           dt_us=SINGLE_CELL_DT_US, box_half_um=SINGLE_CELL_BOX_HALF_UM, maxdrift=-1)
    res = run_lammps(inp, tmp, np=np_ranks, timeout_s=120)
    text = res.log_text()
    assert f"on {np_ranks} procs" in text
    header = re.search(r"^\s*Step\s+PotEng.*$", text, re.M)
    values = text[header.end():].split("\n")[1].split()
    thermo = np.array([float(v) for v in values[1:]])
    lines = (tmp / "forces.dump").read_text().splitlines()
    f = np.loadtxt(lines[lines.index("ITEM: ATOMS id fx fy fz") + 1:])
    return thermo, f[np.argsort(f[:, 0])][:, 1:]


@pytest.mark.parametrize("shift_um", [0.0, 10.5])
def test_one_and_two_ranks_agree(plugin, cell, tmp_path, shift_um):
    mesh, coeffs, x = cell
    xs = x + np.array([shift_um, 0.0, 0.0])  # 10.5 um: part of the cell wraps across the periodic x boundary
    t1, f1 = run(tmp_path / "np1", mesh, coeffs, xs, 1)
    t2, f2 = run(tmp_path / "np2", mesh, coeffs, xs, 2)
    assert np.all(np.abs(t1) > 0)
    assert np.allclose(t2, t1, rtol=1e-10, atol=0)
    assert np.abs(f2 - f1).max() <= 1e-10 * np.abs(f1).max()


def test_periodic_wrap_does_not_change_energy(plugin, cell, tmp_path):
    mesh, coeffs, x = cell
    t0, f0 = run(tmp_path / "a", mesh, coeffs, x, 1)
    tw, fw = run(tmp_path / "b", mesh, coeffs, x + np.array([10.5, 0.0, 0.0]), 1)
    # energies, area and volume identical; pressure too (virial uses image-free relative vectors)
    assert np.allclose(tw, t0, rtol=1e-10)
    assert np.abs(fw - f0).max() <= 1e-10 * np.abs(f0).max()
