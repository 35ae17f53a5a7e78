"""Errors that users see.

Every check of user input raises :class:`ParameterError`, which names the parameter, its value and the allowed
range, e.g. ``hematocrit phi0 = 0.92 is not allowed: must satisfy 0 < phi0 < phim = 0.86``. The CLI turns it into
a one-line message and exit code 2, before any expensive work starts.
"""

from __future__ import annotations

import math
from typing import Any


class ParameterError(ValueError):
    """A user-supplied parameter is outside its allowed range (or not a number).

    Parameters
    ----------
    name : str
        The parameter's name, as the user knows it.
    value : Any
        The value given.
    allowed : str
        What is allowed, e.g. ``"must be >= 0 um"``.
    """

    def __init__(self, name: str, value: Any, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r} is not allowed: {allowed}")


class SimulationFailed(RuntimeError):
    """A simulation stopped for a physical or numerical reason (blow-up, lost atoms, leakage...).

    ``cause`` is a short machine-readable tag (e.g. ``"lost_atoms"``), the message the human diagnosis.

    Parameters
    ----------
    cause : str
        The tag; the exception's text is ``"[cause] message"``.
    message : str
        The diagnosis.
    """

    def __init__(self, cause: str, message: str):
        self.cause = cause
        super().__init__(f"[{cause}] {message}")


class NotSetUp(RuntimeError):
    """A build product that ``make setup`` makes (the LAMMPS plugin) is missing or stale; the message says how to
    make it. Library code never runs the build itself."""


class Interrupted(Exception):
    """rbcsed got SIGINT, SIGTERM or SIGHUP while LAMMPS ran; LAMMPS has been stopped (rbcsed.lammps.run).

    Parameters
    ----------
    signum : int
        The signal number; the message names the signal.
    """

    def __init__(self, signum: int):
        import signal

        self.signum = int(signum)
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


def as_float(name: str, value: Any) -> float:
    """Parse ``value`` as a finite float or raise :class:`ParameterError` naming ``name``.

    Parameters
    ----------
    name : str
        The parameter's name, for the error message.
    value : Any
        Anything ``float()`` accepts (number, numeric string, ...).

    Returns
    -------
    float
        The finite value.

    Raises
    ------
    ParameterError
        If ``value`` is not a number, or is NaN or infinite.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a finite real number") from None
    if not math.isfinite(x):
        raise ParameterError(name, value, "must be a finite real number")
    return x


def check_range(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = "",
) -> float:
    """Return ``value`` as a finite float, checked against [low, high] (bounds optional, inclusive or not).

    Parameters
    ----------
    name : str
        The parameter's name, for the error message.
    value : Any
        The value to check (parsed by :func:`as_float`).
    low : float, optional
        Lower bound; None: no lower bound.
    high : float, optional
        Upper bound; None: no upper bound.
    low_inclusive : bool, default True
        Whether ``value == low`` is allowed.
    high_inclusive : bool, default True
        Whether ``value == high`` is allowed.
    unit : str, default ""
        Unit written after the bounds in the error message.

    Returns
    -------
    float
        The checked value.

    Raises
    ------
    ParameterError
        If ``value`` is not a finite number or lies outside the bounds (the message states them).
    """
    x = as_float(name, value)
    lo_ok = low is None or (x >= low if low_inclusive else x > low)
    hi_ok = high is None or (x <= high if high_inclusive else x < high)
    if not (lo_ok and hi_ok):
        u = f" {unit}" if unit else ""
        parts = []
        if low is not None:
            parts.append(f"{'>=' if low_inclusive else '>'} {low:g}{u}")
        if high is not None:
            parts.append(f"{'<=' if high_inclusive else '<'} {high:g}{u}")
        raise ParameterError(name, value, "must be " + " and ".join(parts))
    return x


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity; inside a SLURM allocation, at least the tasks it holds)."""
    import os

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    for var in ("SLURM_NTASKS", "SLURM_NPROCS"):
        try:
            cores = max(cores, int(os.environ.get(var, "")))
        except ValueError:
            pass
    return cores


def check_mpi_ranks(name: str, value: Any, *, oversubscribe: bool = False) -> int:
    """An MPI rank count: an integer >= 1, at most :func:`available_cores` unless ``oversubscribe``.

    Parameters
    ----------
    name : str
        The parameter's name, for the error message.
    value : Any
        The rank count; an integral float or numeric string is accepted, a bool is not.
    oversubscribe : bool, default False
        Allow more ranks than available cores.

    Returns
    -------
    int
        The rank count.

    Raises
    ------
    ParameterError
        If ``value`` is not an integer, is < 1, or exceeds the available cores without ``oversubscribe``.
    """
    if isinstance(value, bool) or as_float(name, value) != int(as_float(name, value)):
        raise ParameterError(name, value, "must be an integer number of MPI ranks")
    n = int(as_float(name, value))
    if n < 1:
        raise ParameterError(name, value, "must be >= 1")
    cores = available_cores()
    if n > cores and not oversubscribe:
        raise ParameterError(name, value, f"must be <= {cores}, the cores available (pass --oversubscribe to run "
                                          "more ranks than cores)")
    return n
