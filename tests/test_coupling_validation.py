"""Fluid-membrane coupling validated on a simple cubic array of frozen membrane spheres
(rbcsed.validation.coupling_shells) against Zick & Homsy (1982): the geometry and friction rules, and a coarse LAMMPS
version of benchmarks/coupling_sphere_array.py (docs/fluid.md, "Fluid-membrane coupling, validated")."""

import math

import numpy as np
import pytest

from rbcsed.components.fluid import (
    BODY_PLASMA,
    SLIP_LENGTH_PER_SPACING,
    WCA_SIGMA_PER_EDGE,
    coupling_parameters,
    dpd_tangential_friction_integral_um3,
    plasma,
)
from rbcsed.components.mesh import enclosed_volume
from rbcsed.core.constants import (
    FLUID_SPACING_UM,
    SCENE_DT_US,
    SPHERE_ARRAY_REYNOLDS,
)
from rbcsed.core.errors import ParameterError
from rbcsed.validation.coupling_shells import (
    BOUNCEBACK_GAP_PER_SPACING,
    SCENE_EXCLUSION_PER_EDGE,
    SCENE_EXCLUSION_PER_SIGMA,
    hydrodynamic_radius_um,
    measure_shell,
    membrane_sphere,
    shell_array,
    vertices_for_edge,
)
from rbcsed.validation.stokes_flow import zick_homsy_sc_k_over_a2

PLASMA = BODY_PLASMA
"""The plasma of rbcsed.core.constants (1.2 mPa s, 1020.5 kg/m^3, 310 K), given to every plasma() here."""
AT_REST = dict(spacing_um=FLUID_SPACING_UM, body_acceleration_um_per_us2=0.0)
"""The scenes' spacing dx = 1 um and no body force."""
SHELL_ARRAY = dict(spacing_um=FLUID_SPACING_UM, exclusion_per_edge=SCENE_EXCLUSION_PER_EDGE)
"""The shell arrays of the skin coupling: the scenes' fluid spacing and fluid exclusion around the vertices."""
BB_ARRAY = dict(spacing_um=FLUID_SPACING_UM, gap_per_spacing=BOUNCEBACK_GAP_PER_SPACING)
"""The shell arrays of the bounce-back coupling: the scenes' fluid spacing, a 0.25 dx gap at the sphere."""
SHELL_RUN = dict(membrane_dt_guard_us=SCENE_DT_US, reynolds=SPHERE_ARRAY_REYNOLDS)
"""The shell runs: at the scenes' timestep, driven at the sphere arrays' particle Reynolds number."""
FLAT_KW = dict(spacing_um=FLUID_SPACING_UM, edge_um=1.1, skin_sigma_um=0.2, friction_cutoff_um=2.0,
               lattice_gap_per_spacing=BOUNCEBACK_GAP_PER_SPACING, acceleration_um_per_us2=2e-3,
               membrane_dt_guard_us=SCENE_DT_US)
"""The flat-membrane check (docs/fluid.md): the 162-vertex cells' edge (1.1 um), the bounce-back skin of BB_KW
(WCA sigma 0.2 um, friction cutoff 2 um), 0.25 dx of empty lattice at the sheets, a drive of 2e-3 um/us^2, at the
scenes' timestep."""


def test_exclusion_matches_scene():
    from rbcsed.pipeline.scene.compose import FLUID_EXCLUSION_PER_SIGMA

    assert SCENE_EXCLUSION_PER_SIGMA == FLUID_EXCLUSION_PER_SIGMA


@pytest.mark.parametrize("z0, rc", [(1.0, 3.0), (0.8, 2.0), (1.1, 1.5)])
def test_friction_integral_against_monte_carlo(z0, rc):
    # independent estimate: uniform points in the box [-rc, rc]^2 x [z0, rc], weight (1 - r/rc)^2 (x/r)^2 inside rc
    rng = np.random.default_rng(3)
    n = 400_000
    p = rng.uniform([-rc, -rc, z0], [rc, rc, rc], size=(n, 3))
    r = np.linalg.norm(p, axis=1)
    w = np.where(r < rc, (1.0 - r / rc) ** 2 * (p[:, 0] / r) ** 2, 0.0)
    volume = (2 * rc) ** 2 * (rc - z0)
    mc = w.mean() * volume
    mc_err = w.std() / math.sqrt(n) * volume
    assert dpd_tangential_friction_integral_um3(z0, rc) == pytest.approx(mc, abs=4 * mc_err)
    assert dpd_tangential_friction_integral_um3(rc, rc) == 0.0


