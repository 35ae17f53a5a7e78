"""Permeability of a periodic porous medium from body-force-driven flow, and the fixed-sphere-array benchmarks.

Driving (``lammps_inputs/blocks/driving.lmp.j2``, mode "uniform"): every fluid particle gets the force m g along x,
the solid gets minus the total, shared equally by its particles, so the net force is zero and the box does not
accelerate. At steady state the solid's drag balances the drive, and the drive per unit fluid volume plays the role
of the mean pressure gradient:

    dP/dz = F_drive / V_fluid = rho g           [:func:`rbcsed.models.darcy.drive_pressure_gradient`]

(a pressure gradient G pushes the fluid with G per unit fluid volume; its push G V_solid on the solid is taken up by
the solid's holding force, so the fluid flow is the same as under the body force b = G). Darcy's law with the
superficial velocity U = (1 - phi) v_rel (v_rel the mean fluid velocity relative to the solid) gives the seed
paper's Fig. 3b definition (Darras et al.)

    k = (1 - phi) v_rel eta / (dP/dz)   [:func:`rbcsed.models.darcy.darcy_permeability_um2`, U = (1 - phi) v_rel],

which for the uniform drive reads k = (1 - phi) nu v_rel / g. With |grad P| = n F_total this is Zick & Homsy's
convention k/a^2 = 2/(9 phi K) (:mod:`rbcsed.validation.stokes_flow`); the solid's measured drag is (1 - phi)
F_total, van der Hoef's F_d.

Sphere arrays (``lammps_inputs/sphere_array.lmp.j2``): fluid particles on a simple cubic lattice of spacing dx; the
particles whose sites fall inside a sphere are frozen (not integrated, velocity 0) but keep taking part in the SPH
sums, which gives no-slip on the sphere. Two rules, the same for every phi and resolution, nothing fitted to the
sphere arrays:

1. volume rule for the hydrodynamic radius: each frozen particle stands for its lattice cell dx^3, so the solid
   volume fraction is phi = N_solid / N_total and the sphere radius a = (3 phi V / (4 pi n_spheres))^(1/3). The
   sphere selection takes whole shells of lattice sites around the centre(s), chosen so that this phi is as close
   as possible to the target; results are compared with the reference law at the realised phi.
2. no-slip wall: the fluid-solid Morris viscosity is ``WALL_VISCOSITY_FACTOR`` = 2 times eta, the simplest form of
   Morris, Fox & Zhu's (1997) mirrored wall velocity (a wall particle at the mirror image of a fluid particle
   should carry -v, which doubles the relative velocity). With it, the no-slip plane of a flat frozen wall lies at
   the volume-rule surface: :func:`measure_wall_offset_um` gives -0.06 dx (factor 1: +0.61 dx, a slipping wall).
   The solid particles' density follows the continuity equation (``fix sph/stationary``), so the wall carries the
   pressure of the fluid next to it.

Run length (:func:`measure`): the flow starts from rest and relaxes on the Darcy time k / ((1 - phi) nu) and the
pressure-diffusion time L^2 nu / (4 pi^2 c^2 k) (:func:`flow_relaxation_time_us`, :func:`run_length_us`, measured
against recorded approaches), with the sound speed raised to what the viscous timestep allows (:func:`setup_run`).
Random packings can be driven along any axis (:func:`along_axis`).
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rbcsed.components.fluid import BODY_PLASMA, MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS, FluidParameters, plasma
from rbcsed.core.constants import (
    FLUID_PROBE_VELOCITY_UM_PER_US,
)
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.geometry import minimum_image, wrap
from rbcsed.core.inputs import read_ave_time
from rbcsed.core.stats import block_average
from rbcsed.lammps.render import write_input
from rbcsed.lammps.run import run_lammps
from rbcsed.models.darcy import darcy_permeability_um2, darcy_superficial_velocity_um_per_us, drive_pressure_gradient
from rbcsed.validation.stokes_flow import reference_k_over_a2

LATTICES = ("sc", "random")
SOLID_DENSITY_EVOLVES = True
WALL_VISCOSITY_FACTOR = 2.0
PHI_RANGE = {"sc": (0.01, 0.45), "random": (0.05, 0.55)}
SAMPLE_EVERY_STEPS = 10
FLOW_AXES = ("x", "y", "z")
FREE_SOUND_SPEED = True


def particle_reynolds_number(superficial_velocity_um_per_us: float, sphere_radius_um: float,
                             kinematic_viscosity_um2_per_us: float) -> float:
    """Particle Reynolds number Re = U d / nu with U the superficial velocity and d = 2a.

    The definition of van der Hoef, Beetstra & Kuipers 2005 (J. Fluid Mech. 528:233).

    Parameters
    ----------
    superficial_velocity_um_per_us : float
        Superficial (Darcy) velocity U (um/us).
    sphere_radius_um : float
        Sphere radius a (um).
    kinematic_viscosity_um2_per_us : float
        Kinematic viscosity nu (um^2/us).

    Returns
    -------
    float
        Re (dimensionless).
    """
    return superficial_velocity_um_per_us * 2.0 * sphere_radius_um / kinematic_viscosity_um2_per_us


# --- geometry: lattices and sphere packings ------------------------------------------------------------------------

def lattice_sites(n_per_side: int, spacing_um: float) -> np.ndarray:
    """Sites (i + 1/2) dx of a simple cubic lattice filling the periodic box [0, n dx)^3.

    Parameters
    ----------
    n_per_side : int
        Sites per box side n.
    spacing_um : float
        Lattice spacing dx (um).

    Returns
    -------
    numpy.ndarray, shape (n^3, 3)
        Site positions (um), x varying slowest.
    """
    g = (np.arange(n_per_side) + 0.5) * spacing_um
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)


def periodic_distance_to_nearest(points: np.ndarray, centres: np.ndarray, box_um: float) -> np.ndarray:
    """Distance of every point to the nearest centre in a cubic periodic box (minimum image).

    Parameters
    ----------
    points : numpy.ndarray, shape (n, 3)
        Positions (um).
    centres : numpy.ndarray, shape (m, 3) or (3,)
        Centres (um).
    box_um : float
        Edge of the cubic periodic box (um).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Distance of each point to its nearest centre (um); inf if there is no centre.
    """
    best = np.full(len(points), np.inf)
    for c in np.atleast_2d(centres):
        d = minimum_image(points - c, box_um)
        best = np.minimum(best, np.sqrt((d * d).sum(axis=1)))
    return best


def select_solid_shells(distance_um: np.ndarray, target_count: float) -> np.ndarray:
    """Boolean mask of the sites inside the sphere(s), as close as possible to a target count.

    All sites closer than a cut radius, the cut chosen between whole shells of equal distance (rounded to 1e-9 um)
    so that the count is as close as possible to the target.

    Parameters
    ----------
    distance_um : numpy.ndarray, shape (n,)
        Distance of each site to its nearest sphere centre (um).
    target_count : float
        Wanted number of solid sites (e.g. phi N_total).

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True for the sites up to and including the chosen shell.
    """
    d = np.round(distance_um, 9)
    shells, counts = np.unique(d, return_counts=True)
    cumulative = np.cumsum(counts)
    i = int(np.argmin(np.abs(cumulative - target_count)))
    return d <= shells[i]


HARD_SPHERE_SWEEPS = 2000
"""Metropolis sweeps (one trial move per sphere each) that turn the overlap-free start of :func:`random_packing` into
an equilibrium hard-sphere configuration."""


def random_packing(n_spheres: int, phi: float, seed: int = 1, max_iter: int = 200000,
                   mc_sweeps: int = HARD_SPHERE_SWEEPS) -> np.ndarray:
    """Centres of ``n_spheres`` equal non-overlapping spheres at volume fraction ``phi`` in the unit periodic box.

    The centres are drawn from the equilibrium hard-sphere fluid, as the random arrays of van der Hoef, Beetstra &
    Kuipers 2005 (J. Fluid Mech. 528:233) are: random start, overlapping pairs pushed apart along their centre line
    until none overlaps, then ``mc_sweeps`` Metropolis sweeps of hard-sphere moves (:func:`hard_sphere_sweeps`; a
    move is kept if it creates no overlap). The push-apart start alone leaves every pushed pair exactly at contact,
    i.e. clusters and wide open channels, and gave k 13-16 % above the van der Hoef fit at every phi (docs/fluid.md).
    Works up to phi ~ 0.55 (random close packing is 0.64). Sphere radius r = (3 phi / (4 pi n))^(1/3) in box units.

    Parameters
    ----------
    n_spheres : int
        Number of spheres n.
    phi : float
        Solid volume fraction, in (0, 0.55].
    seed : int, default 1
        Seed of the random generator.
    max_iter : int, default 200000
        Push-apart iterations allowed before giving up.
    mc_sweeps : int, default HARD_SPHERE_SWEEPS
        Metropolis sweeps after the push-apart start (2000), an integer >= 0.

    Returns
    -------
    numpy.ndarray, shape (n_spheres, 3)
        Centres in fractional coordinates, in [0, 1).

    Raises
    ------
    ParameterError
        If ``phi`` is outside (0, 0.55] or ``mc_sweeps`` is not an integer >= 0.
    RuntimeError
        If no overlap-free start is found within ``max_iter`` iterations.
    """
    phi = check_range("phi", phi, 0.0, 0.55, low_inclusive=False)
    if not (isinstance(mc_sweeps, int) and mc_sweeps >= 0):
        raise ParameterError("mc_sweeps", mc_sweeps, "must be an integer >= 0")
    rng = np.random.default_rng(seed)
    r = (3.0 * phi / (4.0 * math.pi * n_spheres)) ** (1.0 / 3.0)
    x = rng.random((n_spheres, 3))
    iu = np.triu_indices(n_spheres, 1)
    for _ in range(max_iter):
        d = minimum_image(x[:, None, :] - x[None, :, :], 1.0)
        dist = np.sqrt((d * d).sum(-1))
        np.fill_diagonal(dist, np.inf)
        overlap = 2.0 * r - dist
        if overlap[iu].max() <= 0.0:
            return hard_sphere_sweeps(wrap(x, 1.0), r, mc_sweeps, rng)
        push = np.where(overlap > 0, 0.5 * overlap * 1.05 + 1e-6 * r, 0.0) / dist
        x += (push[:, :, None] * d).sum(axis=1)
        x += rng.normal(scale=1e-4 * r, size=x.shape)  # break symmetric deadlocks
        x = wrap(x, 1.0)
    raise RuntimeError(f"random_packing: no overlap-free packing of {n_spheres} spheres at phi {phi} found")


def hard_sphere_sweeps(x: np.ndarray, radius: float, sweeps: int, rng: np.random.Generator) -> np.ndarray:
    """Metropolis Monte Carlo of hard spheres in the unit periodic box.

    Each trial move displaces one sphere uniformly within a cube of half-width ``step`` and is rejected if it
    overlaps another; ``step`` (internal: 0.5 ``radius`` at the start, at most 0.5) is adapted during the first half
    of the sweeps towards an acceptance of ~0.4 (then fixed, so the second half samples the equilibrium
    distribution).

    Parameters
    ----------
    x : numpy.ndarray, shape (n, 3)
        Start configuration, fractional coordinates; not modified (a copy is moved).
    radius : float
        Sphere radius in box units.
    sweeps : int
        Sweeps; one trial move per sphere each, in random order.
    rng : numpy.random.Generator
        The random generator.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        The final configuration (overlap-free if ``x`` is).
    """
    x = np.array(x, dtype=float)
    n = len(x)
    step, accepted, tried = 0.5 * radius, 0, 0
    min_d2 = (2.0 * radius) ** 2
    for sweep in range(sweeps):
        for i in rng.permutation(n):
            trial = wrap(x[i] + rng.uniform(-step, step, 3), 1.0)
            d = minimum_image(x - trial, 1.0)
            d2 = (d * d).sum(axis=1)
            d2[i] = np.inf
            tried += 1
            if d2.min() > min_d2:
                x[i] = trial
                accepted += 1
        if sweep < sweeps // 2 and (sweep + 1) % 20 == 0:
            rate = accepted / tried
            step *= 1.2 if rate > 0.45 else (0.8 if rate < 0.35 else 1.0)
            step = min(step, 0.5)
            accepted = tried = 0
    return x


@dataclass(frozen=True)
class SphereArray:
    """Lattice sites of a periodic box, with the frozen (solid) ones marked, and the realised geometry."""

    lattice: str
    resolution: int
    spacing_um: float
    sites_um: np.ndarray
    solid: np.ndarray
    n_spheres: int
    phi_target: float
    box_shape: tuple = ()

    @property
    def box_lengths_um(self) -> tuple:
        shape = self.box_shape or (self.resolution,) * 3
        return tuple(n * self.spacing_um for n in shape)

    @property
    def box_um(self) -> float:
        return max(self.box_lengths_um)

    @property
    def phi(self) -> float:
        """Realised solid volume fraction N_solid / N_total (each particle stands for its lattice cell)."""
        return float(self.solid.mean())

    @property
    def radius_um(self) -> float:
        """Hydrodynamic sphere radius of the rule a = (3 phi V / (4 pi n))^(1/3)."""
        return (3.0 * self.phi * self.box_um**3 / (4.0 * math.pi * self.n_spheres)) ** (1.0 / 3.0)


def sc_array(phi: float, resolution: int, *, spacing_um: float) -> SphereArray:
    """One sphere centred in a cubic unit cell of ``resolution`` lattice spacings: a simple cubic array.

    The solid sites are whole distance shells around the centre, chosen to make N_solid / N_total closest to
    ``phi`` (:func:`select_solid_shells`; the volume rule of the module docstring).

    Parameters
    ----------
    phi : float
        Target solid volume fraction, in ``PHI_RANGE["sc"]`` = [0.01, 0.45].
    resolution : int
        Lattice spacings per box side.
    spacing_um : float
        Lattice spacing dx (um).

    Returns
    -------
    SphereArray
        The sites with the solid ones marked (``lattice`` "sc", one sphere).

    Raises
    ------
    ParameterError
        If ``phi`` is outside [0.01, 0.45].
    """
    phi = check_range("phi", phi, *PHI_RANGE["sc"])
    sites = lattice_sites(resolution, spacing_um)
    box = resolution * spacing_um
    dist = periodic_distance_to_nearest(sites, np.array([box / 2.0] * 3), box)
    solid = select_solid_shells(dist, phi * len(sites))
    return SphereArray("sc", resolution, spacing_um, sites, solid, 1, phi)


def random_array(phi: float, resolution: int, n_spheres: int = 8, seed: int = 1, *,
                 spacing_um: float) -> SphereArray:
    """``n_spheres`` random non-overlapping spheres (:func:`random_packing`) in a box of ``resolution`` spacings.

    The solid is every site within a common cut radius of a centre, the cut chosen (by whole distance shells) to
    make N_solid / N_total closest to phi.

    Parameters
    ----------
    phi : float
        Target solid volume fraction, in ``PHI_RANGE["random"]`` = [0.05, 0.55].
    resolution : int
        Lattice spacings per box side.
    n_spheres : int, default 8
        Number of spheres.
    seed : int, default 1
        Seed of the packing.
    spacing_um : float
        Lattice spacing dx (um).

    Returns
    -------
    SphereArray
        The sites with the solid ones marked (``lattice`` "random").

    Raises
    ------
    ParameterError
        If ``phi`` is outside [0.05, 0.55].
    RuntimeError
        If :func:`random_packing` finds no overlap-free packing.
    """
    phi = check_range("phi", phi, *PHI_RANGE["random"])
    box = resolution * spacing_um
    centres = random_packing(n_spheres, phi, seed) * box
    sites = lattice_sites(resolution, spacing_um)
    dist = periodic_distance_to_nearest(sites, centres, box)
    solid = select_solid_shells(dist, phi * len(sites))
    return SphereArray("random", resolution, spacing_um, sites, solid, n_spheres, phi)


def write_sph_data(path: str | Path, array: SphereArray, density_pg_per_um3: float) -> Path:
    """Write the LAMMPS data file of ``array`` for ``atom_style sph``.

    Columns: id type rho esph cv x y z (esph 0, cv 1); type 1 fluid, 2 solid.

    Parameters
    ----------
    path : str or pathlib.Path
        The data file to write.
    array : SphereArray
        The sites and their solid mask; the box is ``array.box_lengths_um``.
    density_pg_per_um3 : float
        Initial SPH density of every particle (pg/um^3).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    types = np.where(array.solid, 2, 1)
    bx, by, bz = array.box_lengths_um
    lines = [
        "rbcsed sphere array: type 1 fluid, type 2 frozen solid",
        "",
        f"{len(types)} atoms",
        "2 atom types",
        "",
        f"0.0 {bx!r} xlo xhi",
        f"0.0 {by!r} ylo yhi",
        f"0.0 {bz!r} zlo zhi",
        "",
        "Atoms # sph",
        "",
    ]
    rows = [f"{i + 1} {t} {density_pg_per_um3!r} 0.0 1.0 {x:.10g} {y:.10g} {z:.10g}"
            for i, (t, (x, y, z)) in enumerate(zip(types, array.sites_um))]
    path.write_text("\n".join(lines + rows) + "\n")
    return path


