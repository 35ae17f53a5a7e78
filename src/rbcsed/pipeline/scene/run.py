"""Run a rendered scene directory in LAMMPS, in restartable segments, and leave only healthy results behind.

Layout of a scene directory (``rbcsed scene render``)::

    scene.json  scene.data  in.scene  topology.data  packing.json         (inputs)
    run/        log.K.lammps traj.K.dcd diagnostics.K.dat permeability.K.dat final.K.dump
                restart.a restart.b segments.json                           (work files of segments K = 0, 1, ...)
    traj.dcd  diagnostics.dat  permeability.dat  health.json               (results, written only on success)

A run is a sequence of segments. Segment 0 starts from ``scene.data``; a ``--resume`` starts segment K+1 from the
newest *readable* of the two alternating restart files (a run killed while writing one still has the other), at
the step stored in it; LAMMPS's ``run N upto`` then goes on to the same last step. Segment K's outputs are kept for
the steps before segment K+1's start, segment K+1 rewrites the rest, so no finished step is lost and none is
counted twice. Results are assembled from the segments once the last step is reached, each written to a temporary
name and renamed; ``health.json`` is written last. A failed run (LAMMPS error, a ``fix halt`` guard, a health bar
missed) writes ``health.json`` with ``status: failed`` and its cause, removes any result file, and leaves the
partial work files in ``run/`` with a ``run/FAILED`` marker: nothing downstream can mistake them for results.

Supervision: while a run is alive the scene folder is locked (``fcntl.flock`` on ``run.lock``, held by
rbcsed and inherited by LAMMPS, so it lasts as long as either lives): a second ``rbcsed scene run`` or ``--resume``
of the same folder is refused. LAMMPS is stopped with rbcsed (SIGINT, SIGTERM, SIGHUP, or rbcsed's death: see
:mod:`rbcsed.lammps.run`); the record is then ``incomplete`` (with the ``signal``) and ``--resume`` continues.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from rbcsed.core.errors import ParameterError, SimulationFailed
from rbcsed.lammps.run import Interrupted, diagnose, run_lammps
from rbcsed.pipeline.scene import health as H
from rbcsed.pipeline.scene import layout
from rbcsed.pipeline.scene.compose import FILES, TOPOLOGY_ATOM_STYLE, SceneRecord
from rbcsed.pipeline.scene.progress import Progress

RESULT_FILES = tuple(layout.RESULTS.values())
RUN_DIR = layout.WORK_DIR
RESTART_FILES = layout.RESTART_FILES
LOCK_FILE = layout.LOCK_FILE
HEALTH_FILE = layout.HEALTH
"""The scene folder's file names, named once in :mod:`rbcsed.pipeline.scene.layout`."""


@contextlib.contextmanager
def scene_lock(scene_dir: Path):
    """Hold the scene folder's lock (yield its file descriptor) or refuse: another run of the folder is alive.

    An exclusive, non-blocking ``fcntl.flock`` on ``run.lock`` (:data:`LOCK_FILE`), which then holds the holder's pid
    and start time. Closing the descriptor on exit releases the lock unless LAMMPS, which inherits it, still holds it.

    Parameters
    ----------
    scene_dir : pathlib.Path
        The scene folder.

    Yields
    ------
    int
        The lock file's descriptor (to pass on to LAMMPS).

    Raises
    ------
    ParameterError
        The folder is locked by a run that is still alive (the message names the holder).
    OSError
        The lock file cannot be created or opened.
    """
    fd = os.open(scene_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown"
            raise ParameterError("scene directory", str(scene_dir),
                                 f"is in use by a run that is still alive ({holder}; lock {LOCK_FILE}): wait for it "
                                 "to end or stop it, then resume") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"rbcsed pid {os.getpid()}, started {time.strftime('%Y-%m-%dT%H:%M:%S')}\n".encode(), 0)
        yield fd
    finally:
        os.close(fd)  # releases the lock unless LAMMPS still holds it (then it ends with LAMMPS)


def load_resolved(scene_dir: Path) -> SceneRecord:
    """The scene record ``scene.json`` of a rendered scene.

    Parameters
    ----------
    scene_dir : Path
        The scene folder (``rbcsed scene render``).

    Returns
    -------
    SceneRecord

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the folder holds no ``scene.json``, or (an :class:`rbcsed.core.inputs.InputError`) if it is unusable.
    """
    p = Path(scene_dir) / FILES["spec"]
    if not p.exists():
        raise ParameterError("scene directory", str(scene_dir), f"must hold {FILES['spec']} (run `rbcsed scene "
                                                                "render` first)")
    return SceneRecord.read(p)


