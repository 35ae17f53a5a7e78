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
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rbcsed.core import units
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
    difference, ``eta_Pa_s`` plasma viscosity, ``g_m_per_s2`` gravity, ``r_rbc_m`` RBC disk radius.
    """

    phi0: float
    phim: float
    gamma: float
    t0_s: float = 0.0
    h0_m: float = units.PAPER_H0_M
    drho_kg_per_m3: float = units.PAPER_DRHO_KG_PER_M3
    eta_Pa_s: float = units.PAPER_ETA_PA_S
    g_m_per_s2: float = units.PAPER_G_M_PER_S2
    r_rbc_m: float = units.PAPER_R_RBC_M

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
        return velocity_scale_m_per_s(self.gamma, drho_kg_per_m3=self.drho_kg_per_m3, eta_Pa_s=self.eta_Pa_s,
                                      g_m_per_s2=self.g_m_per_s2, r_rbc_m=self.r_rbc_m)

    @property
    def reduced_rate_per_s(self) -> float:
        """d tau / dt = phim^3 K / (phi0 h0) = G phim^3 / gamma (Suppl. Eqs. S1, S4)."""
        return self.phim ** 3 * self.velocity_scale_m_per_s / self.cell_column_m


def validate_parameters(*, phi0, phim, gamma, t0_s=0.0, h0_m=units.PAPER_H0_M,
                        drho_kg_per_m3=units.PAPER_DRHO_KG_PER_M3, eta_Pa_s=units.PAPER_ETA_PA_S,
                        g_m_per_s2=units.PAPER_G_M_PER_S2, r_rbc_m=units.PAPER_R_RBC_M) -> CollapseParameters:
    """Check every parameter of the model and return them as :class:`CollapseParameters`.

    Raises :class:`ParameterError` naming the parameter, its value and the allowed range: 0 < phim <= 1,
    0 < phi0 < phim, gamma > 0, t0 >= 0, and h0, drho, eta, g, r_rbc > 0, all finite.
    """
    phim_f = check_range("phim", phim, 0.0, 1.0, low_inclusive=False)
    phi0_f = as_float("phi0", phi0)
    if not 0.0 < phi0_f < phim_f:
        raise ParameterError("phi0", phi0, f"must satisfy 0 < phi0 < phim = {phim_f:g}")
    return CollapseParameters(
        phi0=phi0_f,
        phim=phim_f,
        gamma=check_range("gamma", gamma, 0.0, None, low_inclusive=False),
        t0_s=check_range("t0", t0_s, 0.0, None, unit="s"),
        h0_m=check_range("h0", h0_m, 0.0, None, low_inclusive=False, unit="m"),
        drho_kg_per_m3=check_range("drho", drho_kg_per_m3, 0.0, None, low_inclusive=False, unit="kg/m^3"),
        eta_Pa_s=check_range("eta", eta_Pa_s, 0.0, None, low_inclusive=False, unit="Pa s"),
        g_m_per_s2=check_range("g", g_m_per_s2, 0.0, None, low_inclusive=False, unit="m/s^2"),
        r_rbc_m=check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m"),
    )


def _as_times(t_s) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if not np.all(np.isfinite(t)):
        bad = t[~np.isfinite(t)].flat[0]
        raise ParameterError("t", float(bad), "times must be finite real numbers (s)")
    return t


# --- prefactors and the Carman-Kozeny mapping ---------------------------------------------------------------


def velocity_scale_m_per_s(gamma, *, drho_kg_per_m3=units.PAPER_DRHO_KG_PER_M3, eta_Pa_s=units.PAPER_ETA_PA_S,
                           g_m_per_s2=units.PAPER_G_M_PER_S2, r_rbc_m=units.PAPER_R_RBC_M):
    """K = drho g r_rbc^2 / (gamma eta), the velocity prefactor of Darras Eq. 5 with a^2/kappa0 = r_rbc^2/gamma."""
    return drho_kg_per_m3 * g_m_per_s2 * r_rbc_m ** 2 / (gamma * eta_Pa_s)


def gamma_from_a2_over_kappa0(a2_over_kappa0_m2, r_rbc_m=units.PAPER_R_RBC_M):
    """gamma = r_rbc^2 / (a^2/kappa0) from a Carman-Kozeny prefactor.

    Darras Eq. 4 writes the permeability k = (a^2/kappa0) (phim - phi)^3 / phi^2; the Supplement sets a = R r_rbc
    and gamma = kappa0 / R^2, hence a^2 / kappa0 = r_rbc^2 / gamma. ``a2_over_kappa0_m2`` is in m^2.
    """
    a2 = check_range("a2_over_kappa0", a2_over_kappa0_m2, 0.0, None, low_inclusive=False, unit="m^2")
    r = check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m")
    return r * r / a2


def a2_over_kappa0_from_gamma(gamma, r_rbc_m=units.PAPER_R_RBC_M):
    """a^2/kappa0 = r_rbc^2 / gamma (m^2), the inverse of :func:`gamma_from_a2_over_kappa0` (Darras Eq. 4, Suppl.)."""
    gm = check_range("gamma", gamma, 0.0, None, low_inclusive=False)
    r = check_range("r_rbc", r_rbc_m, 0.0, None, low_inclusive=False, unit="m")
    return r * r / gm


# --- the master curve (Eq. 5 as a function of phi) ----------------------------------------------------------


def interface_velocity_m_per_s(phi, *, phim, gamma, drho_kg_per_m3=units.PAPER_DRHO_KG_PER_M3,
                               eta_Pa_s=units.PAPER_ETA_PA_S, g_m_per_s2=units.PAPER_G_M_PER_S2,
                               r_rbc_m=units.PAPER_R_RBC_M) -> np.ndarray:
    """dh/dt (<= 0, m/s) of the gel interface at volume fraction phi: Darras Eq. 5, the master curve of Fig. 3a.

        dh/dt = -K (phim - phi)^3 / (phi (1 - phi)),   K = drho g r_rbc^2 / (gamma eta).

    For phi >= phim the gel is fully packed and does not move (0). For phim = 1 the factor is evaluated as
    (1 - phi)^2 / phi, which removes the removable 0/0 at phi = 1. ``phi`` must lie in (0, 1].
    """
    pm = check_range("phim", phim, 0.0, 1.0, low_inclusive=False)
    scale = velocity_scale_m_per_s(
        check_range("gamma", gamma, 0.0, None, low_inclusive=False),
        drho_kg_per_m3=check_range("drho", drho_kg_per_m3, 0.0, None, low_inclusive=False, unit="kg/m^3"),
        eta_Pa_s=check_range("eta", eta_Pa_s, 0.0, None, low_inclusive=False, unit="Pa s"),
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
# error against the exact path on dense grids over the whole extreme matrix of issue 2 and against the 50-digit
# reference: worst 0.04 rtol in h and dh (0.2 rtol in q) for rtol = 1e-12 ... 1e-3.

_RTOL_LOWEST = 1e-12
"""Tightest tolerance of the interpolated path (s = 0.018): the coefficients c3..c5 lose ~(tau/Delta)^3 ~ 2e5 of
the ~16 digits of the node data, i.e. ~1e-11 relative on terms that are ~1e-5 of q (measured: 4e-14 overall)."""
_RTOL_HIGHEST = 1e-3
"""Coarsest tolerance (s = 0.56, about four nodes per decade of tau)."""
_TAU_INTERPOLATED = (1e-30, 1e30)
"""Reduced times for which the interpolant's coefficients (c_k ~ q / tau^k, k <= 5) stay normal doubles; the
issue's matrix spans tau ~ 1e-11 ... 1e11. Beyond, the exact path."""
_HERMITE_WEIGHTS = np.array([[10.0, -6.0, -1.5, -4.0, 0.5], [-15.0, 8.0, 1.5, 7.0, -1.0],
                             [6.0, -3.0, -0.5, -3.0, 0.5]])
