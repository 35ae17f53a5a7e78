"""Viscosity of the particle fluid from periodic (reverse) Poiseuille flow.

Backer, Pagonabarraga & Frenkel (2005), J. Chem. Phys. 122:154503: a periodic box, an acceleration +g along x for
z < Lz/2 and -g for z > Lz/2. The steady flow is two counter-flowing Poiseuille profiles with no walls,

    u(z) = + g / (2 nu) * z (Lz/2 - z)             for 0 < z < Lz/2,
    u(z) = - g / (2 nu) * (z - Lz/2) (Lz - z)      for Lz/2 < z < Lz,

so that the amplitude A of u(z) = A s(z), s(z) the bracketed shape, gives the viscosity eta = rho g / (2 A). The
flow is unidirectional, (u . grad) u = 0, so the profile is exact at any Reynolds number below the instability: a
strong force can lift the SDPD signal far above the thermal noise without leaving the linear regime.

The amplitude is fitted to the time series of binned velocity profiles; its error is block-averaged
(:func:`rbcsed.core.stats.block_average`).
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rbcsed.components.fluid import BODY_PLASMA, FluidParameters, check_fluid_kind, plasma
from rbcsed.core.constants import (
    FLUID_PROBE_VELOCITY_UM_PER_US,
)
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.geometry import wrap
from rbcsed.core.stats import block_average
from rbcsed.lammps.render import write_input
from rbcsed.lammps.run import run_lammps


def profile_shape(z_um, box_length_um: float):
    """s(z) of the reverse Poiseuille profile u = A s(z) (Backer et al. 2005).

    z (L/2 - z) below L/2, mirrored with a minus sign above; z is taken modulo L.

    Parameters
    ----------
    z_um : float or array_like
        Height(s) z, um.
    box_length_um : float
        Box length Lz along z, um.

    Returns
    -------
    numpy.ndarray
        s(z), um^2, shaped like ``z_um``.
    """
    z = wrap(np.asarray(z_um, dtype=float), box_length_um)
    half = box_length_um / 2.0
    return np.where(z < half, z * (half - z), -(z - half) * (box_length_um - z))


def acceleration_for_peak_velocity(peak_velocity_um_per_us: float, kinematic_viscosity_um2_per_us: float,
                                   box_length_um: float) -> float:
    """g = 32 nu u_max / Lz^2, inverting u_max = u(Lz/4) = g Lz^2 / (32 nu) of the reverse Poiseuille profile.

    Parameters
    ----------
    peak_velocity_um_per_us : float
        Peak velocity u_max, um/us.
    kinematic_viscosity_um2_per_us : float
        Kinematic viscosity nu, um^2/us.
    box_length_um : float
        Box length Lz along z, um.

    Returns
    -------
    float
        Acceleration g, um/us^2.
    """
    return 32.0 * kinematic_viscosity_um2_per_us * peak_velocity_um_per_us / box_length_um**2


def read_ave_chunk(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a LAMMPS ``fix ave/chunk`` file with one value column.

    Comment and blank lines are skipped; each frame is a header line (step, number of chunks) followed by one line per
    chunk (chunk ID, coordinate, ..., value).

    Parameters
    ----------
    path : str or pathlib.Path
        The ``fix ave/chunk`` output file.

    Returns
    -------
    steps : numpy.ndarray
        Timestep of each frame, shape (n_frames,).
    coords : numpy.ndarray
        Chunk coordinates of the first frame (second column, in the chunk's units), shape (n_chunks,).
    values : numpy.ndarray
        Last column of each chunk line, shape (n_frames, n_chunks).
    """
    steps, frames, coords = [], [], None
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    i = 0
    while i < len(lines):
        head = lines[i].split()
        step, n = int(head[0]), int(head[1])
        rows = np.array([[float(x) for x in ln.split()] for ln in lines[i + 1 : i + 1 + n]])
        if coords is None:
            coords = rows[:, 1]
        steps.append(step)
        frames.append(rows[:, -1])
        i += 1 + n
    return np.array(steps), np.asarray(coords), np.array(frames)


