"""Fluid-membrane coupling block: rules of rbcsed.components.fluid.coupling_parameters and a LAMMPS smoke run of
pair hybrid/overlay (fluid SPH + WCA + dpd/tstat), as the scene will write it (LAMMPS_NOTES: hybrid/overlay with
these sub-styles works; dpd/tstat needs comm_modify vel yes). Impermeability with real membranes is measured with
rbcsed.components.coupling in the cell scenes."""

import math

import pytest

from rbcsed.components.fluid import (
    BODY_PLASMA,
    SLIP_LENGTH_PER_SPACING,
    coupling_parameters,
    dpd_tangential_friction_integral_um3,
    lucy_kernel_gradient_over_r,
    plasma,
)
from rbcsed.core.constants import (
    FLUID_PROBE_VELOCITY_UM_PER_US,
    FLUID_SPACING_UM,
)
from rbcsed.core.errors import ParameterError
from rbcsed.lammps.render import render
from rbcsed.lammps.run import run_lammps
from rbcsed.plugin import ensure_plugin

PLASMA = BODY_PLASMA
"""The plasma of rbcsed.core.constants (1.2 mPa s, 1020.5 kg/m^3, 310 K), given to every plasma() here."""
AT_REST = dict(spacing_um=FLUID_SPACING_UM, body_acceleration_um_per_us2=0.0)
"""The scenes' spacing dx = 1 um and no body force."""


def test_lucy_gradient_matches_lammps_constant():
    # LAMMPS pair sph/taitwater/morris: wfd = -25.066903536973515 (h - r)^2 / h^7 (3-d Lucy kernel)
    h, r = 3.0, 1.2
    assert lucy_kernel_gradient_over_r(r, h) == pytest.approx(-25.066903536973515 * (h - r) ** 2 / h**7, rel=1e-12)
    assert lucy_kernel_gradient_over_r(3.5, 3.0) == 0.0


def test_coupling_rules():
    f = plasma("morris", max_velocity_um_per_us=0.01, **AT_REST, **PLASMA)
    c = coupling_parameters(f, fluid_types="1", membrane_types="2*3", membrane_edge_um=0.8)
    # sigma = 0.75 mean edge (rbcsed.components.fluid.WCA_SIGMA_PER_EDGE): the WCA range covers the longest
    # triangles' centres
    assert c.wca_sigma_um == pytest.approx(0.6) and c.wca_cutoff_um == pytest.approx(0.6 * 2 ** (1 / 6))
    assert c.wca_cutoff_um > 1.32 * 0.8 / math.sqrt(3.0)
    assert c.wca_epsilon == pytest.approx(f.density_pg_per_um3 * f.sound_speed_um_per_us**2)
    # default friction: the slip-length rule (rbcsed.validation.coupling_shells validation;
    # tests/test_coupling_validation.py)
    n_v = 2.0 / (math.sqrt(3.0) * 0.8**2)
    lam = n_v * c.dpd_gamma * dpd_tangential_friction_integral_um3(0.6, 3.0)
    assert 1.2 / lam == pytest.approx(SLIP_LENGTH_PER_SPACING * 1.0)
    assert c.dpd_cutoff_um == 3.0
    old = coupling_parameters(f, fluid_types="1", membrane_types="2*3", membrane_edge_um=0.8, gamma_rule="pair_at_dx")
    pair = 2 * 1.2 * abs(lucy_kernel_gradient_over_r(1.0, 3.0))
    assert old.dpd_gamma * (1 - 1.0 / 3.0) ** 2 == pytest.approx(pair)
    assert c.dpd_gamma > 10 * old.dpd_gamma  # the pre-validation friction was nearly free slip (docs/fluid.md)
    vi = coupling_parameters(f, fluid_types="1", membrane_types="2", membrane_edge_um=0.8, dpd_cutoff_um=1.5,
                             gamma_rule="volume_integral")
    assert vi.dpd_gamma == pytest.approx(old.dpd_gamma * 8.0) and vi.dpd_cutoff_um == 1.5
    with pytest.raises(ParameterError, match="dpd_cutoff_um"):
        coupling_parameters(f, fluid_types="1", membrane_types="2", membrane_edge_um=0.8, dpd_cutoff_um=1.0,
                            gamma_rule="pair_at_dx")
    assert c.temperature_K == 0.0  # deterministic fluid: friction only
    s = coupling_parameters(plasma("sdpd", max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US, **AT_REST, **PLASMA),
                            fluid_types="1", membrane_types="2", membrane_edge_um=0.8)
    assert s.temperature_K == 310.0
    with pytest.raises(ParameterError):
        coupling_parameters(f, fluid_types="1", membrane_types="2", membrane_edge_um=0.0)


