"""Optional membrane viscosity (bond_style rbc/wlcpow visc, Fedosov 2010 Biophys. J. 98:2215, Eqs. 9-10): its
dissipative and random bond forces satisfy fluctuation-dissipation, so a cell integrated with plain NVE and no
other thermostat settles at the target temperature (310 K), and the coefficients follow eta_m = sqrt(3) gammaT +
sqrt(3) gammaC / 4 with gammaC = gammaT / 3.
"""

import math

import pytest

from rbcsed.components.membrane import MembraneModuli, membrane_coefficients, membrane_timestep_guard_us, viscous_gammas
from rbcsed.components.mesh import biconcave_mesh
from rbcsed.core.constants import EVANS_FUNG_R0_UM, SINGLE_CELL_BOX_HALF_UM, SINGLE_CELL_VERTEX_MASS_PG
from rbcsed.core.errors import ParameterError
from rbcsed.lammps.run import run_lammps
from rbcsed.validation.stretch import write_cell_input
from test_membrane_stability import thermo_rows  # the thermo-table parser of the sibling test module


def test_gamma_relation():
    gt, gc = viscous_gammas(1e-7)
    assert gc == pytest.approx(gt / 3)
    assert math.sqrt(3) * gt + math.sqrt(3) * gc / 4 == pytest.approx(1e-7)
    with pytest.raises(ParameterError):
        MembraneModuli(membrane_viscosity_Pa_s_m=-1.0)


def test_viscous_bonds_thermalise_to_target_temperature(plugin, tmp_path):
    mesh = biconcave_mesh(100, radius_um=EVANS_FUNG_R0_UM)
    # gammaT = 0.2 pg/us: velocity relaxation time m / gammaT ~ 1 us for 0.2 pg vertices
    coeffs = membrane_coefficients(mesh, MembraneModuli(membrane_viscosity_Pa_s_m=3.75e-10, temperature_K=310.0))
    assert coeffs.gamma_t == pytest.approx(0.2, rel=0.01)
    dt = membrane_timestep_guard_us(mesh, coeffs, SINGLE_CELL_VERTEX_MASS_PG)
    body = "compute tm all temp\nthermo_style custom step pe ke c_tm\nfix integ all nve\nrun 20000\n"
    inp = write_cell_input(tmp_path, mesh, coeffs, body=body, vertex_mass_pg=SINGLE_CELL_VERTEX_MASS_PG, dt_us=dt,
                           box_half_um=SINGLE_CELL_BOX_HALF_UM, thermo_every=200)
    assert "rbc/wlcpow visc" in inp.read_text()
    text = run_lammps(inp, tmp_path, timeout_s=300).log_text()
    rows = thermo_rows(text)
    temps = rows[len(rows) // 2:, 3]
    # 50 samples 200 steps apart (longer than the ~40-step relaxation time): standard error ~4 K
    assert temps.mean() == pytest.approx(310.0, rel=0.06)