def fit_amplitude(z_um, velocity_um_per_us, box_length_um: float) -> float:
    """Least-squares amplitude A of u(z) = A s(z): A = sum(u s) / sum(s^2).

    Parameters
    ----------
    z_um : array_like
        Bin heights z, um.
    velocity_um_per_us : array_like
        Velocity u along x in each bin, um/us.
    box_length_um : float
        Box length Lz along z, um.

    Returns
    -------
    float
        A, 1/(um us) (so that eta = rho g / (2 A)).
    """
    s = profile_shape(z_um, box_length_um)
    return float(np.dot(velocity_um_per_us, s) / np.dot(s, s))


@dataclass(frozen=True)
class PoiseuilleResult:
    """Measured viscosity of a reverse Poiseuille run, with its block-averaged error."""

    eta_measured: float
    eta_measured_err: float
    eta_input: float
    fluid_kind: str
    peak_velocity_um_per_us: float
    acceleration_um_per_us2: float
    n_particles: int
    steps: int
    wall_s: float

    @property
    def rel_err(self) -> float:
        return (self.eta_measured - self.eta_input) / self.eta_input

    def to_json(self) -> dict:
        """The result as a dict ready for :func:`json.dump` (the one serialiser name of the package).

        Returns
        -------
        dict
        """
        return {
            "eta_measured": self.eta_measured,
            "eta_measured_err": self.eta_measured_err,
            "eta_input": self.eta_input,
            "rel_err": self.rel_err,
            "fluid": self.fluid_kind,
            "peak_velocity_um_per_us": self.peak_velocity_um_per_us,
            "acceleration_um_per_us2": self.acceleration_um_per_us2,
            "n_particles": self.n_particles,
            "steps": self.steps,
            "wall_s": self.wall_s,
        }


def setup(kind: str = "morris", *, spacing_um: float, nz: int = 24, nxy: int = 6, peak_velocity_um_per_us: float,
          dt_us: float | None = None) -> tuple[FluidParameters, float]:
    """Fluid parameters and acceleration for a reverse Poiseuille box of nxy x nxy x nz spacings.

    The validation's peak velocity is ``rbcsed.core.constants.POISEUILLE_PEAK_VELOCITY_UM_PER_US`` (0.05 um/us, 25x
    the SDPD thermal velocity of a 1 pg particle at body temperature, Mach 0.1 with the automatic sound speed); the
    length scale of the sound-speed criteria is the half box Lz/2.

    Parameters
    ----------
    kind : str, optional
        Fluid model (:data:`rbcsed.components.fluid.FLUID_KINDS`); default ``morris``.
    spacing_um : float
        Particle spacing, um.
    nz : int, optional
        Spacings along z (the flow's gradient direction), 8-400; default 24.
    nxy : int, optional
        Spacings along x and y, 3-400 and at least two kernel supports across; default 6.
    peak_velocity_um_per_us : float
        Peak velocity u_max, um/us, in (0, 1].
    dt_us : float or None, optional
        Timestep, us; default None: the fluid's guarded timestep.

    Returns
    -------
    fluid : FluidParameters
        The plasma parameters (sound speed and timestep chosen for u_max, Lz/2 and g).
    g : float
        Acceleration, um/us^2.

    Raises
    ------
    ParameterError
        ``kind`` is unknown, ``nz``, ``nxy`` or the peak velocity is out of range, the box is narrower than two
        kernel supports, or :func:`rbcsed.components.fluid.plasma` refuses a parameter (e.g. ``dt_us`` above its
        guards).
    """
    check_fluid_kind(kind)
    nz = int(check_range("nz", nz, 8, 400))
    nxy = int(check_range("nxy", nxy, 3, 400))
    u_max = check_range("peak_velocity_um_per_us", peak_velocity_um_per_us, 0.0, 1.0, low_inclusive=False,
                        unit="um/us")
    length = nz * spacing_um
    probe = plasma(kind, spacing_um=spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA)
    g = acceleration_for_peak_velocity(u_max, probe.kinematic_viscosity_um2_per_us, length)
    fluid = plasma(kind, spacing_um=spacing_um, max_velocity_um_per_us=u_max, length_scale_um=length / 2.0,
                   body_acceleration_um_per_us2=g, dt_us=dt_us, **BODY_PLASMA)
    if 2 * fluid.smoothing_length_um > nxy * spacing_um:
        raise ParameterError("nxy", nxy, f"must be >= {2 * fluid.smoothing_length_um / spacing_um:g} (two kernel "
                             "supports across the box)")
    return fluid, g