"""(c3, c4 D, c5 D^2) = _HERMITE_WEIGHTS @ ((y1 - y0)/D^3, y0'/D^2, y0''/D, y1'/D^2, y1''/D): the top coefficients
of the quintic Hermite interpolant y0 + y0' u + y0'' u^2/2 + c3 u^3 + c4 u^4 + c5 u^5 on [0, D] that matches y, y',
y'' at both ends (the standard quintic Hermite basis, e.g. c3 = 10 (y1 - y0) - 6 y0' - 4 y1' - 1.5 y0'' + 0.5 y1''
for D = 1)."""
_HALF_K = np.array([[1.0], [0.5]])


# The compiled kernel (src/rbcsed/collapse_kernel.c, built by `make kernel`, part of `make setup`) does the work
# of the numpy code of _interpolated below, operation for operation: the node table (array by array, so that the
# compiler vectorises it), then one fused loop per point: the interval (walking forward on sorted input, binary
# search otherwise), the quintic and h, dh, w, d. A second function computes tau with the sortedness check and
# i0, i1 of solve() in one pass. The numpy code stays the reference and the fallback when the library is absent
# or stale (a package imported without `make setup`); kernel_active() says which one solve() uses. The two agree
# to <= 1.6e-15 relative for rtol <= 1e-6, 2.9e-15 at rtol = 1e-3 (tests/test_collapse_fast.py). Measured under
# load on the benchmark's 10^4 points (paper case, rtol = 1e-10): solve ~45 us compiled against ~160 us numpy.

