"""Fitting ESR recordings with the collapse model (rbcsed.models.esr_fit).

Synthetic recordings are made from the model with the paper's parameters: gamma = 0.42, phim = 0.86 (Darras et
al., Fig. 3a: "gamma = 0.42 +- 0.06 and phim = 0.86 +- 0.04 from the entire set of measurements"), phi0 = 0.45,
h0 = 40 mm, a 20-minute delay t0 (the paper's delays grow with phi0, Suppl. Fig. S2c), sampled every 2 minutes
for 6 hours, with Gaussian noise of 0.1-0.3 mm (a reading precision of a millimetre scale).
"""

import math

import numpy as np
import pytest

from rbcsed.core import constants
from rbcsed.core.errors import ParameterError
from rbcsed.models import collapse, esr_fit

TRUTH = {"gamma": 0.42, "phim": 0.86, "t0": 1200.0}
PHYSICS = dict(drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3, viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S,
               g_m_per_s2=constants.PAPER_G_M_PER_S2, r_rbc_m=constants.PAPER_R_RBC_M)
"""The paper's physical constants of the collapse model (Darras et al., Supplement)."""
PAPER = dict(phi0=0.45, phim=0.86, gamma=0.42, t0_s=1200.0, h0_m=constants.PAPER_H0_M, **PHYSICS)
"""The model of the synthetic recordings: the paper's parameters, a 40 mm fill and a 20-minute delay."""
SAMPLING = dict(noise_m=constants.SYNTHETIC_NOISE_M, t_start_s=constants.SYNTHETIC_T_START_S,
                t_end_s=constants.SYNTHETIC_T_END_S, dt_s=constants.SYNTHETIC_DT_S,
                outlier_m=constants.SYNTHETIC_OUTLIER_M)
"""How they are sampled unless a test says otherwise: 6 h every 2 min, 0.2 mm noise."""


def _synth(**over):
    """esr_fit.synthetic_recording of PAPER and SAMPLING, with the keyword arguments ``over`` replacing them."""
    return esr_fit.synthetic_recording(**{**PAPER, **SAMPLING, **over})


def _fit(t, h, **over):
    """esr_fit.fit_recording with phi0 = 0.45, the 40 mm fill and the paper's physics, ``over`` replacing them."""
    return esr_fit.fit_recording(t, h, **{"phi0": 0.45, "h0_m": constants.PAPER_H0_M, **PHYSICS, **over})


@pytest.mark.filterwarnings("error")
def test_estimates_within_two_standard_errors_in_90_percent_of_100_seeds():
    # The bar: on synthetic recordings with the paper's parameters and noise, the estimates lie within 2
    # standard errors of the truth in >= 90 % of 100 seeds (asymptotically 95.4 %); checked for each parameter.
    hits = {k: 0 for k in TRUTH}
    for seed in range(100):
        noise_m = (1e-4, 2e-4, 3e-4)[seed % 3]
        t, h = _synth(noise_m=noise_m, seed=seed)
        fit = _fit(t, h, phi0=0.45)
        assert fit.all_identifiable, fit.messages
        for name, true in TRUTH.items():
            value, err = fit.estimate[name]
            hits[name] += abs(value - true) <= 2.0 * err
    print("seeds within 2 SE:", hits)
    assert all(n >= 90 for n in hits.values()), hits


def test_noise_free_recording_is_recovered_exactly():
    t, h = _synth(noise_m=0.0)
    fit = _fit(t + 7.0, collapse.height_m(t + 7.0, **PAPER), phi0=0.45)
    assert fit.gamma == pytest.approx(0.42, rel=1e-6)
    assert fit.phim == pytest.approx(0.86, rel=1e-7)
    assert fit.t0_s == pytest.approx(1200.0, abs=1e-3)
    assert fit.rms_residual_m < 1e-9


def test_analytic_jacobian_matches_finite_differences():
    phys = esr_fit._Physics(0.45, 0.04, 80.0, 1.2e-3, 9.81, 4e-6)
    t = np.arange(0.0, 6 * 3600.0, 300.0) + 7.0  # no sample exactly at the kink t0
    theta = np.array([math.log(0.42), 0.86, 1200.0])
    p = phys.params(theta)
    jac = esr_fit._jacobian(t, collapse.solve(t, p), p)
    for j, step in enumerate([1e-6, 1e-7, 1e-3]):
        up, down = theta.copy(), theta.copy()
        up[j] += step
        down[j] -= step
        fd = (collapse.solve(t, phys.params(up)).height_m - collapse.solve(t, phys.params(down)).height_m) / (2 * step)
        np.testing.assert_allclose(jac[:, j], fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())


