"""Optical-tweezers stretching (rbcsed.validation.stretch) against Mills et al. 2004 (Mech. Chem. Biosyst. 1:169,
Fig. 8; tests/data/mills_2004_stretching.csv), coarse version for the default suite: Nv = 100, three forces.

The full curve at ~500 and ~2000 vertices is benchmarks/stretch_resolution.py. Measured with the default
calibration (mu0 = 6.3 uN/m): the axial diameter is within 10 % of Mills at every force (Nv = 100: within 6 %;
Nv = 500 and 2000: within 2.1 %), the transverse diameter is 17-27 % too wide at forces >= 50 pN (the
10 % bar is not met for D_T; see docs/membrane.md). With the published ``economides2021`` moduli and the bead
protocol (contact discs of d_c = 2 um moving rigidly) both diameters are within 10 % at Nv = 100, 500 and 2000.
Every point is a minimisation converged to a residual force two-norm < 1e-4 pN (checked).
"""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from rbcsed.cli import main
from rbcsed.components.membrane import MembraneModuli
from rbcsed.components.mesh import biconcave_mesh, enclosed_volume, surface_area
from rbcsed.core.constants import EVANS_FUNG_R0_UM
from rbcsed.core.errors import ParameterError, SimulationFailed
from rbcsed.validation.stretch import (
    MIN_FORCE_TOL_PN,
    contact_patches,
    mills_2004,
    mills_interpolated,
    minimization_stats,
    oblate_reference_um,
    projected_extents_um,
    published_moduli,
    relative_errors,
    stretch_coefficients,
    stretch_curve,
)

DATA = Path(__file__).parent / "data" / "mills_2004_stretching.csv"
FORCES = [0.0, 100.0, 200.0]


@pytest.fixture(scope="module")
def coarse_curve(plugin, tmp_path_factory):
    return stretch_curve(FORCES, nv=100, workdir=tmp_path_factory.mktemp("stretch"), force_tol_pN=MIN_FORCE_TOL_PN)


def test_packaged_mills_data_is_the_reference_copy():
    rows = [r for r in csv.reader(ln for ln in DATA.read_text().splitlines() if ln and not ln.startswith("#"))]
    body = np.array(rows[1:], dtype=float)
    m = mills_2004()
    assert np.array_equal(m["force_pN"], body[:, 0]) and np.array_equal(m["d_axial_um"], body[:, 2])
    assert mills_interpolated(193.1) == (15.29, 4.271)


def test_axial_within_10_percent_of_mills(coarse_curve):
    errs = relative_errors(coarse_curve["points"])
    for e in errs:
        assert abs(e["err_axial"]) < 0.10, e


def test_rest_shape_and_narrowing(coarse_curve):
    p = coarse_curve["points"]
    assert p[0].d_axial_um == pytest.approx(7.784, rel=0.02)  # zero force: the Evans-Fung diameter (Mills 7.784)
    da = [q.d_axial_um for q in p]
    dt = [q.d_transverse_um for q in p]
    assert np.all(np.diff(da) > 0.5) and np.all(np.diff(dt) < -0.2)  # longer and narrower with force
    for e in relative_errors(p):
        assert abs(e["err_transverse"]) < 0.30, e  # measured 27 % (100 pN) and 24 % (200 pN) on this coarse mesh
    for q in p:  # area and volume kept by the constraints while stretched
        assert abs(q.area_rel_dev) < 0.005 and abs(q.volume_rel_dev) < 0.005
    for q in p:  # the disc stays flat in the x-y plane: the top-view width Mills measured is Fedosov's D_T
        # (to 0.5 % at Nv = 500; on this 100-vertex mesh the two readings differ by up to 3.7 %, at 100 pN)
        assert q.d_transverse_projected_um == pytest.approx(q.d_transverse_um, rel=0.05)
        assert q.thickness_um < 0.6 * q.d_transverse_projected_um


@pytest.mark.xfail(strict=True, reason="default (F-BJ) moduli: D_T is 17-27 % above Mills 2004 at >= 50 pN (bar: 10 %)")
def test_transverse_within_10_percent_of_mills(coarse_curve):
    for e in relative_errors(coarse_curve["points"]):
        assert abs(e["err_transverse"]) < 0.10, e


BEAD = {"contact_diameter_um": 2.0, "rigid_patches": True}
"""Bead protocol of Dao et al. 2003 / Mills et al. 2004: contact discs of d_c = 2 um that move as rigid bodies."""


@pytest.fixture(scope="module")
def bead_curve(plugin, tmp_path_factory):
    return stretch_curve(FORCES, nv=100, moduli=published_moduli("economides2021"),
                         workdir=tmp_path_factory.mktemp("stretch_bead"), force_tol_pN=MIN_FORCE_TOL_PN, **BEAD)


