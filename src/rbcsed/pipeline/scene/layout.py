"""The file names of a scene folder, in one place (the workflow declares them as outputs and inputs of its rules).

A scene folder (``R/runs/<key>/scene/`` in the workflow) holds::

    scene.data  in.scene  topology.data  scene.json  packing.json  local_area.txt    written by `rbcsed scene render`
    traj.dcd  diagnostics.dat  [permeability.dat  permeability_meta.json]             results of `rbcsed scene run`
    health.json                                                                       its record (written last)
    run/  run.lock                                                                    its work files (resume)

The results are written only by a run that reached its last step; a failed run removes them. ``run/`` holds the
segments' files and the two alternating restart files a ``--resume`` continues from: they are never results, and
the workflow does not declare them, so Snakemake never deletes them before a rerun.
"""

from __future__ import annotations

RENDERED = {
    "data": "scene.data",
    "input": "in.scene",
    "topology": "topology.data",
    "spec": "scene.json",
    "packing": "packing.json",
    "local_area": "local_area.txt",
}
"""What ``rbcsed scene render`` writes, by role."""

RESULTS = {
    "trajectory": "traj.dcd",
    "diagnostics": "diagnostics.dat",
    "permeability_series": "permeability.dat",
    "permeability_meta": "permeability_meta.json",
}
"""What a finished ``rbcsed scene run`` writes, by role (the permeability pair only under gravity: see results)."""

HEALTH = "health.json"
"""The run's health record: written by every run, ok or not (``rbcsed scene check`` reads it)."""

WORK_DIR = "run"
RESTART_FILES = ("restart.a", "restart.b")
LOCK_FILE = "run.lock"

GRAVITY_KINDS = ("sedimentation",)
"""Scene kinds with gravity (rbcsed.pipeline.scene.spec: on for sedimentation, off for equilibrium)."""

_GRAVITY_ONLY = ("permeability_series", "permeability_meta")


def results(kind: str) -> dict[str, str]:
    """The result files of a finished run of a scene of ``kind``, by role.

    The permeability series and its metadata are results only for a scene with gravity (:data:`GRAVITY_KINDS`).

    Parameters
    ----------
    kind : str
        The scene kind (``sedimentation``, ``equilibrium``, ...).

    Returns
    -------
    dict of str to str
        ``{role: file name}``: every entry of :data:`RESULTS` for a kind with gravity, all but the permeability
        pair otherwise.
    """
    return {role: name for role, name in RESULTS.items() if kind in GRAVITY_KINDS or role not in _GRAVITY_ONLY}
