"""The generated report: per-run and per-fit JSONs aggregated into tables (CSV + Markdown) and figures.

Everything here reads files that earlier workflow stages wrote and writes files atomically (temporary file +
rename), so a killed job never leaves a half-written table. No physics is computed here beyond evaluating the
models of other modules at fitted parameters (the collapse model of :mod:`rbcsed.models.collapse`, Darras et al.
Eq. 5 and Suppl. S2, and the Carman-Kozeny law of Darras Eq. 4).

Tables (``results/report/tables/<name>.csv`` and ``.md``):

* ``collapse_curves``   the h(t) curves of the collapse model per phi0: plasma layer after 1 h, 2 h, at the end.
* ``esr_fits``          gamma, phim, t0_s of each ESR recording with standard errors, and its 1-h ESR.
* ``percolation``       p(phi) with its 95 % Wilson interval, per kind (equilibrium, sedimentation) and epsilon;
                        contacts per cell, face-to-face fraction, RMS displacement, cluster-size distribution, and
                        the half-window drift of p, contacts, largest cluster and face-to-face fraction (flagged
                        beyond 2 standard errors).
* ``permeability``      k(phi) of each sedimentation run with its error (statistical and drift) and its drift.
* ``carman_kozeny``     a^2/kappa0 and phim of the Carman-Kozeny fit per epsilon.
* ``esr_prediction``    the 1-h ESR that the Carman-Kozeny fit predicts through the collapse model, beside the
                        values of the fitted recordings.
* ``error_vs_runtime``  each observable's standard error beside the wall time spent on it (Snakemake benchmark
                        files): how much a number costs.

Run folders are named by the sweep's Paramspace keys (``kind~K/phi~P/epsilon_kBT~E/seed~S``); the benchmark file
of a job is ``benchmarks/<rule>/<key>.tsv``, which is how costs are matched with observables.

The per-run and per-fit JSONs are read through their artifact classes (:mod:`rbcsed.core.artifact`), each field by
its one name: :class:`rbcsed.pipeline.analysis.percolation.PercolationRecord`,
:class:`rbcsed.pipeline.analysis.permeability.PermeabilityResult`, :class:`rbcsed.pipeline.scene.compose.SceneRecord`,
:class:`rbcsed.models.carman_kozeny.CarmanKozenyFit` and :class:`rbcsed.models.esr_fit.CollapseFitRecord`. A
quantity a record does not determine is NaN there, and an empty cell in the tables.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from rbcsed.core import constants, units
from rbcsed.pipeline.provenance import write_text_atomic
from rbcsed.pipeline.scene import layout

NO_SIMULATIONS = "No simulations in this configuration (config key `simulate: false`)."


# --- small helpers ---------------------------------------------------------------------------------------------
def _percolation(path):
    from rbcsed.pipeline.analysis.percolation import PercolationRecord

    return PercolationRecord.read(path)


def _permeability(path):
    from rbcsed.pipeline.analysis.permeability import PermeabilityResult

    return PermeabilityResult.read(path)


def _carman_kozeny(path):
    from rbcsed.models.carman_kozeny import CarmanKozenyFit

    return CarmanKozenyFit.read(path)


def _collapse_fit(path):
    from rbcsed.models.esr_fit import CollapseFitRecord

    return CollapseFitRecord.read(path)


def _collapse_curve(path):
    from rbcsed.models.collapse import CollapseCurve

    return CollapseCurve.read(path)


def _scene(path):
    from rbcsed.pipeline.scene.compose import SceneRecord

    return SceneRecord.read(path)


def _finite_or(x: float, default: float) -> float:
    return x if math.isfinite(x) else default


def parse_key(path: str | Path) -> dict[str, str]:
    """The ``name~value`` parts of a path (Paramspace keys).

    ``.../kind~equilibrium/phi~0.15/...`` -> ``{"kind": "equilibrium", "phi": "0.15", ...}`` (a file extension
    .json/.csv/.tsv is dropped first; also .yaml, .log and .png).

    Parameters
    ----------
    path : str or Path
        A path whose folders (or file name) hold ``name~value`` parts.

    Returns
    -------
    dict of str to str
        ``{name: value}`` in path order, values as strings.
    """
    path = Path(path)
    if path.suffix in (".json", ".csv", ".tsv", ".yaml", ".log", ".png"):
        path = path.with_suffix("")
    return dict(part.split("~", 1) for part in path.parts if "~" in part)


def _fmt(x, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return ""
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.{digits}g}"
    return str(x)


def markdown_table(df: pd.DataFrame, digits: int = 4) -> str:
    """A GitHub-flavoured Markdown table of ``df`` (numbers to ``digits`` significant digits).

    Parameters
    ----------
    df : pandas.DataFrame
        The table; NaN and None cells are left empty, booleans written yes/no.
    digits : int, default 4
        Significant digits of the floats.

    Returns
    -------
    str
        The header, the separator line and one line per row, each ending with a newline.
    """
    if df.empty:
        return "| " + " | ".join(map(str, df.columns)) + " |\n|" + "---|" * len(df.columns) + "\n"
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v, digits) for v in row) + " |")
    return "\n".join(lines) + "\n"


def write_table(df: pd.DataFrame, csv_path: str | Path, md_path: str | Path, *, title: str, note: str = "",
                md_df: pd.DataFrame | None = None) -> None:
    """The table as CSV (full precision) and as Markdown (title, note, rounded numbers); both atomic.

    The Markdown shows ``md_df`` if given, a display version of the same rows.

    Parameters
    ----------
    df : pandas.DataFrame
        The table (written to the CSV; an empty one gives "(no rows)" in the Markdown).
    csv_path : str or Path
        The CSV file to write.
    md_path : str or Path
        The Markdown file to write.
    title : str
        The Markdown heading (``## title``).
    note : str, default ""
        A paragraph under the heading; none if empty.
    md_df : pandas.DataFrame, optional
        The rows as the Markdown shows them; default None, ``df``.

    Raises
    ------
    OSError
        If a file cannot be written.
    """
    write_text_atomic(csv_path, df.to_csv(index=False))
    text = f"## {title}\n\n"
    if note:
        text += note.strip() + "\n\n"
    shown = df if md_df is None else md_df
    text += markdown_table(shown) if not df.empty else "(no rows)\n"
    write_text_atomic(md_path, text)


def read_benchmark(path: str | Path) -> dict:
    """Wall time ``s``, ``cpu_time`` (s) and ``max_rss`` (MB) of a Snakemake benchmark file (last repeat).

    Parameters
    ----------
    path : str or Path
        The benchmark file (tab-separated, a header line).

    Returns
    -------
    dict
        ``wall_s``, ``cpu_s`` and ``max_rss_mb``; NaN for a column that is missing or not a number.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    IndexError
        If the file has no data row.
    """
    df = pd.read_csv(path, sep="\t")
    row = df.iloc[-1]

    def num(name):
        try:
            return float(row[name])
        except (KeyError, TypeError, ValueError):
            return float("nan")

    return {"wall_s": num("s"), "cpu_s": num("cpu_time"), "max_rss_mb": num("max_rss")}


# --- tables: collapse model ------------------------------------------------------------------------------------
def collapse_curves_table(curve_files: Iterable[str | Path], t0_by_phi0: dict[str, float],
                          collapse: dict) -> pd.DataFrame:
    """One row per phi0: t0, the plasma layer dh after 1 h and 2 h (interpolated on the curve) and at the end.

    Parameters
    ----------
    curve_files : iterable of str or Path
        The collapse curves ``.../curves/phi0~P.json`` (:class:`rbcsed.models.collapse.CollapseCurve`).
    t0_by_phi0 : dict of str to float
        The delay t0 (s) of each phi0, keyed by the phi0 of the file name; NaN for a phi0 it lacks.
    collapse : dict
        The config's collapse-model parameters (``phim``, ``gamma``, ``h0_m``).

    Returns
    -------
    pandas.DataFrame
        Columns phi0, t0_s, phim, gamma, dh_1h_mm, dh_2h_mm (NaN outside the curve's times), t_end_s, dh_end_mm
        and dh_final_mm (h0 (1 - phi0 / phim)), sorted by phi0.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a curve file is missing, empty, not JSON or not a collapse curve record.
    KeyError
        If a file name has no ``phi0~`` part.
    """
    rows = []
    for path in curve_files:
        phi0 = parse_key(path)["phi0"]
        curve = _collapse_curve(path)
        t = np.asarray(curve.t_s, float)
        dh = np.asarray(curve.dh_m, float)
        rows.append({
            "phi0": float(phi0),
            "t0_s": t0_by_phi0.get(phi0, float("nan")),
            "phim": collapse["phim"],
            "gamma": collapse["gamma"],
            "dh_1h_mm": _interp_or_nan(units.S_PER_HOUR, t, dh) * units.M_TO_MM,
            "dh_2h_mm": _interp_or_nan(2 * units.S_PER_HOUR, t, dh) * units.M_TO_MM,
            "t_end_s": float(t[-1]),
            "dh_end_mm": float(dh[-1]) * units.M_TO_MM,
            "dh_final_mm": collapse["h0_m"] * (1.0 - float(phi0) / collapse["phim"]) * units.M_TO_MM,
        })
    return pd.DataFrame(rows, columns=["phi0", "t0_s", "phim", "gamma", "dh_1h_mm", "dh_2h_mm", "t_end_s",
                                       "dh_end_mm", "dh_final_mm"]).sort_values("phi0")


def _interp_or_nan(x: float, xs: np.ndarray, ys: np.ndarray) -> float:
    return float(np.interp(x, xs, ys)) if xs[0] <= x <= xs[-1] else float("nan")


def esr_1h_mm(*, phi0: float, phim: float, gamma: float, t0_s: float, collapse: dict, t_s: float) -> float:
    """The ESR reading: the plasma layer dh(t) after ``t_s`` in mm, from the collapse model (Darras Eq. 5;
    :func:`rbcsed.models.esr_prediction.esr_mm` with the config's physics); the clinical reading is ``t_s`` =
    :data:`rbcsed.core.constants.ESR_READING_TIME_S` (1 h).

    Parameters
    ----------
    phi0 : float
        The initial hematocrit.
    phim : float
        The packing limit.
    gamma : float
        gamma = kappa0/R^2.
    t0_s : float
        The delay before the collapse (s).
    collapse : dict
        The config's collapse-model parameters: ``h0_m`` (m), ``drho_kg_per_m3``, ``viscosity_Pa_s``, ``g_m_per_s2``,
        ``r_rbc_m`` (SI units).
    t_s : float
        The reading time (s).

    Returns
    -------
    float
        dh(t_s) in mm.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If a parameter is outside the model's range (:func:`rbcsed.models.collapse.plasma_layer_m`).
    """
    from rbcsed.models.esr_prediction import esr_mm

    return esr_mm(phi0, gamma=gamma, phim=phim, t0_s=t0_s, t_s=t_s, h0_m=collapse["h0_m"],
                  drho_kg_per_m3=collapse["drho_kg_per_m3"], viscosity_Pa_s=collapse["viscosity_Pa_s"],
                  g_m_per_s2=collapse["g_m_per_s2"], r_rbc_m=collapse["r_rbc_m"])


def _fit_esr_mm(fit, *, phi0: float, collapse: dict, t_s: float) -> float:
    """The ESR of a recording's fit (:func:`esr_1h_mm` with its gamma, phim and t0_s, t0_s = 0 if not determined);
    NaN when gamma or phim is not determined or the model refuses the parameters (the fit table says why)."""
    if not (math.isfinite(fit.gamma) and math.isfinite(fit.phim)):
        return float("nan")
    try:
        return esr_1h_mm(phi0=phi0, phim=fit.phim, gamma=fit.gamma, t0_s=_finite_or(fit.t0_s, 0.0),
                         collapse=collapse, t_s=t_s)
    except Exception:  # noqa: BLE001 - an unidentifiable fit has no ESR; the fit table says why
        return float("nan")


def esr_fits_table(fit_files: Iterable[str | Path], recordings: dict[str, dict], collapse: dict) -> pd.DataFrame:
    """One row per recording: the fitted gamma, phim, t0_s with standard errors, residual, and the 1-h ESR.

    Parameters
    ----------
    fit_files : iterable of str or Path
        ``fits/esr/<name>.json`` (:class:`rbcsed.models.esr_fit.CollapseFitRecord`), named by the recording.
    recordings : dict
        The config's recordings ``{name: {path, phi0, h0_m}}``.
    collapse : dict
        The config's collapse-model parameters (``h0_m``, the physics).

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a fit file is not a collapse fit record.
    """
    rows = []
    for path in fit_files:
        name = Path(path).stem
        fit = _collapse_fit(path)
        rec = recordings.get(name, {})
        phi0 = rec.get("phi0", float("nan"))
        h0_m = rec.get("h0_m", collapse["h0_m"])
        rows.append({"recording": name, "phi0": phi0, "h0_m": h0_m, "gamma": fit.gamma, "gamma_err": fit.gamma_err,
                     "phim": fit.phim, "phim_err": fit.phim_err, "t0_s": fit.t0_s, "t0_err_s": fit.t0_err_s,
                     "rms_residual_mm": fit.rms_residual_m * units.M_TO_MM,
                     "esr_1h_mm": _fit_esr_mm(fit, phi0=phi0, collapse={**collapse, "h0_m": h0_m},
                                              t_s=constants.ESR_READING_TIME_S)})
    cols = ["recording", "phi0", "h0_m", "gamma", "gamma_err", "phim", "phim_err", "t0_s", "t0_err_s",
            "rms_residual_mm", "esr_1h_mm"]
    return pd.DataFrame(rows, columns=cols)


# --- tables: simulations ---------------------------------------------------------------------------------------
STATIONARITY = (("p_percolating", "p"), ("mean_contacts", "mean_contacts"),
                ("largest_cluster_fraction", "largest_cluster_fraction"),
                ("face_to_face_fraction", "face_to_face_fraction"))
"""(name in the analysis' ``stationarity`` block, column prefix in the percolation table) of each observable whose
half-window drift the report shows."""
DRIFT_FLAG_SIGMA = 2.0


def _drift_fields(res) -> dict:
    out = {}
    for name, col in STATIONARITY:
        d = res.stationarity[name]
        out[f"{col}_drift"] = _num(d.drift)
        out[f"{col}_drift_err"] = _num(d.drift_err)
    return out


def _num(x) -> float:
    try:
        return float(x) if x is not None else float("nan")
    except (TypeError, ValueError):
        return float("nan")


def _flagged(drift: float, err: float, threshold: float = DRIFT_FLAG_SIGMA) -> bool:
    """|drift| > threshold x err (an exact zero error flags any non-zero drift; NaN flags nothing)."""
    if not (math.isfinite(drift) and math.isfinite(err)):
        return False
    return abs(drift) > threshold * err if err > 0 else drift != 0.0


PERCOLATION_COLUMNS = ["kind", "epsilon_kBT", "phi", "seeds", "frames", "n_independent", "p_percolating", "ci_low",
                       "ci_high", "largest_cluster_fraction_mean", "mean_contacts", "mean_contacts_err",
                       "face_to_face_fraction", "face_to_face_fraction_err", "rms_displacement_um",
                       "weight_average_cluster_size", "cluster_size_distribution"] + [
    f"{col}_{part}" for _, col in STATIONARITY for part in ("drift", "drift_err")] + ["not_stationary"]


def percolation_table(files: Iterable[str | Path]) -> pd.DataFrame:
    """p(phi) per kind, epsilon and phi, with the structure and the stationarity of each point.

    Several seeds are pooled: p frame-weighted with a Wilson interval on the pooled number of independent frames (a
    single run keeps the analysis' own interval); ``mean_contacts`` (cells in contact per cell) and
    ``face_to_face_fraction`` (the rouleau order parameter, rbcsed.pipeline.analysis.structure) averaged over seeds
    with errors sqrt(sum err^2) / n; ``rms_displacement_um`` (each cell's centroid, first against last frame,
    relative to the box centre of mass) as the RMS over seeds; ``cluster_size_distribution`` P(s) (fraction of
    cells in clusters of s cells, ``s:P`` pairs) averaged over seeds. For p, the mean contact number, the
    largest-cluster fraction and the face-to-face fraction: ``<col>_drift`` = second-half mean - first-half mean of
    the sampling window with ``<col>_drift_err`` (rbcsed.core.stats.half_drift), averaged over seeds like the
    values; ``not_stationary`` names every observable whose |drift| exceeds 2 standard errors.

    Parameters
    ----------
    files : iterable of str or Path
        ``runs/<key>/percolation.json`` (:class:`rbcsed.pipeline.analysis.percolation.PercolationRecord`).

    Returns
    -------
    pandas.DataFrame
        The columns :data:`PERCOLATION_COLUMNS`, one row per kind, epsilon and phi.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a file is not a percolation record.
    KeyError
        If a path lacks a Paramspace key (kind, phi, epsilon_kBT, seed).
    """
    from rbcsed.core.stats import binomial_interval

    runs = []
    for path in files:
        key = parse_key(Path(path).parent)
        res = _percolation(path)
        runs.append({"kind": key["kind"], "epsilon_kBT": float(key["epsilon_kBT"]), "phi": float(key["phi"]),
                     "seed": int(key["seed"]), "frames": float(res.frames), "n_independent": float(res.n_independent),
                     "p": float(res.p_percolating), "ci_low": float(res.ci_low), "ci_high": float(res.ci_high),
                     "largest_cluster_fraction": float(res.largest_cluster_fraction_mean),
                     "mean_contacts": _num(res.mean_contacts),
                     "mean_contacts_err": _num(res.mean_contacts_err),
                     "face_to_face_fraction": _num(res.face_to_face_fraction),
                     "face_to_face_fraction_err": _num(res.face_to_face_fraction_err),
                     "rms_displacement_um": _num(res.rms_displacement_um),
                     "weight_average_cluster_size": _num(res.weight_average_cluster_size),
                     "csd": res.cluster_size_distribution,
                     **_drift_fields(res)})
    if not runs:
        return pd.DataFrame(columns=PERCOLATION_COLUMNS)
    df = pd.DataFrame(runs)
    rows = []
    for (kind, eps, phi), g in df.groupby(["kind", "epsilon_kBT", "phi"], sort=True):
        frames, n_ind = g["frames"].sum(), g["n_independent"].sum()
        p = float((g["p"] * g["frames"]).sum() / frames) if frames > 0 else float("nan")
        if len(g) == 1:
            lo, hi = float(g["ci_low"].iloc[0]), float(g["ci_high"].iloc[0])
        else:
            lo, hi = binomial_interval(p * n_ind, n_ind)
        n = len(g)
        row = {"kind": kind, "epsilon_kBT": eps, "phi": phi, "seeds": n, "frames": int(frames),
               "n_independent": float(n_ind), "p_percolating": p, "ci_low": lo, "ci_high": hi,
               "largest_cluster_fraction_mean": float(g["largest_cluster_fraction"].mean())}
        for col in ("mean_contacts", "face_to_face_fraction"):
            row[col] = float(g[col].mean())
            row[f"{col}_err"] = float(np.sqrt(np.sum(g[f"{col}_err"] ** 2)) / n)
        row["rms_displacement_um"] = float(np.sqrt(np.mean(g["rms_displacement_um"] ** 2)))
        row["weight_average_cluster_size"] = float(g["weight_average_cluster_size"].mean())
        sizes = sorted({int(k) for d in g["csd"] for k in d})
        row["cluster_size_distribution"] = " ".join(
            f"{s}:{np.mean([float(d.get(str(s), 0.0)) for d in g['csd']]):.3g}" for s in sizes)
        flags = []
        for _, col in STATIONARITY:
            drift = float(g[f"{col}_drift"].mean())
            err = float(np.sqrt(np.sum(g[f"{col}_drift_err"] ** 2)) / n)
            row[f"{col}_drift"], row[f"{col}_drift_err"] = drift, err
            if _flagged(drift, err):
                flags.append(col)
        row["not_stationary"] = " ".join(flags)
        rows.append(row)
    return pd.DataFrame(rows, columns=PERCOLATION_COLUMNS)


def _clean_zero(x: float) -> float:
    """Rounding noise of a constant series' error (1e-17) shown as 0."""
    return 0.0 if abs(x) < 1e-12 else x


def _value_err(v, e, digits=3) -> str:
    if v is None or not math.isfinite(float(v)):
        return ""
    err = f" ± {_clean_zero(float(e)):.2g}" if e is not None and math.isfinite(float(e)) else ""
    return f"{float(v):.{digits}g}{err}"


def drift_cell(drift, err, threshold: float = DRIFT_FLAG_SIGMA) -> str:
    """Markdown of a drift: ``+0.012 ± 0.004`` and, when |drift| > threshold x err, a bold **DRIFT** flag.

    Parameters
    ----------
    drift : float or None
        The half-window drift (None or NaN: not determined).
    err : float or None
        Its standard error (None or NaN: the drift is shown without one and not flagged).
    threshold : float, default ``DRIFT_FLAG_SIGMA``
        The flag's bar in standard errors (2).

    Returns
    -------
    str
        The cell's text; empty when the drift is not determined.
    """
    drift, err = _clean_zero(_num(drift)), _clean_zero(_num(err))
    if not math.isfinite(drift):
        return ""
    text = f"{drift:+.2g} ± {err:.2g}" if math.isfinite(err) else f"{drift:+.2g}"
    return f"**{text} DRIFT**" if _flagged(drift, err, threshold) else text


def percolation_markdown_frame(df: pd.DataFrame) -> pd.DataFrame:
    """The percolation table as the report shows it.

    Each value with its error and, beside it, the drift between the two halves of the sampling window (flagged in
    bold when larger than 2 standard errors).

    Parameters
    ----------
    df : pandas.DataFrame
        The percolation table (:func:`percolation_table`).

    Returns
    -------
    pandas.DataFrame
        One row per row of ``df``, its cells as text: kind, epsilon, phi, seeds, frames, p with its 95 %
        interval, the contacts per cell, largest-cluster and face-to-face fractions each with its drift, the RMS
        displacement and the cluster sizes.
    """
    rows = []
    for r in df.to_dict(orient="records"):
        rows.append({
            "kind": r["kind"], "epsilon_kBT": r["epsilon_kBT"], "phi": r["phi"], "seeds": r["seeds"],
            "frames": r["frames"],
            "p [95 % CI]": f"{r['p_percolating']:.3g} [{r['ci_low']:.2g}, {r['ci_high']:.2g}]",
            "p drift": drift_cell(r["p_drift"], r["p_drift_err"]),
            "contacts per cell": _value_err(r["mean_contacts"], r["mean_contacts_err"]),
            "contacts drift": drift_cell(r["mean_contacts_drift"], r["mean_contacts_drift_err"]),
            "largest cluster": _value_err(r["largest_cluster_fraction_mean"], None),
            "largest drift": drift_cell(r["largest_cluster_fraction_drift"], r["largest_cluster_fraction_drift_err"]),
            "face to face": _value_err(r["face_to_face_fraction"], r["face_to_face_fraction_err"]),
            "face-to-face drift": drift_cell(r["face_to_face_fraction_drift"], r["face_to_face_fraction_drift_err"]),
            "rms displacement (um)": _value_err(r["rms_displacement_um"], None),
            "cluster sizes s:P(s)": r["cluster_size_distribution"],
        })
    return pd.DataFrame(rows)


TIME_SCALE_COLUMNS = ["kind", "phi", "epsilon_kBT", "seed", "dynamics", "time_mapping_S", "start", "n_steps",
                      "simulated_time_us", "simulated_time_over_tau_membrane", "run_time_unit",
                      "simulated_time_over_run_unit", "tau_membrane_us", "tau_settling_us", "tau_momentum_us",
                      "tau_cell_motion_us", "mapped_inertial_time_us", "reynolds", "capillary_number",
                      "gravity_over_adhesion"]


def time_scales_table(health_files: Iterable[str | Path]) -> pd.DataFrame:
    """One row per run: its physical time scales and dimensionless numbers.

    The time scales are ``derived.time_scales`` of the scene's ``scene.json``
    (:class:`rbcsed.pipeline.scene.compose.SceneRecord`, :class:`rbcsed.pipeline.scene.timescales.TimeScales`;
    docs/scenes.md section 7), read beside each run's health gate ``R/runs/<key>/health_ok.json``. Every time is
    physical (after the time mapping S).

    Parameters
    ----------
    health_files : iterable of str or Path
        ``R/runs/<key>/health_ok.json`` of every run (its ``scene/scene.json`` is read).

    Returns
    -------
    pandas.DataFrame
        The columns :data:`TIME_SCALE_COLUMNS`, sorted by kind, epsilon, phi and seed.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a scene.json is not a scene record.
    """
    rows = []
    for path in health_files:
        path = Path(path)
        scene = _scene(path.parent / "scene" / layout.RENDERED["spec"])
        scales = scene.time_scales
        key = parse_key(path)
        row = {"kind": key["kind"], "phi": float(key["phi"]), "epsilon_kBT": float(key["epsilon_kBT"]),
               "seed": int(key["seed"]), "start": scene.derived["start"]}
        row.update({c: getattr(scales, c) for c in TIME_SCALE_COLUMNS if c not in row})
        rows.append(row)
    df = pd.DataFrame(rows, columns=TIME_SCALE_COLUMNS)
    return df.sort_values(["kind", "epsilon_kBT", "phi", "seed"]).reset_index(drop=True)


def permeability_row(path: str | Path) -> dict:
    """One sedimentation run's k with its errors and drift.

    Parameters
    ----------
    path : str or Path
        ``runs/<key>/permeability.json`` (:class:`rbcsed.pipeline.analysis.permeability.PermeabilityResult`).

    Returns
    -------
    dict
        The :data:`PERMEABILITY_COLUMNS`: phi, epsilon and seed of the run's key; k (um^2) with its error
        (statistical and drift) and its statistical part; the drift between the two halves of the production
        window with its error and whether it is flagged; the Reynolds number, the run's label
        ``phi_hydrodynamic`` (NaN if the run has none) and the wall time.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the file is not a permeability record.
    """
    key = parse_key(Path(path).parent)
    res = _permeability(path)
    return {"phi": float(key["phi"]), "epsilon_kBT": float(key["epsilon_kBT"]), "seed": int(key["seed"]),
            "k_um2": float(res.k_um2), "k_err_um2": float(res.k_err_um2), "k_stat_err_um2": _num(res.k_stat_err_um2),
            "k_drift_um2": _num(res.k_drift_um2), "k_drift_err_um2": _num(res.k_drift_err_um2),
            "drift_flagged": bool(res.drift_flagged), "reynolds": float(res.reynolds),
            "phi_hydrodynamic": _num(res.labels.get("phi_hydrodynamic")), "wall_s": float(res.wall_s)}


PERMEABILITY_COLUMNS = ["phi", "epsilon_kBT", "seed", "k_um2", "k_err_um2", "k_stat_err_um2", "k_drift_um2",
                        "k_drift_err_um2", "drift_flagged", "reynolds", "phi_hydrodynamic", "wall_s"]


def permeability_table(files: Iterable[str | Path]) -> pd.DataFrame:
    """k(phi) of the sedimentation runs, one row per run (:func:`permeability_row`).

    Parameters
    ----------
    files : iterable of str or Path
        ``runs/<key>/permeability.json`` (:class:`rbcsed.pipeline.analysis.permeability.PermeabilityResult`).

    Returns
    -------
    pandas.DataFrame
        The columns :data:`PERMEABILITY_COLUMNS`, sorted by epsilon, phi and seed.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a file is not a permeability record.
    KeyError
        If a path lacks a Paramspace key (phi, epsilon_kBT, seed).
    """
    rows = [permeability_row(p) for p in files]
    return pd.DataFrame(rows, columns=PERMEABILITY_COLUMNS).sort_values(["epsilon_kBT", "phi", "seed"]).reset_index(
        drop=True)


def permeability_markdown_frame(df: pd.DataFrame) -> pd.DataFrame:
    """The k table as the report shows it.

    k ± its error (which includes the drift), the statistical part, and the drift beside it (flagged in bold when
    larger than 2 standard errors).

    Parameters
    ----------
    df : pandas.DataFrame
        The permeability table (:func:`permeability_table`).

    Returns
    -------
    pandas.DataFrame
        One row per run: phi, epsilon, seed, k with its error, the statistical error and the drift as text, the
        Reynolds number, phi_hydrodynamic and the wall time.
    """
    rows = []
    for r in df.to_dict(orient="records"):
        rows.append({"phi": r["phi"], "epsilon_kBT": r["epsilon_kBT"], "seed": r["seed"],
                     "k (um^2)": _value_err(r["k_um2"], r["k_err_um2"], 4),
                     "statistical error (um^2)": _value_err(r["k_stat_err_um2"], None, 2),
                     "k drift (um^2)": drift_cell(r["k_drift_um2"], r["k_drift_err_um2"]),
                     "reynolds": r["reynolds"], "phi_hydrodynamic": r["phi_hydrodynamic"], "wall_s": r["wall_s"]})
    return pd.DataFrame(rows)


def ck_input(table: pd.DataFrame, epsilon_kBT: float) -> pd.DataFrame:
    """The rows of one attraction depth in the columns of `rbcsed fit carman-kozeny` (phi, k_um2, k_err_um2).

    Parameters
    ----------
    table : pandas.DataFrame
        The permeability table (:func:`permeability_table`), with an ``epsilon_kBT`` column.
    epsilon_kBT : float
        The attraction depth (kBT), matched with :func:`numpy.isclose`.

    Returns
    -------
    pandas.DataFrame
        Columns phi, k_um2, k_err_um2 of the matching rows, re-indexed from 0.
    """
    sel = table[np.isclose(table["epsilon_kBT"].astype(float), float(epsilon_kBT))]
    return sel[["phi", "k_um2", "k_err_um2"]].reset_index(drop=True)


def carman_kozeny_table(fit_files: Iterable[str | Path]) -> pd.DataFrame:
    """One row per attraction depth: the Carman-Kozeny fit's a^2/kappa0 and phim with their errors, chi^2 per
    degree of freedom and whether phim sits on its bound 1.

    Parameters
    ----------
    fit_files : iterable of str or Path
        ``fits/carman_kozeny/epsilon_kBT~E.json`` (:class:`rbcsed.models.carman_kozeny.CarmanKozenyFit`).

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a file is not a Carman-Kozeny fit.
    """
    cols = ["epsilon_kBT", "a2_over_kappa0_um2", "a2_over_kappa0_err_um2", "phim", "phim_err", "chi2_red",
            "phim_at_bound"]
    rows = []
    for path in fit_files:
        eps = float(parse_key(path)["epsilon_kBT"])
        fit = _carman_kozeny(path)
        rows.append({"epsilon_kBT": eps, **{c: getattr(fit, c) for c in cols[1:]}})
    return pd.DataFrame(rows, columns=cols)


def paper_comparison_table(percolation_files: Iterable[str | Path], ck_files: Iterable[str | Path], *,
                           attraction_kBT: float, permeability_files: Iterable[str | Path] = ()) -> pd.DataFrame:
    """The study beside the paper's statements about its simulations (rbcsed.pipeline.paper_comparison): p(phi) from the
    runs' percolation.json (pooled as in :func:`percolation_table`), the Carman-Kozeny fit per epsilon, the box
    edge from the scene.json beside the first run (R/runs/<key>/scene/scene.json), and k per run from the
    sedimentation runs' permeability.json (:func:`permeability_table`).

    Parameters
    ----------
    percolation_files : iterable of str or Path
        The runs' ``percolation.json``.
    ck_files : iterable of str or Path
        The Carman-Kozeny fits ``.../carman_kozeny/epsilon_kBT~E.json``.
    attraction_kBT : float
        The attraction depth of the paper's statements (:data:`rbcsed.core.constants.PAPER_ATTRACTION_KBT`).
    permeability_files : iterable of str or Path
        The sedimentation runs' ``permeability.json``.

    Returns
    -------
    pandas.DataFrame
        :func:`rbcsed.pipeline.paper_comparison.compare`.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a file is not the record its name says.
    """
    from rbcsed.pipeline import paper_comparison
    percolation_files = list(percolation_files)
    perc = percolation_table(percolation_files)
    fits = {float(parse_key(p)["epsilon_kBT"]): _carman_kozeny(p) for p in ck_files}
    box_um = None
    for path in percolation_files:
        scene = Path(path).parent / "scene" / layout.RENDERED["spec"]
        if scene.is_file():
            box_um = float(_scene(scene).derived["box_edge_um"])
            break
    perm_files = list(permeability_files)
    perm = permeability_table(perm_files) if perm_files else None
    return paper_comparison.compare(perc, fits, box_um, attraction_kBT=attraction_kBT, perm=perm)


def esr_prediction_table(ck_files: Iterable[str | Path], esr_fit_files: Iterable[str | Path],
                         recordings: dict[str, dict], collapse: dict, phi0_values: Iterable[float],
                         t_s: float) -> pd.DataFrame:
    """The ESR after ``t_s`` that each Carman-Kozeny fit predicts for each phi0 (gamma = r_rbc^2 / (a^2/kappa0),
    Darras Suppl.; no delay t0), beside the collapse model at the configured gamma and phim (the paper's fit of
    16 samples by default) and the ESR of each fitted recording (with its own t0_s).

    Parameters
    ----------
    ck_files : iterable of str or Path
        The Carman-Kozeny fits (:class:`rbcsed.models.carman_kozeny.CarmanKozenyFit`).
    esr_fit_files : iterable of str or Path
        The recordings' fits (:class:`rbcsed.models.esr_fit.CollapseFitRecord`).
    recordings : dict
        The config's recordings ``{name: {path, phi0, h0_m}}``.
    collapse : dict
        The config's collapse-model parameters.
    phi0_values : iterable of float
        The initial hematocrits to predict.
    t_s : float
        The reading time (s).

    Returns
    -------
    pandas.DataFrame
        Columns source, phi0, gamma, phim, t0_s, esr_mm.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a fit file is not the record it should be.
    """
    from rbcsed.models.collapse import gamma_from_a2_over_kappa0

    rows = []
    for phi0 in phi0_values:  # the reference: the collapse model at the configured (paper) parameters
        rows.append({"source": "collapse model, config gamma and phim", "phi0": phi0, "gamma": collapse["gamma"],
                     "phim": collapse["phim"], "t0_s": 0.0,
                     "esr_mm": esr_1h_mm(phi0=phi0, phim=collapse["phim"], gamma=collapse["gamma"], t0_s=0.0,
                                         collapse=collapse, t_s=t_s)})
    for path in ck_files:
        eps = float(parse_key(path)["epsilon_kBT"])
        fit = _carman_kozeny(path)
        gamma = float(gamma_from_a2_over_kappa0(fit.a2_over_kappa0_um2 * units.UM2_TO_M2, r_rbc_m=collapse["r_rbc_m"]))
        phim = min(float(fit.phim), 1.0)
        # A fit whose phim sits on its bound 1 shows no pore closing: it is no Carman-Kozeny law, predict nothing.
        at_bound = bool(fit.phim_at_bound)
        source = f"Carman-Kozeny fit, epsilon = {eps:g} kBT"
        if at_bound:
            source += " (phim at its bound 1: not a Carman-Kozeny dependence, no prediction)"
        for phi0 in phi0_values:
            esr = esr_1h_mm(phi0=phi0, phim=phim, gamma=gamma, t0_s=0.0, collapse=collapse, t_s=t_s) \
                if phi0 < phim and not at_bound else float("nan")
            rows.append({"source": source, "phi0": phi0, "gamma": gamma,
                         "phim": phim, "t0_s": 0.0, "esr_mm": esr})
    for path in esr_fit_files:
        fit = _collapse_fit(path)
        name = Path(path).stem
        rec = recordings.get(name, {})
        esr = (_fit_esr_mm(fit, phi0=rec["phi0"], collapse={**collapse, "h0_m": rec.get("h0_m", collapse["h0_m"])},
                           t_s=t_s) if "phi0" in rec else float("nan"))
        rows.append({"source": f"recording {name}", "phi0": rec.get("phi0"), "gamma": fit.gamma,
                     "phim": fit.phim, "t0_s": fit.t0_s, "esr_mm": esr})
    return pd.DataFrame(rows, columns=["source", "phi0", "gamma", "phim", "t0_s", "esr_mm"])


# --- table: error against run time ----------------------------------------------------------------------------
def _bench_index(benchmarks: Iterable[str | Path]) -> dict[tuple[str, str], dict]:
    """{(rule, key): benchmark} for files named ``.../benchmarks/<rule>/<key>.tsv``."""
    out = {}
    for path in benchmarks:
        parts = Path(path).with_suffix("").parts
        i = len(parts) - 1 - list(reversed(parts)).index("benchmarks")
        rule, key = parts[i + 1], "/".join(parts[i + 2:])
        out[(rule, key)] = read_benchmark(path)
    return out


def _wall(bench: dict, *jobs: tuple[str, str]) -> tuple[float, float]:
    found = [bench[j] for j in jobs if j in bench]
    if not found:
        return float("nan"), float("nan")
    return sum(b["wall_s"] for b in found), sum(b["cpu_s"] for b in found)


def _run_key(path: Path) -> str:
    """The Paramspace key of a run folder path ``.../runs/<key>/<file>``."""
    parts = path.parent.parts
    i = len(parts) - 1 - list(reversed(parts)).index("runs")
    return "/".join(parts[i + 1:])


def error_vs_runtime_table(observables: Iterable[str | Path], benchmarks: Iterable[str | Path]) -> pd.DataFrame:
    """Each observable with its standard error beside the wall (and CPU) time of the jobs that produced it.

    percolation: p with the standard error sigma = (ci_high - ci_low) / (2 x 1.96) of its 95 % interval; time =
    LAMMPS run + analysis. permeability: k and its block-averaged error; time = run + analysis. ESR fits: gamma,
    phim, t0 with their covariance errors; time = the fit. Carman-Kozeny: a^2/kappa0 and phim; time = every
    sedimentation run and analysis of that epsilon + the fit. Collapse curves: the closed form (error <= 1e-10
    relative, tests/test_collapse.py) with the time of the curve. Convergence tables (``convergence.csv`` of
    ``rbcsed analyze convergence``): the error of k from the first 1/8, 1/4, 1/2 and all of one run's production,
    against that share of the run's wall time (rbcsed.pipeline.analysis.convergence).

    Parameters
    ----------
    observables : iterable of str or Path
        The workflow's result files: ``percolation.json`` and ``permeability.json`` of the runs, the ESR fits
        (``.../esr/<name>.json``), the collapse curves (``.../curves/<phi0>.json``), the convergence tables and the
        Carman-Kozeny fits (``.../carman_kozeny/epsilon_kBT~E.json``), each read through its artifact class.
    benchmarks : iterable of str or Path
        Snakemake benchmark files ``.../benchmarks/<rule>/<key>.tsv``.

    Returns
    -------
    pandas.DataFrame
        Columns observable, where, value, stderr, rel_stderr, wall_s, cpu_s.
    """
    bench = _bench_index(benchmarks)
    rows = []

    def add(observable, where, value, err, wall, cpu):
        rel = abs(err / value) if (err is not None and value not in (None, 0) and math.isfinite(err)) else None
        rows.append({"observable": observable, "where": where, "value": value, "stderr": err,
                     "rel_stderr": rel, "wall_s": wall, "cpu_s": cpu})

    from rbcsed.core.artifact import kind_of
    from rbcsed.models.carman_kozeny import CarmanKozenyFit
    from rbcsed.models.collapse import CollapseCurve
    from rbcsed.models.esr_fit import CollapseFitRecord
    from rbcsed.pipeline.analysis.percolation import PercolationRecord
    from rbcsed.pipeline.analysis.permeability import PermeabilityResult

    kinds = (PercolationRecord, PermeabilityResult, CollapseFitRecord, CollapseCurve, CarmanKozenyFit)
    sed_runs: dict[str, list[str]] = {}
    ck_fits: list[Path] = []
    for path in map(Path, observables):
        # a convergence table is CSV; every other observable is a JSON artifact, sorted by what it holds
        kind = None if path.suffix == ".csv" else kind_of(path, kinds)
        if kind is PercolationRecord:
            key = _run_key(path)
            res = _percolation(path)
            sigma = (float(res.ci_high) - float(res.ci_low)) / (2 * 1.96)
            add("p_percolating", key, float(res.p_percolating), sigma,
                *_wall(bench, ("scene_run", key), ("analyze_percolation", key)))
        elif kind is PermeabilityResult:
            key = _run_key(path)
            row = permeability_row(path)
            sed_runs.setdefault(f"{row['epsilon_kBT']:g}", []).append(key)
            add("k_um2", key, row["k_um2"], row["k_err_um2"],
                *_wall(bench, ("scene_run", key), ("analyze_permeability", key)))
        elif kind is CollapseFitRecord:
            fit = _collapse_fit(path)
            wall = _wall(bench, ("fit_esr", path.stem))
            for name, value, err in (("gamma", fit.gamma, fit.gamma_err), ("phim", fit.phim, fit.phim_err),
                                     ("t0_s", fit.t0_s, fit.t0_err_s)):
                add(f"{name} (ESR fit)", path.stem, value, err, *wall)
        elif kind is CollapseCurve:
            curve = _collapse_curve(path)
            add("dh_end_m (collapse curve)", path.stem, float(curve.dh_m[-1]), None,
                *_wall(bench, ("collapse_curve", path.stem)))
        elif kind is None:
            key = _run_key(path)
            for r in pd.read_csv(path).itertuples(index=False):
                add(f"{r.observable} (first {r.fraction:g} of one run)", key, float(r.estimate), float(r.stderr),
                    float(r.wall_s), float("nan"))
        else:  # a Carman-Kozeny fit
            ck_fits.append(path)  # its cost needs every permeability run of its epsilon: after this loop
    for ck in ck_fits:
        fit = _carman_kozeny(ck)
        eps = f"{float(parse_key(ck)['epsilon_kBT']):g}"
        jobs = [("fit_carman_kozeny", ck.stem)]
        for key in sed_runs.get(eps, []):
            jobs += [("scene_run", key), ("analyze_permeability", key)]
        wall = _wall(bench, *jobs)
        add("a2_over_kappa0_um2 (Carman-Kozeny)", ck.stem, fit.a2_over_kappa0_um2, fit.a2_over_kappa0_err_um2, *wall)
        add("phim (Carman-Kozeny)", ck.stem, fit.phim, fit.phim_err, *wall)
    return pd.DataFrame(rows, columns=["observable", "where", "value", "stderr", "rel_stderr", "wall_s", "cpu_s"])


# --- figures ---------------------------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path) -> None:
    """Save atomically (temporary file in the same folder, then rename) and close.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (saved at 120 dpi, tight bounding box, without software or date metadata).
    path : str or Path
        The file to write; its folder is created if missing, its suffix sets the format.

    Raises
    ------
    OSError
        If the folder or the file cannot be written.
    """
    import os

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=120, bbox_inches="tight", metadata={"Software": None, "CreationDate": None})
    os.replace(tmp, path)
    _pyplot().close(fig)


def _placeholder(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", wrap=True, transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])


def figure_percolation(table_csv: str | Path, out: str | Path) -> None:
    """p(phi) with its 95 % interval, equilibrium and sedimentation (Darras Fig. 1e).

    Parameters
    ----------
    table_csv : str or Path
        The report's percolation table (CSV of :func:`percolation_table`); an empty one gives a placeholder.
    out : str or Path
        The PNG to write.
    """
    plt = _pyplot()
    df = pd.read_csv(table_csv)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    if df.empty:
        _placeholder(ax, NO_SIMULATIONS)
    for (kind, eps), g in df.groupby(["kind", "epsilon_kBT"]):
        g = g.sort_values("phi")
        yerr = np.clip([g["p_percolating"] - g["ci_low"], g["ci_high"] - g["p_percolating"]], 0.0, None)
        ax.errorbar(g["phi"], g["p_percolating"], yerr=yerr, marker="o", capsize=3,
                    label=f"{kind}, epsilon = {eps:g} kBT")
    if not df.empty:
        ax.set(xlabel="hematocrit phi", ylabel="percolation probability p", ylim=(-0.05, 1.05))
        ax.legend(fontsize=8)
    ax.set_title("Percolation of the largest cluster in x and y")
    save_figure(fig, out)


def figure_structure(table_csv: str | Path, out: str | Path) -> None:
    """The structure against phi: contacts per cell and the face-to-face (rouleau) fraction, per kind and epsilon.

    Both with their standard errors (the percolation table; rbcsed.pipeline.analysis.structure).

    Parameters
    ----------
    table_csv : str or Path
        The report's percolation table (CSV of :func:`percolation_table`); an empty one gives a placeholder.
    out : str or Path
        The PNG to write.
    """
    plt = _pyplot()
    df = pd.read_csv(table_csv)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    if df.empty:
        _placeholder(axes[0], NO_SIMULATIONS)
    for (kind, eps), g in df.groupby(["kind", "epsilon_kBT"]):
        g = g.sort_values("phi")
        label = f"{kind}, epsilon = {eps:g} kBT"
        axes[0].errorbar(g["phi"], g["mean_contacts"], yerr=g["mean_contacts_err"], marker="o", capsize=3,
                         label=label)
        axes[1].errorbar(g["phi"], g["face_to_face_fraction"], yerr=g["face_to_face_fraction_err"], marker="o",
                         capsize=3, label=label)
    if not df.empty:
        axes[0].set(xlabel="hematocrit phi", ylabel="contacts per cell")
        axes[1].set(xlabel="hematocrit phi", ylabel="face-to-face fraction of contacts")
        axes[1].legend(fontsize=7)
    fig.suptitle("Structure of the cell network")
    fig.tight_layout()
    save_figure(fig, out)


def carman_kozeny_k_um2(phi, a2_over_kappa0_um2: float, phim: float) -> np.ndarray:
    """k = (a^2/kappa0) (phim - phi)^3 / phi^2, zero beyond phim.

    Darras Eq. 4, :func:`rbcsed.models.carman_kozeny.carman_kozeny_k_um2`.

    Parameters
    ----------
    phi : float or array_like
        Volume fractions.
    a2_over_kappa0_um2 : float
        The amplitude a^2/kappa0 (um^2).
    phim : float
        The maximal packing.

    Returns
    -------
    numpy.ndarray
        k (um^2), 0 where phi >= phim.
    """
    from rbcsed.models.carman_kozeny import carman_kozeny_k_um2 as k_um2

    phi = np.asarray(phi, float)
    return np.where(phi < phim, k_um2(phi, a2_over_kappa0_um2, phim), 0.0)


def figure_permeability(table_csv: str | Path, ck_files: Iterable[str | Path], out: str | Path) -> None:
    """k(phi) of the sedimentation runs with errors and the Carman-Kozeny fit (Darras Fig. 3b).

    Parameters
    ----------
    table_csv : str or Path
        The report's permeability table.
    ck_files : iterable of str or Path
        The Carman-Kozeny fits (:class:`rbcsed.models.carman_kozeny.CarmanKozenyFit`), one per epsilon.
    out : str or Path
        The PNG to write.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a fit file is not a Carman-Kozeny fit.
    """
    plt = _pyplot()
    df = pd.read_csv(table_csv)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    if df.empty:
        _placeholder(ax, NO_SIMULATIONS)
    fits = {f"{float(parse_key(p)['epsilon_kBT']):g}": _carman_kozeny(p) for p in ck_files}
    for eps, g in df.groupby("epsilon_kBT"):
        line = ax.errorbar(g["phi"], g["k_um2"], yerr=g["k_err_um2"], fmt="o", capsize=3,
                           label=f"simulation, epsilon = {eps:g} kBT")
        fit = fits.get(f"{float(eps):g}")
        if fit is not None:
            phi = np.linspace(0.8 * g["phi"].min(), min(1.1 * g["phi"].max(), fit.phim * 0.999), 200)
            ax.plot(phi, carman_kozeny_k_um2(phi, fit.a2_over_kappa0_um2, fit.phim),
                    color=line[0].get_color(),
                    label=f"Carman-Kozeny: a2/kappa0 = {fit.a2_over_kappa0_um2:.3g} um^2, phim = {fit.phim:.3g}")
    if not df.empty:
        ax.set(xlabel="hematocrit phi", ylabel="permeability k (um^2)", yscale="log")
        ax.legend(fontsize=7)
    ax.set_title("Permeability of the RBC network")
    save_figure(fig, out)


def figure_collapse_curves(curve_files: Iterable[str | Path], out: str | Path, *, collapse: dict,
                           recordings: dict[str, dict] | None = None,
                           fit_files: Iterable[str | Path] = ()) -> None:
    """Relative height reduction dh/h0 against time for each phi0 (Darras Fig. 2), with recordings if any.

    Parameters
    ----------
    curve_files : iterable of str or Path
        The collapse curves ``.../curves/phi0~P.json`` (:class:`rbcsed.models.collapse.CollapseCurve`).
    out : str or Path
        The PNG to write.
    collapse : dict
        The config's collapse-model parameters: ``h0_m`` (the fill height of the curves, m), ``drho_kg_per_m3``,
        ``viscosity_Pa_s``, ``g_m_per_s2``, ``r_rbc_m`` (the physics the recordings were fitted with).
    recordings : dict, optional
        The config's recordings ``{name: {path, phi0, h0_m}}``.
    fit_files : iterable of str or Path
        The recordings' fits (:class:`rbcsed.models.esr_fit.CollapseFitRecord`), named by the recording.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a fit file is not a collapse fit record.
    """
    h0_m = collapse["h0_m"]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for path in sorted(curve_files, key=lambda p: float(parse_key(p)["phi0"])):
        curve = _collapse_curve(path)
        t_h = np.asarray(curve.t_s, float) / units.S_PER_HOUR
        ax.plot(t_h, np.asarray(curve.dh_m, float) / h0_m, label=f"model, phi0 = {parse_key(path)['phi0']}")
    for path in fit_files:
        name = Path(path).stem
        rec = (recordings or {}).get(name, {})
        data = _read_recording(rec)
        if data is None:
            continue
        rec_h0 = rec.get("h0_m", h0_m)
        ax.plot(data[0] / units.S_PER_HOUR, (rec_h0 - data[1]) / rec_h0, "o", ms=2.5, alpha=0.6,
                label=f"recording {name}")
        fit = _collapse_fit(path)
        if math.isfinite(fit.gamma) and math.isfinite(fit.phim) and fit.gamma and fit.phim:
            from rbcsed.models.collapse import plasma_layer_m

            t = np.linspace(0.0, float(np.max(data[0])), 300)
            dh = plasma_layer_m(t, phi0=rec["phi0"], phim=fit.phim, gamma=fit.gamma, t0_s=_finite_or(fit.t0_s, 0.0),
                                h0_m=rec_h0, drho_kg_per_m3=collapse["drho_kg_per_m3"],
                                viscosity_Pa_s=collapse["viscosity_Pa_s"], g_m_per_s2=collapse["g_m_per_s2"],
                                r_rbc_m=collapse["r_rbc_m"])
            ax.plot(t / units.S_PER_HOUR, dh / rec_h0, "k--", lw=1, label=f"fit {name}")
    ax.set(xlabel="time t (h)", ylabel="plasma layer dh / h0")
    ax.legend(fontsize=7)
    ax.set_title("Gel collapse: interface height")
    save_figure(fig, out)


def _read_recording(rec: dict):
    """(t_s, h_m) of a recording of the config (``path``, ``phi0``, ``h0_m``: the schema fills its default), read with
    rbcsed.models.esr_fit.read_recordings (first sample of the file)."""
    if not rec:
        return None
    from rbcsed.models.esr_fit import read_recordings

    first_sample = read_recordings(rec["path"], phi0=rec["phi0"], h0_m=rec["h0_m"])[0]
    return np.asarray(first_sample.t_s, float), np.asarray(first_sample.h_m, float)


def master_curve_frame(collapse: dict, phi_min: float, phi_max: float, n: int) -> pd.DataFrame:
    """|dh/dt| against phi from rbcsed.models.collapse.interface_velocity_m_per_s (Darras Eq. 5, Fig. 3a).

    Parameters
    ----------
    collapse : dict
        The config's collapse-model parameters: ``phim``, ``gamma``, ``drho_kg_per_m3``, ``viscosity_Pa_s``,
        ``g_m_per_s2``, ``r_rbc_m`` (SI units).
    phi_min : float
        The smallest phi.
    phi_max : float
        The largest phi.
    n : int
        The number of points, evenly spaced.

    Returns
    -------
    pandas.DataFrame
        Columns phi, dh_dt_m_per_s (m/s, <= 0) and speed_mm_per_h (|dh/dt| in mm/h).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If a parameter or a phi is outside the model's range
        (:func:`rbcsed.models.collapse.interface_velocity_m_per_s`).
    """
    from rbcsed.models.collapse import interface_velocity_m_per_s

    phi = np.linspace(phi_min, phi_max, n)
    v = interface_velocity_m_per_s(phi, phim=collapse["phim"], gamma=collapse["gamma"],
                                   drho_kg_per_m3=collapse["drho_kg_per_m3"],
                                   viscosity_Pa_s=collapse["viscosity_Pa_s"], g_m_per_s2=collapse["g_m_per_s2"],
                                   r_rbc_m=collapse["r_rbc_m"])
    return pd.DataFrame({"phi": phi, "dh_dt_m_per_s": v, "speed_mm_per_h": np.abs(v) * 3.6e6})


def figure_master_curve(master_csv: str | Path, out: str | Path, *, recordings: dict[str, dict] | None = None,
                        fit_files: Iterable[str | Path] = ()) -> None:
    """Interface speed against the local hematocrit phi = phi0 h0 / h (Darras Fig. 3a), with recordings if any.

    Parameters
    ----------
    master_csv : str or Path
        The master curve (CSV of :func:`master_curve_frame`).
    out : str or Path
        The PNG to write.
    recordings : dict, optional
        The config's recordings ``{name: {path, phi0, h0_m}}``.
    fit_files : iterable of str or Path
        The recordings' fits, named by the recording: their names select the recordings drawn (the fits
        themselves are not read).

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a recording's file is unusable (:func:`rbcsed.models.esr_fit.read_recordings`).
    rbcsed.core.errors.ParameterError
        If a recording's columns or phi0 / h0 are refused.
    """
    plt = _pyplot()
    df = pd.read_csv(master_csv)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.plot(df["phi"], df["speed_mm_per_h"], "k-", label="collapse model (Eq. 5)")
    for path in fit_files:
        name = Path(path).stem
        rec = (recordings or {}).get(name, {})
        data = _read_recording(rec)
        if data is None or len(data[0]) < 2:
            continue
        from rbcsed.models.esr_fit import measured_velocities

        phi, v = measured_velocities(data[0], data[1], rec["phi0"], rec["h0_m"], min_drop_m=0.0)
        ok = v < 0
        ax.plot(phi[ok], -v[ok] * units.M_TO_MM * units.S_PER_HOUR, "o", ms=3, label=f"recording {name}")
    ax.set(xlabel="local hematocrit phi", ylabel="interface speed |dh/dt| (mm/h)", yscale="log")
    ax.legend(fontsize=7)
    ax.set_title("Velocity master curve")
    save_figure(fig, out)


def figure_error_vs_runtime(table_csv: str | Path, out: str | Path) -> None:
    """Relative standard error of each observable against the wall time spent on it (log-log).

    Parameters
    ----------
    table_csv : str or Path
        The error-against-run-time table (CSV of :func:`error_vs_runtime_table`); rows without a finite relative
        error and wall time are left out.
    out : str or Path
        The PNG to write.
    """
    plt = _pyplot()
    df = pd.read_csv(table_csv)
    df = df[np.isfinite(pd.to_numeric(df["rel_stderr"], errors="coerce"))
            & np.isfinite(pd.to_numeric(df["wall_s"], errors="coerce"))]
    fig, ax = plt.subplots(figsize=(5, 3.6))
    if df.empty:
        _placeholder(ax, "No observable with a standard error in this configuration\n"
                         "(simulations off and no ESR recordings).")
    prefix = df["observable"].str.contains(r"\(first ", regex=True)
    for obs, g in df[~prefix].groupby("observable"):
        ax.loglog(g["wall_s"].astype(float), g["rel_stderr"].astype(float), "o", label=obs)
    for i, (_where, g) in enumerate(df[prefix].groupby("where")):  # one line per run: its prefixes
        g = g.sort_values("wall_s")
        ax.loglog(g["wall_s"].astype(float), g["rel_stderr"].astype(float), "k.-", lw=0.8, alpha=0.6,
                  label="k from prefixes of one run" if i == 0 else None)
    if not df.empty:
        ax.set(xlabel="wall time spent (s)", ylabel="relative standard error")
        ax.legend(fontsize=7)
    ax.set_title("Error against run time")
    save_figure(fig, out)


# --- the index -------------------------------------------------------------------------------------------------
def write_index(out: str | Path, *, tables_md: Iterable[str | Path], figures: Iterable[str | Path],
                provenance: str | Path, snapshots: Iterable[str | Path] = ()) -> None:
    """results/report/README.md: what ran (preset, software), every table inline, every figure linked.

    Also the picture of each scene's last frame (``snapshots``, files named ``.../snapshots/<run key>.png``).

    Parameters
    ----------
    out : str or Path
        The index to write (``results/report/README.md``); figures and tables are linked relative to its folder.
    tables_md : iterable of str or Path
        The tables' Markdown files (:func:`write_table`), under the index's folder; each is inlined, with a link to
        its CSV beside it.
    figures : iterable of str or Path
        The figures, under the index's folder.
    provenance : str or Path
        The workflow's ``provenance.json`` (config, LAMMPS, packages, git, host, creation time).
    snapshots : iterable of str or Path, default ()
        The pictures of the scenes' last frames, labelled by their Paramspace keys.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the provenance file is missing, empty, not JSON or not a provenance record.
    ValueError
        If a figure or table is not under the index's folder.
    OSError
        If a table cannot be read or the index cannot be written.
    """
    from rbcsed.pipeline.provenance import ProvenanceRecord

    out = Path(out)
    prov = ProvenanceRecord.read(provenance)
    cfg = prov.config or {}
    lam = prov.lammps or {"error": "not recorded"}
    lammps = lam["version"] if "version" in lam else lam["error"]
    pk = prov.packages
    lines = [
        "# rbcsed report",
        "",
        f"Preset `{cfg.get('preset')}`; simulations {'on' if cfg.get('simulate') else 'off (config key simulate)'};"
        f" created {prov.created_utc} on {prov.host}.",
        f"Software: rbcsed {pk.get('rbcsed')}, LAMMPS {lammps}"
        f" (wheel {pk.get('lammps')}), Snakemake {pk.get('snakemake')}, git {prov.git['commit']}"
        f"{' (modified work tree)' if prov.git['dirty'] else ''}.",
        "The full configuration and all package versions are in [provenance.json](provenance.json).",
        "",
    ]
    if cfg.get("simulate"):
        amp = ((cfg.get("scene") or {}).get("gravity") or {}).get("amplification")
        if amp and float(amp) != 1.0:
            lines += [f"**Note:** the sedimentation simulations amplify gravity by a factor {float(amp):g}"
                      " (explicit config key scene.gravity.amplification) to lift the flow above thermal noise,"
                      " kept in the linear (Stokes) regime; k(phi) is a linear-response coefficient.", ""]
    lines += ["## Figures", ""]
    for fig in figures:
        rel = Path(fig).resolve().relative_to(out.parent.resolve())
        lines.append(f"![{Path(fig).stem}]({rel.as_posix()})")
    lines.append("")
    snapshots = list(snapshots)
    if snapshots:
        lines += ["## Snapshots: the last frame of each scene", "",
                  "Cells as triangulated membranes, the largest cluster red, other clusters one colour each, single "
                  "cells grey, the periodic box in black (rbcsed analyze snapshot; the analogue of Darras Fig. "
                  "1b/1c/1f).", ""]
        for snap in snapshots:
            rel = Path(os.path.relpath(Path(snap).resolve(), out.parent.resolve()))
            label = ", ".join(f"{k} {v}" for k, v in parse_key(snap).items())
            lines += [f"**{label}**", "", f"![{label}]({rel.as_posix()})", ""]
    for md in tables_md:
        rel = Path(md).resolve().relative_to(out.parent.resolve())
        lines += ["#" + Path(md).read_text().rstrip(), "",
                  f"(CSV: [{rel.with_suffix('.csv').as_posix()}]({rel.with_suffix('.csv').as_posix()}))", ""]
    write_text_atomic(out, "\n".join(lines) + "\n")