def test_bead_protocol_published_moduli_within_10_percent_of_mills(bead_curve):
    """Economides et al. 2021 moduli (physiological: mu0 = 4.06 uN/m, kc = 5.9e-19 J) with bead contact discs: both
    diameters within 10 % of Mills 2004 (measured at Nv = 100: D_A -1.3/+7.4/+4.8 %, D_T -0.1/+5.0/-1.4 % at
    0/100/200 pN; Nv = 500 and 2000 in docs/membrane.md)."""
    for e in relative_errors(bead_curve["points"]):
        assert abs(e["err_axial"]) < 0.10 and abs(e["err_transverse"]) < 0.10, e
    for q in bead_curve["points"]:
        assert abs(q.area_rel_dev) < 0.005 and abs(q.volume_rel_dev) < 0.005


def test_minimiser_reached_equilibrium(coarse_curve, bead_curve):
    """Every point is an equilibrium: residual force two-norm |F| < 1e-4 pN when the minimiser stopped (an
    iteration limit reached first, as with 2e4 CG iterations at Nv = 2000, left D_T 4.9 % too wide;
    docs/membrane.md)."""
    for q in coarse_curve["points"] + bead_curve["points"]:
        assert q.converged and q.force_norm_pN < MIN_FORCE_TOL_PN, q


def test_equilibrium_does_not_depend_on_the_tolerance(plugin, bead_curve, tmp_path):
    """A 100x looser force tolerance (1e-2 pN) already gives the Nv = 100 bead-protocol diameters of the default
    tolerance to < 2e-4 relative (measured 3e-6 axial, 3e-5 transverse): the default's residual error is far below
    any quoted digit."""
    loose = stretch_curve([100.0], nv=100, moduli=published_moduli("economides2021"), workdir=tmp_path,
                          force_tol_pN=MIN_FORCE_TOL_PN * 100, **BEAD)["points"][0]
    ref = bead_curve["points"][1]
    assert loose.force_pN == ref.force_pN and loose.converged and ref.force_norm_pN < loose.force_norm_pN
    assert loose.d_axial_um == pytest.approx(ref.d_axial_um, rel=2e-4)
    assert loose.d_transverse_um == pytest.approx(ref.d_transverse_um, rel=2e-4)


def test_unconverged_minimisation_is_reported(plugin, tmp_path):
    """A run cut at 50 iterations per stage (FIRE, then CG) stops on the iteration limit: stretch_curve raises,
    or with require_converged=False returns the point flagged, with its residual force."""
    with pytest.raises(SimulationFailed, match="not_converged"):
        stretch_curve([100.0], nv=100, minimize_iters=50, workdir=tmp_path / "a", force_tol_pN=MIN_FORCE_TOL_PN)
    q = stretch_curve([100.0], nv=100, minimize_iters=50, workdir=tmp_path / "b", force_tol_pN=MIN_FORCE_TOL_PN,
                      require_converged=False)["points"][0]
    assert not q.converged and q.min_stop == "max iterations" and q.min_iterations == 100
    assert q.force_norm_pN > MIN_FORCE_TOL_PN
    for bad in ({"force_tol_pN": 0.0}, {"minimize_iters": 0}):
        with pytest.raises(ParameterError):
            stretch_curve([100.0], nv=100, **{"force_tol_pN": MIN_FORCE_TOL_PN, **bad})


def test_minimization_stats_parser():
    log = """Minimization stats:
  Stopping criterion = max iterations
  Energy initial, next-to-last, final =
       1.3587545346103   1.25960655799484   1.25960652546371
  Force two-norm initial, final = 0.010543529 0.00025512439
  Force max component initial, final = 0.0011363636 1.1855504e-05
  Final line search alpha, max atom move = 1 1.1855504e-05
  Iterations, force evaluations = 20000 29107
"""
    st = minimization_stats(log)
    assert st["stop"] == "max iterations" and st["iterations"] == 20000 and st["force_evaluations"] == 29107
    assert st["force_norm_pN"] == pytest.approx(0.25512439) and st["force_max_pN"] == pytest.approx(0.011855504)
    with pytest.raises(SimulationFailed):
        minimization_stats("no minimisation here")


def test_published_moduli_names():
    assert published_moduli("fedosov2010") == MembraneModuli()
    assert published_moduli("economides2021").shear_modulus_N_per_m == pytest.approx(4.058e-6)
    with pytest.raises(ParameterError):
        published_moduli("nope")


def test_contact_patches_are_bead_contact_discs():
    """d_c = 2 um (Dao et al. 2003; Mills et al. 2004): about pi (1 um)^2 / (A / Nv) = 11.8 vertices at Nv = 500,
    all within 1 um of the rim point on the force axis."""
    mesh = biconcave_mesh(500, radius_um=EVANS_FUNG_R0_UM)
    x = mesh.vertices_um - mesh.vertices_um.mean(axis=0)
    left, right = contact_patches(mesh.vertices_um, 2.0)
    for idx, k in ((left, np.argmin(x[:, 0])), (right, np.argmax(x[:, 0]))):
        assert 8 <= len(idx) <= 16
        assert np.all(np.linalg.norm(x[idx] - [x[k, 0], 0.0, 0.0], axis=1) <= 1.0)
    assert np.all(x[left, 0] < -3.0) and np.all(x[right, 0] > 3.0)
    with pytest.raises(ParameterError):
        contact_patches(mesh.vertices_um, 0.0)