# --- the measurement ------------------------------------------------------------------------------------------------

class AgainstReference:
    """Mixin of the result records that carry ``k_over_a2`` and the published ``k_over_a2_reference``."""

    @property
    def rel_err(self) -> float:
        return self.k_over_a2 / self.k_over_a2_reference - 1.0

    def to_json(self) -> dict:
        """The result as a dict ready for :func:`json.dump` (the one serialiser name of the package).

        Returns
        -------
        dict
            One entry per field, plus ``rel_err`` = k_over_a2 / k_over_a2_reference - 1.
        """
        d = asdict(self)
        d["rel_err"] = self.rel_err
        return d


@dataclass(frozen=True)
class SphereArrayResult(AgainstReference):
    """k/a^2 of one driven run with its block-averaged error, the Reynolds number and the cost."""

    lattice: str
    phi_target: float
    phi: float
    resolution: int
    radius_um: float
    k_over_a2: float
    k_over_a2_err: float
    k_over_a2_reference: float
    reynolds: float
    mach: float
    acceleration_um_per_us2: float
    n_particles: int
    steps: int
    wall_s: float
    drift_rel: float
    flow_axis: str
    relaxation_time_us: float
    run_us: float
    settle_time_us: float


def relaxation_time_us(box_um: float, k_um2: float, kinematic_viscosity_um2_per_us: float) -> float:
    """The earlier, generic run-length rule: the larger of L^2 / (4 pi^2 nu) and k / nu.

    Kept for :mod:`rbcsed.validation.coupling_shells`; the fixed-sphere runs use :func:`flow_relaxation_time_us`,
    which follows the measured approach to the steady state (with 6 + 1 of these times, random arrays at 40 spacings
    ran 1.9-6.6x longer than needed, while SC phi 0.125 at 24 spacings, which settles at 138 us, was sampled from
    116 us on).

    Parameters
    ----------
    box_um : float
        Box edge L (um).
    k_um2 : float
        Permeability k (um^2).
    kinematic_viscosity_um2_per_us : float
        Kinematic viscosity nu (um^2/us).

    Returns
    -------
    float
        The relaxation time (us).
    """
    return max(box_um**2 / (4.0 * math.pi**2), k_um2) / kinematic_viscosity_um2_per_us


