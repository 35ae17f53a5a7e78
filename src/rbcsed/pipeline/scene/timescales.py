"""The physical time scales and dimensionless numbers of a scene, and the time mapping that makes them reachable.

Every scene states its simulated time in its own physical time scales (ARCHITECTURE.md, "Physics regime"):

==========================  =======================================================================================
``tau_membrane_us``         shear relaxation of a cell, eta D0 / mu0 (plasma viscosity eta, cell diameter D0,
                            membrane shear modulus mu0; Fedosov, Caswell & Karniadakis 2010 Biophys. J. 98:2215
                            use the same eta D0 / mu0 as their time unit). 2.3 ms for the scenes' membrane.
``tau_settling_us``         D0 over the Stokes velocity F / (6 pi eta a) of one free cell under the scene's
                            (amplified) gravity F (a = 2.82 um, the radius of the sphere of the RBC volume);
                            None without gravity.
``tau_momentum_us``         a cell's momentum relaxation: its mass over its friction, M / (6 pi eta a) in an
                            explicit fluid (Stokes drag), the Langevin damping time in implicit solvent.
``tau_viscous_us``          vorticity diffusion over a cell radius, a^2 / nu (nu = eta / rho): the time the flow
                            around a cell needs to become a Stokes flow (explicit fluid only).
``tau_cell_motion_us``      implicit solvent: the time in which a free cell moves 1 um RMS in the scene's
                            Langevin dynamics (the Ornstein-Uhlenbeck MSD below); the unit of the run length there.
==========================  =======================================================================================

Time mapping of the explicit fluid (overdamped Stokes flow): every hydrodynamic time is proportional to the
viscosity, so the scene simulates with the plasma (and cytoplasm) viscosity divided by ``S`` and maps every time
back, t_phys = S t_sim (and every velocity, v_phys = v_sim / S). Stokes dynamics is unchanged as long as the
inertial times stay small against the physical ones: in the mapped dynamics the momentum time and the viscous
time become S^2 tau_momentum and S^2 tau_viscous (in physical time), and the particle Reynolds number S^2 Re. The
guard (:data:`MAX_INERTIAL_FRACTION_OF_TAU_MEMBRANE`, :data:`MAX_MAPPED_REYNOLDS`) refuses an S beyond them. The
permeability k = U eta / G is invariant (U_sim eta_sim = U_phys eta). The capillary number Ca = eta
v_Stokes / mu0 = F / (6 pi a mu0) does not depend on the viscosity, so it is the same at every S.

Implicit solvent (equilibrium structure, Langevin thermostat on the vertices): the Boltzmann distribution does not
depend on the friction or the masses, so they are chosen for the fastest decorrelation of the cell positions. The
membrane's stiffest mode fixes dt ~ sqrt(m_vertex), so a cell's thermal displacement per step, sqrt(kT / M) dt, does
not depend on the masses (LAMMPS_NOTES: halving them did not help). What does help is a weak friction: a cell then
moves ballistically at its thermal speed sqrt(3 kT / M) ~ 3.6e-4 um/us instead of diffusing with D = kT tau / M.
With the damping time ``tau`` the mean-square displacement of a free cell started from a Maxwell-Boltzmann velocity
is the Ornstein-Uhlenbeck result (Uhlenbeck & Ornstein 1930, Phys. Rev. 36:823)

    MSD(t) = 6 (kT / M) tau^2 [t / tau - 1 + exp(-t / tau)],

which :func:`cell_motion_time_us` solves for MSD = (1 um)^2.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import brentq

from rbcsed.core import units
from rbcsed.core.errors import ParameterError

CELL_MOTION_DISTANCE_UM = 1.0
"""The distance of ``tau_cell_motion_us``: 1 um, the range of the inter-cell attraction (cutoff 1.2 um)."""

MAX_INERTIAL_FRACTION_OF_TAU_MEMBRANE = 0.1
"""Guard of the time mapping: the mapped inertial times S^2 tau_momentum and S^2 tau_viscous (physical time) must
stay below 0.1 tau_membrane, the fastest time of the structure (docs/scenes.md, "Time mapping", for the measured
k and contacts at S = 1, 3, 10)."""

MAX_MAPPED_REYNOLDS = 0.1
"""Guard of the time mapping: the particle Reynolds number of the mapped flow, S^2 Re, must stay below 0.1."""


def membrane_relaxation_time_us(viscosity_pg_per_um_us: float, cell_diameter_um: float,
                                shear_modulus_N_per_m: float) -> float:
    """Membrane shear relaxation time tau_membrane = eta D0 / mu0, in us.

    The time unit of Fedosov, Caswell & Karniadakis 2010 (Biophys. J. 98:2215). With eta in pg/(um us) (= mPa s), D0
    in um and mu0 in N/m: eta D0 / mu0 = 1e-3 Pa s x 1e-6 m / (N/m) = 1e-9 s x (eta D0 / mu0).

    Parameters
    ----------
    viscosity_pg_per_um_us : float
        Viscosity eta of the suspending fluid (plasma), pg/(um us).
    cell_diameter_um : float
        Cell diameter D0, um.
    shear_modulus_N_per_m : float
        Membrane shear modulus mu0, N/m.

    Returns
    -------
    float
        tau_membrane, us.
    """
    return (viscosity_pg_per_um_us * units.MICRO_VISCOSITY_TO_PA_S * cell_diameter_um * units.UM_TO_M
            / shear_modulus_N_per_m * units.S_TO_US)


def stokes_velocity_um_per_us(force_micro: float, viscosity_pg_per_um_us: float, *, radius_um: float) -> float:
    """Stokes settling velocity F / (6 pi eta a) of one cell.

    Parameters
    ----------
    force_micro : float
        Driving force F (the cell's weight), nN = LAMMPS micro force unit.
    viscosity_pg_per_um_us : float
        Fluid viscosity eta, pg/(um us).
    radius_um : float
        Stokes radius a, um; the scenes use ``RBC_EQUIVALENT_RADIUS_UM`` (2.82 um, the sphere of the RBC volume).

    Returns
    -------
    float
        Settling velocity, um/us (signed like ``force_micro``).
    """
    return force_micro / (6.0 * math.pi * viscosity_pg_per_um_us * radius_um)


def stokes_momentum_time_us(mass_pg: float, viscosity_pg_per_um_us: float, *, radius_um: float) -> float:
    """A cell's momentum relaxation time M / (6 pi eta a) under Stokes drag, in us.

    Parameters
    ----------
    mass_pg : float
        Cell mass M, pg.
    viscosity_pg_per_um_us : float
        Fluid viscosity eta, pg/(um us).
    radius_um : float
        Stokes radius a, um; the scenes use ``RBC_EQUIVALENT_RADIUS_UM`` (2.82 um, the sphere of the RBC volume).

    Returns
    -------
    float
        Momentum relaxation time, us.
    """
    return mass_pg / (6.0 * math.pi * viscosity_pg_per_um_us * radius_um)


def viscous_time_us(viscosity_pg_per_um_us: float, density_pg_per_um3: float, *, radius_um: float) -> float:
    """Vorticity diffusion time over a cell radius, a^2 / nu = a^2 rho / eta, in us.

    Parameters
    ----------
    viscosity_pg_per_um_us : float
        Fluid viscosity eta, pg/(um us).
    density_pg_per_um3 : float
        Fluid mass density rho, pg/um^3.
    radius_um : float
        Cell radius a, um; the scenes use ``RBC_EQUIVALENT_RADIUS_UM`` (2.82 um, the sphere of the RBC volume).

    Returns
    -------
    float
        a^2 / nu, us.
    """
    from rbcsed.components.coupling import viscous_time_us as diffusion_time_us

    return diffusion_time_us(radius_um, density_pg_per_um3, viscosity_pg_per_um_us)


def particle_reynolds(density_pg_per_um3: float, velocity_um_per_us: float, viscosity_pg_per_um_us: float, *,
                      radius_um: float) -> float:
    """Particle Reynolds number Re = rho v 2a / eta.

    All quantities in micro units (pg/um^3, um/us, pg/(um us)); the sign of the velocity is ignored.

    Parameters
    ----------
    density_pg_per_um3 : float
        Fluid mass density rho, pg/um^3.
    velocity_um_per_us : float
        Particle velocity v, um/us (its absolute value is used).
    viscosity_pg_per_um_us : float
        Fluid viscosity eta, pg/(um us).
    radius_um : float
        Particle radius a, um (length scale 2a); the scenes use ``RBC_EQUIVALENT_RADIUS_UM`` (2.82 um, the sphere
        of the RBC volume).

    Returns
    -------
    float
        Re (dimensionless).
    """
    return density_pg_per_um3 * abs(velocity_um_per_us) * 2.0 * radius_um / viscosity_pg_per_um_us


def ornstein_uhlenbeck_msd_um2(t_us: float, mass_pg: float, damp_us: float, temperature_K: float) -> float:
    """Mean-square displacement of a free Langevin particle started from a Maxwell-Boltzmann velocity.

    The Ornstein-Uhlenbeck result (Uhlenbeck & Ornstein 1930, Phys. Rev. 36:823)

        MSD(t) = 6 (kT/M) tau^2 [t/tau - 1 + exp(-t/tau)],

    with kT in micro energy units.

    Parameters
    ----------
    t_us : float
        Elapsed time t, us.
    mass_pg : float
        Particle mass M, pg.
    damp_us : float
        Langevin damping time tau, us.
    temperature_K : float
        Temperature, K.

    Returns
    -------
    float
        MSD(t), um^2.
    """
    x = t_us / damp_us
    return 6.0 * units.kbt_micro(temperature_K) / mass_pg * damp_us**2 * (x - 1.0 + math.exp(-x))


def cell_motion_time_us(mass_pg: float, damp_us: float, temperature_K: float,
                        distance_um: float) -> float:
    """The time in which a free cell moves ``distance_um`` RMS in Langevin dynamics of damping ``damp_us``.

    The root of :func:`ornstein_uhlenbeck_msd_um2` = distance^2, bracketed by doubling an upper bound from 1 us and
    solved with Brent's method.

    Parameters
    ----------
    mass_pg : float
        Cell mass M, pg.
    damp_us : float
        Langevin damping time tau, us.
    temperature_K : float
        Temperature, K.
    distance_um : float
        RMS distance, um; the scenes use ``CELL_MOTION_DISTANCE_UM`` (1 um).

    Returns
    -------
    float
        tau_cell_motion, us.
    """
    target = distance_um**2
    hi = 1.0
    while ornstein_uhlenbeck_msd_um2(hi, mass_pg, damp_us, temperature_K) < target:
        hi *= 2.0
    return brentq(lambda t: ornstein_uhlenbeck_msd_um2(t, mass_pg, damp_us, temperature_K) - target, 0.0, hi,
                  xtol=1e-9 * hi, rtol=1e-12)


def face_to_face_attraction_force_micro(vertices_um: np.ndarray, *, epsilon_micro: float, r0_um: float,
                                        width_um: float, cutoff_um: float, contact_cutoff_um: float,
                                        n_gaps: int = 200) -> float:
    """The largest Morse attraction force between two cells stacked face to face.

    Cells of rest shape ``vertices_um`` (axis z), over all separations at which no vertex pair is closer than the
    contact's WCA cutoff. Pair force of U = eps [exp(-2 (r - r0)/w) - 2 exp(-(r - r0)/w)] (the attraction block,
    Fedosov et al. 2011, PNAS 108:35): -dU/dr = (2 eps / w) [exp(-2 (r - r0)/w) - exp(-(r - r0)/w)] (< 0: attractive
    for r > r0); the total z force on the upper cell is the sum over vertex pairs within the cutoff of -dU/dr dz / r.

    Parameters
    ----------
    vertices_um : numpy.ndarray
        Rest-shape vertex positions of one cell, shape (n, 3), um, axis along z.
    epsilon_micro : float
        Morse well depth eps, micro energy units (1e-15 J).
    r0_um : float
        Morse equilibrium distance r0, um.
    width_um : float
        Morse width w, um.
    cutoff_um : float
        Pair cutoff of the attraction, um.
    contact_cutoff_um : float
        WCA cutoff of the contact, um: separations with a closer vertex pair are skipped.
    n_gaps : int, optional
        Number of separations scanned from 0 to the cell thickness + ``cutoff_um``; default 200.

    Returns
    -------
    float
        The largest attraction force, nN (micro force units); 0.0 if no admissible separation attracts.
    """

    def pair_force(r):
        s = (r - r0_um) / width_um
        return 2.0 * epsilon_micro / width_um * (np.exp(-2.0 * s) - np.exp(-s))

    return face_to_face_force_micro(vertices_um, pair_force, cutoff_um=cutoff_um,
                                    contact_cutoff_um=contact_cutoff_um, n_gaps=n_gaps)


def face_to_face_force_micro(vertices_um: np.ndarray, pair_force, *, cutoff_um: float, contact_cutoff_um: float,
                             n_gaps: int = 200) -> float:
    """The largest attraction force between two cells of rest shape ``vertices_um`` (axis z) stacked face to face.

    Scanned over the separations at which no vertex pair is closer than ``contact_cutoff_um`` (the WCA core).

    Parameters
    ----------
    vertices_um : numpy.ndarray
        Rest-shape vertex positions of one cell, shape (n, 3), um, axis along z.
    pair_force : callable
        ``pair_force(r)`` -> -dU/dr of the pair potential for an array of distances r (um); > 0 repulsive, in the unit
        of the result.
    cutoff_um : float
        Pair cutoff, um.
    contact_cutoff_um : float
        WCA core distance, um: separations with a closer vertex pair are skipped.
    n_gaps : int, optional
        Number of separations scanned from 0 to the cell thickness + ``cutoff_um``; default 200.

    Returns
    -------
    float
        The largest attraction (the most negative total z force on the upper cell, sign flipped), in the unit of
        ``pair_force``; 0.0 if no admissible separation attracts.
    """
    from scipy.spatial import cKDTree

    x = np.asarray(vertices_um, dtype=float)
    lower = cKDTree(x)
    thickness = float(np.ptp(x[:, 2]))
    best = 0.0
    for d in np.linspace(0.0, thickness + cutoff_um, n_gaps):
        upper = x + np.array([0.0, 0.0, d])
        pairs = lower.query_ball_point(upper, cutoff_um)
        i = np.repeat(np.arange(len(x)), [len(p) for p in pairs])
        if i.size == 0:
            continue
        j = np.concatenate([np.asarray(p, dtype=int) for p in pairs])
        dr = upper[i] - x[j]
        r = np.linalg.norm(dr, axis=1)
        if r.min() < contact_cutoff_um:
            continue
        f_r = pair_force(r)
        best = max(best, float(-np.sum(f_r * dr[:, 2] / r)))
    return best


@dataclass(frozen=True)
class TimeScales:
    """A scene's time scales (us, physical time) and dimensionless numbers (module docstring); written to
    ``scene.json`` as ``derived.time_scales``."""

    dynamics: str
    """``stokes`` (explicit fluid, times mapped by S) or ``langevin`` (implicit solvent: sampling dynamics)."""
    time_mapping_S: float
    tau_membrane_us: float
    tau_settling_us: float | None
    tau_momentum_us: float
    tau_viscous_us: float | None
    tau_cell_motion_us: float | None
    run_time_unit: str
    """The time scale ``run.duration_tau`` counts in: ``tau_membrane`` (explicit fluid) or ``tau_cell_motion``."""
    run_time_unit_us: float
    dt_simulated_us: float
    dt_physical_us: float
    n_steps: int
    simulated_time_us: float
    """Physical time of the run, n_steps x S x dt (Langevin time in implicit solvent)."""
    simulated_time_over_tau_membrane: float
    simulated_time_over_run_unit: float
    mapped_inertial_time_us: float
    """S^2 max(tau_momentum, tau_viscous): the inertial time of the mapped dynamics, in physical time."""
    reynolds: float
    """Particle Reynolds number of a cell settling at its Stokes velocity, in the mapped dynamics (S^2 Re)."""
    capillary_number: float
    gravity_over_adhesion: float | None
    """A cell's (amplified) weight over the largest face-to-face attraction force between two cells (None without
    attraction)."""

    def to_json(self) -> dict:
        """The time scales as a dict ready for :func:`json.dump` (``derived.time_scales`` of ``scene.json``).

        Returns
        -------
        dict
        """
        from rbcsed.core.artifact import json_value

        return json_value(asdict(self))

    @classmethod
    def from_json(cls, data: dict) -> TimeScales:
        """The inverse of :meth:`to_json` (checked by the scene record's schema).

        Parameters
        ----------
        data : dict
            Every field.

        Returns
        -------
        TimeScales
        """
        from rbcsed.core.artifact import fields_from_json

        return cls(**fields_from_json(cls, data))


def check_time_mapping(S: float, *, tau_membrane_us: float, tau_momentum_us: float, tau_viscous_us: float,
                       reynolds: float) -> None:
    """Refuse a time mapping S whose mapped inertial times or Reynolds number break the Stokes limit.

    The guards are :data:`MAX_INERTIAL_FRACTION_OF_TAU_MEMBRANE` (S^2 max(tau_momentum, tau_viscous) <= 0.1
    tau_membrane) and :data:`MAX_MAPPED_REYNOLDS` (S^2 Re <= 0.1); the quantities are given at S = 1.

    Parameters
    ----------
    S : float
        Time-mapping factor (viscosity divided by S, t_phys = S t_sim).
    tau_membrane_us : float
        Membrane relaxation time at S = 1, us.
    tau_momentum_us : float
        Momentum relaxation time of a cell at S = 1, us.
    tau_viscous_us : float
        Viscous time a^2 / nu at S = 1, us.
    reynolds : float
        Particle Reynolds number at S = 1 (a value <= 0 sets no Reynolds limit).

    Raises
    ------
    ParameterError
        ``fluid.time_mapping_S`` exceeds the largest admissible S; the message names the guard that binds.
    """
    inertial = max(tau_momentum_us, tau_viscous_us)
    s_max_inertia = math.sqrt(MAX_INERTIAL_FRACTION_OF_TAU_MEMBRANE * tau_membrane_us / inertial)
    s_max_re = math.sqrt(MAX_MAPPED_REYNOLDS / reynolds) if reynolds > 0 else math.inf
    s_max = min(s_max_inertia, s_max_re)
    if S > s_max:
        why = (f"S^2 max(tau_momentum, tau_viscous) = {S**2 * inertial:.4g} us must stay <= "
               f"{MAX_INERTIAL_FRACTION_OF_TAU_MEMBRANE:g} tau_membrane = "
               f"{MAX_INERTIAL_FRACTION_OF_TAU_MEMBRANE * tau_membrane_us:.4g} us"
               if s_max_inertia <= s_max_re else
               f"the mapped Reynolds number S^2 Re = {S**2 * reynolds:.3g} must stay <= {MAX_MAPPED_REYNOLDS:g}")
        raise ParameterError("fluid.time_mapping_S", S, f"must be <= {s_max:.3g} for this scene ({why})")


def steps_for_duration(duration: float, unit_us: float, dt_physical_us: float, multiple_of: int = 1) -> int:
    """The step count of a run of ``duration`` x ``unit_us`` physical time at a physical step ``dt_physical_us``.

    Rounded up to a whole multiple of ``multiple_of`` steps (the output intervals: the last step must be a sample and
    a trajectory frame), and at least one step before that rounding.

    Parameters
    ----------
    duration : float
        Run length in units of ``unit_us``.
    unit_us : float
        The run time unit (tau_membrane or tau_cell_motion), us.
    dt_physical_us : float
        Time step in physical time, us.
    multiple_of : int, optional
        The step count is rounded up to a multiple of this; default 1.

    Returns
    -------
    int
        Number of steps.
    """
    n = max(1, int(math.ceil(duration * unit_us / dt_physical_us - 1e-9)))
    return int(math.ceil(n / multiple_of) * multiple_of)
