"""The smooth cell-cell attraction (``attraction.potential: gauss``, rbcsed.components.adhesion): its
calibration against the Morse reference, its registry corrugation, and LAMMPS evaluating the same potential."""

import math

import numpy as np
import pytest

from rbcsed.components import adhesion
from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.core import units
from rbcsed.core.errors import ParameterError
from rbcsed.lammps.env import import_lammps
from rbcsed.pipeline.scene.compose import CONTACT_EPSILON_KBT, CONTACT_SIGMA_PER_EDGE
from rbcsed.pipeline.scene.spec import AttractionSpec

GAUSS = AttractionSpec(potential="gauss", cutoff_um=2.4)
"""The presets' gauss shape (config/config.yaml: demo, paper)."""

MORSE = AttractionSpec()
"""The Morse reference: r0 0.3 um, width 0.5 um, cutoff 1.2 um, 2.5 kBT per vertex pair."""


def _landscape(n_vertices, attraction):
    mesh = cell_template(n_vertices)
    params = adhesion.attraction_parameters(attraction, mesh, 310.0)
    sigma = CONTACT_SIGMA_PER_EDGE * mean_edge_um(mesh)
    return adhesion.face_to_face_landscape(mesh, params, sigma_um=sigma, core_epsilon_kBT=CONTACT_EPSILON_KBT,
                                           angles_rad=np.linspace(0.0, 0.4 * np.pi, 13))


@pytest.fixture(scope="module")
def landscapes():
    return {"morse": _landscape(162, MORSE), "gauss": _landscape(162, GAUSS)}


def test_gauss_binds_face_to_face_like_the_morse_reference_at_the_same_epsilon(landscapes):
    """The calibration constant GAUSS_ADHESION_KBT_PER_UM2_PER_EPSILON_KBT: the same binding within 2 %."""
    ratio = landscapes["gauss"]["binding_kBT"] / landscapes["morse"]["binding_kBT"]
    assert abs(ratio - 1.0) < 0.02, landscapes


def test_gauss_is_flat_in_the_registry_where_morse_is_an_egg_box(landscapes):
    """Target: corrugation <= ~2 kBT at the same binding (Morse: 37 kBT)."""
    assert landscapes["gauss"]["corrugation_kBT"] <= 2.0, landscapes["gauss"]
    assert landscapes["morse"]["corrugation_kBT"] > 10 * landscapes["gauss"]["corrugation_kBT"], landscapes


def test_gauss_contact_sits_outside_the_wca_core(landscapes):
    """At the minimum the nearest vertices are farther apart than the WCA range: the core carries no load."""
    mesh = cell_template(162)
    rc_wca = 2.0 ** (1.0 / 6.0) * CONTACT_SIGMA_PER_EDGE * mean_edge_um(mesh)
    assert landscapes["gauss"]["nearest_vertex_distance_um"][0] > rc_wca + 0.1, landscapes["gauss"]
    assert landscapes["morse"]["nearest_vertex_distance_um"][1] <= rc_wca + 1e-9, landscapes["morse"]


def test_sheet_adhesion_energy_has_its_minimum_and_depth_where_asked():
    """W(h) of :func:`gauss_amplitudes`: depth = the requested adhesion energy per area; the minimum near gap_um
    (moved by the cutoff shift by < 0.05 um); the closed form against a numerical sheet integral."""
    amp = adhesion.gauss_amplitudes(3.0, 1.2, repulsion_width_um=0.5, attraction_width_um=0.8, gap_um=1.2,
                                    cutoff_um=2.4)
    kw = dict(density_per_um2=1.2, repulsion_kBT=amp.repulsion_kBT, repulsion_width_um=0.5,
              attraction_kBT=amp.attraction_kBT, attraction_width_um=0.8, cutoff_um=2.4)
    h = np.linspace(0.0, 3.0, 3001)
    w = adhesion.gauss_adhesion_energy_per_area_kBT_per_um2(h, **kw)
    assert -w.min() == pytest.approx(3.0, rel=1e-9)
    assert abs(h[np.argmin(w)] - 1.2) < 0.05
    rho = np.linspace(0.0, 2.4, 200001)
    h0 = 0.9
    u = adhesion.gauss_pair_energy_kBT(np.hypot(rho, h0), repulsion_kBT=amp.repulsion_kBT, repulsion_width_um=0.5,
                                       attraction_kBT=amp.attraction_kBT, attraction_width_um=0.8, cutoff_um=2.4)
    numeric = 1.2**2 * np.trapezoid(u * 2 * math.pi * rho, rho)
    assert float(adhesion.gauss_adhesion_energy_per_area_kBT_per_um2(h0, **kw)) == pytest.approx(numeric, rel=1e-4)