def flow_relaxation_time_us(box_um: float, k_um2: float, solid_fraction: float,
                            kinematic_viscosity_um2_per_us: float, sound_speed_um_per_us: float) -> float:
    """Slowest relaxation time of the driven flow through a fixed porous solid, started from rest.

    In the weakly compressible fluid it is the larger of

    - the Darcy time T_D = k / ((1 - phi) nu) of the mean flow: per unit fluid volume the drag on the interstitial
      velocity v is rho nu (1 - phi) v / k (steady state v = k g / ((1 - phi) nu)), so dv/dt = g - v / T_D.
      Pore-scale Stokes modes decay faster than the slowest one, whose time is >= T_D (the steady k is a weighted
      sum of the modes' times). Measured (from rest, fit k_inf (1 - A exp(-t/T))): T = 1.09 T_D (SC phi 0.117, 16
      spacings), 1.2 T_D (random phi 0.5), ~1.7 T_D (SC phi 0.345, 24 spacings, free sound speed).
    - the pressure-diffusion time T_p = L^2 nu / (4 pi^2 c^2 k): in a porous medium a density (pressure) imbalance
      at the box scale relaxes by Darcy flow, d rho/dt = (c^2 k / nu) lap rho, slowest mode q = 2 pi / L. It shows
      as a ~1 % overshoot of <v_f> in dense arrays; measured T = 7.3-7.5 us against T_p = 7.5 us (random, phi 0.5,
      4 spheres, 32 spacings).

    The viscous time of the whole box, L^2 / (4 pi^2 nu), does not appear: with the solid fixed every velocity mode
    also feels the drag (Brinkman: rate nu (q^2 + 1/k)), and the mean flow is the slowest of them. Sound waves
    (crossing time L / c) are a third transient: with Morris et al.'s sound speed, SC phi 0.345 at 24 spacings
    (c = 0.88 um/us) showed an echo at ~L/c and a +0.4 % overshoot still decaying at 20 T_D; the free sound speed of
    :func:`setup_run` (c = 2.35 um/us) removes it, which is why the rule has no acoustic term.

    Parameters
    ----------
    box_um : float
        Box edge L (um).
    k_um2 : float
        Permeability k (um^2), > 0.
    solid_fraction : float
        Solid volume fraction phi, in [0, 1).
    kinematic_viscosity_um2_per_us : float
        Kinematic viscosity nu (um^2/us).
    sound_speed_um_per_us : float
        Sound speed c (um/us).

    Returns
    -------
    float
        max(T_D, T_p) (us).

    Raises
    ------
    ParameterError
        If ``k_um2`` is not > 0 or ``solid_fraction`` is outside [0, 1).
    """
    k_um2 = check_range("k_um2", k_um2, 0.0, None, low_inclusive=False, unit="um^2")
    solid_fraction = check_range("solid_fraction", solid_fraction, 0.0, 1.0, high_inclusive=False)
    nu = kinematic_viscosity_um2_per_us
    darcy = k_um2 / ((1.0 - solid_fraction) * nu)
    pressure = box_um**2 * nu / (4.0 * math.pi**2 * sound_speed_um_per_us**2 * k_um2)
    return max(darcy, pressure)