def within(fit, k_sigma):
    return {k: abs(fit.estimate[k][0] - v) <= k_sigma * fit.estimate[k][1] for k, v in TRUTH.items()}


def test_recording_that_starts_after_t0():
    t, h = _synth(t_start_s=2400.0, seed=1)
    fit = _fit(t, h, phi0=0.45)
    assert fit.all_identifiable and all(within(fit, 3).values())
    assert any("before the first point" in m for m in fit.messages)


def test_recording_that_ends_before_the_asymptote():
    t, h = _synth(t_end_s=1.5 * 3600.0, seed=2)
    fit = _fit(t, h, phi0=0.45)
    assert fit.all_identifiable and all(within(fit, 3).values())
    assert fit.phim_err > 3 * _fit(*_synth(seed=2), phi0=0.45).phim_err


def test_outliers_are_found_and_do_not_bias():
    t, h = _synth(seed=3)
    rng = np.random.default_rng(5)
    bad = rng.choice(t.size, size=8, replace=False)
    h_bad = h.copy()
    h_bad[bad] += rng.choice([-3e-3, 3e-3], size=8)  # 15 sigma readings errors
    fit = _fit(t, h_bad, phi0=0.45)
    assert set(np.flatnonzero(fit.outliers)) == set(bad)
    clean = _fit(t, h, phi0=0.45)
    for name in TRUTH:  # the answer without the outliers, up to dropping 8 of 181 points (~0.2 standard error)
        assert abs(fit.estimate[name][0] - clean.estimate[name][0]) < 0.5 * clean.estimate[name][1]
    plain = _fit(t, h_bad, phi0=0.45, loss="linear")
    assert plain.rms_residual_m > 3 * fit.rms_residual_m


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_too_short_recording_says_gamma_and_phim_are_not_determined(seed):
    # 10 minutes of settling: only the initial velocity (phim - phi0)^3/gamma of Eq. 5 is measured.
    t, h = _synth(t_end_s=1800.0, dt_s=60.0, seed=seed)
    fit = _fit(t, h, phi0=0.45)
    assert not fit.identifiable["gamma"] and not fit.identifiable["phim"]
    assert math.isnan(fit.gamma) and math.isnan(fit.phim)
    doc = fit.to_json()
    assert doc["gamma"] is None and doc["phim"] is None and doc["phim_err"] is None
    assert any("not determined" in m for m in fit.messages)
    assert fit.identifiable["t0"] and abs(fit.t0_s - 1200.0) < 4 * fit.t0_err_s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flat_recording_determines_nothing_about_the_collapse(seed):
    t, h = _synth(t_end_s=1100.0, dt_s=60.0, seed=seed)  # all before t0
    fit = _fit(t, h, phi0=0.45)
    assert not fit.identifiable["gamma"] and not fit.identifiable["phim"]


def test_bootstrap_intervals_agree_with_standard_errors():
    t, h = _synth(seed=4)
    fit = _fit(t, h, phi0=0.45, bootstrap=60, seed=1)
    for name in TRUTH:
        lo, hi = fit.bootstrap_interval[name]
        value, err = fit.estimate[name]
        assert lo < value < hi
        assert 0.5 < (hi - lo) / (2 * 1.96 * err) < 2.0  # percentile width ~ the normal 95 % width


def write(path, text):
    path.write_text(text)
    return path


def test_read_recordings_units_samples_and_per_sample_columns(tmp_path):
    t, h = _synth(dt_s=600.0, noise_m=0.0)
    lines = ["sample,t_min,dh_mm,phi0,h0_mm"]
    lines += [f"A,{ti / 60},{(0.04 - hi) * 1e3},0.45,40" for ti, hi in zip(t, h)]
    lines += [f"B,{ti / 60},{(0.04 - hi) * 1e3},0.45,40" for ti, hi in zip(t, h)]
    recs = esr_fit.read_recordings(write(tmp_path / "two.csv", "\n".join(lines)))
    assert [r.sample for r in recs] == ["A", "B"]
    np.testing.assert_allclose(recs[0].t_s, t, rtol=1e-12)
    np.testing.assert_allclose(recs[0].h_m, h, rtol=1e-12, atol=1e-15)
    assert recs[1].phi0 == 0.45 and recs[1].h0_m == pytest.approx(0.04)

    one = write(tmp_path / "one.csv", "t_h,h_mm\n" + "\n".join(f"{a / 3600},{b * 1e3}" for a, b in zip(t, h)))
    (rec,) = esr_fit.read_recordings(one, phi0=0.45)
    assert rec.sample == "one" and rec.h0_m == 0.04
    np.testing.assert_allclose(rec.h_m, h, rtol=1e-12)


