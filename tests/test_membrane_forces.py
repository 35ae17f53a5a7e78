"""Verification of the membrane plugin: energies equal the analytic formulas of Fedosov 2010 (Biophys. J.
98:2215, Eqs. 2-7, implemented in numpy in rbcsed.components.membrane), forces equal -grad E by central finite
differences (relative <= 1e-6 of the largest force), and the virial equals sum_i x_i f_i, term by term.
"""

import dataclasses

import numpy as np
import pytest

from rbcsed.components.membrane import (
    MembraneModuli,
    area_volume_energy,
    bending_energy,
    membrane_coefficients,
    wlcpow_energy,
)
from rbcsed.components.mesh import biconcave_mesh
from rbcsed.core.constants import (
    EVANS_FUNG_R0_UM,
    SINGLE_CELL_BOX_HALF_UM,
    SINGLE_CELL_DT_US,
    SINGLE_CELL_VERTEX_MASS_PG,
)
from rbcsed.lammps.env import import_lammps
from rbcsed.validation.stretch import write_cell_input

TERMS = ("bond", "bending", "area_global", "area_local", "volume")


@pytest.fixture(scope="module")
def cell():
    mesh = biconcave_mesh(100, radius_um=EVANS_FUNG_R0_UM)
    coeffs = membrane_coefficients(mesh, MembraneModuli())
    rng = np.random.default_rng(7)
    x = mesh.vertices_um + rng.normal(scale=0.04, size=mesh.vertices_um.shape)
    return mesh, coeffs, x


def only(coeffs, term):
    """Coefficients with every term but ``term`` switched off."""
    z = dict(ka=0.0, kd=0.0, kv=0.0, dihedral_K=0.0)
    keep = {"bending": "dihedral_K", "area_global": "ka", "area_local": "kd", "volume": "kv"}.get(term)
    z.pop(keep, None)
    c = dataclasses.replace(coeffs, **z)
    if term != "bond":
        bc = c.bond_coeffs.copy()
        bc[:, 0] = 0.0
        bc[:, 2] = 0.0
        c = dataclasses.replace(c, bond_coeffs=bc)
    return c


class Cell:
    """One LAMMPS instance in this process, holding one cell."""

    def __init__(self, workdir, mesh, coeffs, x):
        body = ("atom_modify sort 0 0.0\ncompute vir all pressure NULL virial\n"
                "thermo_style custom step pe c_vir[*]\nrun 0")
        inp = write_cell_input(workdir, mesh, coeffs, positions=x, body=body, vertex_mass_pg=SINGLE_CELL_VERTEX_MASS_PG,
                               dt_us=SINGLE_CELL_DT_US, box_half_um=SINGLE_CELL_BOX_HALF_UM, maxdrift=-1)
        self.lmp = import_lammps().lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
        import os

        cwd = os.getcwd()
        os.chdir(workdir)
        try:
            self.lmp.file(str(inp))
        finally:
            os.chdir(cwd)
        self.n = len(x)

    def set_x(self, x):
        import ctypes

        self.lmp.scatter_atoms("x", 1, 3, (ctypes.c_double * (3 * self.n))(*x.ravel()))
        self.lmp.command("run 0 post no")

    def energy(self):
        return self.lmp.get_thermo("pe")

    def forces(self):
        return np.array(self.lmp.gather_atoms("f", 1, 3)).reshape(-1, 3)

    def virial(self):
        """W_ab = P_ab V (units micro: nktv2p = 1), order xx yy zz xy xz yz."""
        vol = self.lmp.get_thermo("vol")
        return np.array([self.lmp.numpy.extract_compute("vir", 0, 1)[k] for k in range(6)]) * vol

    def close(self):
        self.lmp.close()


