"""Darcy's law, the package's one definition of the permeability k of a porous medium (cells, spheres, a lattice).

    k = U eta / G                                       [:func:`darcy_permeability_um2`]

(Darras et al. 2022, PRL 128:088101, Eq. 3 and Fig. 3b), with

- U the superficial velocity of the fluid relative to the solid: its volume flux per box cross-section. From
  particles, U = sum_i V_i (v_i - v_solid) / V_box with V_i = m_i / rho_i each particle's own volume; for a fluid
  that fills the volume fraction 1 - phi at a mean velocity v_rel relative to the solid, U = (1 - phi) v_rel;
- eta the fluid's dynamic viscosity;
- G the driving pressure gradient (-dP/dz along the flow). A body force density b on the fluid drives the same flow as
  a mean pressure gradient G = b: the force on the fluid per unit *fluid* volume (:func:`drive_pressure_gradient`).
  For a uniform acceleration g of a fluid of density rho, G = rho g, so that k = U nu / g (nu = eta / rho).

For fixed spheres in pressure-driven flow this is Zick & Homsy's convention k/a^2 = 2 / (9 phi K)
(:mod:`rbcsed.validation.stokes_flow`). Units: um^2 from um/us, pg/(um us) (= mPa s) and pg/(um^2 us^2) (LAMMPS
micro units); any consistent set works (lattice units give k in lattice spacings squared).
"""

from __future__ import annotations

import numpy as np


def darcy_permeability_um2(superficial_velocity_um_per_us, viscosity_pg_per_um_us, pressure_gradient_pg_per_um2_us2):
    """Darcy permeability k = U eta / G (module docstring).

    Parameters
    ----------
    superficial_velocity_um_per_us : float or array_like
        U, the fluid's volume flux per box cross-section relative to the solid (um/us).
    viscosity_pg_per_um_us : float or array_like
        eta, the fluid's dynamic viscosity (pg/(um us) = mPa s).
    pressure_gradient_pg_per_um2_us2 : float or array_like
        G, the driving pressure gradient along U (pg/(um^2 us^2)); for a body-force drive
        :func:`drive_pressure_gradient`.

    Returns
    -------
    numpy.ndarray or numpy.float64
        k (um^2), elementwise (broadcasting) over the inputs.

    Notes
    -----
    Darcy's law as the seed paper defines it (Darras et al. 2022, PRL 128:088101, Eq. 3 and Fig. 3b).
    """
    return np.asarray(superficial_velocity_um_per_us) * viscosity_pg_per_um_us / \
        np.asarray(pressure_gradient_pg_per_um2_us2)


def darcy_superficial_velocity_um_per_us(permeability_um2, viscosity_pg_per_um_us, pressure_gradient_pg_per_um2_us2):
    """The superficial velocity Darcy's law gives a permeability: U = k G / eta (:func:`darcy_permeability_um2`
    solved for U).

    Parameters
    ----------
    permeability_um2 : float or array_like
        k (um^2).
    viscosity_pg_per_um_us : float or array_like
        eta (pg/(um us)); with ``pressure_gradient`` the acceleration g, the kinematic viscosity nu (um^2/us), since
        G / eta = g / nu for G = rho g.
    pressure_gradient_pg_per_um2_us2 : float or array_like
        G (pg/(um^2 us^2)), or g (um/us^2) with nu above.

    Returns
    -------
    float or numpy.ndarray
        U (um/us), elementwise.
    """
    return permeability_um2 * pressure_gradient_pg_per_um2_us2 / viscosity_pg_per_um_us


def drive_pressure_gradient(total_fluid_force: float, fluid_volume_um3: float) -> float:
    """The pressure gradient equivalent to a body force on the fluid: G = F_drive / V_fluid.

    A body force density b on the fluid drives the same flow as a mean pressure gradient G = b (a pressure gradient
    pushes the fluid with G per fluid volume, and the solid with G V_solid, which the solid's holding force takes up).
    So the equivalent pressure gradient is the drive per unit *fluid* volume; the solid's drag is then
    (1 - phi) G V, van der Hoef's F_d (van der Hoef, Beetstra & Kuipers 2005, J. Fluid Mech. 528:233).

    Parameters
    ----------
    total_fluid_force : float
        F_drive, the total body force on the fluid (pg um/us^2).
    fluid_volume_um3 : float
        V_fluid, the volume the fluid fills (um^3).

    Returns
    -------
    float
        G (pg/(um^2 us^2)).
    """
    return total_fluid_force / fluid_volume_um3