def restart_step(path: Path) -> int | None:
    """Timestep stored in a LAMMPS restart file, or None if the file is missing or unreadable (e.g. truncated).

    The file is read by a LAMMPS instance (with the rbcsed plugin loaded); any failure to read it gives None.

    Parameters
    ----------
    path : pathlib.Path
        The restart file.

    Returns
    -------
    int or None
        The stored timestep (``ntimestep``), or None.

    Raises
    ------
    RuntimeError
        MPICH's ``libmpi.so.12`` is not found (LAMMPS is not set up: ``make setup``).
    """
    if not path.exists() or path.stat().st_size == 0:
        return None
    from rbcsed.lammps.env import import_lammps, plugin_path

    lmp = import_lammps().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(f"plugin load {plugin_path()}\nread_restart {path}")
        return int(lmp.extract_global("ntimestep"))
    except Exception:  # noqa: BLE001 - any failure to read means: not a usable restart
        return None
    finally:
        lmp.close()


def latest_restart(run_dir: Path) -> tuple[Path, int] | None:
    """The newest readable restart file of ``run_dir`` and its step.

    Parameters
    ----------
    run_dir : pathlib.Path
        The scene's ``run/`` folder holding the alternating :data:`RESTART_FILES`.

    Returns
    -------
    tuple of (pathlib.Path, int) or None
        The restart file with the largest stored step and that step, or None if neither file is readable.

    Raises
    ------
    RuntimeError
        As :func:`restart_step`: LAMMPS is not set up.
    """
    found = [(p, s) for p in (run_dir / n for n in RESTART_FILES) if (s := restart_step(p)) is not None]
    return max(found, key=lambda ps: ps[1]) if found else None


def _segments(run_dir: Path) -> list[dict]:
    p = run_dir / "segments.json"
    return json.loads(p.read_text()) if p.exists() else []


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    tmp.replace(path)


def _clear_results(scene_dir: Path) -> None:
    for name in RESULT_FILES + (HEALTH_FILE,):
        (scene_dir / name).unlink(missing_ok=True)


def run_scene(scene_dir: str | Path, *, np: int = 1, launcher: str = "mpirun", resume: bool = False,
              timeout_s: float | None = None, stop_after_step: int | None = None,
              progress_stream=None) -> H.HealthRecord:
    """Run (or resume) the scene in ``scene_dir``.

    Raises nothing for a failed simulation: the record says why.

    Parameters
    ----------
    scene_dir : str or Path
        A rendered scene folder.
    np : int
        MPI ranks.
    launcher : str
        ``mpirun`` or ``srun``.
    resume : bool
        Continue from the newest readable restart file (a finished healthy run is returned as it is).
    timeout_s : float, optional
        Stop LAMMPS after this wall time; the record is then ``incomplete``.
    stop_after_step : int, optional
        End the segment early at that step (as a kill would, but cleanly): the record is then ``incomplete`` and
        ``resume=True`` continues.
    progress_stream : file, optional
        Where the steps done, the simulated physical time and an ETA are reported while LAMMPS runs (e.g.
        ``sys.stderr``; :mod:`rbcsed.pipeline.scene.progress`).

    Returns
    -------
    rbcsed.pipeline.scene.health.HealthRecord
        The run's health record, also written to ``health.json``.
    """
    scene_dir = Path(scene_dir).resolve()
    resolved = load_resolved(scene_dir)
    with scene_lock(scene_dir) as lock_fd:
        return _run_locked(scene_dir, resolved, np=np, launcher=launcher, resume=resume, timeout_s=timeout_s,
                           stop_after_step=stop_after_step, lock_fd=lock_fd, progress_stream=progress_stream)