KERNEL_VERSION = 2
"""ABI version the loader expects from rbcsed_collapse_kernel_version() (bumped with every change of the C
interface); a library older than its source file is not used either."""


def kernel_path() -> Path:
    """build/rbcsed_collapse_kernel.so of the source checkout (editable install); ``RBCSED_COLLAPSE_KERNEL``
    overrides."""
    env = os.environ.get("RBCSED_COLLAPSE_KERNEL")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "build" / "rbcsed_collapse_kernel.so"


def _load_kernel():
    """The kernel's two functions (interpolation, reduced times) through ctypes, or None if the library is
    missing, older than its source, unloadable or of another ABI version."""
    path, source = kernel_path(), Path(__file__).resolve().parents[1] / "collapse_kernel.c"
    try:
        if source.exists() and path.stat().st_mtime < source.stat().st_mtime:
            return None                                  # stale: `make setup` rebuilds it
        lib = ctypes.CDLL(str(path))
        if lib.rbcsed_collapse_kernel_version() != KERNEL_VERSION:
            return None
        fn, scan = lib.rbcsed_collapse_interpolate, lib.rbcsed_collapse_reduced_times
    except (OSError, AttributeError):
        return None
    dbl, ptr, long_ = ctypes.c_double, ctypes.c_void_p, ctypes.c_long
    fn.argtypes = [long_, ptr, ctypes.c_int, long_, dbl, dbl, dbl, dbl, dbl, dbl, dbl, dbl, dbl, ptr, ptr, ptr, ptr]
    fn.restype = ctypes.c_int
    scan.argtypes = [long_, ptr, dbl, dbl, dbl, ptr, ptr]
    scan.restype = ctypes.c_int
    return fn, scan


_KERNEL, _SCAN = _load_kernel() or (None, None)
use_kernel = _KERNEL is not None
"""Module-level switch: True (the default when the library loaded) makes solve(..., rtol=...) use the compiled
kernel; set it False to force the numpy reference (the tests compare the two)."""


def kernel_active() -> bool:
    """True if solve(..., rtol=...) runs the compiled kernel, False if it runs the numpy reference path."""
    return use_kernel and _KERNEL is not None


def _node_spacing(rtol):
    """Spacing s in log P of the nodes: the a priori bound (s/2)^6 of the steepest power law is rtol/2."""
    return 2.0 * (0.5 * rtol) ** (1.0 / 6.0)


