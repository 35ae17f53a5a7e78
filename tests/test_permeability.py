"""Permeability measurement (rbcsed.validation.sphere_arrays): Darcy conventions, geometry, and fast coarse LAMMPS runs.

References: Zick & Homsy (1982) Table 2 (src/rbcsed/data/zick_homsy_1982_sc.csv); van der Hoef et al. (2005) fit;
planar Poiseuille flow (exact); the seed paper's k = (1 - phi) v eta / (dP/dz) (Darras et al., Fig. 3b).
The full-resolution validations are benchmarks (benchmarks/permeability_resolution.py, permeability_random.py).
"""

import math

import numpy as np
import pytest

from rbcsed.core.constants import FLUID_SPACING_UM
from rbcsed.core.errors import ParameterError
from rbcsed.models.darcy import darcy_permeability_um2, drive_pressure_gradient
from rbcsed.validation import sphere_arrays as pm


def test_darcy_convention_uniform_drive():
    # uniform drive: the equivalent pressure gradient is the drive per fluid volume, dP/dz = rho g, so
    # k = (1-phi) v eta / (rho g) = (1-phi) nu v / g
    rho, eta, g, v, phi, vol = 1.0205, 1.2, 1e-3, 2e-3, 0.3, 1000.0
    dpdz = drive_pressure_gradient(total_fluid_force=rho * (1 - phi) * vol * g, fluid_volume_um3=(1 - phi) * vol)
    assert dpdz == pytest.approx(rho * g)
    assert darcy_permeability_um2((1 - phi) * v, eta, dpdz) == pytest.approx((1 - phi) * eta / rho * v / g, rel=1e-12)


def test_channel_formula_limits():
    # offset 0: plane Poiseuille mean velocity g W^2 / (12 nu) -> k = W^2/12
    assert pm.channel_k_um2(12.0, 0.0) == pytest.approx(12.0)
    # an offset d is the same as a channel of width W + 2d averaged over its inner W: check by quadrature
    w, d = 10.0, 0.7
    z = np.linspace(0, w, 200001)
    k_num = np.trapezoid((z + d) * (w + d - z), z) / (2 * w)
    assert pm.channel_k_um2(w, d) == pytest.approx(k_num, rel=1e-9)


def test_sc_array_geometry():
    a = pm.sc_array(0.125, 24, spacing_um=FLUID_SPACING_UM)
    assert len(a.sites_um) == 24**3
    assert a.phi == pytest.approx(0.125, rel=0.02)  # whole shells: within a couple of per cent of the target
    assert 4 / 3 * math.pi * a.radius_um**3 == pytest.approx(a.phi * 24**3, rel=1e-12)
    # the solid is a ball: every solid site is closer to the centre than every fluid site
    d = pm.periodic_distance_to_nearest(a.sites_um, np.array([12.0, 12.0, 12.0]), 24.0)
    assert d[a.solid].max() < d[~a.solid].min()


def test_random_packing_has_no_overlaps():
    for phi in (0.2, 0.5):
        x = pm.random_packing(10, phi, seed=3)
        r = (3 * phi / (4 * math.pi * 10)) ** (1 / 3)
        d = x[:, None] - x[None]
        d -= np.round(d)
        dist = np.sqrt((d * d).sum(-1))[np.triu_indices(10, 1)]
        assert dist.min() >= 2 * r * (1 - 1e-9)
    arr = pm.random_array(0.3, 20, n_spheres=4, seed=2, spacing_um=FLUID_SPACING_UM)
    assert arr.phi == pytest.approx(0.3, rel=0.03)


def test_bad_lattice_and_phi():
    with pytest.raises(ParameterError):
        pm.check_lattice("fcc")
    with pytest.raises(ParameterError):
        pm.sc_array(0.6, 16, spacing_um=FLUID_SPACING_UM)


def test_setup_keeps_stokes_regime():
    a = pm.sc_array(0.125, 16, spacing_um=FLUID_SPACING_UM)
    fluid, g = pm.setup_run(a, reynolds=0.05)
    assert fluid.mach_number <= 0.1
    k = pm.reference_k_over_a2("sc", a.phi) * a.radius_um**2
    u_sup = k * g / fluid.kinematic_viscosity_um2_per_us
    assert pm.particle_reynolds_number(u_sup, a.radius_um, fluid.kinematic_viscosity_um2_per_us) == \
        pytest.approx(0.05, rel=1e-9)


def test_flow_relaxation_time_is_the_larger_of_darcy_and_pressure_diffusion():
    nu, c, box = 1.176, 2.0, 32.0
    # dilute, permeable: the Darcy time k / ((1 - phi) nu) of the mean flow
    assert pm.flow_relaxation_time_us(box, 10.0, 0.2, nu, c) == pytest.approx(10.0 / (0.8 * nu))
    # dense: the pressure-diffusion time L^2 nu / (4 pi^2 c^2 k) of the slowest density mode
    k = 0.5
    assert pm.flow_relaxation_time_us(box, k, 0.5, nu, c) == pytest.approx(box**2 * nu / (4 * math.pi**2 * c**2 * k))
    # it falls with the sound speed (the pressure term) and never below the Darcy time
    assert pm.flow_relaxation_time_us(box, k, 0.5, nu, 4 * c) < pm.flow_relaxation_time_us(box, k, 0.5, nu, c)
    assert pm.flow_relaxation_time_us(box, k, 0.5, nu, 1e3) == pytest.approx(k / (0.5 * nu))
    with pytest.raises(ParameterError):
        pm.flow_relaxation_time_us(box, -1.0, 0.5, nu, c)


