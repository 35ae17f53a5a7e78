"""Run a LAMMPS input script, serially or under MPI, and read what it printed.

The same call runs a scene on a laptop (``np=1``) or across ranks (``np=2`` -> ``mpirun -np 2 lmp ...``); inside a
SLURM allocation the launcher can be ``srun``. The caller does not care which (pattern of atomman's runner).

LAMMPS errors are mapped to causes that a user can act on (:func:`diagnose`), and a failed run raises
:class:`rbcsed.core.errors.SimulationFailed` instead of leaving NaNs in result files.

Supervision: LAMMPS (or its launcher) starts in its own session and process group, with a parent-death
signal (Linux ``prctl(PR_SET_PDEATHSIG, SIGTERM)``): if the Python process dies, even by SIGKILL, the kernel sends
SIGTERM to the launcher, which ends its ranks (MPICH's hydra forwards it). SIGINT, SIGTERM and SIGHUP to the Python
process, and the wall-time limit, end the whole tree (the process group and every descendant: hydra puts its
ranks into process groups of their own) with SIGTERM, then SIGKILL after a grace period; the caller gets
:class:`Interrupted` (or ``subprocess.TimeoutExpired``).
"""

from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from rbcsed.core.errors import Interrupted, ParameterError, SimulationFailed
from rbcsed.lammps.env import lammps_environment, lmp_binary, mpirun_binary

# LAMMPS error text -> (cause tag, what it usually means for a membrane/fluid scene)
_CAUSES = [
    (r"Lost atoms", "lost_atoms", "atoms left the domain: the integration blew up (timestep too large?)"),
    (r"(Bond|Dihedral|Angle) atoms .* missing", "bond_atoms_missing",
     "a bond/dihedral stretched past the communication cutoff: the membrane blew up or comm cutoff too short"),
    (r"Bond extent > half of periodic box", "bond_extension", "a bond is longer than half the box"),
    (r"WLC bond .*(exceed|beyond|maximum)", "bond_max_extension", "a WLC spring reached its maximum extension"),
    (r"Out of range atoms", "out_of_range_atoms", "atoms moved too far in one step: timestep too large"),
    (r"area/volume drift", "area_volume_drift", "a cell's area or volume drifted beyond the allowed bound"),
    (r"[Nn]a[Nn]|Non-numeric", "nan", "NaN in forces or positions: the integration blew up"),
]


@dataclass
class RunResult:
    """What a finished LAMMPS run left: its log, wall time and the timing breakdown."""

    returncode: int
    wall_s: float
    log_path: Path
    output: str
    timing: dict = field(default_factory=dict)

    def log_text(self) -> str:
        """The text of the log file, or the captured output if there is no log file."""
        return self.log_path.read_text() if self.log_path.exists() else self.output


def diagnose(text: str) -> tuple[str, str]:
    """Return (cause tag, message) for the first LAMMPS ``ERROR`` in ``text`` that matches a known cause.

    Parameters
    ----------
    text : str
        The LAMMPS log and/or output.

    Returns
    -------
    tuple of str
        ``(cause, message)``: a known cause (e.g. ``"lost_atoms"``) with what it usually means and the LAMMPS line;
        else ``("lammps_error", line)`` with the first ``ERROR`` line; else, when no line holds ``ERROR`` (the
        launcher or the loader failed), ``("unknown", ...)`` quoting the last three lines of ``text``.
    """
    err_lines = [ln for ln in text.splitlines() if "ERROR" in ln]
    for ln in err_lines:
        for pattern, cause, meaning in _CAUSES:
            if re.search(pattern, ln):
                return cause, f"{meaning} (LAMMPS: {ln.strip()})"
    if err_lines:
        return "lammps_error", err_lines[0].strip()
    # nothing from LAMMPS itself: the launcher (mpirun, srun) or the loader failed; show what it said
    tail = " | ".join(ln.strip() for ln in text.strip().splitlines()[-3:])
    return "unknown", f"LAMMPS exited with an error and printed no ERROR line (last output: {tail or 'none'})"