def _interpolated(tau, params, rtol, h, dh, w, d, sorted_input=True, tau_range=None, pointers=None):
    """h, dh, w, d (in place) at sorted 0 < tau < _TAU_FULLY_PACKED from the quintic Hermite interpolant above.

    With the compiled kernel active, ``tau`` may also be unsorted (``sorted_input=False``; then ``tau_range`` =
    (min, max) of tau); all arrays must be contiguous doubles, and ``pointers`` (optional) are their addresses
    (tau, h, dh, w, d), which the caller may know more cheaply than ``x.ctypes.data`` (~1 us each).

    Returns False (and the caller uses the exact path) when the path does not apply: more nodes than
    _MAX_NODES_PER_POINT per point, reduced times outside _TAU_INTERPOLATED, or non-finite numbers.
    """
    w0, phim = params.w0, params.phim
    h0, h_inf = params.h0_m, params.final_height_m
    a, b = (2.0 - phim) / w0, (1.0 - phim) / (2.0 * w0 * w0)
    alpha = a + 2.0 * b
    if not (math.isfinite(alpha) and a > 0.0):
        return False
    beta = b / alpha
    k_col = h_inf * w0                                   # h0 - h_inf, without the cancellation of the difference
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
    n = tau.size
    if m > _MAX_NODES_PER_POINT * n + 64:
        return False
    if use_kernel and _KERNEL is not None:
        if pointers is None:
            pointers = tuple(x.ctypes.data for x in (tau, h, dh, w, d))
        p_tau, p_h, p_dh, p_w, p_d = pointers
        status = _KERNEL(n, p_tau, int(sorted_input), m, log_lo, log_range, e_lo, e_hi, a, b, h0, h_inf, w0,
                         p_h, p_dh, p_w, p_d)
        if status == 2:
            raise MemoryError("collapse kernel: no memory for the node table")
        return status == 0
    if not sorted_input:
        raise ValueError("the numpy interpolated path needs sorted reduced times")
    with np.errstate(all="ignore"):
        e = np.arange(m, dtype=float)                    # E_j = P^-1(P_j), P_j geometric, P = E (1 + beta E)
        e *= log_range / (m - 1)
        e += log_lo
        np.exp(e, out=e)
        if beta > 0.0:                                   # E = 2P / (1 + sqrt(1 + 4 beta P))
            s = np.multiply(e, 4.0 * beta)
            s += 1.0
            np.sqrt(s, out=s)
            s += 1.0
            e += e
            e /= s
        e[0], e[-1] = e_lo, e_hi
        r = np.add(e, 1.0)
        np.divide(1.0, r, out=r)                         # r = 1/(1 + E)
        t_nodes = np.multiply(e, b)                      # tau_j = D(E_j) = log(1 + E) + (a + 2b) E + b E^2
        t_nodes += alpha
        t_nodes *= e
        t_nodes += np.log1p(e)
        g = np.multiply(e, 2.0 * b)                      # E' = 1/D',  D' = r + a + 2b (1 + E)
        g += alpha
        g += r
        np.divide(1.0, g, out=g)
        slopes = np.empty((2, m))                        # q' and q'' at the nodes (early form q = K E r)
        dq, ddq = slopes
        np.multiply(r, r, out=dq)
        np.subtract(dq, 2.0 * b, out=ddq)               # q'' = K r^2 (E'' - 2 r E'^2), E'' = (r^2 - 2b) E'^3
        dq *= g
        dq *= k_col                                      # q' = K r^2 E'
        ddq *= g
        ddq -= r
        ddq -= r
        ddq *= g
        ddq *= dq
        scale = np.empty((2, m - 1))                     # 1/D^2, 1/D for the interval widths D
        np.subtract(t_nodes[1:], t_nodes[:-1], out=scale[1])
        np.divide(1.0, scale[1], out=scale[1])
        np.multiply(scale[1], scale[1], out=scale[0])
        feat = np.empty((5, m - 1))                      # (y1 - y0)/D^3, q0'/D^2, q0''/D, q1'/D^2, q1''/D
        y = feat[0]
        np.subtract(e[1:], e[:-1], out=y)                # y1 - y0 = K (E1 - E0) r0 r1, no cancellation
        y *= r[:-1]
        y *= r[1:]
        y *= scale[0]
        y *= scale[1]
        y *= k_col
        np.multiply(slopes[:, :-1], scale, out=feat[1:3])
        np.multiply(slopes[:, 1:], scale, out=feat[3:5])
        table = np.empty((7, m - 1))                     # rows c0 .. c5 in powers of u = tau - tau_j, and tau_j
        np.matmul(_HERMITE_WEIGHTS, feat, out=table[3:6])
        table[4] *= scale[1]
        table[5] *= scale[0]
        np.multiply(slopes[:, :-1], _HALF_K, out=table[1:3])
        table[6] = t_nodes[:-1]
        js = min(int(np.searchsorted(e, 1.0, "left")), m - 1)   # intervals >= js late: q = -(h - h_inf) = -K r
        np.multiply(e[:js], r[:js], out=table[0, :js])
        table[0, :js] *= k_col
        np.multiply(r[js:-1], -k_col, out=table[0, js:])
        cut = np.searchsorted(tau, t_nodes, "left")
        cut[0], cut[-1] = 0, n
        counts = np.subtract(cut[1:], cut[:-1])
        coef = np.repeat(table, counts, axis=1)
        u = np.subtract(tau, coef[6], out=coef[6])
        q = dh
        np.multiply(coef[5], u, out=q)
        for i in (4, 3, 2, 1):
            q += coef[i]
            q *= u
        q += coef[0]
    if not (math.isfinite(q[0]) and math.isfinite(q[-1])):
        return False
    k = int(cut[js])                                     # points of the late intervals start here
    np.subtract(h0, q[:k], out=h[:k])                    # early: h = h0 - q, dh = q, d = q/h_inf, w = w0 - d
    np.subtract(h_inf, q[k:], out=h[k:])                 # late: h = h_inf - q, w = -q/h_inf, d = w0 - w
    np.multiply(q, 1.0 / h_inf, out=d)
    np.subtract(w0, d, out=w)
    np.negative(d[k:], out=w[k:])
    d[k:] += w0
    q[k:] += k_col
    return True