def test_slip_length_rule():
    f = plasma("morris", max_velocity_um_per_us=0.01, **AT_REST, **PLASMA)
    edge = 1.1
    c = coupling_parameters(f, fluid_types="1*2", membrane_types="3", membrane_edge_um=edge)
    n_v = 2.0 / (math.sqrt(3.0) * edge**2)
    assert c.wca_sigma_um == pytest.approx(WCA_SIGMA_PER_EDGE * edge)
    lam = n_v * 1.0 * c.dpd_gamma * dpd_tangential_friction_integral_um3(c.wca_sigma_um, f.smoothing_length_um)
    # Navier: eta / lambda is the slip length, here the default 0.25 dx
    assert f.viscosity_pg_per_um_us / lam == pytest.approx(SLIP_LENGTH_PER_SPACING * f.spacing_um, rel=1e-9)
    half = coupling_parameters(f, fluid_types="1*2", membrane_types="3", membrane_edge_um=edge,
                               slip_length_um=0.5 * SLIP_LENGTH_PER_SPACING)
    assert half.dpd_gamma == pytest.approx(2.0 * c.dpd_gamma)
    assert c.dpd_cutoff_um == f.smoothing_length_um
    with pytest.raises(ParameterError, match="dpd_cutoff_um"):
        coupling_parameters(f, fluid_types="1", membrane_types="3", membrane_edge_um=edge, dpd_cutoff_um=0.8)
    with pytest.raises(ParameterError, match="dpd_cutoff_um"):
        coupling_parameters(f, fluid_types="1", membrane_types="3", membrane_edge_um=edge, dpd_cutoff_um=3.5)
    with pytest.raises(ParameterError, match="gamma_rule"):
        coupling_parameters(f, fluid_types="1", membrane_types="3", membrane_edge_um=edge, gamma_rule="fit")


def test_shell_geometry():
    arr = shell_array(0.125, 16, 1.1, **SHELL_ARRAY)
    # volume rule hits the target within one lattice shell, radius from it
    assert arr.phi == pytest.approx(0.125, abs=0.005)
    assert arr.radius_um == pytest.approx((3 * arr.phi * 16**3 / (4 * math.pi)) ** (1 / 3), rel=1e-12)
    assert arr.edge_um == pytest.approx(1.1, rel=0.05)
    assert enclosed_volume(arr.vertices_um - 8.0, arr.triangles) > 0  # outward oriented
    d = np.linalg.norm(arr.fluid_um[:, None, :] - arr.vertices_um[None, :, :], axis=2).min(axis=1)
    assert d.min() > SCENE_EXCLUSION_PER_SIGMA * WCA_SIGMA_PER_EDGE * arr.edge_um
    r = np.linalg.norm(arr.fluid_um - 8.0, axis=1)
    assert arr.n_cytoplasm > 0 and r[arr.fluid_inside].max() < arr.vertex_radius_um < r[~arr.fluid_inside].min()
    empty = shell_array(0.125, 16, 1.1, cytoplasm=False, **SHELL_ARRAY)
    assert empty.n_cytoplasm == 0 and empty.phi == pytest.approx(arr.phi, abs=1e-12)
    assert vertices_for_edge(3.91, 1.1) == pytest.approx(170, abs=15)  # the 162-vertex scenes' cells
    x, tri = membrane_sphere(162, 1.0)
    assert len(tri) == 2 * 162 - 4
    with pytest.raises(ParameterError, match="resolution"):
        shell_array(0.064, 8, 1.1, **SHELL_ARRAY)
    with pytest.raises(ParameterError, match="phi"):
        shell_array(0.5, 16, 1.1, **SHELL_ARRAY)


def test_hydrodynamic_radius_roundtrip():
    box, a = 16.0, 4.5
    k = zick_homsy_sc_k_over_a2(4 * math.pi * a**3 / (3 * box**3)) * a * a
    assert hydrodynamic_radius_um(k, box) == pytest.approx(a, abs=1e-4)
    assert math.isnan(hydrodynamic_radius_um(1e6, box))


# --- LAMMPS: the coarse validation (benchmark: benchmarks/coupling_sphere_array.py) ------------------------------

DEFAULT_REL_ERR_TOL = 0.06
"""Measured (docs/fluid.md), phi 0.125, edge 1.1 um, default coupling: -1.6 % at 12 spacings (sphere of radius 3.8
um, a red cell's size), -3.2 % at 16, -4.3 % at 24. Couplings that slip give +13 % (gamma x 100 of the old rule,
sigma = edge) to +340 % (the old rule), so 6 % can fail."""


def test_default_coupling_gives_no_slip_and_no_leak():
    arr = shell_array(0.125, 12, 1.1, **SHELL_ARRAY)
    r = measure_shell(arr, relax_times=10.0, sample_times=1.0, **SHELL_RUN)
    assert abs(r.rel_err) <= DEFAULT_REL_ERR_TOL, r.to_json()
    assert abs(r.drift_rel) < 0.01
    assert r.leak_plasma_in == 0 and r.leak_cytoplasm_out == 0
    assert r.reynolds < 0.2
    # the no-slip surface lies at the fluid's volume-rule surface, ~1.05 sigma beyond the vertices (measured: a_h
    # 3.78 um for a = 3.76 um, R_v = 3.03 um)
    assert abs(r.hydrodynamic_radius_um - arr.radius_um) < 0.15
    assert r.noslip_offset_um > 0.5


