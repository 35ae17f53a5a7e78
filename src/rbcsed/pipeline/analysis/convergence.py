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
    ``equilibration_wall_s`` went to the part before the production series."""
    if kind not in ("mean", "fraction"):
        raise ParameterError("kind", kind, "must be 'mean' or 'fraction'")
    check_range("sample_dt_us", sample_dt_us, 0.0, None, low_inclusive=False, unit="us")
    check_range("wall_s", wall_s, 0.0, None, unit="s")
    check_range("equilibration_wall_s", equilibration_wall_s, 0.0, wall_s, unit="s")
    return _prefix_rows(name, values, sample_dt_us, wall_s, equilibration_wall_s, fractions, kind)


def error_vs_time_from_runs(name, runs):
    """Rows from independent runs: each a dict with sim_time_us, wall_s, estimate, stderr (e.g. k_um2/k_err_um2
    of :class:`rbcsed.pipeline.analysis.permeability.PermeabilityResult`, mapped by the caller)."""
    rows = []
    for r in runs:
        rows.append({"observable": name, "fraction": float("nan"), "sim_time_us": float(r["sim_time_us"]),
                     "wall_s": float(r["wall_s"]), "estimate": float(r["estimate"]), "stderr": float(r["stderr"]),
                     "ci_half_width": 1.96 * float(r["stderr"]), "n_samples": int(r.get("n_samples", 0))})
    return sorted(rows, key=lambda r: r["sim_time_us"])


def scaling_exponent(rows, x="sim_time_us", y="stderr") -> float:
    """Slope of log(error) against log(time) by least squares (-1/2 for independent samples)."""
    pts = [(r[x], r[y]) for r in rows if r[x] > 0 and r[y] > 0]
    if len(pts) < 2:
        return float("nan")
    lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(lx, ly, 1)[0])


def as_table(rows):
    import pandas as pd

    return pd.DataFrame(rows, columns=list(COLUMNS))


def plot_error_vs_time(rows, path, title="Statistical error against run time") -> None:
    """Error of each observable against wall time (bottom axis) with a t^-1/2 guide through its longest point;
    one panel per observable (relative error stderr/estimate when the estimate is non-zero)."""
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