def _interpolated_unsorted(t, params, rtol):
    """(h, dh, w, d, tau) at unsorted finite times ``t`` by the compiled kernel's binary-search mode, without
    sorting; None when the interpolated path does not apply (the caller then sorts and takes the usual route).

    Same values as the sorted route, bit for bit: the same reduced times, the same node range (the extreme
    moving reduced times) and, per point, the same interval (largest tau_j <= tau).
    """
    out = np.empty((5, t.size))
    h, dh, w, d, tau = out
    np.subtract(t, params.t0_s, out=tau)
    tau *= params.reduced_rate_per_s
    still = tau <= 0.0
    packed = tau >= _TAU_FULLY_PACKED
    moving = np.flatnonzero(~(still | packed))
    if moving.size < _MIN_FAST:
        return None
    tau_m = tau[moving]
    parts = np.empty((4, moving.size))
    if not _interpolated(tau_m, params, rtol, *parts, sorted_input=False,
                         tau_range=(float(tau_m.min()), float(tau_m.max()))):
        return None
    tau[still] = 0.0
    h[still], dh[still], w[still], d[still] = params.h0_m, 0.0, params.w0, 0.0
    h_inf = params.final_height_m
    h[packed], dh[packed], w[packed], d[packed] = h_inf, h_inf * params.w0, 0.0, params.w0
    for row, part in zip(out[:4], parts):
        row[moving] = part
    return h, dh, w, d, tau


def solve(t_s, params: CollapseParameters, rtol=None) -> CollapseState:
    """Evaluate the closed-form inverse (Suppl. Eqs. S1-S4) at the times ``t_s`` (s) for checked ``params``.

    Times in any order and shape; sorted 1-d input avoids one sort. h = h0 and dh = 0 up to t0; then
    h = h_inf (1 + w), dh = h_inf d from the root of D = tau (see :func:`_moving`), and beyond tau = 1e100 the
    fully packed h_inf.

    ``rtol=None`` (default): h and dh are the root to rounding. ``rtol`` in [1e-12, 1e-3]: h and dh to relative
    error <= rtol from the interpolant of exact node pairs (:func:`_interpolated`, no iteration per point),
    faster on many points; w and d then carry the error of q/h_inf (up to rtol relative, in d early and in w
    late; the other of the two is its complement to w0). Where that path does not apply, the exact one is used.
    The interpolant runs in the compiled kernel when it is loaded (:func:`kernel_active`; then unsorted times are
    located by bisection instead of being sorted), otherwise in numpy; the two agree to a few ulps.
    """
    if rtol is not None:
        rtol = check_range("rtol", rtol, _RTOL_LOWEST, _RTOL_HIGHEST)
    t = np.asarray(t_s, dtype=float)
    shape = t.shape
    t = t.ravel()
    order = None
    w0, h0, h_inf = params.w0, params.h0_m, params.final_height_m
    # One block for the five results and four rows of scratch for the Newton step. With separate arrays and
    # per-operation temporaries, the 0.94 MB in use at the peak of a 10^4-point call exceeded glibc's heap trim
    # threshold (twice the largest block freed so far, 2 x 0.4 MB), so every call gave the memory back to the
    # system and page-faulted it in again: 163 minor faults per call, ~40 % of its time in a fresh process.
    # Now the largest block is 0.72 MB and the peak 1.26 MB: < 2 faults per call (measured with getrusage).
    out = np.empty((9, t.size))
    h, dh, w, d, tau = out[:5]
    span = None
    compiled = rtol is not None and t.size >= _MIN_FAST and use_kernel and _KERNEL is not None
    if compiled and t.flags.c_contiguous:                # tau, sortedness and i0, i1 in one compiled pass
        span = (ctypes.c_long * 2)()
        in_order = bool(_SCAN(t.size, t.ctypes.data, params.t0_s, params.reduced_rate_per_s, _TAU_FULLY_PACKED,
                              out.ctypes.data + 4 * out.strides[0], span))
    else:
        in_order = ((t.size <= 1 or bool(np.all(t[1:] >= t[:-1])))
                    and (t.size == 0 or (math.isfinite(t[0]) and math.isfinite(t[-1]))))
    if not in_order:                                     # (also with any NaN)
        span = None
        t = _as_times(t)
        if compiled:
            state = _interpolated_unsorted(t, params, rtol)
            if state is not None:
                return CollapseState(*(x.reshape(shape) for x in state))
        order = np.argsort(t, kind="stable")
        t = t[order]
    if span is not None:
        i0, i1 = span
    else:
        np.subtract(t, params.t0_s, out=tau)
        tau *= params.reduced_rate_per_s
        i0 = int(np.searchsorted(tau, 0.0, "right"))
        i1 = int(np.searchsorted(tau, _TAU_FULLY_PACKED, "left"))
    if i0:
        tau[:i0] = 0.0
        h[:i0], dh[:i0], w[:i0], d[:i0] = h0, 0.0, w0, 0.0
    if i1 < t.size:
        h[i1:], dh[i1:], w[i1:], d[i1:] = h_inf, h_inf * w0, 0.0, w0
    if i1 > i0:
        moving = (tau[i0:i1], params, h[i0:i1], dh[i0:i1], w[i0:i1], d[i0:i1])
        pointers = None
        if compiled:                                     # addresses of the rows tau, h, dh, w, d of out at i0
            base, row = out.ctypes.data + 8 * i0, out.strides[0]
            pointers = (base + 4 * row, base, base + row, base + 2 * row, base + 3 * row)
        if (rtol is None or i1 - i0 < _MIN_FAST
                or not _interpolated(moving[0], params, rtol, *moving[2:], pointers=pointers)):
            _moving(*moving, scratch=out[5:, i0:i1])
    if order is not None:
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        h, dh, w, d, tau = h[inverse], dh[inverse], w[inverse], d[inverse], tau[inverse]
    return CollapseState(h.reshape(shape), dh.reshape(shape), w.reshape(shape), d.reshape(shape),
                         tau.reshape(shape))