def settle_time_us(times_us: np.ndarray, series: np.ndarray, final_value: float, rel_tol: float = 2e-3) -> float:
    """The time after which ``series`` stays within ``rel_tol`` of ``final_value``.

    That is the first sample of the last stretch inside the band; the start of the series if it never leaves the
    band, +inf if its last sample is outside. Used to check a run-length rule against the run itself.

    Parameters
    ----------
    times_us : numpy.ndarray, shape (n,)
        Time of each sample (us).
    series : numpy.ndarray, shape (n,)
        The sampled quantity.
    final_value : float
        The value the series settles to (nonzero: the band is relative).
    rel_tol : float, default 2e-3
        Half-width of the band, relative to ``final_value``.

    Returns
    -------
    float
        The settling time (us), ``times_us[0]`` or inf as above.
    """
    outside = np.nonzero(np.abs(np.asarray(series) / final_value - 1.0) > rel_tol)[0]
    if len(outside) == 0:
        return float(times_us[0])
    if outside[-1] == len(series) - 1:
        return math.inf
    return float(times_us[outside[-1] + 1])


def setup_run(array: SphereArray, reynolds: float, fluid_kind: str = "morris",
              free_sound_speed: bool = FREE_SOUND_SPEED) -> tuple[FluidParameters, float]:
    """Fluid parameters and the body acceleration g of a driven run at a target particle Reynolds number.

    g gives the target particle Reynolds number according to the reference permeability: U = k g / nu (Darcy with
    dP/dz = rho g), Re = U 2a / nu -> g = Re nu^2 / (k 2a).

    The sound speed is Morris et al.'s (:func:`rbcsed.components.fluid.artificial_sound_speed_um_per_us`,
    Mach <= 0.1) or, with ``free_sound_speed``, raised to the speed at which the CFL limit 0.25 h_M / c equals the
    smallest other timestep limit (viscous, body force), if that is higher: the timestep and the cost per step do
    not change, the fluid is less compressible (smaller Mach number) and its acoustic and pressure-diffusion
    transients (:func:`flow_relaxation_time_us`) end sooner.

    The reference permeability is the published k/a^2 at the array's realised phi
    (:func:`rbcsed.validation.stokes_flow.reference_k_over_a2`: Zick & Homsy 1982, J. Fluid Mech. 115:13, for SC;
    van der Hoef et al. 2005 for random arrays); the largest flow velocity the fluid is sized for is 5 times the
    mean interstitial velocity k g / (nu (1 - phi)), the length scale the sphere radius a.

    Parameters
    ----------
    array : SphereArray
        The sphere array (``lattice`` "sc" or "random").
    reynolds : float
        Target particle Reynolds number (:func:`particle_reynolds_number`).
    fluid_kind : str, default "morris"
        SPH fluid of :func:`rbcsed.components.fluid.plasma`: ``"morris"`` or ``"sdpd"``.
    free_sound_speed : bool, default FREE_SOUND_SPEED
        Raise the sound speed as above (True by default).

    Returns
    -------
    tuple of (FluidParameters, float)
        The fluid parameters and the body acceleration g (um/us^2).

    Raises
    ------
    ParameterError
        If ``array.lattice`` is neither "sc" nor "random", its phi is outside the reference law's range, or
        :func:`rbcsed.components.fluid.plasma` refuses a parameter (e.g. an unknown ``fluid_kind``).
    """
    probe = plasma(fluid_kind, spacing_um=array.spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA)
    nu = probe.kinematic_viscosity_um2_per_us
    a = array.radius_um
    k_ref = reference_k_over_a2(array.lattice, array.phi) * a * a
    g = reynolds * nu**2 / (k_ref * 2.0 * a)
    v_pore = 5.0 * k_ref * g / (nu * (1.0 - array.phi))  # mean interstitial velocity, margin for the fastest pores
    kw = dict(spacing_um=array.spacing_um, max_velocity_um_per_us=v_pore, length_scale_um=a,
              body_acceleration_um_per_us2=g)
    fluid = plasma(fluid_kind, **BODY_PLASMA, **kw)
    if free_sound_speed:
        others = min(v for k, v in fluid.dt_limits_us.items() if k != "cfl")
        h_m = fluid.smoothing_length_um / MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS
        c_free = 0.25 * h_m / others * (1.0 - 1e-9)  # a hair below, so that cfl stays >= the other limits
        if c_free > fluid.sound_speed_um_per_us:
            fluid = plasma(fluid_kind, sound_speed_um_per_us=c_free,
                           **BODY_PLASMA, **kw)
    return fluid, g


