"""Where LAMMPS, MPI and the rbcsed plugin live, and how to start them without the user exporting anything.

The pip wheel ``lammps[mpi]`` links ``liblammps.so`` against MPICH's ``libmpi.so.12``, which the ``mpich`` wheel puts in
``<venv>/lib``. That folder is not on the loader path, so (i) :func:`import_lammps` preloads the library with
``RTLD_GLOBAL`` before ``import lammps``, and (ii) :func:`lammps_environment` returns an environment with
``LD_LIBRARY_PATH`` set for subprocesses (``lmp``, ``mpirun``).
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]
"""The source checkout (editable install): holds ``build/`` with the compiled plugin."""


@functools.cache
def venv_prefix() -> Path:
    """The prefix of the running Python environment (the project's ``.venv``)."""
    return Path(sys.prefix)


@functools.cache
def mpi_lib_dir() -> Path:
    """Folder holding MPICH's ``libmpi.so.12`` (from the ``mpich`` wheel)."""
    for cand in (venv_prefix() / "lib", Path(sys.base_prefix) / "lib"):
        if (cand / "libmpi.so.12").exists():
            return cand
    raise RuntimeError(
        f"libmpi.so.12 not found under {venv_prefix() / 'lib'}; run `make setup` to install the pinned mpich wheel"
    )


@functools.cache
def lammps_package_dir() -> Path:
    """``site-packages/lammps`` of the wheel (holds the real ``lmp`` binary, ``liblammps.so`` and headers)."""
    import importlib.util

    spec = importlib.util.find_spec("lammps")
    if spec is None or spec.origin is None:
        raise RuntimeError("the lammps Python package is not installed; run `make setup`")
    return Path(spec.origin).parent


def lmp_binary() -> Path:
    """The real LAMMPS executable shipped in the wheel (``venv/bin/lmp`` is only a Python wrapper)."""
    return lammps_package_dir() / "lmp"


def mpirun_binary() -> Path:
    """MPICH's hydra ``mpirun`` from the venv."""
    return venv_prefix() / "bin" / "mpirun"


def plugin_path() -> Path:
    """The compiled rbcsed LAMMPS plugin (built by ``make plugin``); ``RBCSED_PLUGIN`` overrides."""
    env = os.environ.get("RBCSED_PLUGIN")
    return Path(env) if env else REPO_ROOT / "build" / "rbcsedplugin.so"


def lammps_environment(base: dict | None = None) -> dict:
    """A copy of ``base`` (default ``os.environ``) with MPI on ``LD_LIBRARY_PATH`` and one OpenMP thread per rank.

    Parameters
    ----------
    base : dict, optional
        The environment to start from (not modified); default ``os.environ``.

    Returns
    -------
    dict
        The environment: MPICH's folder (:func:`mpi_lib_dir`) prepended to ``LD_LIBRARY_PATH`` unless already on
        it, and ``OMP_NUM_THREADS=1`` unless ``base`` sets it.

    Raises
    ------
    RuntimeError
        If ``libmpi.so.12`` is not found (:func:`mpi_lib_dir`).
    """
    env = dict(os.environ if base is None else base)
    lib = str(mpi_lib_dir())
    old = env.get("LD_LIBRARY_PATH", "")
    if lib not in old.split(":"):
        env["LD_LIBRARY_PATH"] = f"{lib}:{old}" if old else lib
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


@functools.cache
def import_lammps():
    """Import and return the ``lammps`` Python module, preloading MPICH so that no export is needed."""
    ctypes.CDLL(str(mpi_lib_dir() / "libmpi.so.12"), mode=ctypes.RTLD_GLOBAL)
    import lammps  # noqa: PLC0415

    return lammps
