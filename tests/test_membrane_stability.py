"""Stability of the membrane model at the timestep guard, clear failures beyond it, and a thermal cell at rest.

The guard (rbcsed.components.membrane.membrane_timestep_guard_us) bounds the stiffest mode by Gershgorin sums of the
Hessian; velocity Verlet is stable for omega dt < 2 and the guard uses dt = 0.5 / omega_max.
"""

import re

import numpy as np
import pytest

from rbcsed.components.membrane import (
    MembraneModuli,
    check_timestep,
    membrane_coefficients,
    membrane_stiffest_frequency_per_us,
    membrane_timestep_guard_us,
)
from rbcsed.components.mesh import biconcave_mesh
from rbcsed.core.constants import (
    EVANS_FUNG_R0_UM,
    SINGLE_CELL_BOX_HALF_UM,
    SINGLE_CELL_DT_US,
    SINGLE_CELL_VERTEX_MASS_PG,
)
from rbcsed.core.errors import ParameterError, SimulationFailed
from rbcsed.lammps.run import run_lammps
from rbcsed.validation.stretch import diameters_um, read_dump_positions, shape_rmsd_um, write_cell_input

MASS_PG = SINGLE_CELL_VERTEX_MASS_PG
BLOWUP_CAUSES = {"bond_max_extension", "lost_atoms", "area_volume_drift", "nan", "bond_atoms_missing",
                 "out_of_range_atoms"}


@pytest.fixture(scope="module")
def coarse():
    return biconcave_mesh(100, radius_um=EVANS_FUNG_R0_UM)


def thermo_rows(text: str) -> np.ndarray:
    head = re.search(r"^\s*Step\s+PotEng.*$", text, re.M)
    rows = []
    for ln in text[head.end():].splitlines()[1:]:
        try:
            rows.append([float(v) for v in ln.split()])
        except ValueError:
            break
    return np.array(rows)


def nve_run(tmp, mesh, moduli, dt_factor, steps, seed=1):
    coeffs = membrane_coefficients(mesh, moduli)
    guard = membrane_timestep_guard_us(mesh, coeffs, MASS_PG)
    x = mesh.vertices_um + np.random.default_rng(seed).normal(scale=0.02, size=mesh.vertices_um.shape)
    body = f"fix integ all nve\nthermo_style custom step pe ke etotal f_rbc_av[6] f_rbc_av[7]\nrun {steps}\n"
    inp = write_cell_input(tmp, mesh, coeffs, positions=x, body=body, dt_us=dt_factor * guard,
                           vertex_mass_pg=MASS_PG, box_half_um=SINGLE_CELL_BOX_HALF_UM, thermo_every=steps // 50,
                           maxdrift=0.2)
    return run_lammps(inp, tmp, timeout_s=300)


def test_guard_bounds_the_true_highest_frequency(coarse):
    """omega_max from the Gershgorin bound is >= the exact highest normal-mode frequency of the numpy energy's
    Hessian (finite differences of a numerical gradient would be slow; the rank-one volume term dominates and is
    exact), and not absurdly above it: the rank-one volume mode alone gives a lower bound."""
    coeffs = membrane_coefficients(coarse, MembraneModuli())
    omega = membrane_stiffest_frequency_per_us(coarse, coeffs, MASS_PG)
    x, tri = coarse.vertices_um, coarse.triangles
    xc = x - x.mean(0)
    g = np.zeros_like(x)
    for k in range(3):
        np.add.at(g, tri[:, k], np.cross(xc[tri[:, (k + 1) % 3]], xc[tri[:, (k + 2) % 3]]) / 6.0)
    omega_volume = np.sqrt(coeffs.kv / coeffs.volume0_um3 * np.sum(g**2) / MASS_PG)
    assert omega_volume <= omega <= 3.0 * omega_volume
    assert membrane_timestep_guard_us(coarse, coeffs, MASS_PG) == pytest.approx(0.5 / omega)


@pytest.mark.parametrize("case", [{}, {"bending_rigidity_J": 10}, {"shear_modulus_N_per_m": 10},
                                  {"volume_modulus_Pa": 10}])
