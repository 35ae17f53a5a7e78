"""Half-window drift and its standard error (rbcsed.core.stats.half_drift), the systematic error k takes from it, and
the stationarity block of the percolation analysis.

References: an AR(1) series x_t = a x_{t-1} + e_t is stationary with tau_int = (1 + a) / (2 (1 - a)) (Sokal
1997); the difference of the half-window means then has zero mean and standard deviation 2 sigma sqrt(2 tau_int / n),
so |drift| > 2 of its standard errors should happen in about 4.6 % of series (two-sided normal tail). A linear trend
of total rise D over the window moves the second-half mean D/2 above the first.
"""

import math

import numpy as np
import pytest

from rbcsed.core.stats import drift_systematic_error, half_drift, mean_stderr
from rbcsed.pipeline.analysis.percolation import Percolation
from rbcsed.pipeline.analysis.universe import open_scene, write_scene


def ar1(n, a, sigma, seed):
    rng = np.random.default_rng(seed)
    e = rng.normal(scale=sigma * math.sqrt(1 - a * a), size=n)
    y = np.empty(n)
    y[0] = rng.normal(scale=sigma)
    for i in range(1, n):
        y[i] = a * y[i - 1] + e[i]
    return y


def test_stationary_series_is_not_flagged():
    d = half_drift(10.0 + ar1(4000, 0.7, 1.0, seed=11))
    assert not d.flagged and d.drift_sigma < 2.0
    tau = (1 + 0.7) / (2 * (1 - 0.7))
    assert d.drift_err == pytest.approx(2 * math.sqrt(2 * tau / 4000), rel=0.3)
    assert d.mean == pytest.approx(10.0, abs=0.2)


def test_flag_rate_of_stationary_series_is_calibrated():
    flagged = [half_drift(ar1(1000, 0.5, 1.0, seed=s)).flagged for s in range(300)]
    rate = float(np.mean(flagged))
    assert 0.01 <= rate <= 0.12, rate  # 4.6 % expected; binomial sd over 300 series 1.2 %


def test_trending_series_is_flagged_with_the_right_drift():
    n = 4000
    trend = 1.0 * np.arange(n) / n  # rises by 1 sigma over the window
    d = half_drift(ar1(n, 0.7, 1.0, seed=11) + trend)
    assert d.flagged and d.drift_sigma > 4
    assert d.drift == pytest.approx(0.5, abs=3 * d.drift_err)  # second half mean - first half mean = D/2
    falling = half_drift(ar1(n, 0.7, 1.0, seed=11) - trend)
    assert falling.flagged and falling.drift < 0


def test_short_and_constant_series():
    assert not half_drift(np.ones(10)).flagged and half_drift(np.ones(10)).drift == 0.0
    step = half_drift([0, 0, 0, 0, 1, 1, 1, 1])  # a 0/1 indicator switching on halfway: zero error, real drift
    assert step.flagged and step.drift == 1.0 and step.drift_sigma == math.inf
    short = half_drift([1.0, 2.0, 3.0])
    assert math.isnan(short.drift) and not short.flagged
    with_nan = half_drift([np.nan, 1.0, 1.0, np.nan, 1.0, 1.0])  # frames without contacts: left out
    assert with_nan.n_samples == 4 and with_nan.drift == 0.0
    x = ar1(12, 0.0, 1.0, seed=2)  # below 16 samples: sqrt(var 2 tau / n)
    assert mean_stderr(x) == pytest.approx(x.std(ddof=1) / math.sqrt(12), rel=0.5)


def test_systematic_error_counts_only_drift_beyond_two_sigma():
    assert drift_systematic_error(0.19, 0.1) == 0.0
    assert drift_systematic_error(-0.2, 0.1) == 0.0
    assert drift_systematic_error(1.0, 0.1) == pytest.approx(0.5 * math.sqrt(1 - 0.04))
    assert drift_systematic_error(float("nan"), 0.1) == 0.0


def test_percolation_stationarity_flags_a_growing_contact_number(tmp_path):
    """Four point-pair cells on a line, x spacing 2; frame k brings cells together one by one (contacts 0 -> 3):
    the mean contact number and the largest-cluster fraction trend, the p series (never percolating) does not."""
    L, cutoff = 20.0, 1.1
    ids = np.repeat([1, 2, 3, 4], 2)
    frames = []
    n_frames = 16
    for k in range(n_frames):
        joined = min(3, (4 * k) // n_frames)  # 0, 0, 0, 0, 1, ..., 3
        xs, x = [], 2.0
        for c in range(4):
            xs += [[x, 5, 5], [x + 0.2, 5, 5]]
            x += 1.0 if c < joined else 3.0
        frames.append(np.array(xs))
    data, dcd = tmp_path / "g.data", tmp_path / "g.dcd"
    write_scene(data, dcd, np.array(frames), ids, (L, L, L))
    res = Percolation(open_scene(data, dcd), cutoff_um=cutoff).run().results
    st = res.stationarity
    assert res.mean_contacts[0] == 0.0 and res.mean_contacts[-1] == pytest.approx(1.5)
    assert st["mean_contacts"]["flagged"] and st["mean_contacts"]["drift"] > 0
    assert st["largest_cluster_fraction"]["flagged"]
    assert not st["p_percolating"]["flagged"] and st["p_percolating"]["drift"] == 0.0