def height_m(t_s, *, phi0, phim, gamma, t0_s, h0_m=units.PAPER_H0_M, drho_kg_per_m3=units.PAPER_DRHO_KG_PER_M3,
             eta_Pa_s=units.PAPER_ETA_PA_S, g_m_per_s2=units.PAPER_G_M_PER_S2,
             r_rbc_m=units.PAPER_R_RBC_M) -> np.ndarray:
    """Height h(t) (m) of the gel interface: h0 for t < t0, then the inverse of Suppl. Eq. S1-S2 (S3 if phim = 1).

    Relative error <= 1e-10 against a 60-digit reference over phi0 in [1e-3, phim - 1e-6], phim in [0.5, 1],
    gamma in [1e-4, 1e4] and t - t0 in [1 ms, 1e8 s] (tests/test_collapse.py); h is non-increasing and never
    below h_inf = phi0 h0 / phim.
    """
    params = validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0_s, h0_m=h0_m,
                                 drho_kg_per_m3=drho_kg_per_m3, eta_Pa_s=eta_Pa_s, g_m_per_s2=g_m_per_s2,
                                 r_rbc_m=r_rbc_m)
    return solve(t_s, params).height_m


def plasma_layer_m(t_s, *, phi0, phim, gamma, t0_s, h0_m=units.PAPER_H0_M,
                   drho_kg_per_m3=units.PAPER_DRHO_KG_PER_M3, eta_Pa_s=units.PAPER_ETA_PA_S,
                   g_m_per_s2=units.PAPER_G_M_PER_S2, r_rbc_m=units.PAPER_R_RBC_M) -> np.ndarray:
    """Plasma layer dh(t) = h0 - h(t) (m), computed directly (not as a difference), so that it keeps its relative
    precision (<= 1e-8 against the reference) when tiny: just after t0 or for phi0 next to phim."""
    params = validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0_s, h0_m=h0_m,
                                 drho_kg_per_m3=drho_kg_per_m3, eta_Pa_s=eta_Pa_s, g_m_per_s2=g_m_per_s2,
                                 r_rbc_m=r_rbc_m)
    return solve(t_s, params).plasma_layer_m


def final_height_m(*, phi0, phim, h0_m=units.PAPER_H0_M) -> float:
    """h_inf = phi0 h0 / phim: where the interface ends (volume conservation h phi = phi0 h0 at phi = phim)."""
    return validate_parameters(phi0=phi0, phim=phim, gamma=1.0, h0_m=h0_m).final_height_m