def run(kind: str = "morris", *, spacing_um: float, nz: int = 24, nxy: int = 6, peak_velocity_um_per_us: float,
        relax_times: float = 6.0, sample_times: float = 4.0,
        profile_bins: int | None = None, dt_us: float | None = None, np_ranks: int = 1,
        workdir: str | Path | None = None, timeout_s: float = 3600) -> PoiseuilleResult:
    """Run one reverse Poiseuille box and measure the viscosity.

    Time is counted in units of the decay time of the slowest mode, tau = Lz^2 / (4 pi^2 nu): ``relax_times`` tau
    to reach the steady state (the start-up transient decays as exp(-t/tau)), then ``sample_times`` tau of profiles.
    The amplitude is fitted to every profile (one every 10 steps, at least 20) and eta = rho g / (2 A) from its
    block average (Backer, Pagonabarraga & Frenkel 2005).

    Parameters
    ----------
    kind : str, optional
        Fluid model; default ``morris``.
    spacing_um : float
        Particle spacing, um.
    nz : int, optional
        Spacings along z; default 24.
    nxy : int, optional
        Spacings along x and y; default 6.
    peak_velocity_um_per_us : float
        Peak velocity, um/us (:func:`setup`).
    relax_times : float, optional
        Equilibration length in units of tau; default 6.
    sample_times : float, optional
        Sampling length in units of tau; default 4.
    profile_bins : int or None, optional
        Bins of the velocity profile along z; default None: ``nz``.
    dt_us : float or None, optional
        Timestep, us; default None: the fluid's guarded timestep.
    np_ranks : int, optional
        MPI ranks; default 1.
    workdir : str or pathlib.Path or None, optional
        Folder of the run (kept); default None: a temporary folder, removed afterwards.
    timeout_s : float, optional
        Wall-time limit of the LAMMPS run, s; default 3600 s.

    Returns
    -------
    PoiseuilleResult
        Measured viscosity and its block-averaged error (pg/(um us) = mPa s), the input viscosity, the peak
        velocity, acceleration, particle count, step count and wall time.

    Raises
    ------
    ParameterError
        A parameter is refused by :func:`setup`.
    SimulationFailed
        LAMMPS failed.
    subprocess.TimeoutExpired
        The run exceeded ``timeout_s``.
    """
    fluid, g = setup(kind, spacing_um=spacing_um, nz=nz, nxy=nxy, peak_velocity_um_per_us=peak_velocity_um_per_us,
                     dt_us=dt_us)
    length = nz * spacing_um
    nu = fluid.kinematic_viscosity_um2_per_us
    tau_us = length**2 / (4 * math.pi**2 * nu)
    equil = max(1, round(relax_times * tau_us / fluid.dt_us))
    sample_every = 10
    sample = max(20 * sample_every, round(sample_times * tau_us / fluid.dt_us / sample_every) * sample_every)
    bins = nz if profile_bins is None else int(profile_bins)
    drive = {"mode": "reverse_poiseuille", "acceleration_um_per_us2": g, "direction": "x",
             "split_axis": "z", "split_at_um": length / 2.0}
    with tempfile.TemporaryDirectory(prefix="rbcsed-poiseuille-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        inp = write_input(wd / "in.poiseuille", "poiseuille.lmp.j2", fluid=fluid.template_params(), nx=nxy, ny=nxy,
                          nz=nz, drive=drive, equilibration_steps=equil, sample_steps=sample,
                          sample_every=sample_every, profile_bins=bins, profile_file="profile.dat")
        t0 = time.perf_counter()
        run_lammps(inp, wd, np=np_ranks, timeout_s=timeout_s)
        wall = time.perf_counter() - t0
        _, coords, frames = read_ave_chunk(wd / "profile.dat")
    z = coords * length  # reduced -> um
    amplitudes = np.array([fit_amplitude(z, u, length) for u in frames])
    est = block_average(amplitudes)
    eta = fluid.density_pg_per_um3 * g / (2.0 * est.mean)
    eta_err = eta * est.stderr / abs(est.mean)
    return PoiseuilleResult(
        eta_measured=eta, eta_measured_err=eta_err, eta_input=fluid.viscosity_pg_per_um_us, fluid_kind=kind,
        peak_velocity_um_per_us=g * length**2 / (32 * nu), acceleration_um_per_us2=g,
        n_particles=nxy * nxy * nz, steps=equil + sample, wall_s=wall,
    )