def _run_locked(scene_dir: Path, resolved: SceneRecord, *, np, launcher, resume, timeout_s, stop_after_step,
                lock_fd, progress_stream=None) -> H.HealthRecord:
    n_steps = int(resolved.derived["n_steps"])
    run_dir = scene_dir / RUN_DIR
    previous = H.load_health(scene_dir)
    if resume and previous and previous.status == "ok":
        return previous
    _clear_results(scene_dir)
    if not resume and run_dir.exists():
        shutil.rmtree(run_dir)
    run_dir.mkdir(exist_ok=True)
    (run_dir / "FAILED").unlink(missing_ok=True)

    segments = _segments(run_dir)
    start = latest_restart(run_dir) if resume else None
    seg = len(segments)
    variables = {"seg": seg, "resume": 0}
    start_step = 0
    if start is not None:
        variables.update(resume=1, restart_file=str(start[0].relative_to(scene_dir)))
        start_step = start[1]
    if stop_after_step is not None:
        variables["n_steps"] = int(stop_after_step)
    segments.append({"segment": seg, "start_step": start_step, "restart": variables.get("restart_file"),
                     "np": np, "launcher": launcher})
    _write_json(run_dir / "segments.json", segments)

    derived = resolved.derived
    base = H.HealthRecord(status="ok", scene=resolved.spec.to_json(), components=list(resolved.components),
                          n_steps=n_steps, dt_us=derived["dt_us"], dt_limited_by=derived["dt_limited_by"],
                          dt_limits_us=derived["dt_limits_us"], segments=segments)
    progress = (Progress.for_scene(resolved.time_scales, run_dir / f"diagnostics.{seg}.dat", start_step,
                                   int(variables.get("n_steps", n_steps)), stream=progress_stream)
                if progress_stream is not None else None)
    t0 = time.perf_counter()
    try:
        result = run_lammps(scene_dir / FILES["input"], scene_dir, np=np, launcher=launcher, variables=variables,
                            log_name=f"{RUN_DIR}/log.{seg}.lammps", timeout_s=timeout_s, check=False,
                            pass_fds=(lock_fd,), on_tick=progress.tick if progress else None)
    except subprocess.TimeoutExpired:
        return _incomplete(scene_dir, base, f"stopped after the wall-time limit of {timeout_s:g} s")
    except Interrupted as exc:
        base.signal = exc.signum
        return _incomplete(scene_dir, base, f"LAMMPS stopped: rbcsed was {exc}")
    except OSError as exc:  # the launcher or the binary could not start
        return _fail(scene_dir, base, "launch", f"LAMMPS could not be started: {exc}")
    finally:
        if progress is not None:
            progress.close()
    segments[-1]["wall_s"] = time.perf_counter() - t0
    segments[-1]["timing"] = result.timing
    _write_json(run_dir / "segments.json", segments)
    base.wall_s = sum(s.get("wall_s", 0.0) for s in segments)
    base.timing = result.timing
    log_text = result.log_text() + "\n" + result.output
    if result.returncode != 0:
        cause, msg = diagnose(log_text)
        return _fail(scene_dir, base, cause, msg)
    halted = H.find_halt(log_text)
    if halted:
        return _fail(scene_dir, base, *halted)
    reached = _last_step(run_dir / f"diagnostics.{seg}.dat")
    if reached is None or reached < n_steps:
        return _incomplete(scene_dir, base, f"stopped at step {reached} of {n_steps}")

    try:
        diagnostics = _join_series(run_dir, "diagnostics", segments, scene_dir / "diagnostics.dat")
        if "gravity" in resolved.components:
            _join_series(run_dir, "permeability", segments, scene_dir / "permeability.dat")
            permeability_metadata(resolved, base.wall_s).write(scene_dir / layout.RESULTS["permeability_meta"])
        _join_dcd(scene_dir, run_dir, segments, int(resolved.spec.output.trajectory_every), n_steps)
    except SimulationFailed as exc:
        return _fail(scene_dir, base, exc.cause, str(exc))
    from rbcsed.components.cellshape import cell_template

    mesh = cell_template(int(resolved.spec.cells.vertices_per_cell))
    record = H.health_from_outputs(resolved, diagnostics, run_dir / f"final.{seg}.dump",
                                   mesh.triangles, base)
    if not record.healthy:
        return _fail(scene_dir, record, record.cause or "unhealthy", record.message or "")
    H.write_health(scene_dir / HEALTH_FILE, record)
    return record


def permeability_metadata(resolved: SceneRecord, wall_s: float):
    """Run metadata that :mod:`rbcsed.pipeline.analysis.permeability` reads beside ``permeability.dat``: phi, the
    driving pressure gradient G and the plasma volume as the scene's
    :class:`rbcsed.pipeline.scene.derived.SceneDerived` holds them (``scene.json`` ``derived.*``), nothing
    recomputed.

    Parameters
    ----------
    resolved : SceneRecord
        The scene's ``scene.json``.
    wall_s : float
        Wall time of the whole run (s).

    Returns
    -------
    rbcsed.pipeline.analysis.permeability.PermeabilityMetadata
        The metadata (``permeability_meta.json``).
    """
    spec, d = resolved.spec, resolved.derived
    ts = resolved.time_scales
    from rbcsed.pipeline.analysis.permeability import PermeabilityMetadata

    return PermeabilityMetadata(
        phi=d["phi_mesh"],
        # the simulated (time-mapped) viscosity goes with the simulated velocities of permeability.dat, so that
        # k = U eta_sim / G is the physical k; times are physical (dt x S)
        viscosity_pg_per_um_us=d["viscosity_simulated_pg_per_um_us"],
        dt_us=ts.dt_physical_us,
        wall_s=wall_s,
        gravity_amplification=spec.gravity.amplification,
        body_force_density_micro=d["pressure_gradient_micro"],
        labels={
            "time_mapping_S": ts.time_mapping_S,
            "kind": spec.kind,
            "seed": spec.seed,
            "epsilon_kBT": spec.attraction.epsilon_kBT,
            "fluid": spec.fluid.kind,
            "coupling": spec.fluid.coupling,
            "n_cells": d["n_cells"],
            "box_edge_um": d["box_edge_um"],
            "vertices_per_cell": spec.cells.vertices_per_cell,
            "phi_hydrodynamic": d["phi_hydrodynamic"],
            "plasma_volume_um3": d["plasma_volume_um3"],
        },
    )