def run_driven(array: SphereArray, fluid: FluidParameters, acceleration_um_per_us2: float, relax_us: float,
               sample_us: float, *, np_ranks: int = 1, workdir: str | Path | None = None,
               timeout_s: float = 7200, record_relaxation: bool = False,
               sample_every: int = SAMPLE_EVERY_STEPS) -> tuple[np.ndarray, int, float]:
    """Run the uniform drive along x through ``array`` (``lammps_inputs/sphere_array.lmp.j2``).

    ``relax_us`` to the steady state, then ``sample_us`` of the mean fluid velocity. With ``record_relaxation`` the
    series covers the whole run (its first sample 2 x ``sample_every`` steps in); the last ``sample_us`` of it is
    the sampling window (at least 40 samples). The series is sampled every ``sample_every`` steps. Both durations
    are rounded to whole multiples of ``sample_every`` steps, the relaxation to at least one, the sampling to at
    least 40.

    Parameters
    ----------
    array : SphereArray
        The sites and their solid mask.
    fluid : FluidParameters
        The fluid (:func:`setup_run`).
    acceleration_um_per_us2 : float
        Body acceleration g of the fluid particles along x (um/us^2); the solid takes minus the total.
    relax_us : float
        Relaxation time before sampling (us).
    sample_us : float
        Sampling time (us).
    np_ranks : int, default 1
        MPI ranks.
    workdir : str or pathlib.Path, optional
        Folder kept with the run's files; default a temporary folder.
    timeout_s : float, default 7200
        Wall-time limit of the LAMMPS run (s).
    record_relaxation : bool, default False
        Record the series over the whole run (see above).
    sample_every : int, default SAMPLE_EVERY_STEPS
        Steps between samples (10).

    Returns
    -------
    tuple of (numpy.ndarray, int, float)
        The mean fluid x-velocity series (um/us), the steps run, and the wall time (s).

    Raises
    ------
    SimulationFailed
        If LAMMPS exits with an error (:func:`rbcsed.lammps.run.run_lammps`).
    InputError
        If the velocity series file is missing or malformed (:func:`rbcsed.core.inputs.read_ave_time`).
    """
    every = int(sample_every)
    relax = max(every, round(relax_us / fluid.dt_us / every) * every)
    sample = max(40 * every, round(sample_us / fluid.dt_us / every) * every)
    if record_relaxation:
        relax, sample = every, relax + sample - every
    drive = {"mode": "uniform", "acceleration_um_per_us2": acceleration_um_per_us2, "direction": "x"}
    with tempfile.TemporaryDirectory(prefix="rbcsed-perm-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        write_sph_data(wd / "array.data", array, fluid.density_pg_per_um3)
        inp = write_input(wd / "in.sphere_array", "sphere_array.lmp.j2", fluid=fluid.template_params(),
                          data_file="array.data", drive=drive, relax_steps=relax, sample_steps=sample,
                          sample_every=every, velocity_file="velocity.dat",
                          solid_density_evolves=SOLID_DENSITY_EVOLVES,
                          wall_viscosity_factor=WALL_VISCOSITY_FACTOR)
        t0 = time.perf_counter()
        run_lammps(inp, wd, np=np_ranks, timeout_s=timeout_s)
        wall = time.perf_counter() - t0
        v_fluid = read_ave_time(wd / "velocity.dat", "velocity series")["v_vx_fluid"]
    return v_fluid, relax + sample, wall


def run_length_us(relaxation_darcy_us: float, relaxation_pressure_us: float, relax_times: float = 10.0,
                  sample_times: float = 1.0) -> tuple[float, float]:
    """(Relaxation, sampling) durations of a driven run from rest, from the times of :func:`flow_relaxation_time_us`.

    Relax for ``relax_times`` Darcy times T_D or ``relax_times / 2`` pressure times T_p, whichever is longer, then
    sample for ``sample_times`` x max(T_D, T_p).

    Why the different counts (measured from rest, whole series recorded): the mean flow approaches its steady value
    roughly as 1 - A exp(-t/T), A ~ 1, T ~ 1.1-1.7 T_D, so a residual <= 1e-3 needs ~7-10 T_D (SC phi 0.117 at 16
    spacings: within 2e-3 from 6.4 T_D on; SC phi 0.345 at 24 spacings with the free sound speed of
    :func:`setup_run`: within 1e-3 from 10 T_D on); the pressure-diffusion transient is an overshoot of ~1 %
    (random, phi 0.5), so 1e-3 needs ~3 T_p, and relax_times / 2 = 5 leaves margin.

    Parameters
    ----------
    relaxation_darcy_us : float
        Darcy time T_D (us).
    relaxation_pressure_us : float
        Pressure-diffusion time T_p (us).
    relax_times : float, default 10.0
        Darcy times of relaxation (pressure times: half as many), > 0.
    sample_times : float, default 1.0
        Sampling time in units of max(T_D, T_p), > 0.

    Returns
    -------
    tuple of (float, float)
        The relaxation and sampling durations (us).

    Raises
    ------
    ParameterError
        If ``relax_times`` or ``sample_times`` is not > 0.
    """
    relax_times = check_range("relax_times", relax_times, 0.0, None, low_inclusive=False)
    sample_times = check_range("sample_times", sample_times, 0.0, None, low_inclusive=False)
    relax = max(relax_times * relaxation_darcy_us, 0.5 * relax_times * relaxation_pressure_us)
    return relax, sample_times * max(relaxation_darcy_us, relaxation_pressure_us)


def along_axis(array: SphereArray, flow_axis: str) -> SphereArray:
    """The same array with its axes permuted cyclically, for a drive along ``flow_axis``.

    A drive along x of the result is a drive along ``flow_axis`` of ``array`` (x -> itself; y: new x = old y;
    z: new x = old z). The lattice of a cubic box maps onto itself, so the run is the same measurement of k along
    another direction (for the trace of the permeability tensor of an anisotropic random packing).

    Parameters
    ----------
    array : SphereArray
        The array.
    flow_axis : str
        "x", "y" or "z".

    Returns
    -------
    SphereArray
        ``array`` itself for "x", else a copy with the site coordinates (and ``box_shape``) permuted.

    Raises
    ------
    ParameterError
        If ``flow_axis`` is not x, y or z.
    """
    if flow_axis not in FLOW_AXES:
        raise ParameterError("flow_axis", flow_axis, f"must be one of {', '.join(FLOW_AXES)}")
    shift = FLOW_AXES.index(flow_axis)
    if shift == 0:
        return array
    order = [(shift + i) % 3 for i in range(3)]
    shape = tuple(array.box_shape[i] for i in order) if array.box_shape else ()
    return SphereArray(array.lattice, array.resolution, array.spacing_um, array.sites_um[:, order], array.solid,
                       array.n_spheres, array.phi_target, box_shape=shape)


def measure(array: SphereArray, *, reynolds: float, acceleration_scale: float = 1.0,
            relax_times: float = 10.0, sample_times: float = 1.0, flow_axis: str = "x", fluid_kind: str = "morris",
            np_ranks: int = 1, workdir: str | Path | None = None, timeout_s: float = 7200) -> SphereArrayResult:
    """Drive the fluid through ``array`` along ``flow_axis`` and measure k/a^2.

    Run length (:func:`run_length_us`): ``relax_times`` Darcy times or ``relax_times / 2`` pressure-diffusion times
    of :func:`flow_relaxation_time_us` (for the reference k), whichever is longer, then ``sample_times`` x the larger
    time of sampling. k = U eta / G (:func:`rbcsed.models.darcy.darcy_permeability_um2`) with U = (1 - phi) <v_f>
    (the frozen solid has v = 0; each lattice particle stands for dx^3) and G = rho g, i.e. (1 - phi) nu <v_f> / g,
    over the sampling window, its error by block averaging. The whole run is recorded: ``settle_time_us`` is when
    the series entered (for good) the band +-0.2 % around the result (:func:`settle_time_us`; < ``run_us`` minus the
    sampling window means the relaxation was long enough), and ``drift_rel`` the relative difference of the second
    and first half of the sampling window (|drift| << 1 at a steady state). ``acceleration_scale`` (e.g. 0.5)
    rescales the drive for the linear-regime check.

    The reference k/a^2 is Zick & Homsy's (1982, J. Fluid Mech. 115:13) for the SC array and the van der Hoef,
    Beetstra & Kuipers (2005, J. Fluid Mech. 528:233) fit for random arrays
    (:func:`rbcsed.validation.stokes_flow.reference_k_over_a2`), at the realised phi.

    Parameters
    ----------
    array : SphereArray
        The sphere array (``lattice`` "sc" or "random").
    reynolds : float
        Target particle Reynolds number of the drive (:func:`setup_run`; the validation's
        ``rbcsed.core.constants.SPHERE_ARRAY_REYNOLDS``, 0.05).
    acceleration_scale : float, default 1.0
        Factor on the drive g.
    relax_times : float, default 10.0
        Darcy times of relaxation (:func:`run_length_us`), > 0.
    sample_times : float, default 1.0
        Sampling time in units of the larger relaxation time, > 0.
    flow_axis : str, default "x"
        Direction of the drive: "x", "y" or "z" (:func:`along_axis`).
    fluid_kind : str, default "morris"
        SPH fluid: ``"morris"`` or ``"sdpd"``.
    np_ranks : int, default 1
        MPI ranks.
    workdir : str or pathlib.Path, optional
        Folder kept with the run's files; default a temporary folder.
    timeout_s : float, default 7200
        Wall-time limit of the LAMMPS run (s).

    Returns
    -------
    SphereArrayResult
        k/a^2 and its block-averaged standard error, the reference k/a^2, the realised phi and radius (um), the
        particle Reynolds number of the measured flow and the fluid's Mach number, the drive (um/us^2), the steps,
        run time and wall time, the drift, the relaxation time of :func:`flow_relaxation_time_us` (us) and the
        settling time (us).

    Raises
    ------
    ParameterError
        If ``array.lattice`` has no reference law, ``flow_axis``, ``relax_times`` or ``sample_times`` is refused,
        or :func:`rbcsed.components.fluid.plasma` refuses the fluid.
    SimulationFailed
        If LAMMPS exits with an error.
    InputError
        If the velocity series file is missing or malformed.
    """
    fluid, g = setup_run(array, reynolds, fluid_kind)
    g *= acceleration_scale
    nu = fluid.kinematic_viscosity_um2_per_us
    a = array.radius_um
    k_ref_um2 = reference_k_over_a2(array.lattice, array.phi) * a * a
    t_darcy = k_ref_um2 / ((1.0 - array.phi) * nu)
    t_relax = flow_relaxation_time_us(array.box_um, k_ref_um2, array.phi, nu, fluid.sound_speed_um_per_us)
    t_pressure = array.box_um**2 * nu / (4.0 * math.pi**2 * fluid.sound_speed_um_per_us**2 * k_ref_um2)
    relax_us, sample_us = run_length_us(t_darcy, t_pressure, relax_times, sample_times)
    every = int(min(SAMPLE_EVERY_STEPS, max(1, sample_us / fluid.dt_us // 40)))  # >= 40 samples in the window
    v_fluid, steps, wall = run_driven(along_axis(array, flow_axis), fluid, g, relax_us, sample_us,
                                      np_ranks=np_ranks, workdir=workdir, timeout_s=timeout_s,
                                      record_relaxation=True, sample_every=every)
    k_all = darcy_permeability_um2((1.0 - array.phi) * v_fluid, fluid.viscosity_pg_per_um_us,
                                   drive_pressure_gradient(fluid.particle_mass_pg * g, fluid.spacing_um**3)) / (a * a)
    times = (np.arange(len(k_all)) + 2) * every * fluid.dt_us  # first sample 2 x every steps in
    n_sample = max(40, round(sample_us / fluid.dt_us / every))
    k_series = k_all[-n_sample:]
    est = block_average(k_series)
    half = len(k_series) // 2
    drift = float(k_series[half:].mean() / k_series[:half].mean() - 1.0)
    u_sup = darcy_superficial_velocity_um_per_us(est.mean * a * a, nu, g)  # U = k g / nu
    return SphereArrayResult(
        lattice=array.lattice, phi_target=array.phi_target, phi=array.phi, resolution=array.resolution,
        radius_um=a, k_over_a2=est.mean, k_over_a2_err=est.stderr,
        k_over_a2_reference=reference_k_over_a2(array.lattice, array.phi),
        reynolds=particle_reynolds_number(u_sup, a, nu), mach=fluid.mach_number, acceleration_um_per_us2=g,
        n_particles=len(array.solid), steps=steps, wall_s=wall, drift_rel=drift, flow_axis=flow_axis,
        relaxation_time_us=t_relax, run_us=steps * fluid.dt_us,
        settle_time_us=settle_time_us(times, k_all, est.mean),
    )


# --- where a frozen-particle wall puts its no-slip plane ----------------------------------------------------------

def slab_channel(n_fluid_layers: int, n_wall_layers: int, n_xy: int = 8, *, spacing_um: float) -> SphereArray:
    """A planar channel of frozen-particle walls and fluid, periodic in z (so the slab is both walls).

    ``n_wall_layers`` lattice planes of frozen particles (the lowest in z) and ``n_fluid_layers`` of fluid,
    ``n_xy`` spacings wide in x and y.

    Parameters
    ----------
    n_fluid_layers : int
        Lattice planes of fluid.
    n_wall_layers : int
        Lattice planes of frozen particles.
    n_xy : int, default 8
        Lattice spacings along x and y.
    spacing_um : float
        Lattice spacing dx (um).

    Returns
    -------
    SphereArray
        ``lattice`` "channel", no spheres, ``resolution`` the planes along z, ``phi_target`` the realised wall
        fraction and ``box_shape`` (n_xy, n_xy, n_fluid_layers + n_wall_layers).
    """
    nz = n_fluid_layers + n_wall_layers
    g = (np.arange(n_xy) + 0.5) * spacing_um
    gz = (np.arange(nz) + 0.5) * spacing_um
    sites = np.stack(np.meshgrid(g, g, gz, indexing="ij"), axis=-1).reshape(-1, 3)
    solid = sites[:, 2] < n_wall_layers * spacing_um
    return SphereArray("channel", nz, spacing_um, sites, solid, 0, float(solid.mean()), box_shape=(n_xy, n_xy, nz))


def channel_k_um2(width_um: float, offset_um: float) -> float:
    """Permeability k = nu <v> / g of planar Poiseuille flow whose no-slip planes lie ``offset_um`` beyond the fluid.

    The flow is averaged over the fluid layers [0, W] when the no-slip planes lie ``offset_um`` beyond them (at
    -delta and W + delta): u = g/(2 nu) (z + delta)(W + delta - z), so

        k = 1/(2W) int_0^W (z + delta)(W + delta - z) dz = W^2/12 + W delta/2 + delta^2/2
          = [ (W + 2 delta) ((W + delta)^2 - delta^2) / 2 - ((W + delta)^3 - delta^3) / 3 ] / (2W),

    both forms exact; the last one is the one computed.

    Parameters
    ----------
    width_um : float
        Width W of the fluid layers (um), > 0.
    offset_um : float
        Offset delta of each no-slip plane beyond the fluid layers (um); negative: inside them.

    Returns
    -------
    float
        k (um^2).
    """
    w, d = width_um, offset_um
    return ((w + 2 * d) * ((w + d) ** 2 - d**2) / 2.0 - ((w + d) ** 3 - d**3) / 3.0) / (2.0 * w)


def measure_wall_offset_um(*, spacing_um: float, smoothing_ratio: float, n_fluid_layers: int = 24,
                           np_ranks: int = 1) -> float:
    """Offset delta of the no-slip plane of a frozen-particle wall beyond the volume-rule surface.

    The volume-rule surface is the outer faces of the frozen particles' lattice cells; delta comes from planar
    Poiseuille flow between frozen slabs (:func:`slab_channel`, :func:`channel_k_um2`). Positive delta: the wall is
    hydrodynamically thinner than its particles' volume.

    The walls are ceil(``smoothing_ratio`` + 1) planes thick (more than a kernel support); the Morris fluid is driven
    to a peak velocity of about 0.01 um/us, relaxed for 8 and sampled for 2 times the decay time of the channel's
    slowest viscous mode, (W + 2 dx)^2 / (pi^2 nu), and delta solves :func:`channel_k_um2` (W, delta) = k measured,
    in [-W/4, W/4].

    Parameters
    ----------
    spacing_um : float
        Lattice spacing dx (um).
    smoothing_ratio : float
        Kernel support h in spacings (the fluid's ``rbcsed.components.fluid.DEFAULT_SMOOTHING_RATIO``: 3).
    n_fluid_layers : int, default 24
        Lattice planes of fluid (W = n dx).
    np_ranks : int, default 1
        MPI ranks.

    Returns
    -------
    float
        The offset delta (um).

    Raises
    ------
    ParameterError
        If :func:`rbcsed.components.fluid.plasma` refuses ``spacing_um`` or ``smoothing_ratio``.
    SimulationFailed
        If LAMMPS exits with an error.
    ValueError
        If no offset in [-W/4, W/4] reproduces the measured k (:func:`scipy.optimize.brentq`).
    """
    from scipy.optimize import brentq

    kw = {"smoothing_ratio": smoothing_ratio}
    n_wall = int(math.ceil(smoothing_ratio + 1))
    array = slab_channel(n_fluid_layers, n_wall, spacing_um=spacing_um)
    probe = plasma("morris", spacing_um=spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA, **kw)
    nu = probe.kinematic_viscosity_um2_per_us
    width = n_fluid_layers * spacing_um
    v_peak = 0.01
    g = 8.0 * nu * v_peak / width**2
    fluid = plasma("morris", spacing_um=spacing_um, max_velocity_um_per_us=v_peak, length_scale_um=width,
                   body_acceleration_um_per_us2=g, **BODY_PLASMA, **kw)
    tau = (width + 2 * spacing_um) ** 2 / (math.pi**2 * nu)  # slowest mode of the channel
    v, _, _ = run_driven(array, fluid, g, 8.0 * tau, 2.0 * tau, np_ranks=np_ranks)
    # U = <v>, G = rho g
    k = float(darcy_permeability_um2(v.mean(), fluid.viscosity_pg_per_um_us, fluid.density_pg_per_um3 * g))
    return brentq(lambda d: channel_k_um2(width, d) - k, -width / 4, width / 4)


def linear_regime(full: SphereArrayResult, half: SphereArrayResult, rel_tol: float = 0.01) -> bool:
    """Stokes (linear) regime check: does k at half the force equal k at the full force?

    Equal means within 3 combined standard errors, or within ``rel_tol`` (a deterministic fluid has almost no
    statistical error, and what is then left is the steady-state convergence, of order 1e-3).

    Parameters
    ----------
    full : SphereArrayResult
        The run at the full drive.
    half : SphereArrayResult
        The run at half the drive.
    rel_tol : float, default 0.01
        Relative tolerance on k/a^2 (of the full-drive value).

    Returns
    -------
    bool
        True if |k_full - k_half| <= max(3 sqrt(err_full^2 + err_half^2), ``rel_tol`` |k_full|).
    """
    diff = abs(full.k_over_a2 - half.k_over_a2)
    err = 3.0 * math.hypot(full.k_over_a2_err, half.k_over_a2_err)
    return diff <= max(err, rel_tol * abs(full.k_over_a2))


def check_lattice(lattice: str) -> str:
    """Check a sphere-array lattice name.

    Parameters
    ----------
    lattice : str
        "sc" or "random" (``LATTICES``).

    Returns
    -------
    str
        ``lattice``.

    Raises
    ------
    ParameterError
        If ``lattice`` is not one of ``LATTICES``.
    """
    if lattice not in LATTICES:
        raise ParameterError("lattice", lattice, f"must be one of {', '.join(LATTICES)}")
    return lattice