@pytest.mark.parametrize("kind", ["morris", "sdpd"])
def test_hybrid_overlay_runs(tmp_path, kind):
    f = plasma(kind, max_velocity_um_per_us=0.01, **AT_REST, **PLASMA)
    c = coupling_parameters(f, fluid_types="1", membrane_types="2", membrane_edge_um=0.8)
    assert c.plugin_style == (kind == "morris")  # the thermal fluid needs dpd/tstat's noise
    fluid_block = render("blocks/fluid.lmp.j2", fluid=f.template_params(), fluid_group="fluid", fluid_types="1",
                         pair_hybrid=True)
    coupling_block = render("blocks/coupling.lmp.j2", coupling=c.template_params())
    mm = (f"{f.density_pg_per_um3} {f.sound_speed_um_per_us} "
          + ("" if kind == "sdpd" else f"{f.viscosity_pg_per_um_us} "))
    (tmp_path / "in.cpl").write_text(f"""units micro
atom_style sph
boundary p p p
comm_modify vel yes
lattice sc 1.0 origin 0.5 0.5 0.5
region box block 0 8 0 8 0 8
create_box 2 box
create_atoms 1 box
region memb block 3 5 3 5 3 5
set region memb type 2
group fluid type 1
mass 2 1.0
{f"plugin load {ensure_plugin()}" if c.plugin_style else ""}
pair_style hybrid/overlay {f.pair_style_args} {c.pair_style_args}
{fluid_block}
pair_coeff 2 2 {f.pair_style} {mm}{f.smoothing_length_um}
{coupling_block}
velocity fluid set 0.01 0 0
run 20
""")
    res = run_lammps(tmp_path / "in.cpl", tmp_path, timeout_s=120)
    text = res.log_text()
    if kind == "morris":
        assert "rbc/noslip" in text and "dpd/tstat" not in text
    else:
        assert "lj/cut" in text and "dpd/tstat" in text
    assert res.timing["steps"] == 20
    assert math.isfinite(res.wall_s)


NOSLIP_PROBE = """units micro
atom_style atomic
boundary p p p
comm_modify vel yes
atom_modify map array sort 0 0.0
read_data probe.data
mass * 1.0
{plugin}
pair_style hybrid/overlay {styles}
pair_coeff 1 1 none
pair_coeff 2 2 none
{coeffs}
neighbor 0.3 bin
compute vir all pressure NULL virial
thermo_style custom step pe c_vir[*]
thermo_modify format float %.17g
run 0
write_dump all custom forces.dump id fx fy fz modify sort id format float %.17g
"""


def _noslip_probe(tmp_path, name, styles, coeffs, plugin="", nprocs=1):
    """Forces (sorted by id), pe and virial of one configuration under the given coupling pair styles."""
    import re

    import numpy as np

    wd = tmp_path / name
    wd.mkdir()
    rng = np.random.default_rng(3)
    L, n_fluid, n_vert = 8.0, 400, 120
    pos = rng.uniform(0.0, L, size=(n_fluid + n_vert, 3))
    vel = rng.normal(scale=0.05, size=pos.shape)
    lines = ["probe: fluid type 1, vertices type 2", "", f"{len(pos)} atoms", "2 atom types", "",
             f"0 {L} xlo xhi", f"0 {L} ylo yhi", f"0 {L} zlo zhi", "", "Atoms # atomic", ""]
    lines += [f"{i + 1} {1 if i < n_fluid else 2} {x:.17g} {y:.17g} {z:.17g}" for i, (x, y, z) in enumerate(pos)]
    lines += ["", "Velocities", ""] + [f"{i + 1} {a:.17g} {b:.17g} {c:.17g}" for i, (a, b, c) in enumerate(vel)]
    (wd / "probe.data").write_text("\n".join(lines) + "\n")
    (wd / "in.probe").write_text(NOSLIP_PROBE.format(plugin=plugin, styles=styles, coeffs=coeffs))
    res = run_lammps(wd / "in.probe", wd, np=nprocs, timeout_s=120)
    row = re.findall(r"^\s*0\s+(\S+(?:\s+\S+){6})\s*$", res.log_text(), flags=re.M)[-1].split()
    forces = np.loadtxt(wd / "forces.dump", skiprows=9)[:, 1:]
    return forces, float(row[0]), np.array([float(v) for v in row[1:]])


