"""Statistical errors of time series: block averaging, autocorrelation, binomial intervals.

Used wherever an observable is averaged over a run (permeability from a velocity series, percolation probability
from frames), so that every reported number carries an error that accounts for correlation in time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BlockEstimate:
    """Mean of a correlated series with its block-averaged standard error."""

    mean: float
    stderr: float
    n_blocks: int
    block_length: int


def block_average(series, n_blocks: int | None = None, min_blocks: int = 8) -> BlockEstimate:
    """Mean and standard error of a correlated series by block averaging (Flyvbjerg & Petersen 1989, J. Chem. Phys.
    91:461).

    With ``n_blocks`` given, the series is cut into that many equal blocks (the tail that does not fill a block is
    dropped) and the error is the standard error of the block means. Without it, the block length is doubled until
    the error estimate stops growing (its plateau within its own uncertainty), keeping at least ``min_blocks``
    blocks; the largest error of the plateau region is returned (conservative).

    Parameters
    ----------
    series : array_like
        The samples (flattened).
    n_blocks : int, optional
        Number of blocks, from 2 to the series length; default: the automatic plateau search.
    min_blocks : int, default 8
        Fewest blocks the automatic search keeps (at least 2).

    Returns
    -------
    BlockEstimate
        The mean of the whole series, the standard error and the block count and length it came from. Without
        ``n_blocks``.

    Raises
    ------
    ValueError
        If the series has fewer than 2 samples, ``n_blocks`` is outside [2, series length], or (without
        ``n_blocks``) the series is shorter than ``max(min_blocks, 2)`` samples, so that no block length fits.
    """
    x = np.asarray(series, dtype=float).ravel()
    if x.size < 2:
        raise ValueError(f"block_average needs at least 2 samples, got {x.size}")
    if n_blocks is not None:
        if n_blocks < 2 or n_blocks > x.size:
            raise ValueError(f"n_blocks = {n_blocks} must be between 2 and the series length {x.size}")
        b = x.size // n_blocks
        means = x[: b * n_blocks].reshape(n_blocks, b).mean(axis=1)
        return BlockEstimate(float(x.mean()), float(means.std(ddof=1) / math.sqrt(n_blocks)), n_blocks, b)
    best = None
    b = 1
    prev_err, prev_unc = None, None
    while x.size // b >= max(min_blocks, 2):
        nb = x.size // b
        means = x[: b * nb].reshape(nb, b).mean(axis=1)
        err = means.std(ddof=1) / math.sqrt(nb)
        unc = err / math.sqrt(2 * (nb - 1))  # uncertainty of the error estimate itself
        est = BlockEstimate(float(x.mean()), float(err), nb, b)
        if best is None or err > best.stderr:
            best = est
        if prev_err is not None and abs(err - prev_err) <= prev_unc + unc and b >= 4:
            break  # plateau reached
        prev_err, prev_unc = err, unc
        b *= 2
    if best is None:
        raise ValueError(f"block_average needs at least min_blocks = {max(min_blocks, 2)} samples without n_blocks, "
                         f"got {x.size}")
    return best


def integrated_autocorrelation_time(series, c: float = 5.0) -> float:
    """Integrated autocorrelation time tau_int (in samples, >= 0.5) with Sokal's automatic window (window M is the
    smallest with M >= c tau_int(M)); Sokal 1997, "Monte Carlo methods in statistical mechanics", Sec. 3.

    The number of independent samples in a series of N is N / (2 tau_int). A constant series returns 0.5.

    Parameters
    ----------
    series : array_like
        The samples (flattened).
    c : float, default 5.0
        Window factor of Sokal's rule.

    Returns
    -------
    float
        tau_int in samples (>= 0.5); 0.5 for fewer than 2 samples or a constant series.
    """
    x = np.asarray(series, dtype=float).ravel()
    n = x.size
    if n < 2:
        return 0.5
    x = x - x.mean()
    var = float(np.dot(x, x) / n)
    if var == 0.0:
        return 0.5
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (n * var)
    tau = 0.5
    for m in range(1, n):
        tau += acf[m]
        if m >= c * tau:
            break
    return float(max(tau, 0.5))


def effective_sample_size(series) -> float:
    """N / (2 tau_int): the number of statistically independent samples in a correlated series.

    Parameters
    ----------
    series : array_like
        The samples (flattened).

    Returns
    -------
    float
        N / (2 tau_int), with tau_int from :func:`integrated_autocorrelation_time`.
    """
    x = np.asarray(series, dtype=float).ravel()
    return float(x.size / (2.0 * integrated_autocorrelation_time(x)))


def binomial_interval(successes: float, trials: float, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927, JASA 22:209).

    ``trials`` may be an effective (non-integer) number of independent trials, with ``successes`` scaled alike;
    it stays within [0, 1] and is sensible at p = 0 or 1, unlike the normal approximation.

    Parameters
    ----------
    successes : float
        Number of successes (may be effective, non-integer).
    trials : float
        Number of trials (may be effective, non-integer).
    confidence : float, default 0.95
        Two-sided confidence level.

    Returns
    -------
    tuple of float
        (low, high), clipped to [0, 1]; (0, 1) when ``trials`` <= 0.
    """
    if trials <= 0:
        return (0.0, 1.0)
    from scipy.special import ndtri  # the normal quantile (scipy.stats.norm.ppf) without importing scipy.stats

    p = successes / trials
    z = float(ndtri(0.5 + confidence / 2.0))
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_stderr(series) -> float:
    """Standard error of the mean of a correlated series: block averaging (:func:`block_average`) from 16 samples
    on, else sqrt(var 2 tau_int / n) with Sokal's tau_int (:func:`integrated_autocorrelation_time`); NaN below 2
    samples, 0 for a constant series.

    Parameters
    ----------
    series : array_like
        The samples (flattened); non-finite samples are dropped first.

    Returns
    -------
    float
        The standard error of the mean, in the unit of the samples.
    """
    x = np.asarray(series, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if x.size < 2:
        return float("nan")
    if x.size >= 16:
        return float(block_average(x).stderr)
    tau = integrated_autocorrelation_time(x)
    return float(math.sqrt(x.var(ddof=1) * 2.0 * tau / x.size))


@dataclass(frozen=True)
class HalfDrift:
    """Stationarity of a series over its sampling window: second-half mean minus first-half mean.

    ``drift`` = <x>_2 - <x>_1 with ``drift_err`` = sqrt(se_1^2 + se_2^2) (the halves' standard errors, see
    :func:`half_drift`); ``drift_sigma`` = |drift| / drift_err; ``flagged`` when |drift| > ``threshold`` x
    drift_err (default 2). For a stationary series E[drift] = 0 and drift_err is about twice the standard error
    of the whole-window mean."""

    mean: float
    first_mean: float
    second_mean: float
    drift: float
    drift_err: float
    drift_sigma: float
    flagged: bool
    n_samples: int
    threshold: float = 2.0

    def to_json(self) -> dict:
        """The fields as a dict ready for :func:`json.dump` (a non-finite number as None).

        Returns
        -------
        dict
            ``{"mean": ..., "first_mean": ..., ..., "threshold": ...}``.
        """
        from rbcsed.core.artifact import json_value

        return {k: json_value(v) for k, v in self.__dict__.items()}

    @classmethod
    def from_json(cls, data: dict) -> HalfDrift:
        """The inverse of :meth:`to_json` (None -> NaN); the enclosing artifact's schema has checked ``data``.

        Parameters
        ----------
        data : dict
            Every field of the class.

        Returns
        -------
        HalfDrift
        """
        from rbcsed.core.artifact import fields_from_json

        return cls(**fields_from_json(cls, data))


def half_drift(series, threshold: float = 2.0) -> HalfDrift:
    """Drift between the first and second halves of a series (:class:`HalfDrift`); the middle sample of an odd
    series is left out. NaN samples (e.g. a face-to-face fraction in a frame without contacts) are dropped.

    Each half's standard error is sqrt(var_half 2 tau_int / h) (h samples per half), with one tau_int (Sokal
    window, :func:`integrated_autocorrelation_time`) estimated from the series with each half's own mean removed,
    so that the drift being tested does not count as correlation (a trend would otherwise inflate tau_int and
    hide itself). Calibration (tests/test_stationarity.py, AR(1) series): a stationary series is flagged in
    ~5 % of cases from 200 samples on; shorter series have a low-biased tau_int and are flagged more often
    (10-25 % at 20-60 samples with tau_int 1.5-4.5): a flag on a short run means "not shown to be stationary".

    Fewer than 4 finite samples: drift and its error are NaN and nothing is flagged. Two constant halves (a 0/1
    series that never changes within each half) have zero error: they are flagged exactly when they differ.

    Parameters
    ----------
    series : array_like
        The samples in time order (flattened).
    threshold : float, default 2.0
        Flag when |drift| > ``threshold`` x drift_err.

    Returns
    -------
    HalfDrift
        Means of the whole series and of each half, the drift, its error and significance, the flag, and the
        number of finite samples.
    """
    x = np.asarray(series, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    nan = float("nan")
    if n < 4:
        m = float(x.mean()) if n else nan
        return HalfDrift(m, nan, nan, nan, nan, nan, False, int(n), float(threshold))
    h = n // 2
    a, b = x[:h], x[n - h:]
    ma, mb = float(a.mean()), float(b.mean())
    tau = integrated_autocorrelation_time(np.r_[a - ma, b - mb])
    err = math.sqrt((a.var(ddof=1) + b.var(ddof=1)) * 2.0 * tau / h)
    drift = mb - ma
    if err > 0:
        sigma = abs(drift) / err
    else:
        sigma = 0.0 if drift == 0 else math.inf
    return HalfDrift(float(x.mean()), ma, mb, drift, float(err), float(sigma), bool(sigma > threshold), int(n),
                     float(threshold))


def drift_systematic_error(drift: float, drift_err: float, threshold: float = 2.0) -> float:
    """Systematic error of a whole-window mean from its half-window drift D (standard error sigma_D):
    0.5 sqrt(max(0, D^2 - (t sigma_D)^2)) with t = ``threshold`` (2).

    If the series relaxes towards its stationary value, the whole-window mean lies D/2 from the second-half mean.
    Only the part of D beyond what noise explains at the flagging threshold counts: a value that is not flagged
    (|D| <= 2 sigma_D, the fate of 95 % of stationary series) keeps its statistical error, and a strongly drifting
    one gets about |D|/2. The function is continuous in D (no jump at the flag).

    Parameters
    ----------
    drift : float
        The half-window drift D (:attr:`HalfDrift.drift`).
    drift_err : float
        Its standard error sigma_D (:attr:`HalfDrift.drift_err`).
    threshold : float, default 2.0
        t, the flagging threshold.

    Returns
    -------
    float
        The systematic error, in the unit of the series; 0 when D or sigma_D is not finite.
    """
    if not (math.isfinite(drift) and math.isfinite(drift_err)):
        return 0.0
    return 0.5 * math.sqrt(max(0.0, drift * drift - (threshold * drift_err) ** 2))
