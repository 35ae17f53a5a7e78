"""Fitting ESR recordings h(t) with the gel-collapse model (Darras et al., Eq. 5, Suppl. Eqs. S1-S4).

A recording is the interface height h (or the plasma layer dh = h0 - h) against time for one sample of known
hematocrit phi0 and fill height h0. Three parameters are fitted, as in the paper's Supplement: gamma = kappa0/R^2
(> 0), the packing limit phim (phi0 < phim <= 1) and the delay t0 (>= 0).

Procedure (:func:`fit_recording`)
1. A noise scale sigma0 from the data alone: the scatter of each point about the chord of its two neighbours
   (robust median absolute deviation), which the smooth model curve hardly contributes to.
2. Starting values from the curve's features: t0 where the drop first exceeds the noise, phim from the lowest
   heights (h phi = phi0 h0, so phim >= phi0 h0 / h_end), gamma from the steepest early velocity through Eq. 5.
3. A robust bounded fit (scipy.optimize.least_squares, trust-region reflective, loss ``soft_l1`` with
   f_scale = 2 sigma0) in (log gamma, phim, t0) with the analytic Jacobian of the closed form; points further
   than 4 standard deviations from it are outliers (the residuals' MAD sigma, but at least sigma0).
4. A final ordinary least-squares fit on the inliers; standard errors from its covariance s^2 (J^T J)^-1,
   s^2 = sum r^2 / (n - 3) (gamma's by the delta method from log gamma). Optional residual bootstrap.
5. Identifiability: a parameter is *not determined* (reported as NaN / null, with a message) when the scaled
   Jacobian is near-singular along it, or its relative error exceeds 1 (gamma: err/gamma; phim: err/(phim - phi0),
   the compaction it sets; t0: err/max(t0, 5 % of the recording's span)); phim and gamma also when the recording
   covers less than half of the fitted drop h0 - h_inf (it then fixes only the initial velocity), and phim when
   a refit with phim = 1 raises the sum of squares by less than 4 s^2 (profile likelihood).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from rbcsed.core import constants, units
from rbcsed.core.artifact import Artifact
from rbcsed.core.errors import ParameterError, as_float
from rbcsed.models import collapse

PARAMETER_NAMES = ("gamma", "phim", "t0")
TIME_COLUMNS = {"t_s": 1.0, "t_min": units.S_PER_MIN, "t_h": units.S_PER_HOUR}
HEIGHT_COLUMNS = {"h_m": 1.0, "h_mm": units.MM_TO_M, "dh_m": 1.0, "dh_mm": units.MM_TO_M}
MIN_POINTS = 5
OUTLIER_THRESHOLD_SIGMA = 4.0
SINGULAR_RATIO = 1e-8
MIN_COVERED_DROP = 0.5
"""phim sets where the curve ends: a recording must follow at least this fraction of the fitted drop h0 - h_inf."""
PROFILE_SKIP_SIGMAS = 10.0
"""No profile check of phim against 1 when 1 - phim exceeds this many standard errors."""
_LOG_GAMMA_BOUNDS = (math.log(1e-8), math.log(1e8))


# --- data --------------------------------------------------------------------------------------------------


@dataclass
class Recording:
    """One sample's ESR recording in SI units: times t_s (s since filling), heights h_m (m), phi0 and h0_m."""

    sample: str
    t_s: np.ndarray
    h_m: np.ndarray
    phi0: float
    h0_m: float = constants.PAPER_H0_M


def _column(frame, names, what):
    present = [c for c in names if c in frame.columns]
    if len(present) != 1:
        raise ParameterError(f"{what} column", present or sorted(frame.columns),
                             f"need exactly one of {', '.join(names)}")
    return present[0]


def _numeric(frame, column):
    import pandas as pd

    values = pd.to_numeric(frame[column], errors="coerce")
    bad = values.isna() & frame[column].notna()
    if bad.any():
        raise ParameterError(f"column {column}", frame[column][bad].iloc[0], "must be a number")
    return values.to_numpy(dtype=float)


def _per_sample_value(group, names, scale, what):
    for name, factor in zip(names, scale):
        if name in group.columns:
            values = np.unique(_numeric(group, name))
            if values.size != 1:
                raise ParameterError(f"column {name}", list(values), f"{what} must be constant within a sample")
            return float(values[0]) * factor
    return None