@pytest.mark.parametrize("nprocs,part", [(1, "both"), (1, "friction"), (2, "both")])
def test_plugin_noslip_equals_lj_cut_plus_dpd_tstat(tmp_path, nprocs, part):
    """pair rbc/noslip (the Morris scenes' coupling) gives the forces, energy and virial of the mainline form
    lj/cut (shifted WCA) + dpd/tstat at zero temperature, on random positions with random velocities (particles at
    all distances down to overlaps), on 1 and 2 ranks; "friction" switches the WCA off so that the (much smaller)
    velocity-dependent part is compared on its own scale."""
    import numpy as np

    f = plasma("morris", max_velocity_um_per_us=0.01, **AT_REST, **PLASMA)
    c = coupling_parameters(f, fluid_types="1", membrane_types="2", membrane_edge_um=0.8)
    eps = c.wca_epsilon if part == "both" else 0.0
    mainline_styles = f"lj/cut {c.wca_cutoff_um!r} dpd/tstat 0.0 0.0 {c.dpd_cutoff_um!r} 5"
    mainline = (f"pair_coeff 1 2 lj/cut {eps!r} {c.wca_sigma_um!r} {c.wca_cutoff_um!r}\n"
                f"pair_coeff 1 2 dpd/tstat {c.dpd_gamma!r} {c.dpd_cutoff_um!r}\npair_modify pair lj/cut shift yes")
    noslip = f"pair_coeff 1 2 rbc/noslip {eps!r} {c.wca_sigma_um!r} {c.dpd_gamma!r} {c.dpd_cutoff_um!r}"
    f_ref, pe_ref, vir_ref = _noslip_probe(tmp_path, "mainline", mainline_styles, mainline, nprocs=nprocs)
    f_new, pe_new, vir_new = _noslip_probe(tmp_path, "noslip", c.pair_style_args, noslip,
                                           plugin=f"plugin load {ensure_plugin()}", nprocs=nprocs)
    scale = np.abs(f_ref).max()
    assert scale > 0
    assert np.abs(f_new - f_ref).max() <= 1e-12 * scale
    assert np.allclose(vir_new, vir_ref, rtol=1e-11, atol=1e-12 * np.abs(vir_ref).max())
    if part == "both":
        assert pe_ref > 0  # overlaps exist: the WCA part is exercised
        assert pe_new == pytest.approx(pe_ref, rel=1e-12)
    else:
        assert pe_ref == 0.0 and pe_new == 0.0  # friction does no conservative work


def test_coupling_friction_timestep_limit():
    """rbcsed.components.fluid.coupling_friction_rates_per_us against the closed forms of its two integrals, and the
    scene's timestep taking that limit (the demo scene blew up at step 116 at the membrane guard 0.050 us without
    it)."""
    from rbcsed.components.fluid import (
        COUPLING_STABILITY_FRACTION,
        coupling_friction_rates_per_us,
        coupling_timestep_limit_us,
    )

    f = plasma("morris", max_velocity_um_per_us=0.01, **AT_REST, **PLASMA)
    edge, m_v = 1.0, 0.6
    c = coupling_parameters(f, fluid_types="1", membrane_types="2", membrane_edge_um=edge)
    rc, z0 = c.dpd_cutoff_um, c.wca_sigma_um

    def prim_s(r):  # int (1 - r/rc)^2 2 pi r dr
        return 2 * math.pi * (r**2 / 2 - 2 * r**3 / (3 * rc) + r**4 / (4 * rc**2))

    def prim_j(r):  # int (1 - r/rc)^2 2 pi r (r - z0) dr
        return 2 * math.pi * (r**3 / 3 - r**4 / (2 * rc) + r**5 / (5 * rc**2)) - z0 * prim_s(r)

    n_v = 2 / (math.sqrt(3) * edge**2)
    rates = coupling_friction_rates_per_us(c, f, membrane_edge_um=edge, vertex_mass_pg=m_v)
    assert rates["fluid"] == pytest.approx(c.dpd_gamma * 2 * n_v * (prim_s(rc) - prim_s(z0)) / f.particle_mass_pg,
                                           rel=1e-9)
    assert rates["vertex"] == pytest.approx(c.dpd_gamma * 2 * (prim_j(rc) - prim_j(z0)) / m_v, rel=1e-9)
    dt = coupling_timestep_limit_us(c, f, membrane_edge_um=edge, vertex_mass_pg=m_v)
    assert dt * max(rates.values()) == pytest.approx(2 * COUPLING_STABILITY_FRACTION)
    with pytest.raises(ParameterError, match="vertex_mass_pg"):
        coupling_friction_rates_per_us(c, f, membrane_edge_um=edge, vertex_mass_pg=0.0)


def test_scene_timestep_respects_the_coupling_limit():
    from rbcsed.components.cellshape import cell_template
    from rbcsed.components.membrane import membrane_coefficients
    from rbcsed.pipeline.scene.compose import (
        CELL_DENSITY_PG_PER_UM3,
        choose_timestep,
        membrane_moduli,
        plasma_parameters,
    )
    from rbcsed.pipeline.scene.spec import SceneSpec

    spec = SceneSpec.from_json({"kind": "sedimentation", "box": {"L_um": 20.0, "phi": 0.3},
                                "cells": {"vertices_per_cell": 162}, "fluid": {"kind": "morris"},
                                "gravity": {"enabled": True, "amplification": 500.0}})
    mesh = cell_template(162)
    coeffs = membrane_coefficients(mesh, membrane_moduli(spec))
    m_v = CELL_DENSITY_PG_PER_UM3 * mesh.volume_um3 / mesh.nv
    fluid = plasma_parameters(spec, 20.0, 1.0, 1e-6, 0.0, mesh, coeffs, m_v)
    dt, limited_by, limits = choose_timestep(spec, mesh, coeffs, m_v, fluid)
    assert limited_by == "coupling_friction" and dt == limits["coupling_friction"] < limits["membrane_guard"]
    assert 0.015 < dt < 0.035  # 0.025 us for 162-vertex cells in Morris plasma at 1 um spacing
