"""From the simulated Carman-Kozeny parameters to the ESR they predict.

The Carman-Kozeny fit of the simulated k(phi) gives A = a^2/kappa0 and phim (Darras et al. 2022, Eq. 4). The
collapse model (:mod:`rbcsed.models.collapse`, Darras Eq. 5 and Suppl. Eqs. S1-S4) is written with
gamma = kappa0/R^2 and a = R r_rbc (Supplement, "Details on the fitting process"), so

    a^2/kappa0 = R^2 r_rbc^2 / kappa0 = r_rbc^2 / gamma,     gamma = r_rbc^2 / A.

With the physical drho, eta, g, h0 (paper: 80 kg/m^3, 1.2 mPa s, 9.81 m/s^2, 40 mm) the model gives h(t) for any
initial hematocrit phi0; the 1-hour ESR (Westergren-like reading, mm) is the plasma layer dh(1 h) = h0 - h(1 h).
The delay t0 is not a property of k(phi): it is a parameter here (``rbcsed fit predict-esr`` assumes 0 unless
told, i.e. the collapse starts at once; the paper's recordings show t0 growing with phi0).

The table puts beside each prediction the ESR that the parameters fitted to recordings give: by default the
paper's average over 16 samples, gamma = 0.42 +- 0.06, phim = 0.86 +- 0.04 (Fig. 3a caption); or the fits of
actual recordings (:mod:`rbcsed.models.esr_fit`). Errors of the prediction follow from the Carman-Kozeny covariance by
linear propagation (numerical derivatives).

Forcing amplification: simulations drive the flow with gravity amplified by a factor (real sedimentation is buried
in thermal noise). k is a property of the structure only if the flow is linear (Stokes regime) and if the
amplified flow did not change the structure; the note returned with the table says so plainly.
"""

from __future__ import annotations

import math

import numpy as np

from rbcsed.core import constants, units
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.models import collapse

UM2_TO_M2 = units.UM2_TO_M2
PAPER_GAMMA, PAPER_GAMMA_ERR = constants.PAPER_GAMMA, constants.PAPER_GAMMA_ERR
PAPER_PHIM, PAPER_PHIM_ERR = constants.PAPER_PHIM, constants.PAPER_PHIM_ERR
DEFAULT_PHI0 = (0.35, 0.40, 0.45, 0.50)


def gamma_from_ck(a2_over_kappa0_um2: float, *, r_rbc_m: float) -> float:
    """gamma = r_rbc^2 / (a^2/kappa0) from the simulated Carman-Kozeny prefactor.

    Supplement of Darras et al. 2022 ("Details on the fitting process"): gamma = kappa0/R^2, a = R r_rbc, so
    a^2/kappa0 = r_rbc^2/gamma (:func:`rbcsed.models.collapse.gamma_from_a2_over_kappa0`); a2_over_kappa0 in um^2.

    Parameters
    ----------
    a2_over_kappa0_um2 : float
        Carman-Kozeny prefactor A = a^2/kappa0 of Darras Eq. 4, um^2 (> 0).
    r_rbc_m : float
        RBC disk radius r_rbc, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    float
        gamma (dimensionless).

    Raises
    ------
    ParameterError
        ``a2_over_kappa0_um2`` or ``r_rbc_m`` is not a finite number > 0.
    """
    a = check_range("a2_over_kappa0_um2", a2_over_kappa0_um2, 0.0, None, low_inclusive=False, unit="um^2")
    return float(collapse.gamma_from_a2_over_kappa0(a * UM2_TO_M2, r_rbc_m=r_rbc_m))


def esr_mm(phi0, *, gamma, phim, t0_s, t_s, h0_m, drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2, r_rbc_m) -> float:
    """ESR reading (mm) at ``t_s``: the plasma layer dh = h0 - h(t) of the collapse model.

    Darras et al. 2022, Eq. 5, solved by :func:`rbcsed.models.collapse.plasma_layer_m`.

    Parameters
    ----------
    phi0 : float
        Initial hematocrit.
    gamma : float
        gamma = kappa0/R^2 (dimensionless).
    phim : float
        Maximal packing fraction.
    t0_s : float
        Delay before the collapse, s.
    t_s : float
        Reading time, s (the ESR's: :data:`rbcsed.core.constants.ESR_READING_TIME_S`).
    h0_m : float
        Initial height h0 of the suspension, m (the paper's: ``PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration, m/s^2 (``PAPER_G_M_PER_S2``).
    r_rbc_m : float
        RBC disk radius, m (the paper's: ``PAPER_R_RBC_M``).

    Returns
    -------
    float
        dh(t_s), mm.

    Raises
    ------
    ParameterError
        A model parameter is out of range (:func:`rbcsed.models.collapse.validate_parameters`), e.g. phi0 >= phim, or
        ``t_s`` is not finite.
    """
    return float(collapse.plasma_layer_m(np.array([t_s]), phi0=phi0, phim=phim, gamma=gamma, t0_s=t0_s, h0_m=h0_m,
                                         drho_kg_per_m3=drho_kg_per_m3, viscosity_Pa_s=viscosity_Pa_s,
                                         g_m_per_s2=g_m_per_s2, r_rbc_m=r_rbc_m)[0] * units.M_TO_MM)