def read_recordings(path, *, phi0=None, h0_m=None) -> list[Recording]:
    """Read ESR recordings from a CSV file.

    Columns: one time column ``t_s``, ``t_min`` or ``t_h``; one height column ``h_m``, ``h_mm`` or the plasma
    layer ``dh_m``, ``dh_mm`` (converted with h = h0 - dh); an optional ``sample`` column (one recording per
    value, otherwise the whole file is one sample named after the file); optional per-sample ``phi0`` and
    ``h0_m`` / ``h0_mm`` columns. ``phi0`` / ``h0_m`` given here apply to every sample and may not be combined
    with the columns. Rows with a missing time or height are dropped.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.
    phi0 : float, optional
        The initial hematocrit of every sample (0 < phi0 < 1); default None, the ``phi0`` column.
    h0_m : float, optional
        The fill height of every sample (m); default None, the ``h0_m`` / ``h0_mm`` column, else the paper's
        ``constants.PAPER_H0_M`` (40 mm).

    Returns
    -------
    list of Recording
        One recording per sample, in file order, in SI units (times in s, heights in m).

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the file is missing or not a CSV table, or a numeric column holds a non-number or an infinite value.
    rbcsed.core.errors.ParameterError
        If there is not exactly one time and one height column, ``phi0`` or ``h0`` is given both here and as a
        column, a sample has no phi0, or a per-sample phi0 or h0 is not constant within its sample.
    """

    from rbcsed.core.inputs import read_csv

    path = Path(path)
    # missing file, directory, empty, not a CSV, missing columns, non-numbers, inf: one line naming file and column
    from rbcsed.core.inputs import numeric_column

    frame = read_csv(path, "ESR recording", optional_numeric=("phi0", "h0_m", "h0_mm"))
    t_col = _column(frame, list(TIME_COLUMNS), "time")
    h_col = _column(frame, list(HEIGHT_COLUMNS), "height")
    for col in (t_col, h_col):  # empty cells allowed (those rows are dropped); non-numbers and inf are not
        frame[col] = numeric_column(path, frame, col, allow_missing=True)
    if phi0 is not None and "phi0" in frame.columns:
        raise ParameterError("phi0", phi0, "give phi0 either as an option or as a CSV column, not both")
    if h0_m is not None and ("h0_m" in frame.columns or "h0_mm" in frame.columns):
        raise ParameterError("h0", h0_m, "give h0 either as an option or as a CSV column, not both")
    groups = frame.groupby("sample", sort=False) if "sample" in frame.columns else [(path.stem, frame)]
    recordings = []
    for name, group in groups:
        t = _numeric(group, t_col) * TIME_COLUMNS[t_col]
        y = _numeric(group, h_col) * HEIGHT_COLUMNS[h_col]
        keep = np.isfinite(t) & np.isfinite(y)
        sample_phi0 = phi0 if phi0 is not None else _per_sample_value(group, ["phi0"], [1.0], "phi0")
        if sample_phi0 is None:
            raise ParameterError("phi0", None, f"sample {name}: give --phi0 or a phi0 column (0 < phi0 < 1)")
        sample_h0 = h0_m if h0_m is not None else _per_sample_value(group, ["h0_m", "h0_mm"], [1.0, units.MM_TO_M],
                                                                    "h0")
        sample_h0 = constants.PAPER_H0_M if sample_h0 is None else as_float("h0", sample_h0)
        h = sample_h0 - y[keep] if h_col.startswith("dh") else y[keep]
        recordings.append(Recording(str(name), t[keep], h, as_float("phi0", sample_phi0), sample_h0))
    return recordings


def check_recording(t_s, h_m, *, phi0, h0_m):
    """Validate one recording (raises ParameterError) and return it sorted by time as float arrays.

    Parameters
    ----------
    t_s : array_like
        Times since the tube was filled (s), finite and >= 0, spanning a time interval.
    h_m : array_like
        Interface heights (m), one per time, in (0, 2 h0].
    phi0 : float
        The initial hematocrit, 0 < phi0 < 1.
    h0_m : float
        The fill height (m), > 0.

    Returns
    -------
    tuple
        ``(t, h, phi0, h0)``: times and heights as float arrays sorted by time (stable), phi0 and h0 as floats.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If times and heights differ in number, there are fewer than ``MIN_POINTS`` points, a value is not finite,
        a time is negative, phi0 or h0 is out of range, a height lies outside (0, 2 h0], the times span no
        interval, every height is equal, or the heights rise significantly with time (trend > 3 standard errors;
        a growing plasma layer belongs in a ``dh_m`` or ``dh_mm`` column).
    """
    t = np.asarray(t_s, dtype=float).ravel()
    h = np.asarray(h_m, dtype=float).ravel()
    if t.shape != h.shape:
        raise ParameterError("recording", f"{t.size} times, {h.size} heights", "need one height per time")
    if t.size < MIN_POINTS:
        raise ParameterError("number of points", int(t.size), f"need >= {MIN_POINTS} to fit gamma, phim and t0")
    for name, x in (("t", t), ("h", h)):
        if not np.all(np.isfinite(x)):
            raise ParameterError(name, float(x[~np.isfinite(x)][0]), "must be finite")
    if np.any(t < 0):
        raise ParameterError("t", float(t[t < 0][0]), "must be >= 0 s (time since the tube was filled)")
    phi0_f = as_float("phi0", phi0)
    if not 0.0 < phi0_f < 1.0:
        raise ParameterError("phi0", phi0, "must satisfy 0 < phi0 < 1")
    h0_f = as_float("h0", h0_m)
    if h0_f <= 0:
        raise ParameterError("h0", h0_m, "must be > 0 m")
    if np.any(h <= 0) or np.any(h > 2.0 * h0_f):
        bad = h[(h <= 0) | (h > 2.0 * h0_f)][0]
        raise ParameterError("h", float(bad), f"heights must satisfy 0 < h <= 2 h0 = {2 * h0_f:g} m")
    order = np.argsort(t, kind="stable")
    if np.ptp(t) <= 0:
        raise ParameterError("t", float(t[0]), "the recording must span a time interval")
    if np.ptp(h) == 0:
        raise ParameterError("h", float(h[0]), "all heights are equal: a recording of a collapse must fall with time")
    # heights that rise significantly (trend > 3 standard errors; noise about a flat line is a recording made
    # before t0, for which the fit reports what is not determined)
    dt = t - t.mean()
    slope, icept = np.polyfit(dt, h, 1)
    slope_err = math.sqrt(float(np.sum((h - slope * dt - icept) ** 2)) / max(t.size - 2, 1) / float(np.sum(dt**2)))
    if slope > 3.0 * slope_err:
        raise ParameterError("h", f"trend {slope:+.3g} m/s", "heights must fall with time (the interface sinks; "
                             "for a plasma layer that grows use a dh_m or dh_mm column)")
    return t[order], h[order], phi0_f, h0_f


