"""Carman-Kozeny fit k = a^2 (phim - phi)^3 / (kappa0 phi^2) (Darras et al. 2022, Eq. 4) on constructed tables.

References: exact tables from the law itself; the classic Carman-Kozeny permeability of packed spheres,
k = d^2 (1 - phi)^3 / (180 phi^2) (Carman 1939; the leading term of van der Hoef et al. 2005, reference notes),
which is the law with phim = 1 and a^2/kappa0 = d^2/180; and noisy tables, over which the fitted parameters must
scatter as their standard errors say (pulls of mean 0 and width 1) with chi^2/dof about 1.
"""

import json

import numpy as np
import pytest

from rbcsed.core.errors import ParameterError
from rbcsed.models.carman_kozeny import carman_kozeny_k_um2, fit_carman_kozeny, plot_fit, read_table

PHI = np.array([0.15, 0.2, 0.25, 0.3, 0.35, 0.4])


def test_exact_law_is_recovered():
    k = carman_kozeny_k_um2(PHI, 2.5, 0.8)
    fit = fit_carman_kozeny(PHI, k, 0.05 * k)
    assert fit.a2_over_kappa0_um2 == pytest.approx(2.5, rel=1e-6)
    assert fit.phim == pytest.approx(0.8, rel=1e-6)
    assert fit.chi2 == pytest.approx(0.0, abs=1e-8) and fit.dof == 4
    assert -1 < fit.correlation < 0 or 0 < fit.correlation < 1


def test_classic_carman_kozeny_of_packed_spheres():
    d_um = 5.64  # diameter of a sphere of the RBC volume 94 um^3
    k = d_um**2 * (1 - PHI) ** 3 / (180 * PHI**2)
    fit = fit_carman_kozeny(PHI, k, 0.02 * k)
    assert fit.phim == pytest.approx(1.0, rel=1e-6)
    assert fit.a2_over_kappa0_um2 == pytest.approx(d_um**2 / 180, rel=1e-6)


def test_errors_are_calibrated_on_noisy_tables():
    rng = np.random.default_rng(3)
    a_true, pm_true, rel = 1.8, 0.86, 0.06
    k0 = carman_kozeny_k_um2(PHI, a_true, pm_true)
    pulls_a, pulls_p, chi2 = [], [], []
    for _ in range(200):
        err = rel * k0
        fit = fit_carman_kozeny(PHI, k0 + rng.normal(size=PHI.size) * err, err)
        pulls_a.append((fit.a2_over_kappa0_um2 - a_true) / fit.a2_over_kappa0_err_um2)
        pulls_p.append((fit.phim - pm_true) / fit.phim_err)
        chi2.append(fit.chi2_red)
    for pulls in (np.array(pulls_a), np.array(pulls_p)):
        assert abs(np.median(pulls)) < 0.2
        assert 0.8 < np.std(pulls) < 1.3
        assert 0.6 < np.mean(np.abs(pulls) < 1) < 0.76  # ~68 % within one standard error
    assert np.mean(chi2) == pytest.approx(1.0, abs=0.15)


def test_bad_tables_are_refused(tmp_path):
    with pytest.raises(ParameterError, match="k_err_um2"):
        fit_carman_kozeny(PHI, np.ones(6), np.zeros(6))
    with pytest.raises(ParameterError, match="phi"):
        fit_carman_kozeny([0.1, 0.2, 1.3], [1, 1, 1], [1, 1, 1])
    with pytest.raises(ParameterError, match="number of points"):
        fit_carman_kozeny([0.1, 0.2], [1, 1], [1, 1])
    p = tmp_path / "t.csv"
    p.write_text("phi,k\n0.1,1\n")
    with pytest.raises(ParameterError, match="columns"):
        read_table(p)


def test_cli_and_plot(tmp_path, capsys):
    from rbcsed.cli import main

    k = carman_kozeny_k_um2(PHI, 2.5, 0.8)
    rng = np.random.default_rng(0)
    kn = k * (1 + 0.03 * rng.normal(size=PHI.size))
    table = tmp_path / "k.csv"
    table.write_text("phi,k_um2,k_err_um2\n" + "".join(f"{p},{v},{0.03 * t}\n" for p, v, t in zip(PHI, kn, k)))
    plot, out = tmp_path / "ck.png", tmp_path / "ck.json"
    assert main(["fit", "carman-kozeny", str(table), "--plot", str(plot), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"a2_over_kappa0_um2", "a2_over_kappa0_err_um2", "phim", "phim_err", "chi2_red"}
    assert doc["phim"] == pytest.approx(0.8, abs=3 * doc["phim_err"])
    assert plot.stat().st_size > 10_000 and json.loads(out.read_text())["phim"] == doc["phim"]
    assert main(["fit", "carman-kozeny", str(tmp_path / "missing.csv"), "--json"]) == 2
    fit = fit_carman_kozeny(PHI, kn, 0.03 * k)
    plot_fit(fit, PHI, kn, 0.03 * k, tmp_path / "again.png")


def test_phim_is_bounded_by_one_and_flagged():
    """k rising with phi (no pore closing, as in an under-resolved box) must not give phim >> 1: it is bounded to 1
    and flagged, so that nothing downstream reads it as a Carman-Kozeny dependence."""
    from rbcsed.models.carman_kozeny import fit_carman_kozeny

    fit = fit_carman_kozeny([0.15, 0.25, 0.35, 0.45], [21.9, 18.7, 18.3, 29.8], [0.38, 0.37, 0.35, 0.30])
    assert fit.phim <= 1.0 and fit.phim_at_bound
    phi = np.array([0.1, 0.2, 0.3, 0.4])
    k = 2.0 * (0.8 - phi) ** 3 / phi**2  # the law itself, A = 2 um^2, phim = 0.8
    good = fit_carman_kozeny(phi, k, 0.01 * k)
    assert good.phim == pytest.approx(0.8, rel=1e-6) and not good.phim_at_bound
