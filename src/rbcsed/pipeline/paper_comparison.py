"""The simulations set beside the paper's statements about them (the report's table ``paper_comparison``).

The statements are those of Darras et al. 2022, PRL 128:088101 (the seed paper), about their own simulations
(L = 50 um, phi 0.15-0.40, 200-500 cells, SDPD):

* P1 (text at Fig. 1e/1g): "For hematocrits phi0 >= 0.30, the largest cluster is always percolating" in
  sedimentation; "for smaller hematocrit values, the largest cluster breaks into smaller clusters".
* P2 (same paragraph): "In the absence of sedimentation [...] percolation appears for smaller hematocrit values and
  the percolation transition with varying volume fraction is sharp".
* P3 (text at Fig. 3b): the Carman-Kozeny law (Eq. 4) "closely approximates the simulation data".
* P4 (Fig. 1b/1c): no rouleaux without attraction (a well-dispersed suspension at phi 0.25), rouleaux at
  epsilon = 2.5 kBT.
* P5 (Fig. 3a, the ESR fits): phim = 0.86 +- 0.04, the maximal packing of the collapse; the same phim enters Eq. 4.

and one of the joint paper (Dasanna et al., "Erythrocyte sedimentation: Effect of aggregation energy on gel
structure during collapse", arXiv:2108.13848, 2021; its abstract):

* P6: "an increase in the attraction strength between cells results in a cell network with larger void spaces
  [...] and leads to an increased gel permeability".

Each statement is evaluated on this study's tables with the criteria below, fixed before any run (no tuning):

* "always percolating" at a hematocrit: p >= ``ALWAYS_P`` (0.9, over the independent frames of all seeds);
  the onset phi_c of a kind is the lowest simulated phi from which every higher phi is always percolating.
* a "sharp" transition: p rises by at least ``SHARP_JUMP`` (0.5) between two neighbouring simulated phi.
* "fits closely": chi2_red <= ``CLOSE_CHI2_RED`` (2) with phim inside its bounds (not on phim = 1).
* rouleaux: the face-to-face fraction at epsilon > 0 exceeds the epsilon = 0 control at the same phi by more than
  ``DISTINCT_SIGMA`` (5) combined standard errors.
* phim: |phim_sim - 0.86| <= 2 sqrt(err_sim^2 + 0.04^2).
* permeability: at every phi with an epsilon = 0 control, the sedimentation k at epsilon > 0 exceeds the control's
  by more than ``DISTINCT_SIGMA`` combined standard errors, compared seed by seed (the same seed gives the same
  packing, so the pair differs only by the attraction). Unlike the others, P6 and this criterion were added after
  the first study runs had been seen (k 18-19 % lower without attraction); the criterion is P4's, not a new one.

The verdict of each row is ``agrees``, ``does not agree`` or ``not tested`` (the study lacks the runs it needs),
and the row says what was measured, so a reader can judge the criterion too.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rbcsed.core.constants import PAPER_PHIM, PAPER_PHIM_ERR

PAPER = "Darras et al. 2022, PRL 128:088101"
JOINT_PAPER = "Dasanna et al., arXiv:2108.13848"
PAPER_BOX_UM = 50.0
PAPER_SED_ONSET_PHI = 0.30
ALWAYS_P = 0.9
SHARP_JUMP = 0.5
CLOSE_CHI2_RED = 2.0
DISTINCT_SIGMA = 5.0

COLUMNS = ["statement", "paper", "this_study", "verdict"]


def percolation_onset(p_by_phi: dict[float, float], always_p: float = ALWAYS_P) -> float | None:
    """The lowest phi from which p >= always_p at that phi and at every higher simulated phi.

    Parameters
    ----------
    p_by_phi : dict of float to float
        Percolation probability p of the largest cluster per simulated hematocrit phi.
    always_p : float, optional
        The "always percolating" bar; default :data:`ALWAYS_P` (0.9).

    Returns
    -------
    float or None
        The onset phi_c; None if the highest phi is not always percolating (or ``p_by_phi`` is empty).
    """
    onset = None
    for phi in sorted(p_by_phi, reverse=True):
        if p_by_phi[phi] >= always_p:
            onset = phi
        else:
            break
    return onset


def largest_jump(p_by_phi: dict[float, float]) -> tuple[float, float, float] | None:
    """(jump, phi_low, phi_high): the largest rise of p between neighbouring simulated phi; None with < 2 phi.

    Parameters
    ----------
    p_by_phi : dict of float to float
        Percolation probability p per simulated hematocrit phi.

    Returns
    -------
    tuple of (float, float, float) or None
        The largest p(phi_high) - p(phi_low) over neighbouring pairs, with the pair; None with fewer than 2 phi.
    """
    phis = sorted(p_by_phi)
    if len(phis) < 2:
        return None
    jumps = [(p_by_phi[b] - p_by_phi[a], a, b) for a, b in zip(phis, phis[1:])]
    return max(jumps)


def _p_by_phi(perc: pd.DataFrame, kind: str, eps: float) -> dict[float, float]:
    g = perc[(perc["kind"] == kind) & np.isclose(perc["epsilon_kBT"], eps)]
    return {float(r["phi"]): float(r["p_percolating"]) for r in g.to_dict(orient="records")}


def _p_list(p: dict[float, float]) -> str:
    return ", ".join(f"{phi:g}: {v:.2f}" for phi, v in sorted(p.items()))


def _onset_text(onset: float | None, p: dict[float, float]) -> str:
    if onset is None:
        return "not always percolating even at the highest phi"
    if onset == min(p):
        return f"always percolating at every simulated phi (>= {onset:g}): the onset lies below the range"
    return f"always percolating from phi = {onset:g}"


def _row(statement, paper, this_study, verdict):
    return {"statement": statement, "paper": paper, "this_study": this_study, "verdict": verdict}


def permeability_pairs(perm: pd.DataFrame, attraction_kBT: float) -> list[tuple[float, int, float, float, float]]:
    """Pairs of permeabilities with and without attraction at the same phi and seed.

    (phi, seed, k at ``attraction_kBT``, k at epsilon 0, difference in combined standard errors) for every
    sedimentation run at epsilon 0 that has a run at ``attraction_kBT`` with the same phi and seed. The combined
    error is sqrt(err_a^2 + err_0^2); with a zero error the difference is +-inf by its sign.

    Parameters
    ----------
    perm : pandas.DataFrame or None
        The report's permeability table (columns phi, epsilon_kBT, seed, k_um2, k_err_um2; sedimentation runs, the
        column ``kind`` is not read). None or empty: no pairs.
    attraction_kBT : float
        The attraction strength compared with the epsilon = 0 controls, kBT.

    Returns
    -------
    list of tuple of (float, int, float, float, float)
        One (phi, seed, k_att_um2, k_0_um2, z) per pair, in the order of the control rows; k in um^2.
    """
    pairs = []
    if perm is None or perm.empty:
        return pairs
    zero = perm[np.isclose(perm["epsilon_kBT"].astype(float), 0.0)]
    for r in zero.to_dict(orient="records"):
        att = perm[np.isclose(perm["phi"].astype(float), r["phi"]) & (perm["seed"] == r["seed"])
                   & np.isclose(perm["epsilon_kBT"].astype(float), attraction_kBT)]
        if att.empty:
            continue
        a = att.iloc[0]
        err = math.hypot(float(a["k_err_um2"]), float(r["k_err_um2"]))
        diff = float(a["k_um2"]) - float(r["k_um2"])
        pairs.append((float(r["phi"]), int(r["seed"]), float(a["k_um2"]), float(r["k_um2"]),
                      diff / err if err > 0 else math.copysign(math.inf, diff)))
    return pairs


def compare(perc: pd.DataFrame, ck_fits: dict, box_um: float | None, *,
            attraction_kBT: float, perm: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per paper statement (module docstring), with the measured values and the verdict.

    The statements are those of Darras et al. 2022 (PRL 128:088101; P1-P5) and of the joint paper Dasanna et al.
    (arXiv:2108.13848; P6), preceded by a row on the box size; each verdict is ``agrees``, ``does not agree``,
    ``not tested`` or, for the box, ``not a claim``.

    Parameters
    ----------
    perc : pandas.DataFrame
        The report's percolation table (columns kind, epsilon_kBT, phi, p_percolating, face_to_face_fraction[_err]).
    ck_fits : dict
        ``{epsilon_kBT: rbcsed.models.carman_kozeny.CarmanKozenyFit}``, the Carman-Kozeny fit per attraction depth.
    box_um : float or None
        This study's box edge (um), None if unknown.
    attraction_kBT : float
        The attraction depth of the paper's statements.
    perm : pandas.DataFrame, optional
        The report's permeability table (columns phi, epsilon_kBT, seed, k_um2, k_err_um2), for the joint paper's
        statement P6.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS` (statement, paper, this_study, verdict), one row for the box and one per statement.

    Raises
    ------
    KeyError
        A table lacks a column named above.
    """
    rows = []
    box = "unknown box" if box_um is None else f"L = {box_um:.3g} um"
    rows.append(_row("Box (finite size)", f"L = {PAPER_BOX_UM:g} um, 200-500 cells",
                     f"{box}" + ("" if box_um is None else f", {box_um / PAPER_BOX_UM:.2f} of the paper's edge"),
                     "not a claim"))
    sed = _p_by_phi(perc, "sedimentation", attraction_kBT) if not perc.empty else {}
    eq = _p_by_phi(perc, "equilibrium", attraction_kBT) if not perc.empty else {}

    # P1: sedimentation always percolates from 0.30 on, not below.
    if len(sed) >= 2 and min(sed) < PAPER_SED_ONSET_PHI <= max(sed):
        onset = percolation_onset(sed)
        agrees = onset is not None and math.isclose(onset, min(v for v in sed if v >= PAPER_SED_ONSET_PHI - 1e-9))
        rows.append(_row("Sedimentation percolates for phi >= 0.30, and not below (Fig. 1e)",
                         "always percolating from phi = 0.30",
                         f"{_onset_text(onset, sed)} (p: {_p_list(sed)})",
                         "agrees" if agrees else "does not agree"))
    else:
        rows.append(_row("Sedimentation percolates for phi >= 0.30, and not below (Fig. 1e)",
                         "always percolating from phi = 0.30", "needs sedimentation runs on both sides of 0.30",
                         "not tested"))

    # P2: equilibrium percolates at lower phi than sedimentation, with a sharp transition.
    if len(sed) >= 2 and len(eq) >= 2:
        on_eq, on_sed = percolation_onset(eq), percolation_onset(sed)
        jump = largest_jump(eq)
        lower = (on_eq is not None and (on_sed is None or on_eq < on_sed))
        sharp = jump is not None and jump[0] >= SHARP_JUMP
        jump_text = "" if jump is None else (f"; largest rise of p {jump[0]:.2f} between phi {jump[1]:g} and "
                                             f"{jump[2]:g}")
        rows.append(_row("Without flow, percolation sets in at lower phi, with a sharp transition (Fig. 1e)",
                         "equilibrium onset below the sedimentation onset; a sharp rise of p",
                         f"equilibrium: {_onset_text(on_eq, eq)}; sedimentation: {_onset_text(on_sed, sed)}"
                         f"{jump_text} (equilibrium p: {_p_list(eq)})",
                         "agrees" if lower and sharp else "does not agree"))
    else:
        rows.append(_row("Without flow, percolation sets in at lower phi, with a sharp transition (Fig. 1e)",
                         "equilibrium onset below the sedimentation onset; a sharp rise of p",
                         "needs equilibrium and sedimentation runs at >= 2 phi", "not tested"))

    # P3: the Carman-Kozeny law fits closely.
    fit = ck_fits.get(float(attraction_kBT))
    if fit is not None:
        close = fit.chi2_red <= CLOSE_CHI2_RED and not fit.phim_at_bound
        bound = " (at its bound phim = 1)" if fit.phim_at_bound else ""
        rows.append(_row("The Carman-Kozeny law (Eq. 4) fits k(phi) closely (Fig. 3b)", "a close fit",
                         f"chi2_red = {fit.chi2_red:.3g} on {fit.n_points} points; phim = {fit.phim:.3g}"
                         f" +- {fit.phim_err:.2g}{bound}; a2/kappa0 = {fit.a2_over_kappa0_um2:.3g}"
                         f" +- {fit.a2_over_kappa0_err_um2:.2g} um^2",
                         "agrees" if close else "does not agree"))
        # P5: phim of the simulated k against the ESR fits' phim.
        if not fit.phim_at_bound:
            tol = 2.0 * math.hypot(fit.phim_err, PAPER_PHIM_ERR)
            rows.append(_row("phim of Eq. 4 (the ESR fits, Fig. 3a)", f"{PAPER_PHIM} +- {PAPER_PHIM_ERR}",
                             f"{fit.phim:.3g} +- {fit.phim_err:.2g} from k(phi)",
                             "agrees" if abs(fit.phim - PAPER_PHIM) <= tol else "does not agree"))
        else:
            rows.append(_row("phim of Eq. 4 (the ESR fits, Fig. 3a)", f"{PAPER_PHIM} +- {PAPER_PHIM_ERR}",
                             "phim at its bound 1: the simulated k(phi) shows no closing of the pores below phi = 1",
                             "does not agree"))
    else:
        rows.append(_row("The Carman-Kozeny law (Eq. 4) fits k(phi) closely (Fig. 3b)", "a close fit",
                         "no fit (needs sedimentation runs at >= 3 phi)", "not tested"))

    # P4: rouleaux with attraction, none without.
    compared = []
    if not perc.empty and "face_to_face_fraction" in perc:
        zero = perc[np.isclose(perc["epsilon_kBT"], 0.0)]
        for r in zero.to_dict(orient="records"):
            att = perc[(perc["kind"] == r["kind"]) & np.isclose(perc["phi"], r["phi"])
                       & np.isclose(perc["epsilon_kBT"], attraction_kBT)]
            if att.empty:
                continue
            a = att.iloc[0]
            err = math.hypot(float(a["face_to_face_fraction_err"]), float(r["face_to_face_fraction_err"]))
            diff = float(a["face_to_face_fraction"]) - float(r["face_to_face_fraction"])
            compared.append((r["kind"], r["phi"], float(a["face_to_face_fraction"]),
                             float(r["face_to_face_fraction"]), diff / err if err > 0 else float("inf")))
    if compared:
        text = "; ".join(f"{kind} phi {phi:g}: {fa:.3f} vs {f0:.3f} without attraction ({z:+.1f} sigma)"
                         for kind, phi, fa, f0, z in compared)
        ok = all(z > DISTINCT_SIGMA for *_, z in compared)
        rows.append(_row(f"Rouleaux form at {attraction_kBT:g} kBT, not without attraction (Fig. 1b/1c)",
                         "face-to-face stacks only with attraction", "face-to-face fraction " + text,
                         "agrees" if ok else "does not agree"))
    else:
        rows.append(_row(f"Rouleaux form at {attraction_kBT:g} kBT, not without attraction (Fig. 1b/1c)",
                         "face-to-face stacks only with attraction",
                         "needs epsilon = 0 controls at a phi of the sweep", "not tested"))

    # P6 (the joint paper): more attraction, larger voids, higher permeability.
    statement = f"More attraction gives a more permeable network ({JOINT_PAPER})"
    claim = "k rises with the attraction strength"
    pairs = permeability_pairs(perm, attraction_kBT)
    if pairs:
        text = "; ".join(f"phi {phi:g} seed {seed}: k {ka:.3g} vs {k0:.3g} um^2 without attraction "
                         f"({ka / k0 - 1.0:+.0%}, {z:+.1f} sigma)" for phi, seed, ka, k0, z in pairs)
        ok = all(z > DISTINCT_SIGMA for *_, z in pairs)
        rows.append(_row(statement, claim, f"epsilon 0 against {attraction_kBT:g} kBT, sedimentation: " + text,
                         "agrees" if ok else "does not agree"))
    else:
        rows.append(_row(statement, claim, "needs epsilon = 0 sedimentation controls at a phi and seed of the sweep",
                         "not tested"))
    return pd.DataFrame(rows, columns=COLUMNS)