@pytest.mark.parametrize("term", TERMS)
def test_energy_matches_formula(plugin, cell, tmp_path, term):
    mesh, coeffs, x = cell
    c = only(coeffs, term)
    sim = Cell(tmp_path, mesh, c, x)
    e = sim.energy()
    sim.close()
    if term == "bond":
        e_ref = np.sum(wlcpow_energy(np.linalg.norm(x[mesh.edges[:, 0]] - x[mesh.edges[:, 1]], axis=1),
                                     *c.bond_coeffs[c.bond_type_of_edge - 1].T))
    elif term == "bending":
        e_ref = bending_energy(x, mesh.dihedrals, c.dihedral_K, c.theta0_of_quad())
    else:
        e_ref = area_volume_energy(x, mesh.triangles, c)[term]
    assert e_ref > 0
    assert e == pytest.approx(e_ref, rel=1e-10)


@pytest.mark.parametrize("term", TERMS)
def test_forces_are_minus_energy_gradient(plugin, cell, tmp_path, term):
    mesh, coeffs, x = cell
    sim = Cell(tmp_path, mesh, only(coeffs, term), x)
    f = sim.forces()
    fscale = np.abs(f).max()
    assert fscale > 0
    h = 1e-5  # um; central differences, truncation ~h^2, round-off ~1e-16 E/h
    rng = np.random.default_rng(3)
    worst = 0.0
    for i in rng.choice(len(x), size=8, replace=False):
        for d in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, d] += h
            xm[i, d] -= h
            sim.set_x(xp)
            ep = sim.energy()
            sim.set_x(xm)
            em = sim.energy()
            worst = max(worst, abs(-(ep - em) / (2 * h) - f[i, d]) / fscale)
    sim.close()
    assert worst <= 1e-6


@pytest.mark.parametrize("term", TERMS)
def test_virial_is_sum_x_f(plugin, cell, tmp_path, term):
    """W_ab = sum_i x_a f_b: for a single cell in a big box no image shifts enter (all image flags 0)."""
    mesh, coeffs, x = cell
    sim = Cell(tmp_path, mesh, only(coeffs, term), x)
    f = sim.forces()
    w = sim.virial()
    sim.close()
    ref = np.array([x[:, 0] @ f[:, 0], x[:, 1] @ f[:, 1], x[:, 2] @ f[:, 2], x[:, 0] @ f[:, 1], x[:, 0] @ f[:, 2],
                    x[:, 1] @ f[:, 2]])
    assert np.allclose(w, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_uniform_spontaneous_angle_energy(plugin, cell, tmp_path):
    """Fedosov's single theta0 (sphere of Nv vertices) instead of per-edge rest angles: same sign convention."""
    mesh, _, x = cell
    c = only(membrane_coefficients(mesh, MembraneModuli(bending_stress_free=False)), "bending")
    assert len(c.theta0_rad) == 1 and c.theta0_rad[0] > 0
    sim = Cell(tmp_path, mesh, c, x)
    e = sim.energy()
    sim.close()
    assert e == pytest.approx(bending_energy(x, mesh.dihedrals, c.dihedral_K, c.theta0_rad[0]), rel=1e-10)


def test_rest_shape_is_force_free(plugin, tmp_path):
    """Stress-free springs and bending: the Evans-Fung mesh itself is an equilibrium (all forces ~ 0)."""
    mesh = biconcave_mesh(100, radius_um=EVANS_FUNG_R0_UM)
    coeffs = membrane_coefficients(mesh, MembraneModuli())
    sim = Cell(tmp_path, mesh, coeffs, mesh.vertices_um)
    f = sim.forces()
    sim.close()
    assert np.abs(f).max() < 1e-10


def test_uniform_local_area_energy(plugin, cell, tmp_path):
    """Without stress-free mode every triangle's rest area is A0 / Nt (one angle type, keyword local_area)."""
    mesh, _, x = cell
    c = only(membrane_coefficients(mesh, MembraneModuli(stress_free=False)), "area_local")
    assert len(c.local_area0_um2) == 1
    sim = Cell(tmp_path, mesh, c, x)
    e = sim.energy()
    sim.close()
    assert e == pytest.approx(area_volume_energy(x, mesh.triangles, c)["area_local"], rel=1e-10)