def synthetic_recording(*, phi0, phim, gamma, t0_s, h0_m, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2, r_rbc_m,
                        noise_m, t_start_s, t_end_s, dt_s, outlier_m, n_outliers=0, seed=0):
    """A recording made from the model (Suppl. Eq. S1-S4) plus Gaussian noise.

    Gaussian noise of ``noise_m`` (and optional outliers of +-``outlier_m``), sampled every ``dt_s`` from
    ``t_start_s`` to ``t_end_s``. Returns (t_s, h_m). The tests' and ``rbcsed collapse synth``'s recording is
    ``rbcsed.core.constants.SYNTHETIC_*`` at the paper's ``PAPER_*`` parameters.

    Parameters
    ----------
    phi0 : float
        The initial hematocrit (``SYNTHETIC_PHI0``: 0.45).
    phim : float
        The packing limit (the paper's: ``PAPER_PHIM``).
    gamma : float
        gamma = kappa0/R^2 (the paper's: ``PAPER_GAMMA``).
    t0_s : float
        The delay before the collapse (s; ``SYNTHETIC_T0_S``: 20 min).
    h0_m : float
        The fill height (m; the paper's: ``PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference (kg/m^3; the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity (Pa s; the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration (m/s^2; ``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius (m; the paper's: ``PAPER_R_RBC_M``).
    noise_m : float
        Standard deviation of the Gaussian noise on the heights (m; ``SYNTHETIC_NOISE_M``: 0.2 mm).
    t_start_s : float
        The first time (s; ``SYNTHETIC_T_START_S``: 0).
    t_end_s : float
        The last time (s; ``SYNTHETIC_T_END_S``: 6 h), included.
    dt_s : float
        The sampling interval (s; ``SYNTHETIC_DT_S``: 2 min).
    outlier_m : float
        The outliers' shift (m; ``SYNTHETIC_OUTLIER_M``: 3 mm); unused without outliers.
    n_outliers : int, default 0
        Number of points shifted by +-``outlier_m`` (random sign), between 0 and the number of points.
    seed : int, default 0
        Seed of the random generator (noise, outlier positions and signs).

    Returns
    -------
    tuple of numpy.ndarray
        ``(t_s, h_m)``: the times (s) and the noisy heights (m).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If a model parameter is out of range (:func:`rbcsed.models.collapse.height_m`) or ``n_outliers`` is outside
        [0, number of points].
    """
    rng = np.random.default_rng(seed)
    t = np.arange(t_start_s, t_end_s + 0.5 * dt_s, dt_s)
    h = collapse.height_m(t, phi0=phi0, phim=phim, gamma=gamma, t0_s=t0_s, h0_m=h0_m, drho_kg_per_m3=drho_kg_per_m3,
                          viscosity_Pa_s=viscosity_Pa_s, g_m_per_s2=g_m_per_s2, r_rbc_m=r_rbc_m)
    h = h + rng.normal(0.0, noise_m, size=t.size)
    if not 0 <= n_outliers <= t.size:
        raise ParameterError("outliers", n_outliers, f"must satisfy 0 <= outliers <= {t.size} points")
    if n_outliers:
        idx = rng.choice(t.size, size=n_outliers, replace=False)
        h[idx] += outlier_m * rng.choice([-1.0, 1.0], size=n_outliers)
    return t, h


# --- the model and its Jacobian in the fit variables (log gamma, phim, t0) ----------------------------------


@dataclass(frozen=True)
class _Physics:
    phi0: float
    h0_m: float
    drho_kg_per_m3: float
    viscosity_Pa_s: float
    g_m_per_s2: float
    r_rbc_m: float

    def params(self, theta) -> collapse.CollapseParameters:
        # theta stays inside the least-squares bounds, which encode the checks of validate_parameters
        return collapse.CollapseParameters(self.phi0, float(theta[1]), math.exp(theta[0]), float(theta[2]),
                                           self.h0_m, self.drho_kg_per_m3, self.viscosity_Pa_s, self.g_m_per_s2,
                                           self.r_rbc_m)


def _jacobian(t, state: collapse.CollapseState, p: collapse.CollapseParameters) -> np.ndarray:
    """dh/d(log gamma, phim, t0) of the closed form, by implicit differentiation of D(w; w0, phim) = tau.

    With F'(w) = (w+1)(w+1-phim)/w^3, D = F(w0) - F(w), tau = phim^3 K (t - t0)/c and h = c (1 + w)/phim:
      dw = [F'(w0) dw0 + dF_phim - dtau] / F'(w),   dw0/dphim = 1/phi0,
      dF_phim = d/dphim [F(w0) - F(w)] at fixed w, w0 = -d [1/(w w0) + (w0 + w)/(2 w^2 w0^2)],
      dtau/dlog(gamma) = -tau, dtau/dphim = 3 tau/phim, dtau/dt0 = -phim^3 K / c.
    Before t0 (and for the fully packed limit w = 0) the rows are zero but for the h_inf term.
    """
    jac = np.zeros((t.size, 3))
    w, d, tau = state.w, state.d, state.tau
    moving = (tau > 0) & (w > 0)
    if not np.any(moving):
        return jac
    w, d, tau = w[moving], d[moving], tau[moving]
    phim, w0, c = p.phim, p.w0, p.cell_column_m
    fp = (w + 1.0) * (w + (1.0 - phim)) / w ** 3
    fp0 = (w0 + 1.0) * (w0 + (1.0 - phim)) / w0 ** 3
    df_phim = -d * (1.0 / (w * w0) + (w0 + w) / (2.0 * w * w * w0 * w0))
    dw_dphim = (fp0 / p.phi0 + df_phim - 3.0 * tau / phim) / fp
    jac[moving, 0] = (c / phim) * tau / fp
    jac[moving, 1] = (c / phim) * dw_dphim - state.height_m[moving] / phim
    jac[moving, 2] = phim ** 2 * p.velocity_scale_m_per_s / fp
    return jac


