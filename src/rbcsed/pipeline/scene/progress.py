"""Progress of a running scene: steps done, simulated physical time in the scene's time unit, and an ETA.

``rbcsed scene run`` starts LAMMPS under supervision (:func:`rbcsed.lammps.run.supervised_run`) and, while it runs,
reads the last line of the segment's ``run/diagnostics.K.dat`` (``fix ave/time``, one line every
``output.series_every`` steps, first column the step). From it and the scene's ``derived.time_scales`` it reports

    step 41200/71000 (58 %)  t = 0.58 tau_membrane (1341 us)  0.9 ms/step  ETA 4 min 28 s

on a terminal as a bar redrawn in place (at most once a second), and otherwise (a Snakemake or SLURM log, a file)
as one such line every :data:`LOG_EVERY_S` seconds, so a user watching the log sees it too. The simulated time is
physical: step x dt x S (the time mapping of docs/scenes.md section 7).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from rbcsed.core import units

LOG_EVERY_S = 30.0
"""Seconds between progress lines when the output is not a terminal."""
BAR_EVERY_S = 1.0
"""Seconds between redraws of the terminal bar."""
BAR_WIDTH = 24
TAIL_BYTES = 4096
"""Bytes read from the end of the diagnostics file: several of its lines."""


def last_step(path: Path) -> int | None:
    """The step of the last complete data line of a ``fix ave/time`` file.

    Only the last :data:`TAIL_BYTES` bytes are read; the text after the last newline (a line being written) and
    comment lines are skipped.

    Parameters
    ----------
    path : pathlib.Path
        The ``fix ave/time`` output file (first column the step).

    Returns
    -------
    int or None
        The step of the last complete data line, or None if there is none yet or the file cannot be read.
    """
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - TAIL_BYTES))
            tail = f.read().decode(errors="replace")
    except OSError:
        return None
    lines = tail.split("\n")
    for line in reversed(lines[:-1]):  # the text after the last newline may be a line being written
        parts = line.split()
        if parts and not line.lstrip().startswith("#"):
            try:
                return int(float(parts[0]))
            except ValueError:
                continue
    return None


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"


@dataclass
class Progress:
    """Progress reporter of one run segment; call :meth:`tick` periodically and :meth:`close` at the end.

    ``dt_physical_us`` is the physical time per step (dt x S); ``unit_us`` and ``unit_name`` the scene's run-time
    unit (``tau_membrane`` with a fluid, ``tau_cell_motion`` in implicit solvent; ``derived.time_scales``).
    """

    series_path: Path
    n_steps: int
    start_step: int
    dt_physical_us: float
    unit_us: float
    unit_name: str
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    tty: bool | None = None
    clock: Callable[[], float] = time.monotonic
    _t0: float = field(init=False, default=0.0)
    _last_print: float = field(init=False, default=float("-inf"))
    _first: tuple[float, int] | None = field(init=False, default=None)
    _drawn: bool = field(init=False, default=False)

    def __post_init__(self):
        if self.tty is None:
            self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._t0 = self.clock()

    @classmethod
    def for_scene(cls, time_scales, series_path: Path, start_step: int, n_steps: int, **kw) -> Progress:
        """The reporter for a scene.

        Parameters
        ----------
        time_scales : rbcsed.pipeline.scene.timescales.TimeScales
            The scene's time scales (``SceneRecord.time_scales`` of its ``scene.json``): the physical timestep
            and the time unit of the run.
        series_path : Path
            The diagnostics series LAMMPS writes (its last step is the progress).
        start_step : int
            The step the segment starts from.
        n_steps : int
            The step the segment runs to.
        **kw
            Passed on to the constructor (``stream``, ``tty``, ``clock``).

        Returns
        -------
        Progress
        """
        return cls(series_path, n_steps, start_step, float(time_scales.dt_physical_us),
                   float(time_scales.run_time_unit_us), time_scales.run_time_unit, **kw)

    def line(self, step: int, now: float) -> str:
        """The progress text at ``step`` (wall clock ``now``).

        Steps done and percentage, the physical time in the run-time unit and in us, and, once the step has advanced
        since the first reading, the wall time per step and the ETA.

        Parameters
        ----------
        step : int
            The last step reached.
        now : float
            Wall-clock reading of :attr:`clock`, s.

        Returns
        -------
        str
            One progress line (no newline).
        """
        frac = min(1.0, step / self.n_steps) if self.n_steps else 1.0
        t_us = step * self.dt_physical_us
        text = f"step {step}/{self.n_steps} ({100 * frac:.0f} %)"
        if self.unit_us > 0:
            text += f"  t = {t_us / self.unit_us:.3g} {self.unit_name} ({t_us:.4g} us)"
        else:
            text += f"  t = {t_us:.4g} us"
        if self._first is not None and step > self._first[1] and now > self._first[0]:
            per_step = (now - self._first[0]) / (step - self._first[1])
            text += f"  {units.S_TO_MS * per_step:.3g} ms/step  ETA {_duration(per_step * (self.n_steps - step))}"
        return text

    def tick(self) -> None:
        """Read the newest step and report it if it is time to (a bar on a terminal, a log line otherwise)."""
        now = self.clock()
        every = BAR_EVERY_S if self.tty else LOG_EVERY_S
        if now - self._last_print < every:
            return
        step = last_step(self.series_path)
        if step is None:
            return
        if self._first is None:
            self._first = (now, step)
        self._last_print = now
        text = self.line(step, now)
        if self.tty:
            frac = min(1.0, step / self.n_steps) if self.n_steps else 1.0
            filled = int(round(BAR_WIDTH * frac))
            self.stream.write(f"\r[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {text}\x1b[K")
            self._drawn = True
        else:
            self.stream.write(f"rbcsed scene run: {text}\n")
        self.stream.flush()

    def close(self) -> None:
        """Report the last step reached (LAMMPS ended) and end the bar's line on a terminal."""
        self._last_print = float("-inf")
        self.tick()
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
