"""Statistical error against run time, for the permeability k and the percolation probability p at one phi.

Two ways to get the curve, both giving rows (observable, sim_time_us, wall_s, estimate, stderr):

* :func:`error_vs_time_from_series` cuts the production part of one long run into its first 1/8, 1/4, 1/2 and all
  of it, and estimates the error of each prefix: block averaging for a mean such as k (Flyvbjerg & Petersen 1989),
  the binomial error sqrt(p (1 - p) / n_ind) with n_ind = n / (2 tau_int) independent frames for a fraction such
  as p (plus the Wilson 95 % half-width, which stays meaningful at p = 0 or 1). The wall time of a prefix is the
  run's equilibration cost plus its share of the production cost (uniform cost per step).
* :func:`error_vs_time_from_runs` tabulates independent runs of 1x, 2x, 4x the length, each with its own estimate,
  error and wall time.

For uncorrelated averages the error falls as t^-1/2; :func:`scaling_exponent` fits the exponent (log-log least
squares), and :func:`plot_error_vs_time` draws error against wall time (and simulated time) with that guide.
"""

from __future__ import annotations

import math

import numpy as np

from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.stats import binomial_interval, block_average, integrated_autocorrelation_time

DEFAULT_FRACTIONS = (0.125, 0.25, 0.5, 1.0)
COLUMNS = ("observable", "fraction", "sim_time_us", "wall_s", "estimate", "stderr", "ci_half_width", "n_samples")


def _prefix_rows(name, values, sample_dt_us, wall_s, equilibration_wall_s, fractions, kind):
    x = np.asarray(values, dtype=float).ravel()
    rows = []
    prod_wall = wall_s - equilibration_wall_s
    for f in fractions:
        f = check_range("fraction", f, 0.0, 1.0, low_inclusive=False)
        n = int(round(f * x.size))
        part = x[:n]
        row = {"observable": name, "fraction": f, "sim_time_us": n * sample_dt_us,
               "wall_s": equilibration_wall_s + f * prod_wall, "n_samples": n}
        if kind == "mean":
            if n < 16:
                continue  # too short for a block estimate
            est = block_average(part)
            row.update(estimate=est.mean, stderr=est.stderr, ci_half_width=1.96 * est.stderr)
        else:
            if n < 2:
                continue
            p = float(part.mean())
            n_ind = min(float(n), n / (2.0 * integrated_autocorrelation_time(part)))
            lo, hi = binomial_interval(p * n_ind, n_ind)
            row.update(estimate=p, stderr=math.sqrt(p * (1 - p) / n_ind), ci_half_width=(hi - lo) / 2)
        rows.append(row)
    return rows


def error_vs_time_from_series(name, values, *, sample_dt_us, wall_s, equilibration_wall_s=0.0,
                              fractions=DEFAULT_FRACTIONS, kind="mean"):
    """Error of the estimate from the first ``fractions`` of one run's production series (module docstring).

    ``values``: per-sample k (``kind="mean"``) or the 0/1 percolation indicator per frame (``kind="fraction"``);
    ``sample_dt_us`` simulated time between samples; ``wall_s`` wall time of the whole run, of which
    ``equilibration_wall_s`` went to the part before the production series. A mean is estimated by block averaging
    (Flyvbjerg & Petersen 1989), a fraction p with the binomial error sqrt(p (1 - p) / n_ind), n_ind = n / (2 tau_int),
    and the Wilson 95 % half-width; prefixes too short for that (fewer than 16 samples for a mean, 2 for a fraction)
    give no row.

    Parameters
    ----------
    name : str
        The observable's name (column ``observable``).
    values : array_like
        The production series, one value per sample.
    sample_dt_us : float
        Simulated time between samples, us (> 0).
    wall_s : float
        Wall time of the whole run, s (>= 0).
    equilibration_wall_s : float, optional
        Wall time before the production series, s, in [0, ``wall_s``]; default 0.
    fractions : iterable of float, optional
        Prefix fractions, each in (0, 1]; default :data:`DEFAULT_FRACTIONS` (1/8, 1/4, 1/2, 1).
    kind : str, optional
        ``mean`` or ``fraction``; default ``mean``.

    Returns
    -------
    list of dict
        One row per prefix with the keys of :data:`COLUMNS` (sim_time_us in us, wall_s in s; ci_half_width 1.96
        stderr for a mean, the Wilson half-width for a fraction).

    Raises
    ------
    ParameterError
        ``kind`` is unknown, ``sample_dt_us``, ``wall_s`` or ``equilibration_wall_s`` is out of range, or a fraction
        is not in (0, 1].
    """
    if kind not in ("mean", "fraction"):
        raise ParameterError("kind", kind, "must be 'mean' or 'fraction'")
    check_range("sample_dt_us", sample_dt_us, 0.0, None, low_inclusive=False, unit="us")
    check_range("wall_s", wall_s, 0.0, None, unit="s")
    check_range("equilibration_wall_s", equilibration_wall_s, 0.0, wall_s, unit="s")
    return _prefix_rows(name, values, sample_dt_us, wall_s, equilibration_wall_s, fractions, kind)


