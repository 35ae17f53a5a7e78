"""Carman-Kozeny fit of the permeability k(phi) of the RBC network.

Modified Carman-Kozeny relation (Terzaghi 1925; Darras et al. 2022, PRL 128:088101, Eq. 4):

    k(phi) = (a^2 / kappa0) (phim - phi)^3 / phi^2

with two parameters: A = a^2/kappa0 (um^2) and the maximal packing phim at which the flow stops. The fit is a
weighted least squares (weights 1/k_err^2, errors taken as absolute): A and phim with their standard errors from the
covariance matrix (inverse Hessian of chi^2 / 2), their correlation, chi^2 and chi^2 per degree of freedom. The model
is linear in A, so for each phim the best A is explicit; phim is first bracketed on a grid of that profile, then both
are refined together (bounded trust-region least squares, scipy ``curve_fit``). phim is a volume fraction: it is
bounded to (max phi, 1]. A best fit that sits on the bound phim = 1 is flagged (``phim_at_bound``): the data then
do not show a Carman-Kozeny closing of the pores below phi = 1, and phim_err is not a meaningful error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit

from rbcsed.core.artifact import Artifact
from rbcsed.core.errors import ParameterError


def carman_kozeny_k_um2(phi, a2_over_kappa0_um2, phim):
    """k = (a^2/kappa0) (phim - phi)^3 / phi^2 (Darras et al. 2022, Eq. 4), in the unit of a2_over_kappa0.

    Parameters
    ----------
    phi : float or array_like
        Volume fractions (hematocrits).
    a2_over_kappa0_um2 : float
        The amplitude A = a^2/kappa0 (um^2; the result has its unit).
    phim : float
        The maximal packing at which the flow stops.

    Returns
    -------
    numpy.ndarray
        k(phi), elementwise, in the unit of ``a2_over_kappa0_um2``.
    """
    phi = np.asarray(phi, dtype=float)
    return a2_over_kappa0_um2 * (phim - phi) ** 3 / phi**2


@dataclass
class CarmanKozenyFit(Artifact):
    """The Carman-Kozeny fit of one attraction depth, ``fits/carman_kozeny/epsilon_kBT~E.json`` (one dataclass per
    artifact, :mod:`rbcsed.core.artifact`): A = a^2/kappa0 and phim with their standard errors and correlation, the
    fit's chi^2 and degrees of freedom, whether phim sits on its bound 1, and the forcing factor of the simulations
    the k(phi) table came from (``gravity_amplification``, None when the table does not say)."""

    SCHEMA = "carman_kozeny_fit.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "Carman-Kozeny fit"

    a2_over_kappa0_um2: float
    a2_over_kappa0_err_um2: float
    phim: float
    phim_err: float
    correlation: float
    chi2: float
    dof: int
    chi2_red: float
    n_points: int
    phim_at_bound: bool = False
    gravity_amplification: float | None = None

    def predict(self, phi):
        """k(phi) of the fitted law (:func:`carman_kozeny_k_um2`), in um^2.

        Parameters
        ----------
        phi : float or array_like
            Volume fractions.

        Returns
        -------
        numpy.ndarray
        """
        return carman_kozeny_k_um2(phi, self.a2_over_kappa0_um2, self.phim)

    def covariance(self) -> np.ndarray:
        """The 2 x 2 covariance of (A, phim) from their standard errors and correlation."""
        s = np.array([self.a2_over_kappa0_err_um2, self.phim_err])
        c = np.array([[1.0, self.correlation], [self.correlation, 1.0]])
        return c * np.outer(s, s)


def _check_data(phi, k, k_err):
    phi, k, k_err = (np.asarray(v, dtype=float).ravel() for v in (phi, k, k_err))
    if not (phi.size == k.size == k_err.size):
        raise ParameterError("table", f"{phi.size}, {k.size}, {k_err.size} values", "phi, k, k_err of equal length")
    if phi.size < 3:
        raise ParameterError("number of points", int(phi.size), "must be >= 3 to fit 2 parameters with a chi^2")
    if np.any(~np.isfinite(phi)) or np.any((phi <= 0) | (phi >= 1)):
        raise ParameterError("phi", phi.tolist(), "must all be in (0, 1)")
    if np.any(~np.isfinite(k)) or np.any(k <= 0):
        raise ParameterError("k_um2", k.tolist(), "must all be finite and > 0")
    if np.any(~np.isfinite(k_err)) or np.any(k_err <= 0):
        raise ParameterError("k_err_um2", k_err.tolist(), "must all be finite and > 0 (weighted least squares)")
    n_phi = np.unique(phi).size
    if n_phi < 3:
        raise ParameterError("phi", sorted(set(phi.tolist())), f"must hold >= 3 distinct hematocrits to fit 2 "
                             f"parameters with a chi^2 (the table has {n_phi}: the fit is degenerate)")
    if np.ptp(k) == 0:
        raise ParameterError("k_um2", float(k[0]), "must vary with phi: all values are equal (degenerate fit)")
    return phi, k, k_err


def _best_amplitude(phi, k, w, phim):
    """For each phim (array), the A that minimises chi^2 (the model is linear in A) and that chi^2."""
    g = (np.atleast_1d(phim)[:, None] - phi) ** 3 / phi**2
    amp = np.sum(w * g * k, axis=1) / np.sum(w * g * g, axis=1)
    return amp, np.sum(w * (k - amp[:, None] * g) ** 2, axis=1)


def fit_carman_kozeny(phi, k_um2, k_err_um2) -> CarmanKozenyFit:
    """Weighted least-squares fit of :func:`carman_kozeny_k_um2` to k(phi) +- k_err (module docstring).

    Parameters
    ----------
    phi : array_like
        Volume fractions, each in (0, 1); at least 3 distinct values.
    k_um2 : array_like
        Permeabilities (um^2), finite and > 0, not all equal; one per ``phi``.
    k_err_um2 : array_like
        Their standard errors (um^2), finite and > 0 (the weights 1/k_err^2); one per ``phi``.

    Returns
    -------
    CarmanKozenyFit
        A and phim with their standard errors and correlation, chi^2, the degrees of freedom (points - 2), chi^2
        per degree of freedom, the number of points and whether phim sits on its bound 1;
        ``gravity_amplification`` is left None.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the three arrays differ in length, hold fewer than 3 points or fewer than 3 distinct hematocrits, a phi
        lies outside (0, 1), a k or k_err is not finite or not > 0, or every k is equal (degenerate fit).
    RuntimeError
        If the bounded least-squares refinement does not converge (:func:`scipy.optimize.curve_fit`).
    """
    phi, k, e = _check_data(phi, k_um2, k_err_um2)
    w = 1.0 / e**2
    pm_low = float(phi.max()) + 1e-6
    grid = np.linspace(pm_low, 1.0, 600)
    amps, chis = _best_amplitude(phi, k, w, grid)
    best = int(np.argmin(chis))
    pm0, a0 = float(min(max(grid[best], pm_low + 1e-9), 1.0 - 1e-9)), float(max(amps[best], 1e-300))
    popt, pcov = curve_fit(carman_kozeny_k_um2, phi, k, p0=(a0, pm0), sigma=e, absolute_sigma=True, maxfev=20000,
                           bounds=([0.0, pm_low], [np.inf, 1.0]))
    amp, pm = (float(v) for v in popt)
    resid = (k - carman_kozeny_k_um2(phi, amp, pm)) / e
    chi2 = float(np.sum(resid**2))
    dof = phi.size - 2
    sa, sp = (float(math.sqrt(v)) if v >= 0 else float("nan") for v in np.diag(pcov))
    corr = float(pcov[0, 1] / (sa * sp)) if sa > 0 and sp > 0 else float("nan")
    return CarmanKozenyFit(a2_over_kappa0_um2=amp, a2_over_kappa0_err_um2=sa, phim=pm, phim_err=sp,
                           correlation=corr, chi2=chi2, dof=dof, chi2_red=chi2 / dof if dof > 0 else float("nan"),
                           n_points=int(phi.size), phim_at_bound=bool(pm >= 1.0 - 1e-6))


def read_table(path):
    """The k(phi) table (CSV with columns ``phi,k_um2,k_err_um2``, others ignored) as three arrays.

    The file is read by :func:`rbcsed.core.inputs.read_csv`: missing columns, non-numbers, empty cells and NaN/inf
    are refused (also in an optional ``gravity_amplification`` column, which is checked but not returned).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.

    Returns
    -------
    tuple of numpy.ndarray
        ``(phi, k_um2, k_err_um2)`` as float arrays, in file order.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the file is missing or unusable, lacks one of the three columns, or a numeric column holds a
        non-number, an empty cell or NaN/inf.
    """
    from rbcsed.core.inputs import read_csv

    df = read_csv(path, "k(phi) table", numeric=("phi", "k_um2", "k_err_um2"),
                  optional_numeric=("gravity_amplification",))
    return df["phi"].to_numpy(float), df["k_um2"].to_numpy(float), df["k_err_um2"].to_numpy(float)


def plot_fit(fit: CarmanKozenyFit, phi, k_um2, k_err_um2, path, title="Carman-Kozeny fit of k(phi)") -> None:
    """Plot a Carman-Kozeny fit over its data and write the figure.

    Two panels: the data with error bars and the fitted curve (log k, as Fig. 3b), and the normalised residuals
    (k - fit)/k_err against phi.

    Parameters
    ----------
    fit : CarmanKozenyFit
        The fit to draw (its curve is drawn for phi < phim only).
    phi : array_like
        The data's volume fractions.
    k_um2 : array_like
        The data's permeabilities (um^2).
    k_err_um2 : array_like
        Their standard errors (um^2).
    path : str or os.PathLike
        The image file to write (its folder must exist).
    title : str, default "Carman-Kozeny fit of k(phi)"
        Title of the upper panel.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phi, k, e = (np.asarray(v, dtype=float) for v in (phi, k_um2, k_err_um2))
    fig, (ax, ar) = plt.subplots(2, 1, figsize=(5, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ax.errorbar(phi, k, yerr=e, fmt="o", capsize=3, label="simulations")
    xs = np.linspace(min(phi.min() * 0.9, phi.min() - 0.02), phi.max() + 0.05, 200)
    xs = xs[(xs > 0) & (xs < fit.phim)]
    ax.plot(xs, fit.predict(xs), "-",
            label=(f"CK: a²/κ0 = {fit.a2_over_kappa0_um2:.3g} ± {fit.a2_over_kappa0_err_um2:.2g} µm², "
                   f"φm = {fit.phim:.3f} ± {fit.phim_err:.3f}"))
    ax.set_yscale("log")
    ax.set_ylabel("k (µm²)")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ar.axhline(0.0, color="k", lw=0.8)
    ar.plot(phi, (k - fit.predict(phi)) / e, "o")
    ar.set_xlabel("φ")
    ar.set_ylabel("(k - fit)/σ")
    ar.text(0.02, 0.85, f"χ²/dof = {fit.chi2_red:.2f}", transform=ar.transAxes, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
