"""Gel-collapse model of erythrocyte sedimentation: the interface height h(t) of Darras et al.

Model (Darras et al., "Erythrocyte sedimentation: fracture and collapse of a high-volume-fraction soft-colloid
gel", Eq. 5, and Supplemental Eqs. S1-S4). The gel of red cells is homogeneous with volume fraction
phi = phi0 h0 / h; for t < t0 it does not move, for t >= t0

    dh/dt = - (drho g a^2 / (kappa0 eta)) (phim - phi)^3 / (phi (1 - phi)),          (Eq. 5)

with a = R r_rbc and gamma = kappa0 / R^2, so that a^2 / kappa0 = r_rbc^2 / gamma (Suppl.). The inverse of the
solution is known in closed form (Suppl. Eqs. S1-S2, S3 for phim = 1):

    f(h) = f(h0) - G phim^3 (t - t0) / gamma,       G = drho g r_rbc^2 / (eta phi0 h0),             (S1, S4)
    f(x) = log(phim x - c) + c (c (3 - phim) - 2 (2 - phim) phim x) / (2 (c - phim x)^2),  c = phi0 h0.  (S2)

How it is evaluated here (and why it is accurate)
-------------------------------------------------
Write the height through the scaled distance to the asymptote h_inf = c / phim,

    w = phim h / c - 1 = phim / phi - 1,        h = h_inf (1 + w),    w0 = phim / phi0 - 1.

Then (S2) becomes f = log c + F(w) with F(w) = log w - (2 - phim)/w - (1 - phim)/(2 w^2), and (S1) reads

    D(w) := F(w0) - F(w) = tau,      tau = phim^3 K (t - t0) / c,    K = drho g r_rbc^2 / (gamma eta).

With d = w0 - w (so that the plasma layer is dh = h0 - h = h_inf d) the difference has no cancellation:

    D = log(w0 / w) + (2 - phim) d / (w w0) + (1 - phim) d (w0 + w) / (2 w^2 w0^2),

a sum of positive terms (phim <= 1). D is convex and increasing in d, with D'(d) = F'(w) = (w+1)(w+1-phim)/w^3.
Two regimes, each solved by a Newton iteration that starts from a proven upper bound of the root and therefore
decreases monotonically onto it (convexity), so no bracketing fallback is ever needed:

* early times, d <= w0/2: unknown d, start at min(tau / F'(w0), w0/2); then h = h0 - h_inf d.
* late times, w < w0/2: unknown s = log(1/w), start at the root of the quadratic part of D (an upper bound, the
  logarithm being dropped); then h = h_inf (1 + w), which is never below h_inf, and d = w0 - w.

In both regimes the unknown is the small, well-conditioned quantity, so h and dh keep their relative precision:
dh when it is tiny (just after t0, or phi0 next to phim), h - h_inf when the gel is almost fully packed.

Many time points (the fast path, :func:`_moving`): in E = w0/w - 1 the equation is explicit the other way round,
tau = D(E), so exact node pairs (E_j, D(E_j)) with exact slopes give a cubic Hermite starting guess for every
point, and one vectorised Newton step whose size certifies, point by point, that the result is the root to
rounding; anything not certified goes to the safeguarded iterations above.

To a tolerance (``solve(t, params, rtol=...)``, :func:`_interpolate`): the same node pairs with exact second
derivatives carry a piecewise quintic Hermite interpolant of the plasma layer (early) or of h - h_inf (late), so
every point is a polynomial evaluation; that path is array code compiled by numba, its only implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numba
import numpy as np

from rbcsed.core.artifact import Artifact
from rbcsed.core.errors import ParameterError, as_float, check_range

_EPS = np.finfo(float).eps
_MAX_NEWTON = 60
_TAU_FULLY_PACKED = 1e100
"""Beyond this reduced time w < 1e-50 (w ~ 1/tau for phim = 1, sqrt((1-phim)/(2 tau)) otherwise), and since
w0 >= 1e-16 for any two doubles phi0 < phim <= 1, h = h_inf and dh = h_inf w0 hold to the last bit."""


# --- parameters --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CollapseParameters:
    """Checked parameters of the collapse model (SI units).

    ``phi0`` initial hematocrit, ``phim`` maximal packing fraction, ``gamma`` = kappa0 / R^2 (dimensionless),
    ``t0_s`` delay before the collapse, ``h0_m`` initial height, ``drho_kg_per_m3`` RBC - plasma density
    difference, ``viscosity_Pa_s`` plasma viscosity eta, ``g_m_per_s2`` gravity, ``r_rbc_m`` RBC disk radius.
    Every field is required (the paper's values are ``rbcsed.core.constants.PAPER_*``).
    """

    phi0: float
    phim: float
    gamma: float
    t0_s: float
    h0_m: float
    drho_kg_per_m3: float
    viscosity_Pa_s: float
    g_m_per_s2: float
    r_rbc_m: float

    @property
    def cell_column_m(self) -> float:
        """c = phi0 h0: the height the red cells would fill at volume fraction 1 (conserved, h phi = c)."""
        return self.phi0 * self.h0_m

    @property
    def final_height_m(self) -> float:
        """h_inf = phi0 h0 / phim, the height of the fully packed gel (t -> infinity)."""
        return self.phi0 * self.h0_m / self.phim

    @property
    def w0(self) -> float:
        """Scaled initial distance to the asymptote, w0 = phim/phi0 - 1 = (phim - phi0)/phi0 (exact difference)."""
        return (self.phim - self.phi0) / self.phi0

    @property
    def velocity_scale_m_per_s(self) -> float:
        """K = drho g a^2 / (kappa0 eta) = drho g r_rbc^2 / (gamma eta), the prefactor of Eq. 5."""
        return velocity_scale_m_per_s(self.gamma, drho_kg_per_m3=self.drho_kg_per_m3,
                                      viscosity_Pa_s=self.viscosity_Pa_s, g_m_per_s2=self.g_m_per_s2,
                                      r_rbc_m=self.r_rbc_m)

    @property
    def reduced_rate_per_s(self) -> float:
        """d tau / dt = phim^3 K / (phi0 h0) = G phim^3 / gamma (Suppl. Eqs. S1, S4)."""
        return self.phim ** 3 * self.velocity_scale_m_per_s / self.cell_column_m


def validate_parameters(*, phi0, phim, gamma, t0_s, h0_m, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2,
                        r_rbc_m) -> CollapseParameters:
    """Check every parameter of the model and return them as :class:`CollapseParameters`.

    Raises :class:`ParameterError` naming the parameter, its value and the allowed range: 0 < phim <= 1,
    0 < phi0 < phim, gamma > 0, t0 >= 0, and h0, drho, viscosity, g, r_rbc > 0, all finite. The paper's values
    of the physical parameters are ``rbcsed.core.constants.PAPER_*``.

    Parameters
    ----------
    phi0 : float
        Initial hematocrit (volume fraction of the cells).
    phim : float
        Maximal packing fraction of the gel.
    gamma : float
        gamma = kappa0 / R^2 (dimensionless; a^2/kappa0 = r_rbc^2/gamma).
    t0_s : float
        Delay before the collapse starts, s.
    h0_m : float
        Initial height h0 of the suspension, m (the paper's: ``PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference drho, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity eta, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration g, m/s^2 (``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    CollapseParameters
        The parameters as finite floats (SI units).

    Raises
    ------
    ParameterError
        A parameter is not a finite number or outside its range.
    """
    phi0_f, phim_f = _check_fractions(phi0, phim)
    return CollapseParameters(
        phi0=phi0_f,
        phim=phim_f,
        gamma=check_range("gamma", gamma, 0.0, None, low_inclusive=False),
        t0_s=check_range("t0", t0_s, 0.0, None, unit="s"),
        h0_m=check_range("h0", h0_m, 0.0, None, low_inclusive=False, unit="m"),
        drho_kg_per_m3=check_range("drho", drho_kg_per_m3, 0.0, None, low_inclusive=False, unit="kg/m^3"),
        viscosity_Pa_s=check_range("viscosity", viscosity_Pa_s, 0.0, None, low_inclusive=False, unit="Pa s"),
        g_m_per_s2=check_range("g", g_m_per_s2, 0.0, None, low_inclusive=False, unit="m/s^2"),
        r_rbc_m=check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m"),
    )


def _check_fractions(phi0, phim) -> tuple[float, float]:
    """(phi0, phim) as floats after the checks 0 < phim <= 1 and 0 < phi0 < phim (ParameterError otherwise)."""
    phim_f = check_range("phim", phim, 0.0, 1.0, low_inclusive=False)
    phi0_f = as_float("phi0", phi0)
    if not 0.0 < phi0_f < phim_f:
        raise ParameterError("phi0", phi0, f"must satisfy 0 < phi0 < phim = {phim_f:g}")
    return phi0_f, phim_f


def _as_times(t_s) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if not np.all(np.isfinite(t)):
        bad = t[~np.isfinite(t)].flat[0]
        raise ParameterError("t", float(bad), "times must be finite real numbers (s)")
    return t


# --- prefactors and the Carman-Kozeny mapping ---------------------------------------------------------------


def velocity_scale_m_per_s(gamma, *, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2, r_rbc_m):
    """K = drho g r_rbc^2 / (gamma eta), the velocity prefactor of Darras Eq. 5 with a^2/kappa0 = r_rbc^2/gamma.

    The arguments are not checked here (the callers check them: :func:`validate_parameters`,
    :func:`interface_velocity_m_per_s`).

    Parameters
    ----------
    gamma : float or numpy.ndarray
        gamma = kappa0 / R^2 (dimensionless).
    drho_kg_per_m3 : float
        RBC - plasma density difference drho, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity eta, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration g, m/s^2 (``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    float or numpy.ndarray
        K, m/s (shaped like ``gamma``).
    """
    return drho_kg_per_m3 * g_m_per_s2 * r_rbc_m ** 2 / (gamma * viscosity_Pa_s)


def gamma_from_a2_over_kappa0(a2_over_kappa0_m2, *, r_rbc_m):
    """gamma = r_rbc^2 / (a^2/kappa0) from a Carman-Kozeny prefactor.

    Darras Eq. 4 writes the permeability k = (a^2/kappa0) (phim - phi)^3 / phi^2; the Supplement sets a = R r_rbc
    and gamma = kappa0 / R^2, hence a^2 / kappa0 = r_rbc^2 / gamma. ``a2_over_kappa0_m2`` is in m^2.

    Parameters
    ----------
    a2_over_kappa0_m2 : float
        Carman-Kozeny prefactor a^2/kappa0, m^2 (> 0).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    float
        gamma (dimensionless).

    Raises
    ------
    ParameterError
        ``a2_over_kappa0_m2`` or ``r_rbc_m`` is not a finite number > 0.
    """
    a2 = check_range("a2_over_kappa0", a2_over_kappa0_m2, 0.0, None, low_inclusive=False, unit="m^2")
    r = check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m")
    return r * r / a2


def a2_over_kappa0_from_gamma(gamma, *, r_rbc_m):
    """a^2/kappa0 = r_rbc^2 / gamma (m^2), the inverse of :func:`gamma_from_a2_over_kappa0` (Darras Eq. 4, Suppl.).

    Parameters
    ----------
    gamma : float
        gamma = kappa0 / R^2 (dimensionless, > 0).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    float
        a^2/kappa0, m^2.

    Raises
    ------
    ParameterError
        ``gamma`` or ``r_rbc_m`` is not a finite number > 0.
    """
    gm = check_range("gamma", gamma, 0.0, None, low_inclusive=False)
    r = check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m")
    return r * r / gm


# --- the master curve (Eq. 5 as a function of phi) ----------------------------------------------------------


def interface_velocity_m_per_s(phi, *, phim, gamma, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2,
                               r_rbc_m) -> np.ndarray:
    """dh/dt (<= 0, m/s) of the gel interface at volume fraction phi: Darras Eq. 5, the master curve of Fig. 3a.

        dh/dt = -K (phim - phi)^3 / (phi (1 - phi)),   K = drho g r_rbc^2 / (gamma eta).

    For phi >= phim the gel is fully packed and does not move (0). For phim = 1 the factor is evaluated as
    (1 - phi)^2 / phi, which removes the removable 0/0 at phi = 1. ``phi`` must lie in (0, 1].

    Parameters
    ----------
    phi : float or array_like
        Volume fraction(s) of the gel, each in (0, 1].
    phim : float
        Maximal packing fraction, in (0, 1].
    gamma : float
        gamma = kappa0 / R^2 (dimensionless, > 0).
    drho_kg_per_m3 : float
        RBC - plasma density difference drho, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity eta, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration g, m/s^2 (``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    numpy.ndarray
        dh/dt, m/s, shaped like ``phi`` (0-d for a scalar).

    Raises
    ------
    ParameterError
        ``phim``, ``gamma`` or a physical constant is out of range, or a ``phi`` is not finite or outside (0, 1].
    """
    pm = check_range("phim", phim, 0.0, 1.0, low_inclusive=False)
    scale = velocity_scale_m_per_s(
        check_range("gamma", gamma, 0.0, None, low_inclusive=False),
        drho_kg_per_m3=check_range("drho", drho_kg_per_m3, 0.0, None, low_inclusive=False, unit="kg/m^3"),
        viscosity_Pa_s=check_range("viscosity", viscosity_Pa_s, 0.0, None, low_inclusive=False, unit="Pa s"),
        g_m_per_s2=check_range("g", g_m_per_s2, 0.0, None, low_inclusive=False, unit="m/s^2"),
        r_rbc_m=check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m"))
    phi_arr = np.asarray(phi, dtype=float)
    if not np.all(np.isfinite(phi_arr)) or np.any(phi_arr <= 0.0) or np.any(phi_arr > 1.0):
        bad = phi_arr[~((phi_arr > 0.0) & (phi_arr <= 1.0))].flat[0]
        raise ParameterError("phi", float(bad), "must satisfy 0 < phi <= 1")
    moving = phi_arr < pm
    x = phi_arr[moving]
    shape = np.empty_like(x)
    if pm == 1.0:
        shape[:] = (1.0 - x) ** 2 / x
    else:
        shape[:] = (pm - x) ** 3 / (x * (1.0 - x))
    v = np.zeros_like(phi_arr)
    v[moving] = -scale * shape
    return v


# --- the solver of (S1)-(S2) ---------------------------------------------------------------------------------


def _dF_dw(w, phim):
    """F'(w) = 1/w + (2 - phim)/w^2 + (1 - phim)/w^3 = (w + 1)(w + (1 - phim))/w^3 > 0.

    The bracket is w + (1 - phim), not (w + 1) - phim: for w and 1 - phim both ~1e-6 the latter loses 5 digits.
    """
    return (w + 1.0) * (w + (1.0 - phim)) / (w * w * w)


def _D_early(d, w0, phim):
    """D = F(w0) - F(w0 - d) for d <= w0/2, as a sum of positive terms (no cancellation)."""
    w = w0 - d
    return (-np.log1p(-d / w0) + (2.0 - phim) * d / (w * w0)
            + (1.0 - phim) * d * (w0 + w) / (2.0 * w * w * w0 * w0))


def _D_late(y, y0, phim):
    """D = F(w0) - F(1/y) with y = 1/w >= 2 y0, y0 = 1/w0: log(y/y0) + (2-phim)(y-y0) + (1-phim)(y^2-y0^2)/2."""
    v = y - y0
    return np.log(y / y0) + (2.0 - phim) * v + 0.5 * (1.0 - phim) * v * (y + y0)


def _newton_early(tau, w0, phim):
    """Solve D(d) = tau for d in [0, w0/2]; D convex increasing, start >= root, so Newton decreases onto it.

    (A start below the root by rounding is harmless: the first step then lands above it, by convexity.)
    """
    d = np.minimum(tau / _dF_dw(w0, phim), 0.5 * w0)
    active = np.flatnonzero(d > 0.0)
    for _ in range(_MAX_NEWTON):
        if active.size == 0:
            break
        da = d[active]
        step = (_D_early(da, w0, phim) - tau[active]) / _dF_dw(w0 - da, phim)
        moving = np.abs(step) > 4.0 * _EPS * da
        d[active] = da - step
        active = active[moving]
    return d


def _newton_late(tau, w0, phim):
    """Solve D(y) = tau for y = 1/w >= 2/w0 by Newton in s = log y (D convex increasing in s).

    Start: the root of the quadratic part of D, (1-phim)/2 v^2 + b v = tau with v = y - y0 and
    b = (2 - phim) + (1 - phim) y0; dropping log(y/y0) >= 0 makes it an upper bound of the root.
    """
    y0 = 1.0 / w0
    b = (2.0 - phim) + (1.0 - phim) * y0
    v = 2.0 * tau / (b + np.sqrt(b * b + 2.0 * (1.0 - phim) * tau))
    s = np.log(y0 + v)
    active = np.arange(s.size)
    for _ in range(_MAX_NEWTON):
        if active.size == 0:
            break
        y = np.exp(s[active])
        slope = 1.0 + (2.0 - phim) * y + (1.0 - phim) * y * y
        step = (_D_late(y, y0, phim) - tau[active]) / slope
        moving = np.abs(step) > 4.0 * _EPS * np.maximum(1.0, np.abs(s[active]))
        s[active] = s[active] - step
        active = active[moving]
    return np.exp(-s)


@dataclass(frozen=True)
class CollapseState:
    """h(t), the plasma layer dh = h0 - h and the solver's variables at the requested times.

    ``w`` = h/h_inf - 1 (scaled distance to the asymptote), ``d`` = w0 - w = dh/h_inf, ``tau`` the reduced time
    phim^3 K (t - t0)/c (0 before t0).
    """

    height_m: np.ndarray
    plasma_layer_m: np.ndarray
    w: np.ndarray
    d: np.ndarray
    tau: np.ndarray


def _safeguarded(tau, params):
    """(w, d) at reduced times 0 < tau < _TAU_FULLY_PACKED by the two monotone Newton iterations above.

    The reference path: it needs no starting guess and converges for every double input; :func:`solve` uses it
    for any point that the fast path (below) cannot certify.
    """
    w0, phim = params.w0, params.phim
    w, d = np.empty_like(tau), np.empty_like(tau)
    early = tau <= float(_D_early(np.array(0.5 * w0), w0, phim))
    if np.any(early):
        d[early] = _newton_early(tau[early], w0, phim)
        w[early] = w0 - d[early]
    late = ~early
    if np.any(late):
        w[late] = _newton_late(tau[late], w0, phim)
        d[late] = w0 - w[late]
    return w, d


# --- the fast path: exact node pairs, Hermite guess, one certified Newton step --------------------------------
#
# Unknown E = w0/w - 1 = d/w >= 0 (so w = w0/(1 + E), d = w E, both without cancellation). With
# a = (2 - phim)/w0 and b = (1 - phim)/(2 w0^2) the equation D = tau of the module docstring reads
#
#     D(E) = log(1 + E) + (a + 2b) E + b E^2 = tau,      D'(E) = 1/(1 + E) + (a + 2b) + 2b E > 0.
#
# D is explicit in E, so exact node pairs (E_j, tau_j = D(E_j)) with exact slopes dE/dtau = 1/D'(E_j) (Darras
# Eq. 5 through the chain rule) cost no root finding. A cubic Hermite interpolant through them gives every
# point a starting guess E_g (relative error ~1e-9 at the node spacing below); one Newton step then gives
# E = E_g - delta, delta = (D(E_g) - tau)/D'(E_g). Since |D''|/D' <= 1/(1 + E), Newton's error bound gives
# |E - E*| / E* <= (1/2) (delta/E)^2 (1 + O(delta/E)): a step |delta| <= 1e-8 E certifies a truncation error
# below 5e-17, i.e. E (and h, dh) is the root to rounding. Points whose step is larger (or not finite) get a
# second step, then, if still uncertified, the safeguarded solver.

_NODE_SPACING = 0.02
"""Spacing of the nodes in log Q(E), Q = (1 + a + 2b) E + b E^2 (an upper bound of D, exactly invertible):
successive node times differ by a factor <= ~exp(0.02), where the Hermite guess is good to ~1e-9."""
_CERTIFIED_STEP = 1e-8
"""Largest relative Newton step accepted: the step after it would be below (1/2) 1e-16 relative."""
_MAX_NODES_PER_POINT = 4.0
"""Above this many nodes per point (a few points spread over hundreds of decades) the safeguarded path is
cheaper; so it is for fewer than _MIN_FAST points."""
_MIN_FAST = 8


def _root_scalar(tau, a, b):
    """E*(tau) for one reduced time, by Newton in s = log(1 + E) from an upper bound (D convex in s, so the
    iterates decrease monotonically onto the root); only used to bracket the node range."""
    s = tau / (1.0 + a + 2.0 * b)
    if a > 0.0:
        s = min(s, math.log1p(tau / a))
    if b > 0.0:
        s = min(s, 0.5 * math.log1p(tau / b))
    for _ in range(_MAX_NEWTON):
        e = math.expm1(s)
        step = (s + e * (a + b * (e + 2.0)) - tau) / (1.0 + (e + 1.0) * (a + 2.0 * b * (e + 1.0)))
        s -= step
        if abs(step) <= 4.0 * _EPS * s:
            break
    return math.expm1(s)


def _hermite_guess(tau, a, b):
    """Starting guesses E_g at sorted reduced times 0 < tau[0] <= ... from exact node pairs (see above).

    Returns None when the nodes would outnumber the points (then the safeguarded path is cheaper).
    """
    a2b = a + 2.0 * b
    c = 1.0 + a2b
    e_lo = _root_scalar(float(tau[0]), a, b) * (1.0 - 1e-6)
    e_hi = _root_scalar(float(tau[-1]), a, b) * (1.0 + 1e-6)
    q_lo, q_hi = c * e_lo + b * e_lo * e_lo, c * e_hi + b * e_hi * e_hi
    log_range = math.log(q_hi / q_lo)
    n_nodes = max(2, int(math.ceil(log_range / _NODE_SPACING)) + 1)
    if n_nodes > _MAX_NODES_PER_POINT * tau.size + 64:
        return None
    q = np.arange(n_nodes, dtype=float)
    q *= log_range / (n_nodes - 1)
    q += math.log(q_lo)
    np.exp(q, out=q)
    if b > 0.0:  # E_j = Q^-1(q_j) = q / (c/2 + sqrt(c^2/4 + b q))
        e = np.multiply(q, b)
        e += 0.25 * c * c
        np.sqrt(e, out=e)
        e += 0.5 * c
        np.divide(q, e, out=e)
    else:
        e = np.divide(q, c, out=q)
    e[0], e[-1] = min(e[0], e_lo), max(e[-1], e_hi)
    p = e + 1.0
    t_nodes = np.multiply(e, b)               # tau_j = D(E_j)
    t_nodes += a2b
    t_nodes *= e
    t_nodes += np.log1p(e)
    m = p * (2.0 * b)                          # m_j = dE/dtau = 1 / D'(E_j) = p / (1 + p (a + 2 b p))
    m += a
    m *= p
    m += 1.0
    np.divide(p, m, out=m)
    width = np.diff(t_nodes)
    slope = np.diff(e)
    slope /= width
    lo = np.subtract(m[:-1], slope)            # E = E_j + u (m_j + u (-c2 + u c3)), u = tau - tau_j
    hi = np.subtract(m[1:], slope, out=slope)
    c3 = lo + hi
    lo += lo
    lo += hi
    lo /= width                                # c2 = (2 (m_j - S) + (m_j+1 - S)) / width, S the chord slope
    width *= width
    c3 /= width
    cut = np.searchsorted(tau, t_nodes[1:-1], "left")
    counts = np.empty(n_nodes - 1, dtype=np.intp)
    if cut.size:
        counts[0] = cut[0]
        np.subtract(cut[1:], cut[:-1], out=counts[1:-1])
        counts[-1] = tau.size - cut[-1]
    else:
        counts[0] = tau.size
    table = np.empty((5, n_nodes - 1))       # one np.repeat for the five per-interval arrays
    table[0], table[1], table[2], table[3], table[4] = t_nodes[:-1], c3, lo, m[:-1], e[:-1]
    x_j, c3_j, c2_j, m_j, e_j = np.repeat(table, counts, axis=1)
    u = np.subtract(tau, x_j, out=x_j)
    guess = np.multiply(c3_j, u, out=c3_j)
    guess -= c2_j
    guess *= u
    guess += m_j
    guess *= u
    guess += e_j
    return guess


def _newton_step(e, tau, a, b, scratch=None):
    """One Newton step on D(E) = tau in place; returns (E, the relative step delta/E, 1 + E).

    ``scratch``: optional five arrays shaped like ``e`` for the temporaries (the last one returns 1 + E), so
    that a call on many points allocates nothing (see :func:`_moving`).
    """
    a2b = a + 2.0 * b
    work, be, slope, res, p = scratch if scratch is not None else (np.empty_like(e) for _ in range(5))
    np.log1p(e, out=work)
    np.multiply(e, b, out=be)
    np.add(be, a2b, out=slope)
    np.multiply(slope, e, out=res)
    res += work
    res -= tau                                 # D(E_g) - tau
    np.add(e, 1.0, out=p)
    np.divide(1.0, p, out=work)
    slope += be
    slope += work                              # D'(E_g)
    res /= slope
    e -= res
    p -= res
    np.divide(res, e, out=work)
    return e, work, p


def _moving(tau, params, h, dh, w, d, scratch=None):
    """h, dh, w, d (written in place) at sorted reduced times 0 < tau < _TAU_FULLY_PACKED.

    Fast certified path (Hermite guess + one Newton step), the safeguarded solver for whatever it cannot
    certify. h = h0 - dh while d <= w0/2 (never above h0), h = h_inf (1 + w) beyond (never below h_inf);
    d = w E while E <= 1, d = w0 - w beyond (no cancellation in either, both monotone). ``scratch``: optional
    four arrays like ``tau`` for the Newton step's temporaries (w serves as the fifth).
    """
    w0, phim = params.w0, params.phim
    h0, h_inf = params.h0_m, params.final_height_m
    a, b = (2.0 - phim) / w0, (1.0 - phim) / (2.0 * w0 * w0)
    guess = None
    with np.errstate(all="ignore"):  # overflow/NaN in a guess only fails its certificate
        if tau.size >= _MIN_FAST and math.isfinite(a) and math.isfinite(b) and a > 0.0:
            try:
                guess = _hermite_guess(tau, a, b)
            except (OverflowError, ValueError, ZeroDivisionError):
                guess = None
        if guess is not None:
            e, rel, p = _newton_step(guess, tau, a, b, None if scratch is None else (*scratch, w))
            worse = None
            if not max(-rel.min(), rel.max()) <= _CERTIFIED_STEP:  # also catches NaN
                bad = np.flatnonzero(~(np.abs(rel) <= _CERTIFIED_STEP))
                e_b, rel_b, p_b = _newton_step(e[bad], tau[bad], a, b)
                e[bad], p[bad] = e_b, p_b
                worse = bad[~(np.abs(rel_b) <= _CERTIFIED_STEP) | ~(e_b > 0.0)]
            if worse is not None and worse.size:
                w_safe, d_safe = _safeguarded(tau[worse], params)
                e[worse] = d_safe / np.maximum(w_safe, np.finfo(float).tiny)  # keeps e ordered for the splits
            np.divide(w0, p, out=w)
            k = int(np.searchsorted(e, 1.0, "right"))  # E <= 1  <=>  d <= w0/2
            np.multiply(w[:k], e[:k], out=d[:k])
            np.subtract(w0, w[k:], out=d[k:])
            if worse is not None and worse.size:
                w[worse], d[worse] = w_safe, d_safe
    if guess is None:
        w[:], d[:] = _safeguarded(tau, params)
        k = int(np.searchsorted(d, 0.5 * w0, "right"))
    np.multiply(d, h_inf, out=dh)
    np.subtract(h0, dh[:k], out=h[:k])
    np.multiply(w[k:], h_inf, out=h[k:])
    h[k:] += h_inf


# --- the tolerance-driven path: exact nodes, quintic Hermite interpolant, no per-point iteration --------------
#
# solve(t, params, rtol=...) does not find the root at every point: it evaluates a piecewise quintic Hermite
# interpolant in tau of
#
#     q = dh = K E/(1 + E)              on intervals whose left node has E < 1 (d < w0/2, early),
#     q = -(h - h_inf) = -K/(1 + E)     on the others (late),            K = h_inf w0 = h0 - h_inf,
#
# built from exact node data: E_j on a grid, tau_j = D(E_j) (Suppl. S1-S2 in the explicit direction, no root
# finding) and the exact derivatives q' = K r^2 E', q'' = K r^2 (E'' - 2 r E'^2), r = 1/(1 + E), with E' = 1/D'(E)
# (Eq. 5 through the chain rule) and E'' = -D''(E) E'^3, D'' = 2b - r^2. Both forms of q have the same
# derivatives and the same node differences y1 - y0 = K (E1 - E0) r0 r1 (computed so, without cancellation); only
# the constant term differs. Then early h = h0 - q, dh = q, late h = h_inf - q, dh = K + q; since dh <= h early
# and h - h_inf <= h, dh late, a relative error eps of q is at most eps in h and in dh.
#
# Error bound (a priori). Hermite interpolation with q, q', q'' at both ends of an interval of width Delta errs
# by q^(6)(xi) u^3 (u - Delta)^3 / 6!, at most |q^(6)| Delta^6 / 46080. On a power law q ~ tau^p that is
# |p (p-1) ... (p-5)| / 720 (Delta/(2 tau))^6 relative. The steepest power that occurs is p = -1 (h - h_inf ~ 1/tau
# late for phim = 1 and for dilute gels, where the linear term of D dominates), with factor 1; E ~ tau (early),
# h - h_inf ~ tau^(-1/2) (late, phim < 1) give 0 and 0.23, and the logarithmic regime of dilute gels
# (E ~ exp(tau)) gives (Delta/2)^6/720 at an absolute width Delta. The nodes are equispaced at s in log P(E),
# P = E (1 + beta E), beta = b/(a + 2b), which is exactly invertible and proportional to tau in all power regimes
# (and to exp(tau) in the logarithmic one), so Delta/tau ~ s there; s = 2 (rtol/2)^(1/6) puts the bound at rtol/2.
# The transitions between regimes are not covered by this argument; tests/test_collapse_fast.py measures the
# error against the exact path on dense grids over the whole extreme parameter matrix (``matrix_cases`` of
# tests/test_collapse.py) and against the 50-digit reference: worst 0.04 rtol in h and dh (0.2 rtol in q) for
# rtol = 1e-12 ... 1e-3.

_RTOL_LOWEST = 1e-12
"""Tightest tolerance of the interpolated path (s = 0.018): the coefficients c3..c5 lose ~(tau/Delta)^3 ~ 2e5 of
the ~16 digits of the node data, i.e. ~1e-11 relative on terms that are ~1e-5 of q (measured: 4e-14 overall)."""
_RTOL_HIGHEST = 1e-3
"""Coarsest tolerance (s = 0.56, about four nodes per decade of tau)."""
_TAU_INTERPOLATED = (1e-30, 1e30)
"""Reduced times for which the interpolant's coefficients (c_k ~ q / tau^k, k <= 5) stay normal doubles; the
test matrix (``matrix_cases`` of tests/test_collapse.py) spans tau ~ 1e-11 ... 1e11. Beyond, the exact path."""


# --- the compiled array code: one implementation of the tolerance path and of the reduced-time scan -----------
#
# The functions below are compiled by numba (nopython mode) and are the only implementation of what they do:
# there is no numpy mirror. Options: fastmath=False keeps IEEE semantics (no reassociation, no fused multiply-add
# contraction, no finite-math assumptions), so the operations round as written; error_model="numpy" makes a
# division by zero give inf/nan (then caught by the finiteness checks, which send the call to the exact path)
# instead of raising ZeroDivisionError. cache=True stores the machine code in __pycache__ next to this module,
# or, where that is read-only, in the user's cache directory (NUMBA_CACHE_DIR overrides both); where no cache
# directory is writable at all, the functions are compiled in memory on first use in every process (~2.5 s
# here) instead of being loaded from the cache (first call of a process ~0.3 s, most of it numba's one-time
# LLVM set-up). Any change of this file invalidates the cache (numba keys it on the source's content).

_JIT_OPTIONS = {"nopython": True, "fastmath": False, "error_model": "numpy", "nogil": True}


def _jit(fn):
    """numba.jit(fn) with the options above, cached on disk where a writable cache directory exists (used for
    the compiled parts of the solution of Darras et al., Suppl. Eqs. S1-S2, below)."""
    try:
        return numba.jit(cache=True, **_JIT_OPTIONS)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available for file ..." (nothing writable)
        return numba.jit(cache=False, **_JIT_OPTIONS)(fn)


@_jit
def _count_below(x, v, strict):
    """Number of leading elements of the non-decreasing ``x`` with x <= v (``strict``: x < v), by bisection.

    Parameters
    ----------
    x : ndarray of float64
        Non-decreasing values (reduced times of Darras et al., Suppl. Eq. S1).
    v : float
        Threshold.
    strict : bool
        Count x < v instead of x <= v.

    Returns
    -------
    int
        The count, i.e. ``np.searchsorted(x, v, "left" if strict else "right")``.
    """
    lo, hi = 0, x.size                                   # answer in [lo, hi]
    while lo < hi:
        mid = lo + (hi - lo) // 2
        if (x[mid] < v) if strict else (x[mid] <= v):
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit
def _reduced_times(t, t0, rate, tau_packed, tau):
    """Reduced times tau = (t - t0) rate of Darras et al., Suppl. Eq. S1 (rate = phim^3 K / c), with the
    sortedness check and the moving range that :func:`solve` needs, in one compiled pass.

    Parameters
    ----------
    t : ndarray of float64, 1-d, contiguous
        Times (s), in any order; NaN and inf allowed (they make the result "not in order").
    t0 : float
        Delay t0 (s) before the collapse.
    rate : float
        d tau / dt = phim^3 K / (phi0 h0) (1/s), :attr:`CollapseParameters.reduced_rate_per_s`.
    tau_packed : float
        Reduced time from which the gel counts as fully packed (_TAU_FULLY_PACKED).
    tau : ndarray of float64, like ``t``
        Output: tau_i = (t_i - t0) rate at every point (also when the result is not in order).

    Returns
    -------
    in_order : bool
        True if ``t`` is non-decreasing (no NaN) with finite first and last elements.
    i0 : int
        Number of points with tau <= 0 (before t0), 0 unless ``in_order``.
    i1 : int
        Number of points with tau < ``tau_packed`` (the moving ones are i0 .. i1 - 1), 0 unless ``in_order``.
    """
    n = t.size
    for i in range(n):
        tau[i] = (t[i] - t0) * rate
    if n == 0:
        return True, 0, 0
    if not (math.isfinite(t[0]) and math.isfinite(t[n - 1])):
        return False, 0, 0
    later, earlier = t[1:], t[:-1]                       # (slices: the loop vectorises, no early exit)
    in_order = True
    for i in range(later.size):
        in_order &= later[i] >= earlier[i]               # False also with a NaN
    if not in_order:
        return False, 0, 0
    return True, _count_below(tau, 0.0, False), _count_below(tau, tau_packed, True)


@_jit
def _horner(c0, c1, c2, c3, c4, c5, u):
    """q = c0 + c1 u + ... + c5 u^5 by Horner's rule: one interval's quintic of :func:`_interpolate` (the
    interpolant of Darras et al., Suppl. Eqs. S1-S2) at u = tau - tau_j.

    Parameters
    ----------
    c0, c1, c2, c3, c4, c5 : float
        The interval's coefficients.
    u : float
        Reduced time since the interval's left node.

    Returns
    -------
    float
        q (the plasma layer dh early, -(h - h_inf) late, in m).
    """
    return (((((c5 * u + c4) * u + c3) * u + c2) * u + c1) * u) + c0


@_jit
def _heights(tau, tau_late, h0, h_inf, w0, h, dh, w, d):
    """h, dh, w, d from the interpolated q (held in ``dh`` on entry) at every point: the two forms of q of
    :func:`_interpolate` (Darras et al., Suppl. Eqs. S1-S2; w = h/h_inf - 1, d = w0 - w).

    Early (tau < ``tau_late``): q = dh, so h = h0 - q, d = q/h_inf, w = w0 - d. Late: q = -(h - h_inf), so
    h = h_inf - q, dh = K + q, w = -q/h_inf, d = w0 - w, K = h_inf w0. Neither form cancels.

    Parameters
    ----------
    tau : ndarray of float64
        Reduced times.
    tau_late : float
        The left node time of the first late interval (-inf if all are late, inf if none is): a point is late
        if and only if its interval is, both for the forward walk and for the bisection of :func:`_interpolate`.
    h0, h_inf, w0 : float
        Initial height, fully packed height and w0 of the parameters.
    h, dh, w, d : ndarray of float64, like ``tau``
        Outputs; ``dh`` holds q on entry.
    """
    k_col = h_inf * w0
    inv_h_inf = 1.0 / h_inf
    for i in range(tau.size):                            # (selects only: the loop vectorises)
        q = dh[i]
        dd = q * inv_h_inf
        late = tau[i] >= tau_late
        h[i] = (h_inf if late else h0) - q
        dh[i] = q + k_col if late else q
        w[i] = -dd if late else w0 - dd
        d[i] = dd + w0 if late else dd


@_jit
def _interpolate(tau, sorted_input, m, log_lo, log_range, e_lo, e_hi, a, b, h0, h_inf, w0, h, dh, w, d):
    """h, dh, w, d at reduced times 0 < tau < 1e100 from the piecewise quintic Hermite interpolant of exact node
    pairs of Darras et al., Suppl. Eqs. S1-S2 (S3 for phim = 1), written in the variable E = w0/w - 1 as

        D(E) = log(1 + E) + (a + 2b) E + b E^2 = tau,   a = (2 - phim)/w0,  b = (1 - phim)/(2 w0^2).

    The nodes are E_j = P^-1(exp(log_lo + j log_range/(m - 1))), P(E) = E (1 + beta E), beta = b/(a + 2b), with
    E_0 = ``e_lo`` and E_{m-1} = ``e_hi`` exactly; tau_j = D(E_j) and the exact derivatives E' = 1/D'(E) (Eq. 5
    through the chain rule) and E'' = -D''(E) E'^3 need no root finding. On each interval the quintic in
    u = tau - tau_j matches q, q', q'' at both ends, where q = dh = K E/(1 + E) on intervals whose left node has
    E < 1 (early) and q = -(h - h_inf) = -K/(1 + E) on the others (late), K = h_inf w0 (derivation and error
    bound: the comment above _RTOL_LOWEST). The top coefficients are the standard quintic Hermite weights,

        (c3, c4 D, c5 D^2) = W ((y1 - y0)/D^3, y0'/D^2, y0''/D, y1'/D^2, y1''/D),
        W = [[10, -6, -1.5, -4, 0.5], [-15, 8, 1.5, 7, -1], [6, -3, -0.5, -3, 0.5]],

    D the interval width, y1 - y0 = K (E1 - E0) r0 r1 (r = 1/(1 + E); no cancellation), c1 = q', c2 = q''/2.
    Then, per point, the interval (walking forward on sorted input, bisection otherwise), the quintic by Horner
    (:func:`_horner`) and h, dh, w, d (:func:`_heights`).

    Parameters
    ----------
    tau : ndarray of float64, 1-d
        Reduced times, all in (0, 1e100); non-decreasing if ``sorted_input``.
    sorted_input : bool
        Whether ``tau`` is non-decreasing (then the points are located by one forward walk).
    m : int
        Number of nodes (>= 2).
    log_lo, log_range : float
        log P(E_0) and log P(E_{m-1}) - log P(E_0).
    e_lo, e_hi : float
        The end nodes E_0 < E_{m-1}; every root E*(tau) lies between them.
    a, b : float
        The coefficients of D above.
    h0, h_inf, w0 : float
        Initial height, fully packed height c/phim and w0 = phim/phi0 - 1.
    h, dh, w, d : ndarray of float64, like ``tau``
        Outputs: height (m), plasma layer (m), w = h/h_inf - 1 and d = w0 - w. Written in any case.

    Returns
    -------
    bool
        True on success; False if q is not finite somewhere (checked at every interval's first and last point
        on sorted input, at every point otherwise; the caller then uses the exact path).

    Raises
    ------
    MemoryError
        If the node table cannot be allocated.
    """
    n = tau.size
    alpha = a + 2.0 * b
    beta = b / alpha
    k_col = h_inf * w0
    step = log_range / (m - 1)
    two_b = 2.0 * b
    four_beta = 4.0 * beta
    e = np.empty(m)                                      # node arrays: E, r = 1/(1 + E), tau_j, q', q''
    r = np.empty(m)
    tn = np.empty(m)
    dq = np.empty(m)
    ddq = np.empty(m)
    coef = np.empty((6, m - 1))                          # c0 .. c5 per interval
    last = m - 2                                         # intervals 0 .. m - 2
    for j in range(1, m - 1):
        e[j] = math.exp(j * step + log_lo)
    if beta > 0.0:                                       # E = 2P / (1 + sqrt(1 + 4 beta P))
        for j in range(1, m - 1):
            e[j] = (e[j] + e[j]) / (math.sqrt(e[j] * four_beta + 1.0) + 1.0)
    e[0] = e_lo
    e[m - 1] = e_hi
    for j in range(m):
        ej = e[j]
        rj = 1.0 / (ej + 1.0)
        g = 1.0 / ((ej * two_b + alpha) + rj)            # E' = 1/D',  D' = r + a + 2b (1 + E)
        q1 = rj * rj
        q2 = q1 - two_b                                  # q'' = K r^2 (E'' - 2 r E'^2), E'' = (r^2 - 2b) E'^3
        q1 = q1 * g
        q1 = q1 * k_col                                  # q' = K r^2 E'
        q2 = q2 * g
        q2 = q2 - rj
        q2 = q2 - rj
        q2 = q2 * g
        q2 = q2 * q1
        r[j] = rj
        dq[j] = q1
        ddq[j] = q2
        tn[j] = (ej * b + alpha) * ej
    for j in range(m):
        tn[j] = tn[j] + math.log1p(e[j])                 # tau_j = D(E_j) = log(1 + E) + (a + 2b) E + b E^2
    js = m - 1                                           # first interval whose left node has E >= 1 (late)
    for j in range(m):
        if e[j] >= 1.0:
            js = j
            break
    for j in range(last + 1):
        s1 = 1.0 / (tn[j + 1] - tn[j])
        s0 = s1 * s1
        y = e[j + 1] - e[j]
        y = y * r[j]
        y = y * r[j + 1]
        y = y * s0
        y = y * s1
        y = y * k_col
        f1 = dq[j] * s0
        f2 = ddq[j] * s1
        f3 = dq[j + 1] * s0
        f4 = ddq[j + 1] * s1
        coef[3, j] = (((10.0 * y + -6.0 * f1) + -1.5 * f2) + -4.0 * f3) + 0.5 * f4
        coef[4, j] = ((((-15.0 * y + 8.0 * f1) + 1.5 * f2) + 7.0 * f3) + -1.0 * f4) * s1
        coef[5, j] = ((((6.0 * y + -3.0 * f1) + -0.5 * f2) + -3.0 * f3) + 0.5 * f4) * s0
        coef[1, j] = dq[j]
        coef[2, j] = ddq[j] * 0.5
        if j < js:                                       # c0 = q at the left node: K E r early, -K r late
            coef[0, j] = (e[j] * r[j]) * k_col
        else:
            coef[0, j] = r[j] * -k_col
    tau_late = -math.inf if js == 0 else (tn[js] if js <= last else math.inf)
    finite = True
    if sorted_input:                                     # interval by interval: walk forward to its end
        i = 0
        for j in range(last + 1):
            if i >= n:
                break
            end = n
            if j < last:                                 # points with tau < tau_{j+1} (all the rest in the last)
                end = i
                t_next = tn[j + 1]
                while end + 8 <= n and tau[end + 7] < t_next:    # eight at a time (tau is sorted), then one
                    end += 8
                while end < n and tau[end] < t_next:
                    end += 1
            if end > i:
                c0, c1, c2, c3, c4, c5 = coef[0, j], coef[1, j], coef[2, j], coef[3, j], coef[4, j], coef[5, j]
                tj = tn[j]
                t_int, q_int = tau[i:end], dh[i:end]     # (slices: the loop vectorises)
                for k in range(t_int.size):
                    q_int[k] = _horner(c0, c1, c2, c3, c4, c5, t_int[k] - tj)
                # a non-finite coefficient makes q non-finite at every point of its interval
                finite = finite and math.isfinite(q_int[0]) and math.isfinite(q_int[-1])
            i = end
    else:
        for i in range(n):                               # largest j <= last with tau_j <= tau (0 if none)
            x = tau[i]
            lo, length = 0, last + 1                     # invariant: tau_lo <= x (or lo = 0), answer in
            while length > 1:                            # [lo, lo + length)
                half = length // 2
                if x >= tn[lo + half]:
                    lo += half
                length -= half
            q = _horner(coef[0, lo], coef[1, lo], coef[2, lo], coef[3, lo], coef[4, lo], coef[5, lo], x - tn[lo])
            dh[i] = q
            finite = finite and math.isfinite(q)
    _heights(tau, tau_late, h0, h_inf, w0, h, dh, w, d)
    return finite


def _node_spacing(rtol):
    """Spacing s in log P of the nodes: the a priori bound (s/2)^6 of the steepest power law is rtol/2."""
    return 2.0 * (0.5 * rtol) ** (1.0 / 6.0)


def _interpolated(tau, params, rtol, h, dh, w, d, sorted_input=True, tau_range=None):
    """h, dh, w, d (in place) at reduced times 0 < tau < _TAU_FULLY_PACKED from the quintic Hermite interpolant
    of exact node pairs of Darras et al., Suppl. Eqs. S1-S2 (the comment above _RTOL_LOWEST; :func:`_interpolate`).

    Here only the node range and count are chosen; the work is the compiled :func:`_interpolate`.

    Parameters
    ----------
    tau : ndarray of float64, 1-d, contiguous
        Reduced times, non-decreasing unless ``sorted_input`` is False.
    params : CollapseParameters
        Checked parameters.
    rtol : float
        Tolerance in [_RTOL_LOWEST, _RTOL_HIGHEST]; sets the node spacing (:func:`_node_spacing`).
    h, dh, w, d : ndarray of float64, like ``tau``
        Outputs (height, plasma layer, w, d).
    sorted_input : bool, optional
        Whether ``tau`` is non-decreasing (walk) or not (bisection per point).
    tau_range : tuple of float, optional
        (min, max) of ``tau``; required when ``sorted_input`` is False.

    Returns
    -------
    bool
        False (and the caller uses the exact path) when the path does not apply: more nodes than
        _MAX_NODES_PER_POINT per point, reduced times outside _TAU_INTERPOLATED, or non-finite numbers.
    """
    w0, phim = params.w0, params.phim
    h0, h_inf = params.h0_m, params.final_height_m
    a, b = (2.0 - phim) / w0, (1.0 - phim) / (2.0 * w0 * w0)
    alpha = a + 2.0 * b
    if not (math.isfinite(alpha) and a > 0.0):
        return False
    beta = b / alpha
    t_lo, t_hi = (float(tau[0]), float(tau[-1])) if tau_range is None else tau_range
    if not _TAU_INTERPOLATED[0] <= t_lo <= t_hi <= _TAU_INTERPOLATED[1]:
        return False
    try:
        # node range: alpha E + b E^2 <= D(E) <= (1 + alpha) E + b E^2 and D(E) >= log(1 + E) bound the root
        c_up = 1.0 + alpha
        e_lo = 2.0 * t_lo / (c_up + math.sqrt(c_up * c_up + 4.0 * b * t_lo))
        if e_lo > 1e-3:                                  # the bound is loose beyond tiny E: take the root
            e_lo = _root_scalar(t_lo, a, b)
        e_hi = 2.0 * t_hi / (alpha + math.sqrt(alpha * alpha + 4.0 * b * t_hi))
        if t_hi < 700.0:
            e_hi = min(e_hi, math.expm1(t_hi))
        e_lo *= 1.0 - 1e-9
        e_hi *= 1.0 + 1e-9
        log_lo = math.log(e_lo * (1.0 + beta * e_lo))
        log_range = math.log(e_hi * (1.0 + beta * e_hi)) - log_lo
    except (OverflowError, ValueError, ZeroDivisionError):
        return False
    m = int(math.ceil(log_range / _node_spacing(rtol))) + 2
    if m > _MAX_NODES_PER_POINT * tau.size + 64:
        return False
    return bool(_interpolate(tau, sorted_input, m, log_lo, log_range, e_lo, e_hi, a, b, h0, h_inf, w0,
                             h, dh, w, d))


def _interpolated_unsorted(tau, params, rtol, h, dh, w, d):
    """h, dh, w, d (in place) at unsorted reduced times ``tau`` (of finite times) by the bisection mode of
    :func:`_interpolate`, without sorting; False when the interpolated path does not apply (the caller then sorts
    and takes the usual route; ``tau`` and the outputs are then left as they were).

    Same values as the sorted route, bit for bit: the same reduced times, the same node range (the extreme
    moving reduced times) and, per point, the same interval (largest tau_j <= tau). Before t0 tau is set to 0
    and h = h0; beyond _TAU_FULLY_PACKED h = h_inf (Darras et al., Suppl. Eq. S1 with tau -> infinity).
    """
    still = tau <= 0.0
    packed = tau >= _TAU_FULLY_PACKED
    moving = np.flatnonzero(~(still | packed))
    if moving.size < _MIN_FAST:
        return False
    tau_m = tau[moving]
    parts = np.empty((4, moving.size))
    if not _interpolated(tau_m, params, rtol, *parts, sorted_input=False,
                         tau_range=(float(tau_m.min()), float(tau_m.max()))):
        return False
    tau[still] = 0.0
    h[still], dh[still], w[still], d[still] = params.h0_m, 0.0, params.w0, 0.0
    h_inf = params.final_height_m
    h[packed], dh[packed], w[packed], d[packed] = h_inf, h_inf * params.w0, 0.0, params.w0
    for row, part in zip((h, dh, w, d), parts):
        row[moving] = part
    return True


def solve(t_s, params: CollapseParameters, rtol=None) -> CollapseState:
    """Evaluate the closed-form inverse of Darras et al. (Suppl. Eqs. S1-S4, the solution of Eq. 5) at times
    ``t_s`` for checked ``params``.

    h = h0 and dh = 0 up to t0; then h = h_inf (1 + w), dh = h_inf d from the root of D = tau (see
    :func:`_moving`), and beyond tau = 1e100 the fully packed h_inf. Times may come in any order and shape;
    sorted 1-d input avoids one sort.

    Parameters
    ----------
    t_s : array_like of float
        Times (s) since the tube was filled; any shape, any order, finite.
    params : CollapseParameters
        Checked parameters (:func:`validate_parameters`).
    rtol : float or None, optional
        None (default): h and dh are the root to rounding (certified Newton step from a Hermite guess, the
        safeguarded monotone Newton iterations where uncertified). A float in [1e-12, 1e-3]: h and dh to
        relative error <= rtol from the quintic interpolant of exact node pairs (:func:`_interpolate`, compiled,
        no iteration per point; unsorted times are located by bisection instead of being sorted), faster on
        many points; w and d then carry the error of q/h_inf (up to rtol relative, in d early and in w late; the
        other of the two is its complement to w0). Where that path does not apply (fewer than 8 moving points,
        more nodes than points, reduced times beyond 1e30), the exact one is used.

    Returns
    -------
    CollapseState
        Height h (m), plasma layer dh = h0 - h (m), w, d and the reduced time tau, each shaped like ``t_s``.

    Raises
    ------
    ParameterError
        If a time is not finite, or ``rtol`` is not a number in [1e-12, 1e-3].
    """
    if rtol is not None:
        rtol = check_range("rtol", rtol, _RTOL_LOWEST, _RTOL_HIGHEST)
    t = np.asarray(t_s, dtype=float)
    shape = t.shape
    t = np.ascontiguousarray(t.ravel())
    order = None
    w0, h0, h_inf = params.w0, params.h0_m, params.final_height_m
    # One block for the five results and four rows of scratch for the Newton step. With separate arrays and
    # per-operation temporaries, the 0.94 MB in use at the peak of a 10^4-point call exceeded glibc's heap trim
    # threshold (twice the largest block freed so far, 2 x 0.4 MB), so every call gave the memory back to the
    # system and page-faulted it in again: 163 minor faults per call, ~40 % of its time in a fresh process.
    # Now the largest block is 0.72 MB and the peak 1.26 MB: < 2 faults per call (measured with getrusage).
    out = np.empty((9, t.size))
    h, dh, w, d, tau = out[:5]
    in_order, i0, i1 = _reduced_times(t, params.t0_s, params.reduced_rate_per_s, _TAU_FULLY_PACKED, tau)
    if not in_order:                                     # (also with any NaN)
        t = _as_times(t)
        if rtol is not None and t.size >= _MIN_FAST and _interpolated_unsorted(tau, params, rtol, h, dh, w, d):
            return CollapseState(*(x.reshape(shape) for x in (h, dh, w, d, tau)))
        order = np.argsort(t, kind="stable")
        t = t[order]
        in_order, i0, i1 = _reduced_times(t, params.t0_s, params.reduced_rate_per_s, _TAU_FULLY_PACKED, tau)
    if i0:
        tau[:i0] = 0.0
        h[:i0], dh[:i0], w[:i0], d[:i0] = h0, 0.0, w0, 0.0
    if i1 < t.size:
        h[i1:], dh[i1:], w[i1:], d[i1:] = h_inf, h_inf * w0, 0.0, w0
    if i1 > i0:
        moving = (tau[i0:i1], params, h[i0:i1], dh[i0:i1], w[i0:i1], d[i0:i1])
        if (rtol is None or i1 - i0 < _MIN_FAST
                or not _interpolated(moving[0], params, rtol, *moving[2:])):
            _moving(*moving, scratch=out[5:, i0:i1])
    if order is not None:
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        h, dh, w, d, tau = h[inverse], dh[inverse], w[inverse], d[inverse], tau[inverse]
    return CollapseState(h.reshape(shape), dh.reshape(shape), w.reshape(shape), d.reshape(shape),
                         tau.reshape(shape))


def height_m(t_s, *, phi0, phim, gamma, t0_s, h0_m, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2,
             r_rbc_m) -> np.ndarray:
    """Height h(t) (m) of the gel interface: h0 for t < t0, then the inverse of Suppl. Eq. S1-S2 (S3 if phim = 1).

    Relative error <= 1e-10 against a 60-digit reference over phi0 in [1e-3, phim - 1e-6], phim in [0.5, 1],
    gamma in [1e-4, 1e4] and t - t0 in [1 ms, 1e8 s] (tests/test_collapse.py); h is non-increasing and never
    below h_inf = phi0 h0 / phim.

    Parameters
    ----------
    t_s : array_like of float
        Times since the tube was filled, s; any shape and order, finite.
    phi0 : float
        Initial hematocrit.
    phim : float
        Maximal packing fraction.
    gamma : float
        gamma = kappa0 / R^2 (dimensionless).
    t0_s : float
        Delay before the collapse, s.
    h0_m : float
        Initial height h0 of the suspension, m (the paper's: ``PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference drho, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity eta, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration g, m/s^2 (``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    numpy.ndarray
        h, m, shaped like ``t_s``.

    Raises
    ------
    ParameterError
        A parameter is out of range (:func:`validate_parameters`) or a time is not finite.
    """
    params = validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0_s, h0_m=h0_m,
                                 drho_kg_per_m3=drho_kg_per_m3, viscosity_Pa_s=viscosity_Pa_s,
                                 g_m_per_s2=g_m_per_s2, r_rbc_m=r_rbc_m)
    return solve(t_s, params).height_m


def plasma_layer_m(t_s, *, phi0, phim, gamma, t0_s, h0_m, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2,
                   r_rbc_m) -> np.ndarray:
    """Plasma layer dh(t) = h0 - h(t) (m), computed directly (not as a difference).

    So it keeps its relative precision (<= 1e-8 against the reference) when tiny: just after t0 or for phi0 next to
    phim. At one hour it is the ESR reading (Westergren-like, in m).

    Parameters
    ----------
    t_s : array_like of float
        Times since the tube was filled, s; any shape and order, finite.
    phi0 : float
        Initial hematocrit.
    phim : float
        Maximal packing fraction.
    gamma : float
        gamma = kappa0 / R^2 (dimensionless).
    t0_s : float
        Delay before the collapse, s.
    h0_m : float
        Initial height h0 of the suspension, m (the paper's: ``PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference drho, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity eta, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration g, m/s^2 (``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    numpy.ndarray
        dh, m, shaped like ``t_s``.

    Raises
    ------
    ParameterError
        A parameter is out of range (:func:`validate_parameters`) or a time is not finite.
    """
    params = validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0_s, h0_m=h0_m,
                                 drho_kg_per_m3=drho_kg_per_m3, viscosity_Pa_s=viscosity_Pa_s,
                                 g_m_per_s2=g_m_per_s2, r_rbc_m=r_rbc_m)
    return solve(t_s, params).plasma_layer_m


def final_height_m(*, phi0, phim, h0_m) -> float:
    """h_inf = phi0 h0 / phim: where the interface ends (volume conservation h phi = phi0 h0 at phi = phim).

    Parameters
    ----------
    phi0 : float
        Initial hematocrit.
    phim : float
        Maximal packing fraction.
    h0_m : float
        Initial height h0, m (the paper's: ``PAPER_H0_M``).

    Returns
    -------
    float
        h_inf, m.

    Raises
    ------
    ParameterError
        ``phim`` is not in (0, 1], ``phi0`` not in (0, phim), or ``h0_m`` not > 0.
    """
    phi0_f, phim_f = _check_fractions(phi0, phim)
    return phi0_f * check_range("h0", h0_m, 0.0, None, low_inclusive=False, unit="m") / phim_f


# --- the curve as a workflow artifact -----------------------------------------------------------------------


@dataclass
class CollapseCurve(Artifact):
    """The collapse model's h(t) for one initial hematocrit, ``collapse/curves/phi0~P.json`` (one dataclass per
    artifact, :mod:`rbcsed.core.artifact`; written by ``rbcsed collapse curve --json``): the model's parameters
    (the fields of :class:`CollapseParameters`, SI units), the times ``t_s`` (s since filling), the heights ``h_m``
    and the plasma layer ``dh_m`` = h0 - h (m), one per time (Darras et al., Suppl. Eqs. S1-S4)."""

    SCHEMA = "collapse_curve.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "collapse curve"

    phi0: float
    phim: float
    gamma: float
    t0_s: float
    h0_m: float
    drho_kg_per_m3: float
    viscosity_Pa_s: float
    g_m_per_s2: float
    r_rbc_m: float
    t_s: list[float]
    h_m: list[float]
    dh_m: list[float]

    @classmethod
    def validate(cls, data, *, source="JSON document") -> None:
        """The schema's checks (:meth:`rbcsed.core.artifact.Artifact.validate`), then one height and one plasma
        layer per time.

        Parameters
        ----------
        data : Any
            A parsed JSON document.
        source : str or Path
            The file (or stream) it came from, named in the error.

        Raises
        ------
        rbcsed.core.inputs.InputError
            If the document breaks the schema, or ``h_m`` or ``dh_m`` does not hold as many values as ``t_s``.
        """
        from rbcsed.core.inputs import InputError

        super().validate(data, source=source)
        for key in ("h_m", "dh_m"):
            if len(data[key]) != len(data["t_s"]):
                raise InputError(source, f"key {key}", f"holds {len(data[key])} values for {len(data['t_s'])} times "
                                                     f"in t_s (one per time)")


def collapse_curve(t_s, params: CollapseParameters) -> CollapseCurve:
    """The curve artifact of checked ``params`` at times ``t_s``: h and dh from :func:`solve` (to rounding).

    Parameters
    ----------
    t_s : array_like of float
        Times since the tube was filled, s (>= 0 for a valid artifact), in the order the curve lists them.
    params : CollapseParameters
        Checked parameters (:func:`validate_parameters`).

    Returns
    -------
    CollapseCurve
        The parameters with ``t_s``, ``h_m`` and ``dh_m`` as lists of floats.

    Raises
    ------
    ParameterError
        If a time is not finite.
    """
    t = np.asarray(t_s, dtype=float).ravel()
    state = solve(t, params)
    return CollapseCurve(**{f.name: getattr(params, f.name) for f in fields(params)}, t_s=t.tolist(),
                         h_m=state.height_m.tolist(), dh_m=state.plasma_layer_m.tolist())
