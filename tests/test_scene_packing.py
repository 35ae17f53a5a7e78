"""Packing: cells in the periodic box without overlaps, the hematocrit reached, deterministic per seed."""

import numpy as np
import pytest

from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.pipeline.scene.packing import Packing, count_overlaps, min_membrane_distance_um, pack


@pytest.fixture(scope="module")
def mesh():
    return cell_template(162)


@pytest.fixture(scope="module")
def packed(mesh):
    sigma = 0.75 * mean_edge_um(mesh)
    return [pack(mesh, 0.3, 14.0, seed, sigma_um=sigma, temperature_K=310.0, compress_steps=1500)
            for seed in (1, 1, 2)], sigma


def test_packing_reaches_phi_without_overlaps(packed, mesh):
    (p, _, _), sigma = packed
    r = p.record
    # N = round(0.3 * 14^3 / V) cells and the box adjusted to hold exactly phi = 0.3 with rest-shape cells;
    # the rigid compression keeps every cell at its exact rest shape (volume to rounding)
    assert r["n_cells"] == round(0.3 * 14.0**3 / mesh.volume_um3)
    assert r["phi_rest_volumes"] == pytest.approx(0.3, rel=1e-12)
    assert r["phi_achieved"] == pytest.approx(0.3, rel=1e-9)
    assert r["max_cell_volume_deviation"] < 1e-9
    assert r["compressed_rigid"] and r["initial_box_edge_um"] > 1.5 * r["box_edge_um"]
    assert r["overlapping_vertices"] == 0
    assert r["min_membrane_distance_um"] >= 0.5 * sigma
    # the record is what the checks measure on the positions
    assert min_membrane_distance_um(p) == pytest.approx(r["min_membrane_distance_um"])
    assert count_overlaps(p) == 0


def test_packing_is_deterministic_for_a_seed(packed):
    (a, b, c), _ = packed
    np.testing.assert_array_equal(a.positions_um, b.positions_um)
    assert np.abs(a.positions_um - c.positions_um).max() > 1.0


def test_overlap_check_detects_interpenetrating_cells(packed):
    (p, _, _), _ = packed
    x = p.positions_um.copy()
    nv = p.template.nv
    centres = p.centres_um()
    # move cell 2 onto cell 1, shifted by 1 um: its vertices now lie inside cell 1
    x[nv:2 * nv] += centres[0] - centres[1] + np.array([1.0, 0.0, 0.0])
    bad = Packing(x, p.n_cells, p.box_edge_um, p.template)
    assert count_overlaps(bad) > 0
    assert min_membrane_distance_um(bad) < 0.5


def test_dilute_packing_needs_no_compression(mesh):
    p = pack(mesh, 0.05, 20.0, 4, sigma_um=0.75 * mean_edge_um(mesh), temperature_K=310.0)
    assert not p.record["compressed_rigid"] and p.record["overlapping_vertices"] == 0
    assert p.record["phi_achieved"] == pytest.approx(0.05, rel=1e-9)
    wrapped, image = p.wrapped()
    assert wrapped.min() >= 0.0 and wrapped.max() < p.box_edge_um
    np.testing.assert_allclose(wrapped + image * p.box_edge_um, p.positions_um, atol=1e-9)


def test_pack_refuses_an_unknown_initial_structure():
    """A misspelt initial structure is refused before any packing work, naming the parameter and the choices."""
    import pytest

    from rbcsed.core.errors import ParameterError
    from rbcsed.pipeline.scene.packing import pack

    with pytest.raises(ParameterError, match="initial_structure = 'rouleau' .*dispersed, rouleaux"):
        pack(cell_template(162), 0.25, 20.0, 1, sigma_um=0.3, temperature_K=310.0, initial_structure="rouleau")
