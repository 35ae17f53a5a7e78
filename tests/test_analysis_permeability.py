"""Permeability of one run from its fix ave/time series, and the k(phi) table, on constructed series.

Known answers: a relative velocity relaxing to v_inf with AR(1) noise of known correlation, at constant body force
G, has k = (1 - phi) v_inf eta / G (Darras et al. 2022, Eq. 3 / Fig. 3b) and a block-averaged standard error
sigma sqrt(2 tau_int / N) with tau_int = (1 + a) / (2 (1 - a)) for AR(1) (Sokal 1997).
"""

import json

import numpy as np
import pytest

from artifact_docs import permeability_meta_doc
from rbcsed.core.errors import ParameterError
from rbcsed.core.inputs import read_ave_time
from rbcsed.models.darcy import darcy_permeability_um2
from rbcsed.pipeline.analysis.permeability import (
    combine_seeds,
    permeability_from_run,
    permeability_from_series,
    permeability_table,
    superficial_velocity_um_per_us,
    write_ave_time,
)

PHI, ETA, G, V_INF = 0.3, 1.2, 2.0e-3, 5.0e-4  # mPa s, pg/(um^2 us^2), um/us
K_TRUE = (1 - PHI) * V_INF * ETA / G  # 0.21 um^2


def ar1(n, a, sigma, seed):
    rng = np.random.default_rng(seed)
    e = rng.normal(scale=sigma * np.sqrt(1 - a * a), size=n)
    y = np.empty(n)
    y[0] = rng.normal(scale=sigma)
    for i in range(1, n):
        y[i] = a * y[i - 1] + e[i]
    return y


def run_files(tmp_path, n=6000, a=0.8, rel_noise=0.05, seed=0, drift=0.0, with_force_column=True, tau_us=20.0,
              **meta):
    dt_us, every = 0.01, 10
    step = np.arange(n) * every
    t = step * dt_us
    v = V_INF * (1 - np.exp(-t / tau_us)) + ar1(n, a, rel_noise * V_INF, seed) + drift * V_INF * t / t[-1]
    cols = {"TimeStep": step, "v_vrel_z": v}
    if with_force_column:
        cols["v_fbody_z"] = np.full(n, G)
    series = tmp_path / f"perm{seed}.dat"
    write_ave_time(series, cols)
    md = permeability_meta_doc(phi=PHI, viscosity_pg_per_um_us=ETA, dt_us=dt_us, wall_s=120.0, equilibration_us=150.0,
                               seed=seed, gravity_amplification=1e4)
    if not with_force_column:
        md["body_force_density_micro"] = G
    md.update(meta)
    metadata = tmp_path / f"perm{seed}.json"
    metadata.write_text(json.dumps(md))
    return series, metadata


def test_darcy_formula():
    # without a measured volume flux U = (1 - phi) v_rel (Darras et al. 2022, Fig. 3b): 0.7 x 5e-4 x 1.2 / 2e-3
    assert darcy_permeability_um2(superficial_velocity_um_per_us(V_INF, PHI), ETA, G) == pytest.approx(0.21)


def test_known_k_and_its_error(tmp_path):
    a, rel = 0.8, 0.05
    series, meta = run_files(tmp_path, a=a, rel_noise=rel)
    r = permeability_from_run(series, meta)
    n = r.n_samples
    expected_err = K_TRUE * rel * np.sqrt(2 * (1 + a) / (2 * (1 - a)) / n)
    assert r.k_um2 == pytest.approx(K_TRUE, abs=4 * expected_err)
    assert r.k_stat_err_um2 == pytest.approx(expected_err, rel=0.35)
    # the reported error adds the systematic part of the half-window drift (zero unless it exceeds 2 sigma)
    assert r.k_err_um2 == pytest.approx(np.hypot(r.k_stat_err_um2, r.k_sys_err_um2), rel=1e-12)
    assert r.k_err_um2 >= r.k_stat_err_um2
    assert r.steady and r.phi == PHI and r.wall_s == 120.0 and r.gravity_amplification == 1e4
    assert r.sim_time_us == pytest.approx((6000 - 1500 - 1) * 0.1)  # production after 150 us, samples every 0.1 us
    assert r.labels["seed"] == 0


def test_reynolds_number_of_the_flow_through_the_cells(tmp_path):
    # Re = rho (1 - phi) <v> 2a / eta; micro units: 1 kg/m^3 = 1e-3 pg/um^3, so plasma (1020.5 kg/m^3) is
    # 1.0205 pg/um^3; eta 1.2 mPa s = 1.2 pg/(um us); a = 2.82 um (sphere of the RBC volume)
    series, meta = run_files(tmp_path, rel_noise=0.0)
    r = permeability_from_run(series, meta)
    v_mean = V_INF * np.mean(1 - np.exp(-np.arange(1500, 6000) * 0.1 / 20.0))  # production part of the series
    assert r.reynolds == pytest.approx(1.0205 * (1 - PHI) * v_mean * 2 * 2.82 / ETA, rel=1e-12)
    assert r.to_json()["reynolds"] == r.reynolds < 0.01  # carried into the run record; Stokes regime
    series, meta = run_files(tmp_path, rel_noise=0.0, density_kg_per_m3=2041.0)
    assert permeability_from_run(series, meta).reynolds == pytest.approx(2 * r.reynolds, rel=1e-12)


