"""Provenance: which configuration, package versions and LAMMPS build a results folder came from.

Every results folder of the workflow gets a ``provenance.json`` (the report folder one with the resolved
configuration, each run folder one with its scene spec), so that a table can always be traced back to the inputs
and the software that made it. Files are written atomically (temporary file + rename), so a killed job never
leaves a half-written record.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rbcsed.core.artifact import Artifact

PACKAGES = (
    "rbcsed", "lammps", "snakemake", "snakemake-executor-plugin-slurm", "MDAnalysis", "numpy", "scipy", "pandas",
    "matplotlib", "jinja2", "mpmath", "PyYAML", "jsonschema",
)
"""The distributions whose versions are recorded (the direct dependencies pinned in pyproject.toml)."""


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and an atomic rename.

    The parent folders are created; the temporary file is ``.<name>.<pid>.tmp``.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file.
    text : str
        Content to write.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        The folder or the file cannot be written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (:func:`write_text_atomic`).

    Indented by 2, keys sorted, values JSON cannot encode written as their ``str``, a final newline.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file.
    data : Any
        The document.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OSError
        The folder or the file cannot be written.
    """
    return write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def package_versions(names=PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution (None when it is not installed).

    Parameters
    ----------
    names : iterable of str, optional
        Distribution names; default :data:`PACKAGES`.

    Returns
    -------
    dict of str to (str or None)
        Version string of each name, None for a distribution that is not installed.
    """
    out = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def lammps_version() -> dict[str, Any]:
    """The LAMMPS library's version (e.g. 20250722) and its installed packages, from an in-process instance.

    Returns ``{"error": ...}`` instead of raising when the library cannot be loaded (provenance must not fail a run).
    """
    try:
        from rbcsed.lammps.env import import_lammps

        lammps = import_lammps()
        lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            info = {"version": int(lmp.version()), "packages": sorted(lmp.installed_packages)}
            has_mpi = getattr(lmp, "has_mpi_support", None)
            if has_mpi is not None:
                info["mpi_support"] = bool(has_mpi)
        finally:
            lmp.close()
        return info
    except Exception as exc:  # noqa: BLE001 - recorded, not raised
        return {"error": f"{type(exc).__name__}: {exc}"}


def plugin_digest() -> dict[str, Any]:
    """SHA-256 of the compiled rbcsed LAMMPS plugin (build/rbcsedplugin.so), if built."""
    try:
        from rbcsed.lammps.env import plugin_path

        path = Path(plugin_path())
    except Exception as exc:  # noqa: BLE001
        return {"error": f"{type(exc).__name__}: {exc}"}
    if not path.is_file():
        return {"path": str(path), "sha256": None}
    return {"path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def git_state(repo: str | Path | None = None) -> dict[str, Any]:
    """Commit and whether the work tree differs from it (read-only git commands; None outside a repository).

    A git command that fails, cannot start or takes more than 20 s gives None; untracked files do not count as a
    difference.

    Parameters
    ----------
    repo : str or pathlib.Path or None, optional
        Folder in the repository; default None: the rbcsed repository (``REPO_ROOT``).

    Returns
    -------
    dict
        ``commit`` (the HEAD hash or None) and ``dirty`` (bool, or None when ``git status`` failed).
    """
    from rbcsed.pipeline.config import REPO_ROOT

    cwd = Path(repo) if repo else REPO_ROOT

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def file_digest(path: str | Path) -> dict[str, Any]:
    """The SHA-256 digest of a file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    dict
        ``path`` (str) and ``sha256`` (hex digest).

    Raises
    ------
    OSError
        The file cannot be read.
    """
    path = Path(path)
    return {"path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


@dataclass
class ProvenanceRecord(Artifact):
    """``provenance.json``: where a results folder came from (one dataclass per artifact, :mod:`rbcsed.core.artifact`).

    ``lammps`` is ``{"version", "packages"[, "mpi_support"]}``, ``{"error"}`` when the library could not be loaded,
    or None when not asked for; ``plugin`` is ``{"path", "sha256"}`` (sha256 None: not built) or ``{"error"}``;
    ``git`` is ``{"commit", "dirty"}`` (None outside a checkout); ``config`` the resolved configuration or None;
    ``attached`` the embedded files (``path``, ``sha256``, ``content``)."""

    SCHEMA = "provenance.schema.json"
    SCHEMA_VERSION = 1
    WHAT = "provenance record"

    created_utc: str
    host: str
    platform: str
    python: str
    packages: dict
    lammps: dict | None
    plugin: dict
    git: dict
    config: dict | None = None
    attached: list = field(default_factory=list)


def collect(config: dict | None = None, attach: list[str | Path] = (), with_lammps: bool = True) -> ProvenanceRecord:
    """The provenance record: time, host, Python, packages, LAMMPS, plugin, git, config and attached files.

    ``attach`` files (e.g. a scene spec, a health record) are embedded as parsed JSON/YAML with their SHA-256.
    LAMMPS and plugin failures are recorded as ``{"error": ...}``, never raised (provenance must not fail a run).

    Parameters
    ----------
    config : dict or None, optional
        The resolved configuration, recorded under ``config``; default None: no ``config`` key.
    attach : list of (str or pathlib.Path), optional
        Files to embed under ``attached`` (each with ``path``, ``sha256``, ``content``); default none.
    with_lammps : bool, optional
        Start an in-process LAMMPS instance to record its version and packages; default True (False: ``lammps`` is
        None).

    Returns
    -------
    ProvenanceRecord
        ``created_utc``, ``host``, ``platform``, ``python``, ``packages``, ``lammps``, ``plugin``, ``git``,
        ``config`` (None when not given) and ``attached`` (empty when nothing is attached).

    Raises
    ------
    ParameterError
        (:class:`rbcsed.core.inputs.InputError`) an attached file is missing, empty or not valid YAML/JSON.
    """
    from rbcsed.core.inputs import read_yaml

    files = []
    for path in attach:
        content = read_yaml(path, "--attach file", mapping=False)  # JSON is YAML; refuses missing/empty/corrupt
        entry = file_digest(path)
        entry["content"] = content
        files.append(entry)
    return ProvenanceRecord(
        created_utc=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"), host=platform.node(),
        platform=platform.platform(), python=sys.version.split()[0], packages=package_versions(),
        lammps=lammps_version() if with_lammps else None, plugin=plugin_digest(), git=git_state(), config=config,
        attached=files)


__all__ = ["ProvenanceRecord", "collect", "package_versions", "lammps_version", "plugin_digest", "git_state",
           "write_json_atomic", "write_text_atomic", "PACKAGES"]
