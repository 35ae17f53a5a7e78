"""Plasma parameters (rbcsed.components.fluid) and the rendered fluid / driving blocks.

References: plasma eta 1.2 mPa s (seed paper) and SG 1.0205 at 37 C (Trudnowski & Rico 1974, reference notes);
Morris, Fox & Zhu (1997) sound-speed and timestep criteria; LAMMPS_NOTES: Morris fluid with a = 1 um, c0 = 10 um/us
is stable at dt 0.02-0.03 us and grows density noise at 0.04 us.
"""

import math

import pytest

from rbcsed.components.fluid import (
    BODY_PLASMA,
    artificial_sound_speed_um_per_us,
    kinematic_viscosity_um2_per_us,
    plasma,
    thermal_velocity_um_per_us,
    timestep_limits_us,
)
from rbcsed.core.constants import (
    FLUID_PROBE_VELOCITY_UM_PER_US,
    FLUID_SPACING_UM,
)
from rbcsed.core.errors import ParameterError
from rbcsed.lammps.render import render

PLASMA = BODY_PLASMA
"""The plasma of rbcsed.core.constants (1.2 mPa s, 1020.5 kg/m^3, 310 K), given to every plasma() here."""
AT_REST = dict(spacing_um=FLUID_SPACING_UM, body_acceleration_um_per_us2=0.0)
"""The scenes' spacing dx = 1 um and no body force."""


def test_plasma_units_micro():
    p = plasma("morris", max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US, **AT_REST, **PLASMA)
    assert p.viscosity_pg_per_um_us == pytest.approx(1.2)
    assert p.density_pg_per_um3 == pytest.approx(1.0205)
    assert p.particle_mass_pg == pytest.approx(1.0205)  # rho dx^3 with dx = 1 um
    assert p.kinematic_viscosity_um2_per_us == pytest.approx(1.2 / 1.0205)
    assert kinematic_viscosity_um2_per_us(1.2, 1.0205) == pytest.approx(1.17589, rel=1e-5)


def test_sound_speed_keeps_mach_below_0p1():
    for v in (1e-3, 0.05, 1.0):
        p = plasma("morris", max_velocity_um_per_us=v, **AT_REST, **PLASMA)
        assert p.mach_number <= 0.1 + 1e-12
    # the three Morris terms: Mach, viscous, body force
    assert artificial_sound_speed_um_per_us(1.0, 1e-6, 1.0, 0.0) == pytest.approx(10.0)
    assert artificial_sound_speed_um_per_us(1e-6, 1.0, 1e-4, 0.0) == pytest.approx(math.sqrt(1e-6 / 1e-6))
    assert artificial_sound_speed_um_per_us(1e-9, 1e-9, 10.0, 0.01) == pytest.approx(math.sqrt(0.01 * 10 / 0.01))


def test_timestep_matches_measured_stability():
    # c0 = 10 um/us, a = 1 um, h = 2.5 um: the automatic step must fall in LAMMPS_NOTES' stable range 0.02-0.03 us
    p = plasma("morris", spacing_um=1.0, smoothing_ratio=2.5, max_velocity_um_per_us=1.0,
               body_acceleration_um_per_us2=0.0, **PLASMA)
    assert p.sound_speed_um_per_us == pytest.approx(10.0)
    assert 0.02 <= p.dt_us <= 0.03
    assert p.dt_limited_by == "cfl"


def test_timestep_criteria_scale_as_morris():
    lim = timestep_limits_us(3.0, 10.0, 1.0, body_acceleration_um_per_us2=4.0)
    assert lim["cfl"] == pytest.approx(0.25 * 1.0 / 10.0)
    assert lim["viscous"] == pytest.approx(0.125 * 1.0 / 1.0)
    assert lim["body_force"] == pytest.approx(0.25 * math.sqrt(1.0 / 4.0))


def test_membrane_guard_caps_and_refuses():
    p = plasma("morris", max_velocity_um_per_us=1e-3, membrane_dt_guard_us=0.005, **AT_REST, **PLASMA)
    assert p.dt_us == pytest.approx(0.005) and p.dt_limited_by == "membrane_guard"
    with pytest.raises(ParameterError) as exc:
        plasma("morris", max_velocity_um_per_us=1e-3, membrane_dt_guard_us=0.005, dt_us=0.01, **AT_REST, **PLASMA)
    msg = str(exc.value)
    assert "0.01" in msg and "0.005" in msg and "membrane guard" in msg
    # a user step below every limit is kept
    assert plasma("morris", membrane_dt_guard_us=0.005, dt_us=0.004,
                  max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US, **AT_REST, **PLASMA).dt_us == 0.004


def test_bad_inputs_raise_parameter_error():
    with pytest.raises(ParameterError):
        plasma("dpd", max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US, **AT_REST, **PLASMA)
    with pytest.raises(ParameterError):
        plasma("morris", spacing_um=-1, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
               body_acceleration_um_per_us2=0.0, **PLASMA)
    with pytest.raises(ParameterError):
        plasma("morris", max_velocity_um_per_us=1.0, sound_speed_um_per_us=1.0, **AT_REST, **PLASMA)  # Mach 1


def test_sdpd_adds_thermal_velocity():
    v_th = thermal_velocity_um_per_us(1.0205, 310.0)
    assert v_th == pytest.approx(math.sqrt(1.380649e-8 * 310 / 1.0205))
    assert 1e-3 < v_th < 3e-3  # LAMMPS_NOTES: ~2e-3 um/us for a 1 pg particle
    s = plasma("sdpd", max_velocity_um_per_us=1e-4, **AT_REST, **PLASMA)
    m = plasma("morris", max_velocity_um_per_us=1e-4, **AT_REST, **PLASMA)
    assert s.sound_speed_um_per_us > m.sound_speed_um_per_us
    assert s.pair_style_args.startswith("sdpd/taitwater/isothermal 310.0 1.2 ")


@pytest.mark.parametrize("kind", ["sdpd", "morris"])
@pytest.mark.parametrize("hybrid", [False, True])
def test_fluid_block_renders(kind, hybrid):
    p = plasma(kind, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US, **AT_REST, **PLASMA)
    text = render("blocks/fluid.lmp.j2", fluid=p.template_params(), fluid_group="fluid", fluid_types="1*2",
                  pair_hybrid=hybrid)
    has_pair_style = any(ln.startswith("pair_style") for ln in text.splitlines())
    assert has_pair_style == (not hybrid)
    coeff = [ln for ln in text.splitlines() if ln.startswith("pair_coeff")][0].split()
    if hybrid:
        assert coeff[3] == p.pair_style
        coeff = coeff[:3] + coeff[4:]
    n_expected = 6 if kind == "morris" else 5  # morris: rho0 c0 eta h; sdpd: rho0 c0 h
    assert len(coeff) == n_expected + 1
    assert float(coeff[-1]) == pytest.approx(p.smoothing_length_um)
    assert "fix             fluid_integrate fluid sph" in text
    assert f"timestep        {p.dt_us}" in text


def test_driving_block_is_net_zero():
    text = render("blocks/driving.lmp.j2", drive={"mode": "uniform", "acceleration_um_per_us2": 0.01,
                                                  "direction": "x"}, fluid_group="fluid", solid_group="solid")
    assert "variable        drive_solid_each equal $(-v_drive_fluid_total/count(solid):%.17g)" in text
    assert "fix             drive_solid solid addforce $(v_drive_solid_each:%.17g) 0 0" in text
    assert "fix             drive_fluid fluid addforce $(v_drive_fluid_each:%.17g) 0 0" in text