def test_pre_validation_friction_slips():
    """The rule used before the validation (gamma matched to one Morris pair at r = dx) is nearly free slip: the
    check must see it (k/a^2 several times Zick & Homsy's)."""
    arr = shell_array(0.125, 12, 1.1, **SHELL_ARRAY)
    r = measure_shell(arr, gamma_rule="pair_at_dx", relax_times=20.0, sample_times=1.0, **SHELL_RUN)
    assert r.rel_err > 1.0, r.to_json()


# --- bounce-back coupling (plugin fix rbc/bounceback + thin WCA core + short friction) ------------------------------

BB_KW = dict(skin_sigma_um=0.2, skin_gamma_factor=1.0, friction_cutoff_um=2.0, cross_membrane_sph=False)
"""The bounce-back coupling measured in docs/fluid.md: WCA sigma 0.2 um (a numerical core only), the slip-length
friction rule with cutoff 2 dx, no SPH contact across the membrane (the cytoplasm sees the plasma only through the
membrane)."""

ZH_TOL = 0.05
"""k/a^2 within 5 % of Zick & Homsy with a = the vertex radius. Measured at 12 spacings per box:
+1.3 % (phi 0.125), -4.3 % (0.216), -1.2 % (0.34), -5.5 % (0.064; at 16 spacings: see docs/fluid.md). The skin
coupling gives k/a^2(R_v) 2-4x the reference, pure bounce-back without friction +310 %."""

OFFSET_TOL_PER_SPACING = 0.15
"""The no-slip surface within 0.15 dx of the membrane (measured -0.014 to +0.07 um at dx = 1 um)."""


def test_bounceback_shell_matches_zick_homsy_at_vertex_radius():
    from rbcsed.validation.coupling_shells import bounceback_shell_array, measure_bounceback_shell

    arr = bounceback_shell_array(0.125, 12, 1.1, **BB_ARRAY)
    r = measure_bounceback_shell(arr, relax_times=10.0, **BB_KW, **SHELL_RUN)
    assert abs(r.rel_err) <= ZH_TOL, r.to_json()
    assert abs(r.noslip_offset_um) <= OFFSET_TOL_PER_SPACING * arr.spacing_um, r.to_json()
    assert r.leak_plasma_in == 0 and r.leak_cytoplasm_out == 0
    assert abs(r.drift_rel) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("phi, resolution", [(0.064, 16), (0.216, 12), (0.34, 12)])
def test_bounceback_shell_arrays_slow(phi, resolution):
    from rbcsed.validation.coupling_shells import bounceback_shell_array, measure_bounceback_shell

    arr = bounceback_shell_array(phi, resolution, 1.1, **BB_ARRAY)
    r = measure_bounceback_shell(arr, relax_times=10.0, **BB_KW, **SHELL_RUN)
    assert abs(r.rel_err) <= ZH_TOL, r.to_json()
    assert abs(r.noslip_offset_um) <= OFFSET_TOL_PER_SPACING * arr.spacing_um, r.to_json()
    assert r.leak_plasma_in == 0 and r.leak_cytoplasm_out == 0


def test_bounceback_without_friction_slips():
    """Bounce-back alone makes the membrane impermeable but, in a deterministic SPH fluid that barely moves at the
    wall, imposes no tangential stress (and SPH across the membrane drags the cytoplasm along): the check must see
    it (measured k/a^2 4.1x Zick & Homsy)."""
    from rbcsed.validation.coupling_shells import bounceback_shell_array, measure_bounceback_shell

    arr = bounceback_shell_array(0.125, 12, 1.1, **BB_ARRAY)
    r = measure_bounceback_shell(arr, relax_times=4.0, sample_times=0.5, **SHELL_RUN)
    assert r.rel_err > 0.5, r.to_json()
    assert r.leak_plasma_in == 0 and r.leak_cytoplasm_out == 0


SLIP_TOL_PER_SPACING = 0.1
"""The slip length of a flat membrane <= 0.1 dx."""


def test_flat_membrane_slip_length():
    from rbcsed.validation.coupling_shells import measure_flat_slip

    r = measure_flat_slip(6.0, **FLAT_KW)
    assert abs(r.slip_per_spacing) <= SLIP_TOL_PER_SPACING, r
    assert r.leak == 0


def test_flat_membrane_weak_friction_slips():
    """A tenth of the rule's friction must show as slip beyond the bar (the test can fail)."""
    from rbcsed.validation.coupling_shells import measure_flat_slip

    r = measure_flat_slip(6.0, gamma_factor=0.1, **FLAT_KW)
    assert r.slip_per_spacing > SLIP_TOL_PER_SPACING, r