def test_per_area_calibration_scales_the_pair_amplitudes_with_the_vertex_density():
    p162 = adhesion.attraction_parameters(GAUSS, cell_template(162), 310.0)
    p642 = adhesion.attraction_parameters(GAUSS, cell_template(642), 310.0)
    assert p162["adhesion_energy_kBT_per_um2"] == p642["adhesion_energy_kBT_per_um2"]
    density_ratio = p642["vertex_density_per_um2"] / p162["vertex_density_per_um2"]
    assert p162["attraction_kBT_per_pair"] / p642["attraction_kBT_per_pair"] == pytest.approx(density_ratio**2)


def test_contact_distance_does_not_depend_on_the_strength():
    weak = AttractionSpec(potential="gauss", cutoff_um=2.4, epsilon_kBT=0.0)
    assert adhesion.contact_distance_um(weak) == adhesion.contact_distance_um(GAUSS)
    assert 1.2 < adhesion.contact_distance_um(GAUSS) < 2.4
    assert adhesion.contact_distance_um(MORSE) == MORSE.cutoff_um


def test_lammps_gauss_pair_styles_give_the_same_energy_and_force():
    """The attraction block's pair gauss + gauss/cut (shifted) against :func:`gauss_pair_energy_kBT`."""
    p = adhesion.attraction_parameters(GAUSS, cell_template(162), 310.0)
    kbt = units.kbt_micro(310.0)
    lammps = import_lammps()
    for r in (0.5, 1.0, 1.6, 2.3):
        lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
        try:
            lmp.commands_string(f"""units micro
atom_style atomic
region b block -10 10 -10 10 -10 10
create_box 1 b
create_atoms 1 single 0 0 0
create_atoms 1 single {r} 0 0
mass 1 1.0
pair_style hybrid/overlay gauss {p['cutoff_um']} gauss/cut {p['cutoff_um']}
pair_coeff 1 1 gauss {p['gauss_A_micro']} {p['gauss_B_per_um2']} {p['cutoff_um']}
pair_coeff 1 1 gauss/cut {p['gausscut_H_micro']} 0.0 {p['gausscut_sigma_um']} {p['cutoff_um']}
pair_modify pair gauss shift yes
pair_modify pair gauss/cut shift yes
run 0""")
            energy = lmp.get_thermo("pe") / kbt
            force = lmp.numpy.extract_atom("f")[1, 0] / kbt
        finally:
            lmp.close()
        assert energy == pytest.approx(float(adhesion.pair_energy_kBT(r, p)), rel=1e-9, abs=1e-12)
        assert force == pytest.approx(float(adhesion.pair_force_kBT_per_um(r, p)), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("field, value", [("potential", "lj"), ("cutoff_um", 1.2), ("gap_um", 0.2),
                                          ("attraction_width_um", 0.4)])
def test_bad_gauss_parameters_are_refused_by_name(field, value):
    with pytest.raises(ParameterError, match=f"attraction.{field}"):
        AttractionSpec(**{"potential": "gauss", "cutoff_um": 2.4, field: value}).validate()


def test_the_analysis_reads_the_contact_distance_of_the_spec(tmp_path):
    import json

    from artifact_docs import scene_doc
    from rbcsed.cli.analyze import contact_cutoff_from_spec
    from rbcsed.pipeline.scene.spec import SceneSpec

    spec = SceneSpec().with_overrides({"attraction": {"potential": "gauss", "cutoff_um": 2.4}})
    (tmp_path / "scene.json").write_text(json.dumps(scene_doc(spec)))
    assert contact_cutoff_from_spec(tmp_path / "scene.json") == adhesion.contact_distance_um(GAUSS)
    (tmp_path / "morse.json").write_text(json.dumps(scene_doc(SceneSpec())))
    assert contact_cutoff_from_spec(tmp_path / "morse.json") == 1.2