def _esr_with_error(phi0, a2, phim, cov, t0_s, t_s, r_rbc_m, physics):
    """ESR from (A, phim) and its linearly propagated standard error from their covariance ``cov``."""

    def f(a, pm):
        return esr_mm(phi0, gamma=gamma_from_ck(a, r_rbc_m=r_rbc_m), phim=pm, t0_s=t0_s, t_s=t_s, r_rbc_m=r_rbc_m,
                      **physics)

    value = f(a2, phim)
    if cov is None:
        return value, float("nan")
    ha = 1e-4 * a2
    hp = 1e-5 * max(phim - phi0, 1e-3)
    da = (f(a2 + ha, phim) - f(a2 - ha, phim)) / (2 * ha)
    dp = (f(a2, min(phim + hp, 1.0)) - f(a2, phim - hp)) / (min(phim + hp, 1.0) - (phim - hp))
    j = np.array([da, dp])
    return value, float(math.sqrt(max(0.0, j @ np.asarray(cov) @ j)))


def predict_esr_table(a2_over_kappa0_um2, phim, *, phi0_values, t0_s, t_s, gravity_amplification, r_rbc_m, h0_m,
                      drho_kg_per_m3, viscosity_Pa_s, g_m_per_s2, covariance=None, reference=None):
    """Predicted ESR (mm after ``t_s``, the ESR's 1 h) for each phi0 from the Carman-Kozeny parameters.

    ``covariance``: 2x2 covariance of (A in um^2, phim) for the error column. ``reference``: the parameters
    fitted to recordings, a dict {"gamma", "phim"} applied to every phi0, or a list of dicts with "phi0", "gamma",
    "phim" (and optionally "t0_s", "esr_mm"); default the paper's average gamma = 0.42, phim = 0.86.
    Returns ``(rows, note)``: rows of dicts (phi0, gamma_sim, esr_sim_mm, esr_sim_err_mm, gamma_ref, phim_ref,
    esr_ref_mm) and a plain-language note on what the numbers mean and assume.

    gamma_sim = r_rbc^2 / A (Supplement of Darras et al. 2022); the ESR is the plasma layer of Darras Eq. 5; the
    error is propagated linearly from ``covariance`` with numerical derivatives.

    Parameters
    ----------
    a2_over_kappa0_um2 : float
        Carman-Kozeny prefactor A = a^2/kappa0 fitted to the simulated k(phi) (Darras Eq. 4), um^2.
    phim : float
        Maximal packing fraction of the same fit (> 0).
    phi0_values : iterable of float
        Initial hematocrits (``rbcsed fit predict-esr``'s: :data:`DEFAULT_PHI0`, 0.35, 0.40, 0.45, 0.50).
    t0_s : float
        Assumed collapse delay, s (also used for a reference row without its own ``t0_s``).
    t_s : float
        Reading time, s (> 0; the ESR's: :data:`rbcsed.core.constants.ESR_READING_TIME_S`).
    gravity_amplification : float
        The factor by which the simulations amplified gravity (>= 1; 1: the real forcing), stated in the note.
    r_rbc_m : float
        RBC disk radius, m (the paper's: ``PAPER_R_RBC_M``).
    h0_m : float
        Initial height h0 of the suspension, m (the paper's: ``PAPER_H0_M``).
    drho_kg_per_m3 : float
        RBC - plasma density difference, kg/m^3 (the paper's: ``PAPER_DRHO_KG_PER_M3``).
    viscosity_Pa_s : float
        Plasma viscosity, Pa s (the paper's: ``PAPER_VISCOSITY_PA_S``).
    g_m_per_s2 : float
        Gravitational acceleration, m/s^2 (``PAPER_G_M_PER_S2``).
    covariance : array_like or None, optional
        2x2 covariance of (A in um^2, phim); default None: the error column is NaN.
    reference : dict or list of dict or None, optional
        Parameters fitted to recordings (see above); default None: the paper's fit of 16 samples, ``PAPER_GAMMA``
        and ``PAPER_PHIM``.

    Returns
    -------
    rows : list of dict
        Per phi0: ``phi0``, ``gamma_sim``, ``phim_sim``, ``t0_s``, ``esr_sim_mm``, ``esr_sim_err_mm``, ``problem``
        (the model's refusal, e.g. a fitted phim > 1 or <= phi0: then the ESR columns are NaN; else ""), and, when a
        reference applies to that phi0, ``gamma_ref``, ``phim_ref``, ``esr_ref_mm``.
    note : str
        The plain-language note (:func:`bridge_note`).

    Raises
    ------
    ParameterError
        ``a2_over_kappa0_um2`` or ``r_rbc_m`` is not > 0, ``phim`` or ``t_s`` not > 0, ``gravity_amplification``
        below 1, or a reference's parameters are refused by the collapse model.
    """
    physics = dict(h0_m=h0_m, drho_kg_per_m3=drho_kg_per_m3, viscosity_Pa_s=viscosity_Pa_s, g_m_per_s2=g_m_per_s2)
    gamma_sim = gamma_from_ck(a2_over_kappa0_um2, r_rbc_m=r_rbc_m)
    check_range("phim", phim, 0.0, None, low_inclusive=False)
    check_range("t", t_s, 0.0, None, low_inclusive=False, unit="s")
    amp = check_range("gravity_amplification", gravity_amplification, 1.0, None)
    if reference is None:
        reference = {"gamma": PAPER_GAMMA, "phim": PAPER_PHIM}
    rows = []
    for phi0 in phi0_values:
        row = {"phi0": float(phi0), "gamma_sim": gamma_sim, "phim_sim": float(phim), "t0_s": float(t0_s)}
        try:
            v, e = _esr_with_error(phi0, a2_over_kappa0_um2, phim, covariance, t0_s, t_s, r_rbc_m, physics)
            row.update(esr_sim_mm=v, esr_sim_err_mm=e, problem="")
        except ParameterError as exc:  # e.g. fitted phim > 1 or <= phi0: the model does not apply
            row.update(esr_sim_mm=float("nan"), esr_sim_err_mm=float("nan"), problem=str(exc))
        ref = _reference_for(reference, phi0)
        if ref is not None:
            row.update(gamma_ref=float(ref["gamma"]), phim_ref=float(ref["phim"]))
            row["esr_ref_mm"] = float(ref["esr_mm"]) if "esr_mm" in ref else esr_mm(
                phi0, gamma=ref["gamma"], phim=ref["phim"], t0_s=ref.get("t0_s", t0_s), t_s=t_s, r_rbc_m=r_rbc_m,
                **physics)
        rows.append(row)
    return rows, bridge_note(a2_over_kappa0_um2, phim, gamma_sim, amp, t0_s, t_s)


