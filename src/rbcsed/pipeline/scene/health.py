"""The health record of a scene run: is what it produced a result, or a failure to be thrown away?

Every run writes ``health.json`` (atomically, last), a :class:`HealthRecord`, with

- ``status``: ``ok`` | ``failed`` | ``incomplete`` (stopped before the last step without an error: resume it);
- ``cause`` and ``message`` when not ok: a LAMMPS error diagnosed by :func:`rbcsed.lammps.run.diagnose` (lost
  atoms, NaN, bond atoms missing, WLC bond at maximum extension...), an early stop by one of the scene's ``fix halt``
  guards (``halt_bond``, ``halt_speed``, ``halt_area``, ``halt_volume``), or a health bar missed at the end;
- ``nan_or_lost_atoms``; ``max_bond_length_um`` and ``max_bond_extension`` (over the rest length of the mean
  edge) and ``max_bond_over_lmax``; ``area_drift_max`` / ``volume_drift_max`` (worst cell over the run, from
  ``fix rbc/areavolume``) and ``area_drift_per_cell`` / ``volume_drift_per_cell`` (each cell, last frame);
  ``leakage`` (fluid scenes, via :mod:`rbcsed.components.coupling`); ``energy_drift_rel``; ``dt_us`` and
  ``dt_limited_by``;
- ``healthy``: True only when status is ok and every bar below is met.

A measurement a run did not reach (it failed before its end) is ``null``.

Bars: area and volume within ``DRIFT_BAR`` (5 %) of the rest values for every cell; normalised leakage
<= ``LEAKAGE_BAR`` (0.5 % of the near-membrane fluid per viscous time); no NaN.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rbcsed.core.artifact import Artifact
from rbcsed.core.constants import EVANS_FUNG_R0_UM
from rbcsed.pipeline.scene import layout

DRIFT_BAR = 0.05
LEAKAGE_BAR = 0.005

HALT_CAUSES = {
    "halt_bond": ("bond_max_extension", "a membrane spring came within 3 % of its WLC maximum extension"),
    "halt_speed": ("velocity_blowup", "an atom moved more than 0.2 interaction lengths in one step (unstable "
                                      "integration: timestep too large for the forces)"),
    "halt_area": ("area_drift", "a cell's area deviated from its rest value by more than the halt limit"),
    "halt_volume": ("volume_drift", "a cell's volume deviated from its rest value by more than the halt limit"),
}

DIAGNOSTIC_COLUMNS = ("step", "time_us", "pe", "temp", "membrane_temp", "etotal", "bond_max_um", "speed_max",
                      "area_dev_max", "volume_dev_max")


def find_halt(log_text: str) -> tuple[str, str] | None:
    """(cause, message) if one of the scene's fix halt guards stopped the run, else None.

    Parameters
    ----------
    log_text : str
        The LAMMPS log (or screen output) of the run.

    Returns
    -------
    tuple of (str, str) or None
        The cause (of :data:`HALT_CAUSES`, or ``halt`` for another fix) and a message with its meaning, the step and
        the value; None if no ``Fix halt condition ... met`` line is found.
    """
    m = re.search(r"Fix halt condition for fix-id (\S+) met on step (\d+) with value (\S+)", log_text)
    if not m:
        return None
    fix_id, step, value = m.groups()
    cause, meaning = HALT_CAUSES.get(fix_id, ("halt", f"fix {fix_id} stopped the run"))
    return cause, f"{meaning}: stopped at step {step} (value {value})"


def read_series(path: str | Path) -> np.ndarray:
    """Rows of a ``fix ave/time`` file (comment lines skipped), shape (n, n_columns); empty (0, 0) if none.

    Parameters
    ----------
    path : str or Path
        The file (e.g. the scene's ``diagnostics.dat``).

    Returns
    -------
    numpy.ndarray
        The rows as floats, shape (n, n_columns), or shape (0, 0) if the file holds no data row.

    Raises
    ------
    OSError
        If the file cannot be read.
    ValueError
        If a value is not a number or the rows differ in length.
    """
    rows = []
    for line in Path(path).read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            rows.append([float(v) for v in line.split()])
    return np.array(rows) if rows else np.zeros((0, 0))


def cell_area_volume(positions_um: np.ndarray, triangles: np.ndarray, n_cells: int, nv: int
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Area and enclosed volume of each cell (unwrapped vertices, cell-major), divergence theorem for V.

    Parameters
    ----------
    positions_um : numpy.ndarray
        The vertices (n_cells x nv, 3) in um, unwrapped (every cell whole), cell after cell.
    triangles : numpy.ndarray
        The triangles of the cell template (nt, 3), vertex indices within one cell.
    n_cells : int
        The number of cells.
    nv : int
        Vertices per cell.

    Returns
    -------
    tuple of numpy.ndarray
        ``(area, volume)``, each of shape (n_cells,), in um^2 and um^3.

    Raises
    ------
    ValueError
        If ``positions_um`` does not hold n_cells x nv points of 3 coordinates.
    """
    x = positions_um.reshape(n_cells, nv, 3)
    x = x - x.mean(axis=1, keepdims=True)
    t = x[:, triangles]  # (n_cells, nt, 3, 3)
    cross = np.cross(t[:, :, 1] - t[:, :, 0], t[:, :, 2] - t[:, :, 0])
    area = 0.5 * np.linalg.norm(cross, axis=-1).sum(axis=1)
    vol = np.einsum("cti,cti->ct", t[:, :, 0], np.cross(t[:, :, 1], t[:, :, 2])).sum(axis=1) / 6.0
    return area, vol


def read_final_dump(path: str | Path, box_um: float) -> dict:
    """Atoms of ``write_dump ... id type mol x y z ix iy iz`` sorted by id: types, unwrapped positions.

    Parameters
    ----------
    path : str or Path
        The dump file (one frame).
    box_um : float
        The edge of the cubic periodic box (um), for the unwrapping x + box (ix, iy, iz).

    Returns
    -------
    dict
        ``id``, ``type`` and ``mol`` (int arrays) and ``x`` (unwrapped positions, (n, 3), um), sorted by id.

    Raises
    ------
    OSError
        If the file cannot be read.
    StopIteration
        If the file has no ``ITEM: ATOMS`` line.
    ValueError
        If an atom line holds a value that is not a number, or the lines differ in length.
    """
    lines = Path(path).read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    arr = np.array([ln.split() for ln in lines[start:] if ln.strip()], dtype=float)
    arr = arr[np.argsort(arr[:, 0])]
    x = arr[:, 3:6] + box_um * arr[:, 6:9]
    return {"id": arr[:, 0].astype(int), "type": arr[:, 1].astype(int), "mol": arr[:, 2].astype(int), "x": x}


def energy_drift(etotal: np.ndarray) -> float:
    """Relative change of the total energy between the first and the last tenth of the run.

    Thermostatted scenes exchange energy with the bath, so this is a diagnostic, not a bar.

    Parameters
    ----------
    etotal : numpy.ndarray
        The total energy series of the run.

    Returns
    -------
    float
        (mean of the last tenth - mean of the first tenth) / |mean of the first tenth| (at least one sample each);
        0 for fewer than 2 samples.
    """
    if len(etotal) < 2:
        return 0.0
    k = max(1, len(etotal) // 10)
    first, last = float(np.mean(etotal[:k])), float(np.mean(etotal[-k:]))
    scale = max(abs(first), 1e-300)
    return (last - first) / scale


@dataclass
class HealthRecord(Artifact):
    """``health.json``: the health record of a scene run (module docstring; one dataclass per artifact,
    :mod:`rbcsed.core.artifact`). ``scene`` is the run's spec (as in ``scene.json``), ``segments`` the restartable
    segments it ran in, ``timing`` the LAMMPS timing breakdown of the last one; ``signal`` the signal that stopped
    an interrupted run. Fields after ``signal`` are the measurements of a run that reached its last step (None
    otherwise)."""

    SCHEMA = "health.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "health record"

    status: str
    healthy: bool = False
    cause: str | None = None
    message: str | None = None
    scene: dict = field(default_factory=dict)
    components: list = field(default_factory=list)
    n_steps: int = 0
    dt_us: float = float("nan")
    dt_limited_by: str = ""
    dt_limits_us: dict = field(default_factory=dict)
    segments: list = field(default_factory=list)
    wall_s: float | None = None
    timing: dict | None = None
    signal: int | None = None
    nan_or_lost_atoms: bool | None = None
    max_bond_length_um: float | None = None
    max_bond_extension: float | None = None
    max_bond_over_lmax: float | None = None
    area_drift_max: float | None = None
    volume_drift_max: float | None = None
    energy_drift_rel: float | None = None
    membrane_temperature_K_last: float | None = None
    steps_recorded: int | None = None
    area_drift_per_cell: list | None = None
    volume_drift_per_cell: list | None = None
    leakage: dict | None = None


def assess(record: HealthRecord) -> HealthRecord:
    """Decide whether a finished run is healthy.

    Parameters
    ----------
    record : HealthRecord
        The record of a run that ended.

    Returns
    -------
    HealthRecord
        A copy with ``healthy`` set and, when a bar is missed, ``status`` failed with its ``cause`` and
        ``message``; a record whose status is not ok is returned unhealthy as it is.
    """
    if record.status != "ok":
        return replace(record, healthy=False)
    problems = []
    if record.nan_or_lost_atoms:
        problems.append(("nan", "NaN in the diagnostics"))
    if record.area_drift_max is not None and record.area_drift_max > DRIFT_BAR:
        problems.append(("area_drift", f"a cell's area drifted by {record.area_drift_max:.3g} > {DRIFT_BAR}"))
    if record.volume_drift_max is not None and record.volume_drift_max > DRIFT_BAR:
        problems.append(("volume_drift", f"a cell's volume drifted by {record.volume_drift_max:.3g} > {DRIFT_BAR}"))
    leak = record.leakage["normalised"] if record.leakage else None
    if leak is not None and leak > LEAKAGE_BAR:
        problems.append(("leakage", f"normalised leakage {leak:.3g} > {LEAKAGE_BAR} (fluid crossed membranes)"))
    if problems:
        return replace(record, status="failed", healthy=False, cause=problems[0][0],
                       message="; ".join(p[1] for p in problems))
    return replace(record, healthy=True)


def health_from_outputs(scene, diagnostics: np.ndarray, final_dump: Path | None,
                        mesh_triangles: np.ndarray, base: HealthRecord) -> HealthRecord:
    """The health record of a run that reached its last step.

    Parameters
    ----------
    scene : rbcsed.pipeline.scene.compose.SceneRecord
        Its ``scene.json``.
    diagnostics : numpy.ndarray
        The joined diagnostics series (columns :data:`DIAGNOSTIC_COLUMNS`).
    final_dump : Path or None
        The last frame (``write_dump`` of the last segment), if written.
    mesh_triangles : numpy.ndarray
        The triangles of the cell template.
    base : HealthRecord
        The record so far (status, timestep, segments, timing).

    Returns
    -------
    HealthRecord
        ``base`` with the measurements, assessed (:func:`assess`).
    """
    derived = scene.derived
    measured = {}
    if diagnostics.size:
        col = {name: diagnostics[:, i] for i, name in enumerate(DIAGNOSTIC_COLUMNS[:diagnostics.shape[1]])}
        measured["nan_or_lost_atoms"] = bool(not np.all(np.isfinite(diagnostics)))
        measured["max_bond_length_um"] = float(np.nanmax(col["bond_max_um"]))
        measured["max_bond_extension"] = measured["max_bond_length_um"] / derived["mean_edge_um"]
        measured["max_bond_over_lmax"] = measured["max_bond_length_um"] / derived["max_bond_length_um"]
        measured["area_drift_max"] = float(np.nanmax(col["area_dev_max"]))
        measured["volume_drift_max"] = float(np.nanmax(col["volume_dev_max"]))
        measured["energy_drift_rel"] = energy_drift(col["etotal"])
        measured["membrane_temperature_K_last"] = float(col["membrane_temp"][-1])
        measured["steps_recorded"] = int(len(diagnostics))
    if final_dump is not None and final_dump.exists():
        atoms = read_final_dump(final_dump, derived["box_edge_um"])
        n_cells, nv = derived["n_cells"], derived["n_membrane_atoms"] // derived["n_cells"]
        mem = atoms["type"] == derived["types"]["membrane"]
        area, vol = cell_area_volume(atoms["x"][mem], mesh_triangles, n_cells, nv)
        measured["area_drift_per_cell"] = (area / derived["cell_area_um2"] - 1.0).tolist()
        measured["volume_drift_per_cell"] = (vol / derived["cell_volume_um3"] - 1.0).tolist()
        if derived["n_fluid_atoms"]:
            measured["leakage"] = leakage_record(atoms, mesh_triangles, derived)
    return assess(replace(base, **measured))


def leakage_record(atoms: dict, triangles: np.ndarray, derived: dict) -> dict:
    """Fluid that crossed a membrane during the run: fluid types mark the side at the start
    (rbcsed.pipeline.scene.compose.atom_types); the final side comes from the winding-number test of
    :func:`rbcsed.core.geometry.inside_any_cell`.

    Parameters
    ----------
    atoms : dict
        The last frame (:func:`read_final_dump`).
    triangles : numpy.ndarray
        The cell template's triangles.
    derived : dict
        ``derived`` of the scene's ``scene.json``.

    Returns
    -------
    dict
        ``health.json``'s ``leakage``: crossings each way, fluid counts, times and ``normalised`` against ``bar``.
    """
    from rbcsed.components.coupling import count_near_membranes, normalised_leakage, viscous_time_us
    from rbcsed.core.geometry import inside_any_cell

    L = derived["box_edge_um"]
    n_cells = derived["n_cells"]
    nv = derived["n_membrane_atoms"] // n_cells
    types = derived["types"]
    mem = atoms["type"] == types["membrane"]
    xm = atoms["x"][mem].reshape(n_cells, nv, 3)
    fl = ~mem
    xf = atoms["x"][fl]
    inside_now = inside_any_cell(xf, [(xm[i], triangles) for i in range(n_cells)], box_um=L) >= 0
    inside_before = atoms["type"][fl] == types["fluid_in"]
    out_in = int(np.sum(~inside_before & inside_now))
    in_out = int(np.sum(inside_before & ~inside_now))
    near = count_near_membranes(xf, xm.reshape(-1, 3), 2.0 * EVANS_FUNG_R0_UM, box_um=L)  # within a cell diameter
    fluid = derived["fluid"]
    elapsed = derived["n_steps"] * derived["dt_us"]  # simulated time, with the simulated viscosity below
    t_visc = viscous_time_us(L, fluid["density_pg_per_um3"], fluid["viscosity_pg_per_um_us"])
    crossed = out_in + in_out
    return {
        "outside_to_inside": out_in,
        "inside_to_outside": in_out,
        "n_fluid": int(fl.sum()),
        "n_near_membranes": near,
        "elapsed_us": elapsed,
        "viscous_time_us": t_visc,
        "normalised": normalised_leakage(crossed, near, elapsed, t_visc) if near and elapsed > 0 else 0.0,
        "bar": LEAKAGE_BAR,
    }


def write_health(path: Path, record: HealthRecord) -> None:
    """Write the record atomically (temporary name, then rename).

    Parameters
    ----------
    path : Path
        ``health.json`` of the scene.
    record : HealthRecord
    """
    record.write(path, indent=2)


def load_health(scene_dir: str | Path, *, strict: bool = False) -> HealthRecord | None:
    """``health.json`` of a scene.

    Parameters
    ----------
    scene_dir : str or Path
        The scene folder.
    strict : bool
        Refuse an unusable record instead of ignoring it.

    Returns
    -------
    HealthRecord or None
        The record, or None if there is none (or, without ``strict``, if it is empty, truncated or malformed: a
        run rewrites it).

    Raises
    ------
    rbcsed.core.inputs.InputError
        With ``strict``, if the record is unusable (names the file and the key).
    """
    from rbcsed.core.errors import ParameterError

    p = Path(scene_dir) / layout.HEALTH
    if not p.exists():
        return None
    try:
        return HealthRecord.read(p)
    except ParameterError:
        if strict:
            raise
        return None