def test_run_length_counts_darcy_and_pressure_times_differently():
    relax, sample = pm.run_length_us(3.0, 1.0, relax_times=10, sample_times=1)
    assert (relax, sample) == pytest.approx((30.0, 3.0))
    relax, sample = pm.run_length_us(1.0, 8.0, relax_times=10, sample_times=1)  # pressure-limited: 5 T_p
    assert (relax, sample) == pytest.approx((40.0, 8.0))
    with pytest.raises(ParameterError):
        pm.run_length_us(1.0, 1.0, relax_times=0)


def test_settle_time_of_an_exponential_approach():
    t = np.linspace(0, 100, 1001)
    k = 1 - np.exp(-t / 10.0)
    # |k/1 - 1| <= 2e-3 from t = 10 ln(500) = 62.1 on
    assert pm.settle_time_us(t, k, 1.0) == pytest.approx(10 * math.log(500), abs=0.11)
    assert pm.settle_time_us(t, np.ones_like(t), 1.0) == 0.0
    assert pm.settle_time_us(t, k, 2.0) == math.inf


def test_along_axis_permutes_the_geometry():
    # a slab channel with walls normal to z: driving along z of the original (through the walls) is driving
    # along x of the permuted array, whose walls are then normal to x
    ch = pm.slab_channel(6, 2, n_xy=4, spacing_um=FLUID_SPACING_UM)
    assert ch.box_lengths_um == (4.0, 4.0, 8.0)
    rz = pm.along_axis(ch, "z")
    assert rz.box_lengths_um == (8.0, 4.0, 4.0)
    assert np.all(rz.sites_um[rz.solid][:, 0] < 2.0) and np.all(rz.sites_um[~rz.solid][:, 0] > 2.0)
    assert pm.along_axis(ch, "x") is ch
    # a random array keeps its phi, radius and site set; only the axes are renamed
    arr = pm.random_array(0.3, 12, n_spheres=2, seed=4, spacing_um=FLUID_SPACING_UM)
    ry = pm.along_axis(arr, "y")
    assert ry.phi == arr.phi and ry.radius_um == arr.radius_um
    np.testing.assert_array_equal(ry.sites_um[:, 0], arr.sites_um[:, 1])
    with pytest.raises(ParameterError):
        pm.along_axis(arr, "w")


def test_free_sound_speed_costs_no_timestep():
    # raising c up to the CFL = viscous limit keeps dt and lowers the Mach number
    for arr in (pm.sc_array(0.343, 24, spacing_um=FLUID_SPACING_UM),
                pm.random_array(0.2, 24, n_spheres=8, seed=1, spacing_um=FLUID_SPACING_UM)):
        base, _ = pm.setup_run(arr, 0.05, free_sound_speed=False)
        free, _ = pm.setup_run(arr, 0.05, free_sound_speed=True)
        assert free.dt_us == pytest.approx(base.dt_us, rel=1e-6)
        assert free.sound_speed_um_per_us >= base.sound_speed_um_per_us
        assert free.mach_number <= base.mach_number <= 0.1
    # where the CFL limit already binds (dense, coarse: c from the Mach rule is above it) nothing changes
    dense = pm.random_array(0.5, 24, n_spheres=8, seed=1, spacing_um=FLUID_SPACING_UM)
    assert pm.setup_run(dense, 0.05, free_sound_speed=True)[0] == pm.setup_run(dense, 0.05, free_sound_speed=False)[0]


def test_random_packing_is_an_equilibrium_hard_sphere_configuration():
    """The push-apart start leaves every pushed pair at contact (clusters, open channels: k 13-16 % above van der
    Hoef at every phi, docs/fluid.md); the Metropolis sweeps of rbcsed.validation.sphere_arrays.hard_sphere_sweeps
    remove that: no overlaps, and at phi 0.2 the pair-distance histogram near contact matches the equilibrium contact
    value g(sigma) of Carnahan-Starling, (1 - phi/2) / (1 - phi)^3 = 1.76, within the sampling noise."""
    phi, n = 0.2, 16
    r = (3 * phi / (4 * np.pi * n)) ** (1 / 3)
    shell = 0.05  # pairs with 2r < d < 2r (1 + shell)
    ideal = (n - 1) / 2 * 4 * np.pi * (2 * r) ** 3 * ((1 + shell) ** 3 - 1) / 3 * n  # pairs an ideal gas puts there

    def contact_pairs(x):
        d = x[:, None] - x[None]
        d -= np.round(d)
        dist = np.sqrt((d * d).sum(-1))[np.triu_indices(n, 1)]
        assert dist.min() >= 2 * r * (1 - 1e-12)  # no overlaps
        return np.sum(dist < 2 * r * (1 + shell))

    pushed = np.mean([contact_pairs(pm.random_packing(n, phi, seed=s, mc_sweeps=0)) for s in range(1, 41)])
    equilibrated = np.mean([contact_pairs(pm.random_packing(n, phi, seed=s, mc_sweeps=300)) for s in range(1, 41)])
    g_cs = (1 - phi / 2) / (1 - phi) ** 3
    assert pushed / ideal > 2 * g_cs  # the start is strongly clustered at contact
    assert abs(equilibrated / ideal / g_cs - 1) < 0.35, (equilibrated / ideal, g_cs)
    with pytest.raises(ParameterError, match="mc_sweeps"):
        pm.random_packing(n, phi, mc_sweeps=-1)