def reference_from_fits(fits) -> list[dict]:
    """The ``reference`` rows of :func:`predict_esr_table` from fits of recordings.

    Fits are :class:`rbcsed.models.esr_fit.CollapseFit`: each sample's phi0 with its fitted gamma, phim and delay t0
    (its own ESR is then computed with its own t0). Fits whose gamma or phim is not determined (NaN) are skipped.

    Parameters
    ----------
    fits : iterable of rbcsed.models.esr_fit.CollapseFit
        The fits.

    Returns
    -------
    list of dict
        ``phi0``, ``gamma``, ``phim``, ``t0_s`` (0 where the fitted delay is not finite) and ``sample`` per kept fit.
    """
    rows = []
    for f in fits:
        if math.isfinite(f.gamma) and math.isfinite(f.phim):
            rows.append({"phi0": f.phi0, "gamma": f.gamma, "phim": f.phim,
                         "t0_s": f.t0_s if math.isfinite(f.t0_s) else 0.0, "sample": f.sample})
    return rows


def _reference_for(reference, phi0):
    if isinstance(reference, dict):
        return reference
    close = [r for r in reference if abs(float(r["phi0"]) - float(phi0)) < 1e-9]
    return close[0] if close else None


def bridge_note(a2_over_kappa0_um2, phim, gamma_sim, gravity_amplification, t0_s, t_s) -> str:
    """A plain statement of what the predicted ESR assumes.

    The model (Darras Eq. 5) and its Carman-Kozeny parameters, the assumed delay t0, and whether the simulations
    amplified gravity (then: k is assumed independent of the forcing).

    Parameters
    ----------
    a2_over_kappa0_um2 : float
        Carman-Kozeny prefactor a^2/kappa0, um^2.
    phim : float
        Maximal packing fraction of the fit.
    gamma_sim : float
        gamma from the fit (dimensionless).
    gravity_amplification : float
        The simulations' gravity amplification factor (1: real forcing).
    t0_s : float
        Assumed collapse delay, s.
    t_s : float
        Reading time, s.

    Returns
    -------
    str
        The note, one paragraph.
    """
    parts = [
        f"The ESR column 'esr_sim_mm' is the plasma layer after {t_s / units.S_PER_HOUR:g} h predicted by the "
        f"gel-collapse model "
        f"(Darras Eq. 5) with the Carman-Kozeny parameters fitted to the simulated permeabilities: "
        f"a^2/kappa0 = {a2_over_kappa0_um2:.4g} um^2 (gamma = r_rbc^2 kappa0/a^2 = {gamma_sim:.4g}) and "
        f"phim = {phim:.4g}, with the physical density difference, viscosity, gravity and fill height.",
        f"The collapse delay t0 = {t0_s:g} s is assumed, not simulated.",
    ]
    if gravity_amplification > 1.0:
        parts.append(
            f"The simulations drove the flow with gravity amplified {gravity_amplification:g} times the real "
            f"value. The prediction assumes that k does not depend on the forcing (linear Stokes flow, and a gel "
            f"structure that the stronger flow did not rearrange); it is not a simulation at the real forcing.")
    else:
        parts.append("The simulations used the real gravitational forcing (no amplification).")
    return " ".join(parts)
