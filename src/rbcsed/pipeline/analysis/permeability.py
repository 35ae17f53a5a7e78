"""Permeability k of the RBC network from one sedimentation run, and the table k(phi) across runs.

Darcy's law (Darras et al. 2022, PRL 128:088101, Eq. 3 and Fig. 3b), the package's one definition
:func:`rbcsed.models.darcy.darcy_permeability_um2`:

    k = U eta / G,      G = -dP/dz

with ``U`` the superficial velocity of the plasma relative to the cells (its volume flux per box cross-section) and
``G`` the driving pressure gradient. In a periodic sedimentation box there is no macroscopic pressure gradient: the
cells are pushed down and the plasma up with equal and opposite total forces F; the body force on the plasma per
unit plasma volume plays the role of G (paper Eq. 2), G = F / V_plasma (:mod:`rbcsed.pipeline.scene.derived`). A scene
measures U from the plasma's actual volume flux, U = sum_i (m_i / rho_i)(v_i,z - v_cells,z) / V_box (column
``v_usup_z``), so k needs no volume fraction. For fixed spheres in pressure-driven flow this is Zick &
Homsy's convention k/a^2 = 2/(9 phi K) (:mod:`rbcsed.validation.stokes_flow`).

Input format (what a sedimentation scene writes; documented in docs/analysis.md)
-------------------------------------------------------------------------------
1. A time series as written by LAMMPS ``fix ave/time ... mode scalar file permeability.dat`` whose header's last
   comment line names the columns, e.g. ``# TimeStep v_vrel_z v_fbody_z v_usup_z``:

   * ``TimeStep`` -- the step number;
   * ``v_vrel_z`` -- <v_fluid,z> - <v_cells,z> in um/us (fluid particles' mean minus membrane vertices' mean),
     positive along the fluid's body force;
   * ``v_fbody_z`` (optional) -- G in LAMMPS micro units pg/(um^2 us^2) (= 1e9 Pa/m). If absent, the metadata's
     ``body_force_density_micro`` is used;
   * ``v_usup_z`` (optional; every scene with a fluid writes it) -- U in um/us. Without it U = (1 - phi) v_rel,
     the superficial velocity of a fluid that fills the volume fraction 1 - phi (series from other tools).

2. A JSON of run metadata: ``phi`` (the mesh hematocrit; the table's phi), ``viscosity_pg_per_um_us`` (the
   simulated plasma viscosity, eta / S of a time-mapped run; 1 pg/(um us) = 1 mPa s), ``dt_us``, ``wall_s`` (wall
   time of the whole run), ``gravity_amplification`` (the explicit forcing factor of the scene, 1 for real
   gravity), ``body_force_density_micro`` (G; null if the series has it), ``equilibration_us`` (samples before it
   are dropped; null: the first 20 % of the series), ``density_kg_per_m3`` (null: the plasma's), and any labels
   (``seed``, ``epsilon_kBT``, ``kind``, ``phi_hydrodynamic``...), which are carried into the table
   (:class:`PermeabilityMetadata`, schema ``permeability_meta.schema.json``).

k is in um^2 (micro units: (pg/(um us)) (um/us) / (pg/(um^2 us^2)) = um^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rbcsed.core.artifact import LabelledArtifact
from rbcsed.core.constants import RBC_EQUIVALENT_RADIUS_UM
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.inputs import read_ave_time
from rbcsed.core.stats import block_average, drift_systematic_error
from rbcsed.core.units import KG_PER_M3_TO_MICRO_DENSITY
from rbcsed.models.darcy import darcy_permeability_um2

VREL_COLUMN = "v_vrel_z"
FBODY_COLUMN = "v_fbody_z"
SUPERFICIAL_COLUMN = "v_usup_z"
"""Optional: U = sum_plasma (m/rho)(v_z - v_cells,z) / V, the superficial velocity from the plasma's actual volume
flux. With it k = U eta / G (:func:`rbcsed.models.darcy.darcy_permeability_um2`), which does not need phi."""
STEP_COLUMN = "TimeStep"
DEFAULT_EQUILIBRATION_FRACTION = 0.2
DRIFT_FLAG_SIGMA = 2.0
"""A value whose half-window drift exceeds this many standard errors is flagged in the report."""


def write_ave_time(path, columns: dict[str, np.ndarray], title: str = "permeability series") -> None:
    """Write columns in the ``fix ave/time`` layout :func:`rbcsed.core.inputs.read_ave_time` reads.

    For tests and converters: a title comment line, a comment line naming the columns, then one row per sample (the
    first column written as an integer, the step number; the others with 10 significant digits).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (overwritten).
    columns : dict of str to numpy.ndarray
        ``{column name: values}``, in file order, all of one length; the first is the step column.
    title : str, default "permeability series"
        Named in the first comment line.

    Raises
    ------
    OSError
        If the file cannot be written.
    ValueError
        If the columns differ in length.
    """
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with open(path, "w") as f:
        f.write(f"# Time-averaged data for {title}\n# {' '.join(names)}\n")
        for row in data:
            f.write(" ".join(f"{int(v)}" if k == 0 else f"{v:.10g}" for k, v in enumerate(row)) + "\n")


def superficial_velocity_um_per_us(vrel_um_per_us, phi, superficial_um_per_us=None):
    """U: the measured volume flux ``superficial_um_per_us`` (``v_usup_z``) if given, else (1 - phi) v_rel.

    The fallback is the superficial velocity of a fluid filling the volume fraction 1 - phi; elementwise.

    Parameters
    ----------
    vrel_um_per_us : array_like
        v_rel = <v_fluid,z> - <v_cells,z> (um/us), used only without ``superficial_um_per_us``.
    phi : float
        The volume fraction of the cells.
    superficial_um_per_us : array_like, optional
        The measured superficial velocity (um/us); default None, use (1 - phi) v_rel.

    Returns
    -------
    numpy.ndarray
        U (um/us), as floats.
    """
    if superficial_um_per_us is not None:
        return np.asarray(superficial_um_per_us, dtype=float)
    return (1.0 - phi) * np.asarray(vrel_um_per_us, dtype=float)


@dataclass
class PermeabilityResult(LabelledArtifact):
    """``permeability.json``: k of one run with its error and what it cost (one dataclass per artifact,
    :mod:`rbcsed.core.artifact`).

    ``k_err_um2`` = sqrt(k_stat_err^2 + k_sys_err^2): the block-averaged standard error of the mean
    (``k_stat_err_um2``, Flyvbjerg & Petersen 1989) and the systematic error of a drifting window
    (``k_sys_err_um2`` = :func:`rbcsed.core.stats.drift_systematic_error` of the half-window drift ``k_drift_um2`` =
    <k>_second half - <k>_first half, whose standard error is ``k_drift_err_um2``). ``drift_flagged``: |drift| >
    2 drift errors; ``steady``: |drift| <= 3 drift errors (``drift_sigma`` = |drift| / drift error).

    In the JSON the run's ``labels`` (the scalar metadata that is not an input of k: ``kind``, ``seed``,
    ``epsilon_kBT``, ``phi_hydrodynamic``, ...) follow the fields at the top level, as table columns do; every
    field is required, every other key is a label."""

    SCHEMA = "permeability.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "permeability record"

    phi: float
    k_um2: float
    k_err_um2: float
    n_samples: int
    n_blocks: int
    sim_time_us: float
    equilibration_us: float
    wall_s: float
    steady: bool
    drift_sigma: float
    k_stat_err_um2: float = float("nan")
    k_drift_um2: float = float("nan")
    k_drift_err_um2: float = float("nan")
    k_sys_err_um2: float = 0.0
    drift_flagged: bool = False
    gravity_amplification: float = 1.0
    reynolds: float = float("nan")
    labels: dict = field(default_factory=dict)


@dataclass
class PermeabilityMetadata(LabelledArtifact):
    """``permeability_meta.json``: what the analysis needs beside a run's ``permeability.dat`` (module docstring,
    input 2), written by :func:`rbcsed.pipeline.scene.run.permeability_metadata` or by hand for a series of
    another tool.

    ``viscosity_pg_per_um_us`` is the viscosity the simulation used (eta / S of a time-mapped run), so that k = U
    eta / G is physical with the simulated U. ``body_force_density_micro`` (G) is None when the series has a
    ``v_fbody_z`` column; ``equilibration_us`` None drops the first 20 % of the series; ``density_kg_per_m3`` None
    takes the plasma's for the Reynolds number. As in :class:`PermeabilityResult` the run's labels (``kind``,
    ``seed``, ``epsilon_kBT``, ...) follow the fields at the top level of the JSON: every field is required (null
    where allowed), every other key is a label, carried into the table."""

    SCHEMA = "permeability_meta.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "run metadata"

    phi: float
    viscosity_pg_per_um_us: float
    dt_us: float
    wall_s: float
    gravity_amplification: float
    body_force_density_micro: float | None = None
    equilibration_us: float | None = None
    density_kg_per_m3: float | None = None
    labels: dict = field(default_factory=dict)


def load_metadata(path) -> PermeabilityMetadata:
    """The run metadata JSON beside ``permeability.dat`` (:class:`PermeabilityMetadata`).

    Parameters
    ----------
    path : str or os.PathLike
        The metadata file (``permeability_meta.json``).

    Returns
    -------
    PermeabilityMetadata

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the file is missing, empty or not JSON, holds NaN or Infinity, or breaks the schema (a required key
        missing, a value of the wrong type or out of range).
    """
    return PermeabilityMetadata.read(path)


def permeability_from_series(step, vrel_um_per_us, body_force_density_micro, *, phi, viscosity_pg_per_um_us,
                             dt_us, wall_s, gravity_amplification, equilibration_us=None, labels=None,
                             n_blocks=None, density_kg_per_m3=None,
                             superficial_um_per_us=None) -> PermeabilityResult:
    """k of one run from its series (see the module docstring).

    Samples before ``equilibration_us`` are dropped (default: the first 20 %). ``steady`` is False when the means of
    the two halves of the production part differ by more than 3 combined standard errors (``drift_sigma`` says by
    how many), ``drift_flagged`` when by more than 2; the error ``k_err_um2`` includes the drift (see
    :class:`PermeabilityResult`).

    ``reynolds``: the particle Reynolds number Re = rho U 2a / eta of the flow through the cells, with U the
    superficial velocity and a = 2.82 um the radius of the sphere of an RBC's volume (the definition of van der
    Hoef et al. 2005, J. Fluid Mech. 528:233, used for the sphere arrays of rbcsed.validation.sphere_arrays); rho
    defaults to the plasma's 1020.5 kg/m^3 (rbcsed.core.constants). Re << 1: the Stokes regime Darcy's law
    assumes.

    k = U eta / G (:func:`rbcsed.models.darcy.darcy_permeability_um2`) with U the series ``superficial_um_per_us``
    (the plasma's actual volume flux) if given, else (1 - phi) v_rel.

    Parameters
    ----------
    step : array_like
        The step numbers (``TimeStep``), increasing from sample to sample; at least 2.
    vrel_um_per_us : array_like
        v_rel = <v_fluid,z> - <v_cells,z> per sample (um/us), finite.
    body_force_density_micro : float or array_like
        G, the body force per unit plasma volume (pg/(um^2 us^2) = 1e9 Pa/m), one value or one per sample; finite
        and > 0.
    phi : float
        The mesh hematocrit, in (0, 1) (the table's phi).
    viscosity_pg_per_um_us : float
        The plasma viscosity eta (pg/(um us)), > 0: the simulated one (eta / S of a time-mapped run).
    dt_us : float
        The timestep (us), > 0.
    wall_s : float
        The wall time of the whole run (s), >= 0.
    equilibration_us : float, optional
        Samples earlier than this (us after the first) are dropped, >= 0; default None, the first 20 % of the
        series.
    gravity_amplification : float
        The scene's explicit forcing factor (1 for real gravity), carried into the result.
    labels : dict, optional
        Labels carried into the result (``seed``, ``epsilon_kBT``, ``kind``, ...); default none.
    n_blocks : int, optional
        Number of blocks of the block average, in [2, production samples]; default None, the automatic plateau
        search (:func:`rbcsed.core.stats.block_average`).
    density_kg_per_m3 : float, optional
        The plasma density rho of the Reynolds number (kg/m^3), > 0; default None, the plasma's 1020.5 kg/m^3.
    superficial_um_per_us : array_like, optional
        The measured superficial velocity U per sample (``v_usup_z``, um/us), finite; default None, U = (1 - phi)
        v_rel.

    Returns
    -------
    PermeabilityResult
        k (um^2) with its statistical, drift and total errors, the sample and block counts, the production time and
        the equilibration (us), the drift test, the Reynolds number and the labels.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If phi, the viscosity, dt_us, wall_s, equilibration_us, n_blocks or the density is out of range, the steps
        do not increase (or there are fewer than 2), a series holds a non-finite value, G is not > 0, or fewer than
        16 samples remain after the equilibration.
    """
    phi = check_range("phi", phi, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    eta = check_range("viscosity_pg_per_um_us", viscosity_pg_per_um_us, 0.0, None, low_inclusive=False,
                      unit="pg/(um us)")
    dt_us = check_range("dt_us", dt_us, 0.0, None, low_inclusive=False, unit="us")
    wall_s = check_range("wall_s", wall_s, 0.0, None, unit="s")
    step = np.asarray(step, dtype=float)
    if step.size < 2 or np.any(np.diff(step) <= 0):
        raise ParameterError("TimeStep", step[:3].tolist(), "must increase from sample to sample")
    for name, x in (("v_vrel_z", vrel_um_per_us), ("body force density", body_force_density_micro),
                    (SUPERFICIAL_COLUMN, superficial_um_per_us)):
        if x is None:
            continue
        x = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(x)):
            raise ParameterError(name, float(x[~np.isfinite(x)].flat[0]), "must be finite in every sample")
    t_us = (step - step[0]) * dt_us
    fb = np.broadcast_to(np.asarray(body_force_density_micro, dtype=float), step.shape)
    if np.any(fb <= 0):
        raise ParameterError("body force density", float(fb.min()), "must be > 0 (along the measured velocity)")
    if equilibration_us is None:
        equilibration_us = DEFAULT_EQUILIBRATION_FRACTION * t_us[-1]
    equilibration_us = check_range("equilibration_us", equilibration_us, 0.0, None, unit="us")
    keep = t_us >= equilibration_us
    u_sup = superficial_velocity_um_per_us(vrel_um_per_us, phi, superficial_um_per_us)[keep]
    k_t = darcy_permeability_um2(u_sup, eta, fb[keep])
    if k_t.size < 16:
        raise ParameterError("production samples", int(k_t.size),
                             "must be >= 16 after the equilibration (longer run or denser fix ave/time)")
    if n_blocks is not None:
        n_blocks = int(check_range("n_blocks", n_blocks, 2, k_t.size))
    est = block_average(k_t, n_blocks=n_blocks)
    if density_kg_per_m3 is None:
        from rbcsed.core.constants import PLASMA_DENSITY_KG_PER_M3 as density_kg_per_m3
    rho = check_range("density_kg_per_m3", density_kg_per_m3, 0.0, None, low_inclusive=False, unit="kg/m^3")
    superficial = abs(float(np.mean(u_sup)))
    # micro units: rho pg/um^3 = 1e-3 kg/m^3 x ..., eta pg/(um us)
    reynolds = rho * KG_PER_M3_TO_MICRO_DENSITY * superficial * 2.0 * RBC_EQUIVALENT_RADIUS_UM / eta
    half = k_t.size // 2
    a, b = block_average(k_t[:half]), block_average(k_t[half:2 * half])
    comb = math.hypot(a.stderr, b.stderr)
    drift = abs(a.mean - b.mean) / comb if comb > 0 else (0.0 if a.mean == b.mean else math.inf)
    k_drift = float(b.mean - a.mean)
    k_sys = drift_systematic_error(k_drift, comb, DRIFT_FLAG_SIGMA)
    return PermeabilityResult(
        phi=phi, k_um2=est.mean, k_err_um2=float(math.hypot(est.stderr, k_sys)), n_samples=int(k_t.size),
        n_blocks=est.n_blocks, k_stat_err_um2=est.stderr, k_drift_um2=k_drift, k_drift_err_um2=float(comb),
        k_sys_err_um2=float(k_sys), drift_flagged=bool(drift > DRIFT_FLAG_SIGMA),
        sim_time_us=float(t_us[keep][-1] - t_us[keep][0]), equilibration_us=float(equilibration_us),
        wall_s=wall_s, steady=bool(drift <= 3.0), drift_sigma=float(drift),
        gravity_amplification=float(gravity_amplification), reynolds=float(reynolds), labels=dict(labels or {}))


def production_series(series_path, metadata_path):
    """(time_us, k_t) of the production part of a run and its metadata.

    The per-sample k series that :func:`permeability_from_run` averages (used by the error-against-run-time
    analysis).

    Parameters
    ----------
    series_path : str or os.PathLike
        The run's ``fix ave/time`` file (``permeability.dat``).
    metadata_path : str or os.PathLike
        Its metadata JSON (:func:`load_metadata`).

    Returns
    -------
    tuple
        ``(t_us, k_t, meta)``: the production samples' times (us since the first sample) and k (um^2), and the
        metadata.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the series or the metadata file is unusable (:func:`rbcsed.core.inputs.read_ave_time`,
        :func:`load_metadata`).
    rbcsed.core.errors.ParameterError
        If the series lacks the ``TimeStep`` or ``v_vrel_z`` column, or G is neither a column nor in the metadata.
    """
    cols = read_ave_time(series_path, "time series", required=(STEP_COLUMN,), step_column=STEP_COLUMN)
    meta = load_metadata(metadata_path)
    step, vrel, fb = _columns(cols, meta, series_path)
    t_us = (step - step[0]) * meta.dt_us
    eq = meta.equilibration_us if meta.equilibration_us is not None else DEFAULT_EQUILIBRATION_FRACTION * t_us[-1]
    keep = t_us >= eq
    u_sup = superficial_velocity_um_per_us(vrel, meta.phi, cols.get(SUPERFICIAL_COLUMN))
    k_t = darcy_permeability_um2(u_sup[keep], meta.viscosity_pg_per_um_us, np.broadcast_to(fb, step.shape)[keep])
    return t_us[keep], k_t, meta


def _columns(cols, meta, series_path):
    for name in (STEP_COLUMN, VREL_COLUMN):
        if name not in cols:
            raise ParameterError(f"column {name!r}", sorted(cols), f"must be in {series_path}")
    if FBODY_COLUMN in cols:
        fb = cols[FBODY_COLUMN]
    elif meta.body_force_density_micro is not None:
        fb = np.asarray(meta.body_force_density_micro)
    else:
        raise ParameterError("body force density", None,
                             f"needs a {FBODY_COLUMN!r} column or 'body_force_density_micro' in the metadata")
    return cols[STEP_COLUMN], cols[VREL_COLUMN], fb


def permeability_from_run(series_path, metadata_path, n_blocks=None) -> PermeabilityResult:
    """k of one sedimentation run from its ``fix ave/time`` file and metadata JSON (module docstring).

    Parameters
    ----------
    series_path : str or os.PathLike
        The run's ``fix ave/time`` file (``permeability.dat``).
    metadata_path : str or os.PathLike
        Its metadata JSON (:func:`load_metadata`); its scalar keys that are not inputs of k become the labels.
    n_blocks : int, optional
        Number of blocks of the block average; default None, the automatic search
        (:func:`permeability_from_series`).

    Returns
    -------
    PermeabilityResult

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the series or the metadata file is unusable (:func:`rbcsed.core.inputs.read_ave_time`,
        :func:`load_metadata`).
    rbcsed.core.errors.ParameterError
        If the series lacks the ``TimeStep`` or ``v_vrel_z`` column, G is neither a column nor in the metadata, or
        :func:`permeability_from_series` refuses the data.
    """
    cols = read_ave_time(series_path, "time series", required=(STEP_COLUMN,), step_column=STEP_COLUMN)
    meta = load_metadata(metadata_path)
    step, vrel, fb = _columns(cols, meta, series_path)
    labels = {k: v for k, v in meta.labels.items() if isinstance(v, (str, int, float, bool))}
    return permeability_from_series(
        step, vrel, fb, phi=meta.phi, viscosity_pg_per_um_us=meta.viscosity_pg_per_um_us, dt_us=meta.dt_us,
        wall_s=meta.wall_s, equilibration_us=meta.equilibration_us, gravity_amplification=meta.gravity_amplification,
        labels=labels, n_blocks=n_blocks, density_kg_per_m3=meta.density_kg_per_m3,
        superficial_um_per_us=cols.get(SUPERFICIAL_COLUMN))


def permeability_table(results):
    """k(phi) across runs as a table sorted by phi.

    Parameters
    ----------
    results : iterable of PermeabilityResult
        One record per run.

    Returns
    -------
    pandas.DataFrame
        First the columns ``phi,k_um2,k_err_um2`` (the input of ``rbcsed fit carman-kozeny``), then every other
        field and label of the records (their ``to_json()`` keys but ``schema_version``).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If there is no record.
    """
    import pandas as pd

    rows = []
    for r in results:
        row = r.to_json()
        del row["schema_version"]
        rows.append(row)
    if not rows:
        raise ParameterError("runs", 0, "must be at least one")
    df = pd.DataFrame(rows)
    first = ["phi", "k_um2", "k_err_um2"]
    return df[first + [c for c in df.columns if c not in first]].sort_values("phi", kind="stable").reset_index(
        drop=True)


def combine_seeds(table):
    """One row per phi: inverse-variance weighted mean of k over runs (seeds) at that phi, its error, and the runs'
    total wall time.

    If the runs scatter more than their errors say (chi2/dof > 1), the error is inflated by sqrt(chi2/dof)
    (Particle Data Group scale factor).

    Parameters
    ----------
    table : pandas.DataFrame
        Columns ``phi``, ``k_um2``, ``k_err_um2`` and optionally ``wall_s`` and ``gravity_amplification``
        (:func:`permeability_table`).

    Returns
    -------
    pandas.DataFrame
        Columns ``phi``, ``k_um2``, ``k_err_um2``, ``n_runs`` and, if in ``table``, ``wall_s`` (the sum) and
        ``gravity_amplification`` (the largest), sorted by phi.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If an error ``k_err_um2`` is not > 0.
    """
    import pandas as pd

    out = []
    for phi, g in table.groupby("phi", sort=True):
        k, e = g["k_um2"].to_numpy(float), g["k_err_um2"].to_numpy(float)
        if np.any(e <= 0):
            raise ParameterError("k_err_um2", float(e.min()), "must be > 0 to combine runs")
        w = 1.0 / e**2
        mean = float(np.sum(w * k) / np.sum(w))
        err = float(1.0 / math.sqrt(np.sum(w)))
        if k.size > 1:
            chi2 = float(np.sum(w * (k - mean) ** 2) / (k.size - 1))
            err *= max(1.0, math.sqrt(chi2))
        row = {"phi": phi, "k_um2": mean, "k_err_um2": err, "n_runs": int(k.size)}
        if "wall_s" in g:
            row["wall_s"] = float(g["wall_s"].sum())
        if "gravity_amplification" in g:
            row["gravity_amplification"] = float(g["gravity_amplification"].max())
        out.append(row)
    return pd.DataFrame(out)