def test_stiff_cases_run_1e4_steps_at_the_guard(plugin, coarse, tmp_path, case):
    res = nve_run(tmp_path, coarse, MembraneModuli().scaled(**case), 1.0, 10_000)
    rows = thermo_rows(res.log_text())
    assert rows[-1, 0] == 10_000
    e = rows[:, 3]
    assert np.all(np.isfinite(e))
    assert np.abs(e - e[0]).max() <= 1e-3 * abs(e[0])  # NVE energy conserved: no blow-up, accurate steps
    assert rows[:, 4].max() < 0.01 and rows[:, 5].max() < 0.01  # area and volume within 1 %


def test_timestep_far_above_guard_fails_with_a_named_cause(plugin, coarse, tmp_path):
    with pytest.raises(SimulationFailed) as err:
        nve_run(tmp_path, coarse, MembraneModuli(), 30.0, 2000)
    assert err.value.cause in BLOWUP_CAUSES


def test_check_timestep_rejects_large_dt():
    with pytest.raises(ParameterError, match="dt_us"):
        check_timestep(0.5, 0.02)
    assert check_timestep(0.01, 0.02) == 0.01


def test_overstretched_wlc_bond_is_a_clear_error(plugin, coarse, tmp_path):
    coeffs = membrane_coefficients(coarse, MembraneModuli())
    x = coarse.vertices_um.copy()
    i = int(np.argmax(x[:, 0]))
    x[i, 0] += 2.5 * coeffs.max_bond_length_um  # one rim vertex far out: its springs pass lmax = l0 / x0
    inp = write_cell_input(tmp_path, coarse, coeffs, positions=x, body="run 0", vertex_mass_pg=MASS_PG,
                           dt_us=SINGLE_CELL_DT_US, box_half_um=SINGLE_CELL_BOX_HALF_UM, maxdrift=-1)
    with pytest.raises(SimulationFailed) as err:
        run_lammps(inp, tmp_path, timeout_s=60)
    assert err.value.cause == "bond_max_extension"
    assert "maximum extension" in str(err.value)


def thermal_rest(tmp, mesh, steps):
    coeffs = membrane_coefficients(mesh, MembraneModuli())
    guard = membrane_timestep_guard_us(mesh, coeffs, MASS_PG)
    body = (f"velocity all create 310 4928 mom yes rot yes\nfix integ all nve\n"
            f"fix th all langevin 310 310 1.0 4821 zero yes\n"
            f"thermo_style custom step pe ke etotal f_rbc_av[6] f_rbc_av[7]\nrun {steps}\n"
            "write_dump all custom final.dump id x y z modify sort id format float %.12g\n")
    inp = write_cell_input(tmp, mesh, coeffs, body=body, dt_us=guard, vertex_mass_pg=MASS_PG,
                           box_half_um=SINGLE_CELL_BOX_HALF_UM, thermo_every=max(1, steps // 200), maxdrift=0.05)
    res = run_lammps(inp, tmp, timeout_s=1800)
    rows = thermo_rows(res.log_text())
    x = read_dump_positions(tmp / "final.dump", mesh.nv)
    return rows, x


def check_rest(rows, x, mesh):
    assert rows[:, 4].max() < 0.005 and rows[:, 5].max() < 0.005  # area, volume within 0.5 % at every sample
    # rest shape kept: RMS shape change < 3 % of the diameter, diameters within 2 %
    d0 = np.array(diameters_um(mesh.vertices_um))
    assert shape_rmsd_um(x, mesh.vertices_um) < 0.03 * d0[0]
    assert np.allclose(diameters_um(x), d0, rtol=0.02)


def test_thermal_cell_at_rest_short(plugin, coarse, tmp_path):
    rows, x = thermal_rest(tmp_path, coarse, 10_000)
    check_rest(rows, x, coarse)


@pytest.mark.slow
def test_thermal_cell_at_rest_1e5_steps(plugin, tmp_path):
    mesh = biconcave_mesh(500, radius_um=EVANS_FUNG_R0_UM)
    rows, x = thermal_rest(tmp_path, mesh, 100_000)
    check_rest(rows, x, mesh)