def test_transient_biases_k_unless_dropped(tmp_path):
    series, meta = run_files(tmp_path, rel_noise=0.01, tau_us=100.0, equilibration_us=0.0)
    r = permeability_from_run(series, meta)
    assert r.k_um2 < 0.9 * K_TRUE  # the slow start (time constant 1/6 of the run) drags the mean down
    assert not r.steady  # and the two halves differ


def test_drift_is_flagged(tmp_path):
    series, meta = run_files(tmp_path, drift=0.3)
    r = permeability_from_run(series, meta)
    assert not r.steady and r.drift_sigma > 3
    # drift 0.3 V over the whole series: between the two halves' means about 0.3 x (production 3/4 of it) / 2
    assert r.drift_flagged and r.k_drift_um2 == pytest.approx(0.3 * K_TRUE * 0.75 / 2, rel=0.2)
    # the error bar includes it: about half the drift
    assert r.k_err_um2 > 0.4 * abs(r.k_drift_um2) and r.k_err_um2 > 2 * r.k_stat_err_um2


def test_force_from_metadata_and_column_names(tmp_path):
    series, meta = run_files(tmp_path, with_force_column=False)
    cols = read_ave_time(series)
    assert list(cols) == ["TimeStep", "v_vrel_z"]
    assert permeability_from_run(series, meta).k_um2 == pytest.approx(K_TRUE, rel=0.05)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(permeability_meta_doc(phi=PHI, viscosity_pg_per_um_us=ETA, dt_us=0.01, wall_s=1.0)))
    with pytest.raises(ParameterError, match="body force"):
        permeability_from_run(series, bad)
    with pytest.raises(ParameterError, match="phi"):
        permeability_from_series(np.arange(100), np.ones(100), 1.0, phi=1.2, viscosity_pg_per_um_us=1, dt_us=1,
                                 wall_s=1, gravity_amplification=1.0)


def test_table_and_seed_combination(tmp_path):
    results = []
    for seed in range(3):
        series, meta = run_files(tmp_path, seed=seed, phi=0.3 if seed == 2 else 0.2)
        results.append(permeability_from_run(series, meta))
    table = permeability_table(results)
    assert list(table.columns[:3]) == ["phi", "k_um2", "k_err_um2"]
    assert table["phi"].tolist() == [0.2, 0.2, 0.3]
    combined = combine_seeds(table)
    assert combined["n_runs"].tolist() == [2, 1]
    w = 1 / table["k_err_um2"][:2] ** 2
    assert combined["k_um2"][0] == pytest.approx(float((w * table["k_um2"][:2]).sum() / w.sum()))
    assert combined["k_err_um2"][0] <= table["k_err_um2"][:2].max()


def test_cli_permeability(tmp_path, capsys):
    from rbcsed.cli import main

    series, meta = run_files(tmp_path)
    out = tmp_path / "k.json"
    assert main(["analyze", "permeability", str(series), str(meta), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["k_um2"] == pytest.approx(K_TRUE, rel=0.05) and doc["seed"] == 0
    table = tmp_path / "table.csv"
    assert main(["analyze", "permeability-table", str(out), str(out), "--out", str(table)]) == 0
    assert table.read_text().splitlines()[0].startswith("phi,k_um2,k_err_um2")
    assert main(["analyze", "permeability", str(tmp_path / "none.dat"), str(meta), "--json"]) == 2


def test_k_from_the_plasmas_volume_flux(tmp_path):
    """With the column v_usup_z (U = sum_plasma (m/rho)(v - v_cells) / V) k = U eta / G, whatever phi says. Case:
    the plasma fills only 0.5 of the box (a skin doubles the cells' volume at mesh phi 0.3), so the scene's G (drive
    per plasma volume, rbcsed.pipeline.scene.derived) is F / (0.5 V) = G_mesh (0.7 / 0.5) and U = 0.5 v:
    k = 0.5 v eta / G, while the mesh-phi formula (1 - phi) v eta / G_mesh, which mixes two volume fractions,
    overstates it by (0.7/0.5)^2 = 1.96."""
    g_plasma = G * 0.7 / 0.5
    series, meta = run_files(tmp_path, rel_noise=0.0, with_force_column=False, body_force_density_micro=g_plasma)
    cols = read_ave_time(series)
    cols["v_usup_z"] = 0.5 * cols["v_vrel_z"]
    write_ave_time(series, cols)
    r = permeability_from_run(series, meta)
    k_flux = 0.5 * V_INF * ETA / g_plasma
    assert r.k_um2 == pytest.approx(k_flux, rel=1e-3)
    assert K_TRUE / r.k_um2 == pytest.approx(1.96, rel=1e-3)
    assert darcy_permeability_um2(0.5 * V_INF, ETA, g_plasma) == pytest.approx(k_flux, rel=1e-12)
    cols["v_usup_z"][5] = np.nan
    write_ave_time(series, cols)
    with pytest.raises(ParameterError, match="v_usup_z"):
        permeability_from_run(series, meta)