@pytest.mark.parametrize("text,kwargs,name", [
    ("time,h_m\n0,0.04\n", {"phi0": 0.45}, "time column"),
    ("t_s,height\n0,0.04\n", {"phi0": 0.45}, "height column"),
    ("t_s,h_m,h_mm\n0,0.04,40\n", {"phi0": 0.45}, "height column"),
    ("t_s,h_m\n0,0.04\n", {}, "phi0"),
    ("t_s,h_m,phi0\n0,0.04,0.45\n", {"phi0": 0.45}, "phi0"),
    ("t_s,h_m\n0,abc\n", {"phi0": 0.45}, "column h_m"),
])
def test_read_recordings_rejects_bad_files(tmp_path, text, kwargs, name):
    with pytest.raises(ParameterError) as exc:
        esr_fit.read_recordings(write(tmp_path / "bad.csv", text), **kwargs)
    assert exc.value.name == name


@pytest.mark.parametrize("t,h,kwargs,name", [
    ([0, 1, 2], [0.04, 0.04, 0.039], {"phi0": 0.45}, "number of points"),
    ([0, 1, 2, 3, 4], [0.04] * 5, {"phi0": 1.2}, "phi0"),
    ([-1, 1, 2, 3, 4], [0.04] * 5, {"phi0": 0.45}, "t"),
    ([0, 1, 2, 3, 4], [0.04, 0.04, -0.01, 0.03, 0.03], {"phi0": 0.45}, "h"),
    ([0, 1, 2, 3, 4], [0.04] * 5, {"phi0": 0.45, "h0_m": 0.0}, "h0"),
])
def test_fit_recording_rejects_bad_input(t, h, kwargs, name):
    with pytest.raises(ParameterError) as exc:
        _fit(t, h, **kwargs)
    assert exc.value.name == name


def test_table_and_plots(tmp_path):
    fits = []
    for seed, phi0 in enumerate([0.35, 0.45]):
        t, h = _synth(seed=seed, phi0=phi0)
        fits.append(_fit(t, h, phi0=phi0, sample=f"s{seed}"))
    table = esr_fit.fit_table(fits)
    assert list(table["sample"]) == ["s0", "s1"] and np.all(np.abs(table["gamma"] - 0.42) < 0.05)
    for path in (esr_fit.plot_fit(fits[0], tmp_path / "fit.png"),
                 esr_fit.plot_master_curve(fits, tmp_path / "master.png")):
        assert path.stat().st_size > 10_000


def test_measured_velocities_follow_eq5_on_exact_data():
    # Fig. 3a construction: the average velocity between two points lies on Eq. 5 at the mean-height phi up to
    # the curvature of h(t) over the interval (here 2-minute steps: < 2 %).
    t = np.arange(1200.0, 4 * 3600.0, 120.0)
    h = collapse.height_m(t, **PAPER)
    phi, v = esr_fit.measured_velocities(t, h, 0.45, 0.04, min_drop_m=0.0)
    model = collapse.interface_velocity_m_per_s(phi, phim=0.86, gamma=0.42, **PHYSICS)
    np.testing.assert_allclose(v, model, rtol=0.02)


def test_sparse_recording_has_no_false_outliers():
    # 13 readings every 30 min with 0.3 mm Gaussian noise: nothing is an outlier (at 4 sigma, P ~ 1e-3 a point);
    # the fit can follow most of 13 points, so the outlier scale is floored by the model-free scatter sigma0.
    flagged = 0
    for seed in range(8):
        t, h = _synth(dt_s=1800.0, noise_m=3e-4, seed=seed)
        fit = _fit(t, h, phi0=0.45)
        flagged += int(np.sum(fit.outliers))
        assert fit.all_identifiable and all(within(fit, 3.5).values()), (seed, fit.estimate)
    assert flagged <= 1