def parse_timing(text: str) -> dict:
    """Parse the last "MPI task timing breakdown" table: ``{section: percent_of_total}`` plus ``loop_s``.

    Sections are LAMMPS's own (Pair, Bond, Neigh, Comm, Output, Modify, Other); ``Bond`` holds bonds, angles,
    dihedrals; ``Modify`` holds fixes (plugin constraint fixes land there).

    Parameters
    ----------
    text : str
        A LAMMPS log.

    Returns
    -------
    dict
        ``loop_s`` (s), ``procs`` and ``steps`` from the last "Loop time" line, and the ``%total`` of each section
        of the last breakdown table; keys are missing when the log lacks them.
    """
    out: dict = {}
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", text)
    if loops:
        t, procs, steps = loops[-1]
        out["loop_s"] = float(t)
        out["procs"] = int(procs)
        out["steps"] = int(steps)
    idx = text.rfind("MPI task timing breakdown")
    if idx >= 0:
        for ln in text[idx:].splitlines()[3:12]:
            parts = [p.strip() for p in ln.split("|")]
            if len(parts) >= 6 and parts[0] and parts[0][0].isalpha():
                try:
                    out[parts[0]] = float(parts[5])
                except ValueError:
                    pass
    return out


PR_SET_PDEATHSIG = 1
STOP_GRACE_S = 5.0
"""Seconds between SIGTERM and SIGKILL when a LAMMPS run is stopped."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _libc():
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:  # not Linux / no libc: no parent-death signal (the signal handlers still stop the tree)
        return None


def _child_setup(parent_pid: int, libc):
    """preexec_fn: SIGTERM when the parent dies; if it died already (before prctl), stop at once."""

    def setup():
        if libc is not None:
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), signal.SIGTERM)

    return setup


def _proc_table() -> dict[int, tuple[int, str]]:
    """{pid: (ppid, state)} of every process, from /proc (empty where there is no /proc)."""
    table = {}
    for entry in os.listdir("/proc") if os.path.isdir("/proc") else []:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        rest = stat[stat.rfind(")") + 2:].split()
        table[int(entry)] = (int(rest[1]), rest[0])
    return table


def descendants(pid: int) -> list[int]:
    """Every living descendant of ``pid`` (children first).

    Read from ``/proc``; zombies are left out.

    Parameters
    ----------
    pid : int
        The root process.

    Returns
    -------
    list of int
        The descendants' PIDs (the direct children first); empty where there is no ``/proc``.
    """
    table = _proc_table()
    children: dict[int, list[int]] = {}
    for p, (pp, state) in table.items():
        if state != "Z":
            children.setdefault(pp, []).append(p)
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            stat = fh.read()
        return stat[stat.rfind(")") + 2:].split()[0] != "Z"
    except OSError:
        try:
            os.kill(pid, 0)
            return True
        except (ProcessLookupError, PermissionError):
            return False


def _signal(pid: int, sig: int, group: bool = False) -> None:
    try:
        (os.killpg if group else os.kill)(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop_tree(proc: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> None:
    """End ``proc``, its process group and all its descendants: SIGTERM, then SIGKILL after ``grace_s``.

    Returns once ``proc`` has been reaped.

    Parameters
    ----------
    proc : subprocess.Popen
        The process, leader of its own process group (``start_new_session=True``).
    grace_s : float, default STOP_GRACE_S
        Seconds between SIGTERM and SIGKILL (5 s).
    """
    pids = descendants(proc.pid)
    _signal(proc.pid, signal.SIGTERM, group=True)
    for pid in pids:
        _signal(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline and (proc.poll() is None or any(_alive(p) for p in pids)):
        time.sleep(0.05)
    pids += [p for p in descendants(proc.pid) if p not in pids]
    if proc.poll() is None:
        _signal(proc.pid, signal.SIGKILL, group=True)
    for pid in pids:
        if _alive(pid):
            _signal(pid, signal.SIGKILL)
    proc.wait()


def supervised_run(cmd: list[str], *, cwd, env, timeout_s: float | None = None,
                   pass_fds: tuple[int, ...] = (), on_tick=None) -> tuple[int, str]:
    """Run ``cmd`` under supervision (module docstring); return (exit code, stdout + stderr).

    Raises :class:`Interrupted` after SIGINT/SIGTERM/SIGHUP and ``subprocess.TimeoutExpired`` after ``timeout_s``,
    in both cases with the whole process tree ended. ``on_tick()``, if given, is called about every
    :data:`TICK_S` seconds while the command runs (progress reports, :mod:`rbcsed.pipeline.scene.progress`).

    The signal handlers are installed only when called from the main thread; they are restored on return.

    Parameters
    ----------
    cmd : list of str
        The command line.
    cwd : str or pathlib.Path
        Working directory of the command.
    env : dict
        Its environment.
    timeout_s : float, optional
        Wall-time limit (s); default none.
    pass_fds : tuple of int, default ()
        File descriptors kept open in the child.
    on_tick : callable, optional
        Called without arguments about every :data:`TICK_S` seconds.

    Returns
    -------
    tuple of (int, str)
        The exit code (negative: killed by that signal) and the combined stdout + stderr.

    Raises
    ------
    Interrupted
        After SIGINT, SIGTERM or SIGHUP (the process tree has been ended).
    subprocess.TimeoutExpired
        After ``timeout_s`` (the process tree has been ended).
    OSError
        If ``cmd`` cannot be started.
    """
    state: dict = {"signum": None, "proc": None}

    def handler(signum, _frame):
        first = state["signum"] is None
        state["signum"] = state["signum"] or signum
        if first and state["proc"] is not None:
            raise Interrupted(signum)

    main_thread = threading.current_thread() is threading.main_thread()
    previous = {}
    with tempfile.TemporaryFile() as out:
        try:
            if main_thread:  # before the start: a signal during the start must not be lost
                previous = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
            proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True, pass_fds=pass_fds,
                                    preexec_fn=_child_setup(os.getpid(), _libc()))
            try:
                state["proc"] = proc
                if state["signum"] is not None:  # arrived while starting
                    raise Interrupted(state["signum"])
                _wait(proc, timeout_s, on_tick)
            except BaseException:  # Interrupted, TimeoutExpired, KeyboardInterrupt...: no LAMMPS left behind
                stop_tree(proc)
                raise
        finally:
            for sig, old in previous.items():
                signal.signal(sig, old)
        out.seek(0)
        return proc.returncode, out.read().decode(errors="replace")


TICK_S = 0.5
"""Seconds between ``on_tick`` calls of :func:`supervised_run`."""


def _wait(proc: subprocess.Popen, timeout_s: float | None, on_tick) -> None:
    """``proc.wait(timeout_s)``, calling ``on_tick()`` every :data:`TICK_S` seconds meanwhile."""
    if on_tick is None:
        proc.wait(timeout=timeout_s)
        return
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            raise subprocess.TimeoutExpired(proc.args, timeout_s)
        try:
            proc.wait(timeout=TICK_S if left is None else min(TICK_S, left))
            return
        except subprocess.TimeoutExpired:
            on_tick()


def run_lammps(
    input_file: str | Path,
    workdir: str | Path | None = None,
    *,
    np: int = 1,
    launcher: str = "mpirun",
    variables: dict | None = None,
    log_name: str = "log.lammps",
    timeout_s: float | None = None,
    extra_args: list[str] | None = None,
    check: bool = True,
    pass_fds: tuple[int, ...] = (),
    on_tick=None,
) -> RunResult:
    """Run ``lmp -in input_file`` in ``workdir`` on ``np`` MPI ranks.

    ``launcher`` is ``"mpirun"`` (the venv's MPICH hydra) or ``"srun"`` (inside a SLURM allocation); with ``np=1``
    and ``launcher="mpirun"`` the binary runs directly. ``variables`` become ``-var NAME VALUE``. With ``check`` a
    non-zero exit raises :class:`SimulationFailed` with the diagnosed cause. The run is supervised
    (:func:`supervised_run`); ``pass_fds`` stay open in LAMMPS (e.g. the scene's lock, held while LAMMPS lives);
    ``on_tick`` is called every :data:`TICK_S` seconds while it runs.

    The command is ``lmp -in INPUT -log LOG_NAME -nocite -screen none`` with the variables and ``extra_args``
    appended, behind :func:`launcher_command`; it runs in :func:`rbcsed.lammps.env.lammps_environment`.

    Parameters
    ----------
    input_file : str or pathlib.Path
        The LAMMPS input script.
    workdir : str or pathlib.Path, optional
        Working directory, created if missing; default the folder of ``input_file``.
    np : int, default 1
        Number of MPI ranks.
    launcher : str, default "mpirun"
        ``"mpirun"`` or ``"srun"``.
    variables : dict, optional
        ``{NAME: value}``, passed as ``-var NAME VALUE``.
    log_name : str, default "log.lammps"
        Log file name, in ``workdir``.
    timeout_s : float, optional
        Wall-time limit (s); default none.
    extra_args : list of str, optional
        More command-line arguments for ``lmp``.
    check : bool, default True
        Raise :class:`SimulationFailed` on a failed run (see Raises); False returns the result as it is.
    pass_fds : tuple of int, default ()
        File descriptors kept open in LAMMPS.
    on_tick : callable, optional
        Called without arguments about every :data:`TICK_S` seconds.

    Returns
    -------
    RunResult
        Exit code, wall time (s), log path, captured output and the timing breakdown of the log
        (:func:`parse_timing`).

    Raises
    ------
    SimulationFailed
        With ``check``: on a non-zero exit (cause from :func:`diagnose`), or when LAMMPS reports a rank count other
        than ``np`` (cause ``"mpi_launch"``).
    ParameterError
        If ``launcher`` is neither ``"mpirun"`` nor ``"srun"``.
    Interrupted
        After SIGINT, SIGTERM or SIGHUP (:func:`supervised_run`).
    subprocess.TimeoutExpired
        After ``timeout_s``.
    RuntimeError
        If the LAMMPS package or MPICH's library is not installed (:mod:`rbcsed.lammps.env`).
    """
    input_file = Path(input_file).resolve()
    workdir = Path(workdir).resolve() if workdir else input_file.parent
    workdir.mkdir(parents=True, exist_ok=True)
    cmd = [str(lmp_binary()), "-in", str(input_file), "-log", log_name, "-nocite", "-screen", "none"]
    for name, value in (variables or {}).items():
        cmd += ["-var", str(name), str(value)]
    cmd += list(extra_args or [])
    cmd = launcher_command(launcher, np) + cmd
    t0 = time.perf_counter()
    returncode, output = supervised_run(cmd, cwd=workdir, env=lammps_environment(), timeout_s=timeout_s,
                                        pass_fds=pass_fds, on_tick=on_tick)
    wall = time.perf_counter() - t0
    log_path = workdir / log_name
    text = log_path.read_text(errors="replace") if log_path.exists() else output
    result = RunResult(returncode, wall, log_path, output, parse_timing(text))
    if check and returncode != 0:
        cause, msg = diagnose(text + "\n" + output)
        raise SimulationFailed(cause, f"{msg}; input {input_file}, log {log_path}")
    ran_on = result.timing.get("procs")
    if check and ran_on is not None and ran_on != np:
        # e.g. `srun --mpi=none -n 2`: two independent 1-rank copies overwrote each other's files
        raise SimulationFailed(
            "mpi_launch",
            f"asked for {np} MPI ranks but LAMMPS ran on {ran_on} (launcher {launcher!r}: the MPI library did not "
            f"get its process-manager interface; under SLURM use srun --mpi=pmi2); log {log_path}",
        )
    return result


SRUN_MPI_ENV = "RBCSED_SRUN_MPI"
"""Environment variable naming srun's ``--mpi`` plugin (default ``pmi2``, the PMI the pip wheel's MPICH speaks)."""


def launcher_command(launcher: str, np: int) -> list[str]:
    """The command prefix that starts ``np`` ranks: ``[]``, ``mpirun -n N`` or ``srun --mpi=pmi2 -n N``.

    ``"mpirun"`` is the venv's MPICH hydra (also works inside a SLURM allocation, where hydra starts its proxies
    with srun); ``"srun"`` needs ``--mpi=pmi2``: without it (SLURM's ``MpiDefault=none``) srun starts ``np``
    independent single-rank copies, and Debian's SLURM cannot load PMIx. ``$RBCSED_SRUN_MPI`` overrides
    the plugin for a cluster that needs another one.

    Parameters
    ----------
    launcher : str
        ``"mpirun"`` or ``"srun"``.
    np : int
        Number of MPI ranks.

    Returns
    -------
    list of str
        The prefix; empty for ``"mpirun"`` with ``np`` = 1 (``srun`` is used even for one rank).

    Raises
    ------
    ParameterError
        If ``launcher`` is neither ``"mpirun"`` nor ``"srun"``.
    """
    if launcher == "mpirun":
        return [str(mpirun_binary()), "-n", str(np)] if np > 1 else []
    if launcher == "srun":
        return ["srun", f"--mpi={os.environ.get(SRUN_MPI_ENV, 'pmi2')}", "-n", str(np)]
    raise ParameterError("launcher", launcher, "'mpirun' or 'srun'")