# --- noise scale and starting values -----------------------------------------------------------------------


def noise_scale_m(t, h) -> float:
    """Robust noise standard deviation: each point against the chord of its neighbours.

    Normalised so that for white noise sigma of (h_i - chord_i) is sigma sqrt(1 + a^2 + b^2) (a, b the chord's
    weights); 1.4826 MAD.

    Parameters
    ----------
    t : numpy.ndarray
        Times (s), sorted.
    h : numpy.ndarray
        Heights (m), one per time.

    Returns
    -------
    float
        The noise standard deviation of the heights (m); 0 for fewer than 3 points.
    """
    if t.size < 3:
        return 0.0
    t_l, t_m, t_r = t[:-2], t[1:-1], t[2:]
    span = t_r - t_l
    ok = span > 0
    a = np.where(ok, (t_r - t_m) / np.where(ok, span, 1.0), 0.5)
    b = 1.0 - a
    r = (h[1:-1] - a * h[:-2] - b * h[2:]) / np.sqrt(1.0 + a * a + b * b)
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


def _initial_guess(t, h, phys: _Physics, sigma):
    """Starting (log gamma, phim, t0) from the curve's features (see module docstring)."""
    h0, phi0 = phys.h0_m, phys.phi0
    drop = h0 - h
    threshold = max(3.0 * sigma, 0.02 * max(float(np.max(drop)), 0.0), 1e-9 * h0)
    falling = np.flatnonzero(drop > threshold)
    if falling.size == 0:
        return np.array([math.log(1.0), 0.5 * (phi0 + 1.0), float(t[0])])
    i1 = int(falling[0])
    # early velocity: slope of the first quarter of the drop after onset
    upto = falling[drop[falling] <= drop[i1] + 0.25 * (np.max(drop) - drop[i1])]
    seg = upto if upto.size >= 2 else falling[:2]
    if seg.size >= 2 and np.ptp(t[seg]) > 0:
        slope = -np.polyfit(t[seg], h[seg], 1)[0]
    else:
        slope = drop[i1] / max(t[i1] - t[0], 1.0)
    slope = max(slope, 1e-12)
    t0 = float(t[i1] - drop[i1] / slope) if i1 == 0 else float(t[i1 - 1])
    t0 = min(max(t0, 0.0), float(t[-1]))
    h_end = float(np.median(np.sort(h)[: max(3, h.size // 20)]))
    phim = min(max(phi0 * h0 / max(h_end, 1e-12) * 1.01, phi0 + 0.05 * (1 - phi0)), 1.0)
    shape = (phim - phi0) ** 3 / (phi0 * (1.0 - phi0))
    gamma = collapse.velocity_scale_m_per_s(1.0, drho_kg_per_m3=phys.drho_kg_per_m3,
                                            viscosity_Pa_s=phys.viscosity_Pa_s, g_m_per_s2=phys.g_m_per_s2,
                                            r_rbc_m=phys.r_rbc_m) * shape / slope
    log_gamma = min(max(math.log(gamma), _LOG_GAMMA_BOUNDS[0] + 1), _LOG_GAMMA_BOUNDS[1] - 1)
    return np.array([log_gamma, phim, t0])


# --- the fit -----------------------------------------------------------------------------------------------


@dataclass
class CollapseFit:
    """Result of :func:`fit_recording` (SI units). Undetermined parameters are NaN (see ``identifiable``)."""

    sample: str
    phi0: float
    h0_m: float
    gamma: float
    gamma_err: float
    phim: float
    phim_err: float
    t0_s: float
    t0_err_s: float
    rms_residual_m: float
    residuals: np.ndarray
    t_s: np.ndarray
    h_m: np.ndarray
    outliers: np.ndarray
    noise_m: float
    estimate: dict
    """Raw estimates and standard errors (also when not determined): {"gamma": (value, err), ...}."""
    identifiable: dict
    messages: list = field(default_factory=list)
    covariance: np.ndarray | None = None
    """Covariance of (log gamma, phim, t0)."""
    bootstrap_interval: dict | None = None
    """95 % percentile intervals {"gamma": (lo, hi), ...} from the residual bootstrap (if requested)."""
    physics: dict = field(default_factory=dict)

    @property
    def all_identifiable(self) -> bool:
        return all(self.identifiable.values())

    def model_height_m(self, t_s) -> np.ndarray:
        """h(t) of the fitted model (raw estimates, even for an undetermined parameter).

        Parameters
        ----------
        t_s : array_like
            Times since the tube was filled (s).

        Returns
        -------
        numpy.ndarray
            The heights (m), shaped like ``t_s``.

        Raises
        ------
        rbcsed.core.errors.ParameterError
            If a time is not finite or a raw estimate is outside the model's range
            (:func:`rbcsed.models.collapse.height_m`).
        """
        return collapse.height_m(t_s, phi0=self.phi0, phim=self.estimate["phim"][0],
                                 gamma=self.estimate["gamma"][0], t0_s=self.estimate["t0"][0], h0_m=self.h0_m,
                                 **self.physics)

    def record(self) -> CollapseFitRecord:
        """The fit's artifact: the parameters, their errors and the residual (NaN where not determined).

        Returns
        -------
        CollapseFitRecord
        """
        return CollapseFitRecord(gamma=float(self.gamma), gamma_err=float(self.gamma_err), phim=float(self.phim),
                                 phim_err=float(self.phim_err), t0_s=float(self.t0_s),
                                 t0_err_s=float(self.t0_err_s), rms_residual_m=float(self.rms_residual_m))

    def to_json(self) -> dict:
        """``record().to_json()``: the JSON of ``rbcsed collapse fit --json`` (null where not determined).

        Returns
        -------
        dict
        """
        return self.record().to_json()


@dataclass
class CollapseFitRecord(Artifact):
    """The fit of one ESR recording, ``fits/esr/<name>.json`` (one dataclass per artifact,
    :mod:`rbcsed.core.artifact`): gamma = kappa0/R^2, the packing limit phim and the delay ``t0_s`` with their
    standard errors, and the RMS residual of the heights. A parameter that is not determined (see
    :class:`CollapseFit`, ``identifiable``) is NaN (``null`` in the JSON)."""

    SCHEMA = "collapse_fit.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "collapse fit"

    gamma: float
    gamma_err: float
    phim: float
    phim_err: float
    t0_s: float
    t0_err_s: float
    rms_residual_m: float


def _least_squares(t, h, phys, theta0, bounds, loss, f_scale):
    last = {}

    def state(theta):  # the Jacobian is asked for at the point whose residual was just computed: solve once
        key = theta.tobytes()
        if last.get("key") != key:
            p = phys.params(theta)
            last.update(key=key, p=p, state=collapse.solve(t, p))
        return last["p"], last["state"]

    def residual(theta):
        return state(theta)[1].height_m - h

    def jac(theta):
        p, st = state(theta)
        return _jacobian(t, st, p)

    theta0 = np.clip(theta0, bounds[0], bounds[1])
    return least_squares(residual, theta0, jac=jac, bounds=bounds, loss=loss, f_scale=f_scale, x_scale="jac",
                         method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)


def _bounds(t, phi0):
    lower = np.array([_LOG_GAMMA_BOUNDS[0], phi0 + 1e-9 * (1.0 - phi0), 0.0])
    upper = np.array([_LOG_GAMMA_BOUNDS[1], 1.0, float(t[-1])])
    return lower, upper


def _covariance(jac, residuals, scales):
    """s^2 (J^T J)^-1, s^2 = sum r^2/(n - 3), through the SVD of the column-scaled Jacobian J diag(scales).

    Singular values below SINGULAR_RATIO times the largest are near-null directions: the parameters with a
    component > 0.3 along one of them are returned as ``weak`` and get an infinite variance.
    """
    n, k = jac.shape
    _, s, vt = np.linalg.svd(jac * scales, full_matrices=False)
    s2 = float(residuals @ residuals) / max(n - k, 1)
    singular = s <= SINGULAR_RATIO * s[0] if s[0] > 0 else np.ones(k, dtype=bool)
    weak = np.any(np.abs(vt[singular]) > 0.3, axis=0)
    inv = np.where(singular, 0.0, 1.0 / np.where(singular, 1.0, s) ** 2)
    cov = (vt.T * inv) @ vt * np.outer(scales, scales) * s2
    cov[weak, :] = np.inf
    cov[:, weak] = np.inf
    return cov, weak


def fit_recording(t_s, h_m, *, phi0, h0_m, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2, r_rbc_m, loss="soft_l1",
                  bootstrap=0, seed=0, sample="") -> CollapseFit:
    """Fit gamma, phim and t0 of the collapse model (Darras Eq. 5 through Suppl. Eqs. S1-S4) to h(t).

    See the module docstring for the procedure and the identifiability rules.

    Parameters
    ----------
    t_s : array_like
        Times (s since filling).
    h_m : array_like
        Interface heights (m), one per time (:func:`check_recording`).
    phi0 : float
        The initial hematocrit, 0 < phi0 < 1.
    h0_m : float
        The fill height (m; the paper's: ``constants.PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference (kg/m^3; the paper's: ``constants.PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity (Pa s; the paper's: ``constants.PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration (m/s^2; ``constants.PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius (m; the paper's: ``constants.PAPER_R_RBC_M``).
    loss : str, default "soft_l1"
        The robust loss of the first stage (a loss of :func:`scipy.optimize.least_squares`; ``linear`` disables
        it and the outlier rejection).
    bootstrap : int, default 0
        The number of residual-bootstrap refits (0: none).
    seed : int, default 0
        Seed of the bootstrap's random generator.
    sample : str, default ""
        The sample's name, carried into the result.

    Returns
    -------
    CollapseFit
        The estimates with their standard errors (NaN where not determined), the residuals, outliers, noise scale,
        covariance, identifiability flags with their messages and, with ``bootstrap``, the 95 % percentile
        intervals.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the recording is refused (:func:`check_recording`), a physical parameter is out of range
        (:func:`rbcsed.models.collapse.validate_parameters`), or fewer than ``MIN_POINTS`` points lie within
        ``OUTLIER_THRESHOLD_SIGMA`` robust standard deviations of the robust fit.
    ValueError
        If ``loss`` is not a loss :func:`scipy.optimize.least_squares` knows.
    """
    t, h, phi0_f, h0_f = check_recording(t_s, h_m, phi0=phi0, h0_m=h0_m)
    physics = dict(drho_kg_per_m3=drho_kg_per_m3, viscosity_Pa_s=viscosity_Pa_s, g_m_per_s2=g_m_per_s2,
                   r_rbc_m=r_rbc_m)
    # the checks of the physics (phim, gamma and t0 here are placeholders, fitted below)
    collapse.validate_parameters(phi0=phi0_f, phim=1.0, gamma=1.0, t0_s=0.0, h0_m=h0_f, **physics)
    phys = _Physics(phi0_f, h0_f, *(float(v) for v in physics.values()))
    bounds = _bounds(t, phi0_f)
    sigma0 = max(noise_scale_m(t, h), 1e-7 * h0_f)

    theta0 = _initial_guess(t, h, phys, sigma0)
    robust = _least_squares(t, h, phys, theta0, bounds, loss, 2.0 * sigma0)
    r = robust.fun
    # outlier scale: the residuals' robust sigma (corrected for the 3 fitted parameters), but never below the
    # model-free scatter sigma0 -- on short recordings the fit can follow most points and make the MAD too small
    mad_sigma = 1.4826 * float(np.median(np.abs(r - np.median(r)))) * math.sqrt(t.size / max(t.size - 3, 1))
    sigma_r = max(mad_sigma, sigma0)
    outliers = np.abs(r) > OUTLIER_THRESHOLD_SIGMA * sigma_r if loss != "linear" else np.zeros(t.size, bool)
    inl = ~outliers
    if int(inl.sum()) < MIN_POINTS:
        raise ParameterError("h", f"{int(inl.sum())} of {t.size} points within {OUTLIER_THRESHOLD_SIGMA:g} sigma",
                             f"the collapse model must follow >= {MIN_POINTS} points of the recording (is it one?)")
    final = _least_squares(t[inl], h[inl], phys, robust.x, bounds, "linear", 1.0)
    theta = final.x
    p = phys.params(theta)
    residuals = collapse.solve(t, p).height_m - h
    jac = _jacobian(t[inl], collapse.solve(t[inl], p), p)
    span = float(np.ptp(t))
    scales = np.array([1.0, max(theta[1] - phi0_f, 1e-6), span])
    cov, weak = _covariance(jac, residuals[inl], scales)
    err = np.sqrt(np.where(np.diag(cov) >= 0, np.diag(cov), np.inf))

    gamma = math.exp(theta[0])
    values = {"gamma": gamma, "phim": float(theta[1]), "t0": float(theta[2])}
    errors = {"gamma": gamma * float(err[0]), "phim": float(err[1]), "t0": float(err[2])}
    ident, messages = _identifiability(values, errors, weak, t, h, phi0_f, bounds, outliers)
    covered = float(collapse.solve(t[-1:], p).plasma_layer_m[0]) / (h0_f - p.final_height_m)
    if covered < MIN_COVERED_DROP and (ident["phim"] or ident["gamma"]):
        ident["phim"] = ident["gamma"] = False
        messages.append(f"phim and gamma are not determined: the recording covers only {100 * covered:.0f} % of "
                        f"the fitted total drop h0 - h_inf (< {100 * MIN_COVERED_DROP:.0f} %), so it fixes only "
                        f"the initial velocity (phim - phi0)^3/gamma of Eq. 5; record longer")
    if ident["phim"]:
        _profile_phim_at_one(t[inl], h[inl], phys, theta, bounds, residuals[inl], values, errors, ident, messages)

    fit = CollapseFit(
        sample=str(sample), phi0=phi0_f, h0_m=h0_f,
        gamma=values["gamma"] if ident["gamma"] else math.nan,
        gamma_err=errors["gamma"] if ident["gamma"] else math.nan,
        phim=values["phim"] if ident["phim"] else math.nan,
        phim_err=errors["phim"] if ident["phim"] else math.nan,
        t0_s=values["t0"] if ident["t0"] else math.nan,
        t0_err_s=errors["t0"] if ident["t0"] else math.nan,
        rms_residual_m=float(np.sqrt(np.mean(residuals[inl] ** 2))),
        residuals=residuals, t_s=t, h_m=h, outliers=outliers, noise_m=sigma_r,
        estimate={k: (values[k], errors[k]) for k in PARAMETER_NAMES}, identifiable=ident, messages=messages,
        covariance=cov, physics=physics)
    if bootstrap:
        fit.bootstrap_interval = _bootstrap(t[inl], h[inl], residuals[inl], phys, theta, bounds, int(bootstrap),
                                            seed)
    return fit


def _identifiability(values, errors, weak, t, h, phi0, bounds, outliers):
    """Which parameters the recording determines, and messages saying why not (see module docstring)."""
    span = float(np.ptp(t))
    relative = {
        "gamma": errors["gamma"] / values["gamma"],
        "phim": errors["phim"] / max(values["phim"] - phi0, 1e-300),
        "t0": errors["t0"] / max(values["t0"], 0.05 * span),
    }
    ident, messages = {}, []
    for j, name in enumerate(PARAMETER_NAMES):
        ok = bool(not weak[j] and math.isfinite(relative[name]) and relative[name] <= 1.0)
        ident[name] = ok
        if weak[j]:
            messages.append(f"{name} is not determined: the recording is insensitive to it (near-singular "
                            f"Jacobian); record longer or denser")
        elif not ok:
            messages.append(f"{name} is not determined: relative error {relative[name]:.3g} > 1")
    if values["t0"] < t[0]:
        messages.append(f"t0 = {values['t0']:.4g} s lies before the first point (t = {t[0]:.4g} s): extrapolated "
                        f"from the known h0")
    if values["t0"] >= bounds[1][2] * (1 - 1e-9):
        messages.append("no settling seen: the interface does not move during the recording")
    if values["phim"] >= 1.0 - 1e-9:
        messages.append("phim is at its upper bound 1")
    if values["t0"] <= 0.0:
        messages.append("t0 is at its lower bound 0")
    if np.any(outliers):
        messages.append(f"{int(np.sum(outliers))} outlier(s) beyond {OUTLIER_THRESHOLD_SIGMA:g} robust standard "
                        f"deviations left out of the final fit")
    return ident, messages


def _profile_phim_at_one(t, h, phys, theta, bounds, residuals, values, errors, ident, messages):
    """Likelihood-ratio check of phim against its bound 1: refit gamma and t0 with phim = 1; if the sum of squares
    grows by less than 4 s^2 (a 2-sigma profile interval reaching 1), the recording does not determine phim, and
    gamma neither if it moved by more than 2 of its standard errors along that profile (short recordings fix only
    the initial velocity, a combination of the two through Eq. 5)."""
    if values["phim"] >= 1.0 - 1e-6 or (1.0 - values["phim"]) > PROFILE_SKIP_SIGMAS * errors["phim"]:
        return  # at the bound already, or so many standard errors from it that the profile cannot reach it
    free = [0, 2]

    def with_phim_one(x):
        return np.array([x[0], 1.0, x[1]])

    def residual(x):
        return collapse.solve(t, phys.params(with_phim_one(x))).height_m - h

    def jac(x):
        p = phys.params(with_phim_one(x))
        return _jacobian(t, collapse.solve(t, p), p)[:, free]

    lower, upper = bounds[0][free], bounds[1][free]
    x0 = np.clip(theta[free], lower, upper)
    prof = least_squares(residual, x0, jac=jac, bounds=(lower, upper), x_scale="jac", method="trf", xtol=1e-10,
                         ftol=1e-10, gtol=1e-10, max_nfev=200)
    s2 = float(residuals @ residuals) / max(t.size - 3, 1)
    delta_chi2 = (float(prof.fun @ prof.fun) - float(residuals @ residuals)) / s2
    if delta_chi2 < 4.0:
        ident["phim"] = False
        messages.append(f"phim is not determined: the recording is consistent with phim = 1 (profile "
                        f"delta chi^2 = {delta_chi2:.3g} < 4); record until the interface stops")
        gamma_one = math.exp(prof.x[0])
        if abs(gamma_one - values["gamma"]) > 2.0 * errors["gamma"] and ident["gamma"]:
            ident["gamma"] = False
            messages.append(f"gamma is not determined: it follows the undetermined phim (gamma = "
                            f"{gamma_one:.3g} at phim = 1)")


def _bootstrap(t, h, residuals, phys, theta, bounds, n_boot, seed):
    """Residual bootstrap: refit the model + resampled residuals n_boot times; 95 % percentile intervals."""
    rng = np.random.default_rng(seed)
    model = h + residuals  # residuals = model - data
    samples = np.empty((n_boot, 3))
    centred = residuals - residuals.mean()
    for b in range(n_boot):
        synthetic = model - rng.choice(centred, size=centred.size, replace=True)
        samples[b] = _least_squares(t, synthetic, phys, theta, bounds, "linear", 1.0).x
    samples[:, 0] = np.exp(samples[:, 0])
    lo, hi = np.percentile(samples, [2.5, 97.5], axis=0)
    return {name: (float(lo[j]), float(hi[j])) for j, name in enumerate(PARAMETER_NAMES)}


def fit_recordings(recordings: list[Recording], **kwargs) -> list[CollapseFit]:
    """Fit every recording (see :func:`fit_recording`; keyword arguments are passed on).

    Parameters
    ----------
    recordings : list of Recording
        The recordings (:func:`read_recordings`); each brings its times, heights, phi0, h0 and sample name.
    **kwargs
        Further keyword arguments of :func:`fit_recording`: the physics ``drho_kg_per_m3``, ``viscosity_Pa_s``,
        ``g_m_per_s2`` and ``r_rbc_m`` (required), and ``loss``, ``bootstrap``, ``seed``.

    Returns
    -------
    list of CollapseFit
        One fit per recording, in order.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If :func:`fit_recording` refuses a recording or a parameter.
    """
    return [fit_recording(r.t_s, r.h_m, phi0=r.phi0, h0_m=r.h0_m, sample=r.sample, **kwargs) for r in recordings]


# --- tables and plots --------------------------------------------------------------------------------------


def fit_table(fits: list[CollapseFit]):
    """One row per sample: phi0, h0, the estimates with their errors (NaN if not determined), rms, flags.

    Parameters
    ----------
    fits : list of CollapseFit
        The fits (:func:`fit_recording`).

    Returns
    -------
    pandas.DataFrame
        Columns ``sample``, ``phi0``, ``h0_m``, ``gamma``, ``gamma_err``, ``phim``, ``phim_err``, ``t0_s``,
        ``t0_err_s``, ``rms_residual_m``, ``n_points``, ``n_outliers``, ``messages`` (joined by "; ") and, for a
        fit with a bootstrap, ``<name>_boot_lo`` and ``<name>_boot_hi``.
    """
    import pandas as pd

    rows = []
    for f in fits:
        row = {"sample": f.sample, "phi0": f.phi0, "h0_m": f.h0_m, "gamma": f.gamma, "gamma_err": f.gamma_err,
               "phim": f.phim, "phim_err": f.phim_err, "t0_s": f.t0_s, "t0_err_s": f.t0_err_s,
               "rms_residual_m": f.rms_residual_m, "n_points": int(f.t_s.size),
               "n_outliers": int(np.sum(f.outliers)), "messages": "; ".join(f.messages)}
        if f.bootstrap_interval:
            for name, (lo, hi) in f.bootstrap_interval.items():
                row[f"{name}_boot_lo"], row[f"{name}_boot_hi"] = lo, hi
        rows.append(row)
    return pd.DataFrame(rows)


def measured_velocities(t_s, h_m, phi0, h0_m, *, min_drop_m):
    """The paper's Fig. 3a points: the average velocity between two measurements, dh/dt.

    Each velocity is placed at the volume fraction phi = phi0 h0 / h of the two measurements' mean height.
    Consecutive points are merged until the height has changed by at least ``min_drop_m`` (e.g. 10 noise standard
    deviations), so that noise does not swamp the velocity. Returns (phi, v_m_per_s).

    Parameters
    ----------
    t_s : array_like
        Times (s), in recording order.
    h_m : array_like
        Interface heights (m), one per time.
    phi0 : float
        The initial hematocrit.
    h0_m : float
        The fill height (m).
    min_drop_m : float
        The smallest height change (m) between the two ends of a velocity (0: every pair of consecutive
        measurements).

    Returns
    -------
    tuple of numpy.ndarray
        ``(phi, v_m_per_s)``: the volume fractions and the velocities dh/dt (m/s, negative for a sinking
        interface).
    """
    t, h = np.asarray(t_s, float), np.asarray(h_m, float)
    phi, v = [], []
    i = 0
    for j in range(1, t.size):
        if t[j] > t[i] and abs(h[j] - h[i]) >= min_drop_m:
            v.append((h[j] - h[i]) / (t[j] - t[i]))
            phi.append(phi0 * h0_m / (0.5 * (h[i] + h[j])))
            i = j
    return np.array(phi), np.array(v)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fit(fit: CollapseFit, path) -> Path:
    """Data and fitted h(t) (with h_inf and t0 marked) over the residuals, for one sample.

    Parameters
    ----------
    fit : CollapseFit
        The fit (:func:`fit_recording`), drawn with its raw estimates.
    path : str or os.PathLike
        The image file to write (its folder is created if missing).

    Returns
    -------
    Path
        ``path``.
    """
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    t_h = fit.t_s / units.S_PER_HOUR
    tt = np.linspace(0.0, fit.t_s.max(), 600)
    inl = ~fit.outliers
    ax.plot(t_h[inl], fit.h_m[inl] * units.M_TO_MM, "o", ms=3, label="data")
    if np.any(fit.outliers):
        ax.plot(t_h[fit.outliers], fit.h_m[fit.outliers] * units.M_TO_MM, "x", color="C3", label="outliers")
    ax.plot(tt / units.S_PER_HOUR, fit.model_height_m(tt) * units.M_TO_MM, "-", color="C1", label="fit")
    est = fit.estimate
    ax.axhline(fit.phi0 * fit.h0_m / est["phim"][0] * units.M_TO_MM, ls=":", color="0.5", label=r"$h_\infty$")
    ax.axvline(est["t0"][0] / units.S_PER_HOUR, ls="--", color="0.5", lw=0.8)
    ax.set_ylabel("h (mm)")
    ax.set_title(f"{fit.sample}: phi0={fit.phi0:g}  gamma={est['gamma'][0]:.3g}  phim={est['phim'][0]:.3g}  "
                 f"t0={est['t0'][0] / units.S_PER_MIN:.3g} min", fontsize=9)
    ax.legend(fontsize=8)
    axr.plot(t_h, fit.residuals * units.M_TO_MM, ".", ms=3)
    axr.axhline(0.0, color="0.5", lw=0.8)
    axr.set_xlabel("t (h)")
    axr.set_ylabel("model - data (mm)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_master_curve(fits: list[CollapseFit], path) -> Path:
    """All samples' measured interface velocities against phi (Fig. 3a) with Eq. 5.

    Eq. 5 is drawn at the mean fitted gamma and phim over the samples that determine them (none drawn if no
    sample determines both).

    Parameters
    ----------
    fits : list of CollapseFit
        The fits (:func:`fit_recording`); each sample's inliers give its velocities (:func:`measured_velocities`,
        merged over 5 noise standard deviations).
    path : str or os.PathLike
        The image file to write (its folder is created if missing).

    Returns
    -------
    Path
        ``path``.
    """
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    phi_lo = 1.0
    for f in fits:
        phi, v = measured_velocities(f.t_s[~f.outliers], f.h_m[~f.outliers], f.phi0, f.h0_m,
                                     min_drop_m=5.0 * f.noise_m)
        ax.plot(phi, -v * units.M_TO_UM, "o", ms=3, label=f"{f.sample} (phi0={f.phi0:g})")
        phi_lo = min(phi_lo, f.phi0)
    good = [f for f in fits if f.identifiable["gamma"] and f.identifiable["phim"]]
    if good:
        gamma = float(np.mean([f.gamma for f in good]))
        phim = float(np.mean([f.phim for f in good]))
        phi = np.linspace(0.95 * phi_lo, phim, 400)
        v = collapse.interface_velocity_m_per_s(phi, phim=phim, gamma=gamma, **good[0].physics)
        ax.plot(phi, -v * units.M_TO_UM, "k-", lw=1.5, label=f"Eq. 5, mean gamma={gamma:.3g}, phim={phim:.3g}")
    ax.set_xlabel(r"$\phi = \phi_0 h_0 / h$")
    ax.set_ylabel(r"$-dh/dt$ ($\mu$m/s)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