def _incomplete(scene_dir: Path, record: H.HealthRecord, why: str) -> H.HealthRecord:
    """A run that stopped without an error before its last step: not a result, but resumable."""
    record = replace(record, status="incomplete", healthy=False, cause="stopped",
                     message=f"{why}: resume with `rbcsed scene run DIR --resume`")
    H.write_health(scene_dir / HEALTH_FILE, record)
    return record


def _fail(scene_dir: Path, record: H.HealthRecord, cause: str, message: str) -> H.HealthRecord:
    """Mark the run failed: no result files, ``run/FAILED``, ``health.json`` naming the cause."""
    _clear_results(scene_dir)
    record = replace(record, status="failed", healthy=False, cause=cause, message=message)
    (scene_dir / RUN_DIR / "FAILED").write_text(f"{cause}: {message}\n")
    H.write_health(scene_dir / HEALTH_FILE, record)
    return record


def _last_step(path: Path) -> int | None:
    if not path.exists():
        return None
    data = H.read_series(path)
    return int(data[-1, 0]) if data.size else None


def _kept_range(segments: list[dict], k: int) -> tuple[int, float]:
    """Steps [start_k, start_{k+1}) that segment k contributes (the last segment: to the end)."""
    lo = segments[k]["start_step"]
    hi = segments[k + 1]["start_step"] if k + 1 < len(segments) else float("inf")
    return lo, hi


def _join_series(run_dir: Path, name: str, segments: list[dict], out: Path) -> np.ndarray:
    """Concatenate the ``fix ave/time`` files of all segments, each trimmed to the steps it owns."""
    header, parts = [], []
    for k in range(len(segments)):
        p = run_dir / f"{name}.{k}.dat"
        if not p.exists():
            continue
        if not header:
            header = [ln for ln in p.read_text().splitlines() if ln.startswith("#")]
        data = H.read_series(p)
        if data.size:
            lo, hi = _kept_range(segments, k)
            parts.append(data[(data[:, 0] >= lo) & (data[:, 0] < hi)])
    joined = np.vstack(parts) if parts else np.zeros((0, 0))
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write("\n".join(header) + "\n")
        if joined.size:
            np.savetxt(fh, joined, fmt="%.10g")
    tmp.replace(out)
    return joined


def _join_dcd(scene_dir: Path, run_dir: Path, segments: list[dict], every: int, n_steps: int) -> None:
    """Concatenate the segments' membrane DCDs into ``traj.dcd`` (frames at steps 0, every, 2 every, ...)."""
    import warnings

    import MDAnalysis as mda

    topology = scene_dir / FILES["topology"]
    tmp = scene_dir / "traj.dcd.tmp"
    n_written = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        writer = None
        for k in range(len(segments)):
            p = run_dir / f"traj.{k}.dcd"
            if not p.exists() or p.stat().st_size == 0:
                continue
            lo, hi = _kept_range(segments, k)
            u = mda.Universe(str(topology), str(p), topology_format="DATA", format="DCD",
                             atom_style=TOPOLOGY_ATOM_STYLE)
            if writer is None:
                writer = mda.Writer(str(tmp), n_atoms=u.atoms.n_atoms, format="DCD")
            first = -(-lo // every) * every  # first multiple of every >= lo
            for i, _ts in enumerate(u.trajectory):
                step = first + i * every
                if step < hi:
                    writer.write(u.atoms)
                    n_written += 1
        if writer is not None:
            writer.close()
    expected = n_steps // every + 1
    if n_written != expected:
        raise SimulationFailed("trajectory_incomplete",
                               f"joined trajectory holds {n_written} frames, expected {expected} (steps 0..{n_steps} "
                               f"every {every})")
    tmp.replace(scene_dir / layout.RESULTS["trajectory"])
