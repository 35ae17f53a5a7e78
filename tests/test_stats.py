"""Block averaging, autocorrelation time and binomial intervals against series with known answers."""

import numpy as np
import pytest

from rbcsed.core.stats import binomial_interval, block_average, effective_sample_size, integrated_autocorrelation_time


def ar1(n, a, seed):
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    y = np.empty(n)
    y[0] = e[0] / np.sqrt(1 - a * a)
    for i in range(1, n):
        y[i] = a * y[i - 1] + e[i]
    return y


def test_block_average_white_noise():
    x = np.random.default_rng(0).normal(size=50_000)
    est = block_average(x)
    assert est.stderr == pytest.approx(1 / np.sqrt(x.size), rel=0.1)


def test_block_average_ar1_matches_analytic_error():
    # AR(1) with a = 0.9: variance 1/(1-a^2), tau_int = (1+a)/(2(1-a)) = 9.5 -> stderr^2 = var 2 tau / N
    a, n = 0.9, 200_000
    y = ar1(n, a, 1)
    expected = np.sqrt(1 / (1 - a * a) * 2 * 9.5 / n)
    assert block_average(y).stderr == pytest.approx(expected, rel=0.15)
    assert integrated_autocorrelation_time(y) == pytest.approx(9.5, rel=0.15)
    assert effective_sample_size(y) == pytest.approx(n / 19.0, rel=0.15)


def test_fixed_blocks_and_bad_input():
    est = block_average(np.arange(10.0), n_blocks=5)
    assert est.mean == 4.5 and est.n_blocks == 5 and est.block_length == 2
    with pytest.raises(ValueError, match="n_blocks"):
        block_average(np.arange(10.0), n_blocks=11)


def test_wilson_interval():
    lo, hi = binomial_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)  # textbook Wilson interval, z = 1.96
    lo, hi = binomial_interval(10, 10)
    assert hi == pytest.approx(1.0) and 0.70 < lo < 0.73
    assert binomial_interval(0, 0) == (0.0, 1.0)


def test_block_average_refuses_a_series_too_short_for_min_blocks():
    """Without n_blocks, a series shorter than min_blocks has no block length: an error, not a silent None."""
    import pytest

    from rbcsed.core.stats import block_average

    with pytest.raises(ValueError, match="min_blocks = 8"):
        block_average([1.0, 2.0, 3.0, 4.0, 5.0])
    assert block_average(list(range(16))).n_blocks >= 8