def test_oblate_stress_free_reference():
    """Same area as the cell, the requested reduced volume, axisymmetric about z; the coefficients keep the
    biconcave area/volume targets and take lmax = l0 / x0 from the spheroid's edges."""
    mesh = biconcave_mesh(100, radius_um=EVANS_FUNG_R0_UM)
    for v in (0.8, 0.96):
        x = oblate_reference_um(mesh, v)
        area = surface_area(x, mesh.triangles)
        assert area == pytest.approx(mesh.area_um2, rel=1e-12)
        r_a = np.sqrt(area / (4 * np.pi))
        assert enclosed_volume(x, mesh.triangles) / (4 / 3 * np.pi * r_a**3) == pytest.approx(v, rel=1e-9)
        ex, ey, ez = projected_extents_um(x)
        assert ex == pytest.approx(ey, rel=0.02) and ez < ex
    c = stretch_coefficients(mesh, MembraneModuli(), 0.96)
    assert c.area0_um2 == pytest.approx(mesh.area_um2) and c.volume0_um3 == pytest.approx(mesh.volume_um3)
    ref = oblate_reference_um(mesh, 0.96)
    e = mesh.edges
    l0 = np.linalg.norm(ref[e[:, 0]] - ref[e[:, 1]], axis=1)
    assert np.allclose(c.bond_coeffs[c.bond_type_of_edge - 1, 1], l0 / MembraneModuli().x0, rtol=1e-12)
    with pytest.raises(ParameterError):
        oblate_reference_um(mesh, 1.5)
    with pytest.raises(ParameterError):
        stretch_coefficients(mesh, MembraneModuli(stress_free=False), 0.96)


def test_cli_json(plugin, capsys):
    """`rbcsed validate stretch` with its defaults (the scenes' economides2021 membrane, Mills' bead protocol) prints
    the JSON list and, even at the coarse Nv = 100, lies within 10 % of Mills on both diameters at 150 pN; the
    F-BJ moduli with Fedosov's patches (``--moduli-set fedosov2010 --protocol fedosov2010``) miss D_T there."""
    assert main(["validate", "stretch", "--nv", "100", "--forces", "0", "150", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p["force_pN"] for p in out] == [0.0, 150.0]
    assert set(out[0]) == {"force_pN", "d_axial_um", "d_transverse_um"}
    assert out[1]["d_axial_um"] > out[0]["d_axial_um"]
    ma, mt = mills_interpolated(150.0)
    assert abs(out[1]["d_axial_um"] / ma - 1) <= 0.10 and abs(out[1]["d_transverse_um"] / mt - 1) <= 0.10
    assert main(["validate", "stretch", "--nv", "100", "--forces", "150", "--moduli-set", "fedosov2010",
                 "--protocol", "fedosov2010", "--json"]) == 0
    old = json.loads(capsys.readouterr().out)[0]
    assert old["d_transverse_um"] / mt - 1 > 0.10


def test_cli_rejects_bad_force(capsys):
    assert main(["validate", "stretch", "--nv", "100", "--forces", "-5", "--json"]) == 2
    assert "force_pN" in capsys.readouterr().err
    with pytest.raises(ParameterError):
        stretch_curve([1000.0], nv=100, force_tol_pN=MIN_FORCE_TOL_PN)


@pytest.mark.slow
@pytest.mark.parametrize("nv", [500, 2000])
def test_bead_protocol_full_curve(plugin, tmp_path, nv):
    """The 10 % bar at Fedosov's resolution and 4x finer: Economides 2021 moduli, bead contact discs, 0-200 pN,
    each point a converged equilibrium (measured: max |D_A| 5.6 % / 2.8 %, max |D_T| 7.1 % / 8.3 % at Nv = 500 /
    2000; the 2000-vertex D_T +11.2 % at 50 pN reported before was a minimisation stopped at 2e4 CG iterations)."""
    res = stretch_curve([0, 16.4, 30.78, 50, 100, 150, 200], nv=nv, moduli=published_moduli("economides2021"),
                        workdir=tmp_path, force_tol_pN=MIN_FORCE_TOL_PN, **BEAD)
    for q in res["points"]:
        assert q.converged and q.force_norm_pN < MIN_FORCE_TOL_PN, q
    for e in relative_errors(res["points"]):
        assert abs(e["err_axial"]) < 0.10 and abs(e["err_transverse"]) < 0.10, e


@pytest.mark.slow
def test_full_curve_500_vertices(plugin, tmp_path):
    """Full curve at Fedosov's resolution (benchmarks/stretch_resolution.py reports it with 2000 vertices too)."""
    res = stretch_curve([0, 50, 100, 150, 200], nv=500, workdir=tmp_path, force_tol_pN=MIN_FORCE_TOL_PN)
    for e in relative_errors(res["points"]):
        assert abs(e["err_axial"]) < 0.10, e
        assert abs(e["err_transverse"]) < 0.30, e