def error_vs_time_from_runs(name, runs):
    """Rows from independent runs, sorted by simulated time.

    Each run is a dict with sim_time_us, wall_s, estimate, stderr (e.g. k_um2/k_err_um2 of
    :class:`rbcsed.pipeline.analysis.permeability.PermeabilityResult`, mapped by the caller), optionally n_samples.

    Parameters
    ----------
    name : str
        The observable's name.
    runs : iterable of dict
        One mapping per run (keys above; sim_time_us in us, wall_s in s).

    Returns
    -------
    list of dict
        Rows with the keys of :data:`COLUMNS` (fraction NaN, ci_half_width 1.96 stderr, n_samples 0 if not given).

    Raises
    ------
    KeyError
        A run lacks sim_time_us, wall_s, estimate or stderr.
    """
    rows = []
    for r in runs:
        rows.append({"observable": name, "fraction": float("nan"), "sim_time_us": float(r["sim_time_us"]),
                     "wall_s": float(r["wall_s"]), "estimate": float(r["estimate"]), "stderr": float(r["stderr"]),
                     "ci_half_width": 1.96 * float(r["stderr"]), "n_samples": int(r.get("n_samples", 0))})
    return sorted(rows, key=lambda r: r["sim_time_us"])


def scaling_exponent(rows, x="sim_time_us", y="stderr") -> float:
    """Slope of log(error) against log(time) by least squares (-1/2 for independent samples).

    Parameters
    ----------
    rows : iterable of dict
        Rows of :func:`error_vs_time_from_series` or :func:`error_vs_time_from_runs`; rows with a non-positive time
        or error are left out.
    x : str, optional
        Key of the time; default ``sim_time_us``.
    y : str, optional
        Key of the error; default ``stderr``.

    Returns
    -------
    float
        The exponent; NaN with fewer than 2 usable rows.
    """
    pts = [(r[x], r[y]) for r in rows if r[x] > 0 and r[y] > 0]
    if len(pts) < 2:
        return float("nan")
    lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(lx, ly, 1)[0])


def as_table(rows):
    """The rows as a table.

    Parameters
    ----------
    rows : iterable of dict
        Rows of :func:`error_vs_time_from_series` or :func:`error_vs_time_from_runs`.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`, in that order.
    """
    import pandas as pd

    return pd.DataFrame(rows, columns=list(COLUMNS))


def plot_error_vs_time(rows, path, title="Statistical error against run time") -> None:
    """Error of each observable against wall time (bottom axis) with a t^-1/2 guide through its longest point.

    One panel per observable, log-log; the error is the absolute standard error (``ci_half_width`` / 1.96 where
    ``stderr`` is 0, e.g. p = 0 or 1), and each panel's title gives the simulated time range.

    Parameters
    ----------
    rows : iterable of dict
        Rows with the keys of :data:`COLUMNS`.
    path : str or pathlib.Path
        Image file to write (format from the suffix, 120 dpi).
    title : str, optional
        Figure title; default "Statistical error against run time".
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = sorted({r["observable"] for r in rows})
    fig, axes = plt.subplots(1, len(names), figsize=(4.5 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names):
        rs = sorted((r for r in rows if r["observable"] == name), key=lambda r: r["wall_s"])
        w = np.array([r["wall_s"] for r in rs])
        e = np.array([r["ci_half_width"] / 1.96 if r["stderr"] == 0 else r["stderr"] for r in rs])
        ax.loglog(w, e, "o-", label=name)
        if w.size and w[-1] > 0 and e[-1] > 0:
            ax.loglog(w, e[-1] * np.sqrt(w[-1] / w), "k--", lw=0.8, label="∝ t^-1/2")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("standard error")
        sim = [r["sim_time_us"] for r in rs]
        ax.set_title(f"{name}: {sim[0]:.3g}-{sim[-1]:.3g} µs simulated", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
