"""Reference laws of Stokes flow through arrays of spheres, and the Darcy conventions that link them.

Conventions (sphere radius a, solid volume fraction phi, superficial/Darcy velocity U, mean pressure gradient
|grad P|, fluid viscosity mu):

- Darcy: U = (k / mu) |grad P|, i.e. k = U mu / |grad P| (the package's one definition,
  :func:`rbcsed.models.darcy.darcy_permeability_um2`); in a periodic cell at steady state |grad P| = n F with
  n = phi / (4/3 pi a^3) the number density of spheres and F the total force of the fluid on one sphere.
- Zick & Homsy (1982) drag: F = 6 pi mu a K U, hence (Zick & Homsy 1982, J. Fluid Mech. 115:13, and the reference
  file's header) k / a^2 = 2 / (9 phi K)            [:func:`k_over_a2_from_drag`].
- van der Hoef, Beetstra & Kuipers (2005), J. Fluid Mech. 528:233: normalised drag F_vdH = F_d / (6 pi mu a U) with
  F_d = (1 - phi) F the drag without the "buoyancy" share of the mean pressure gradient, so F_vdH = (1 - phi) K and
  k / a^2 = 2 (1 - phi) / (9 phi F_vdH)             [:func:`van_der_hoef_k_over_a2`].
  The normalisation is checked by two limits (tests/test_stokes_flow.py): F_vdH -> 1 (Stokes drag of one sphere)
  for phi -> 0, and its leading term 10 phi / (1 - phi)^2 reproduces Carman-Kozeny k = d^2 (1-phi)^3 / (180 phi^2),
  d = 2a, exactly. (The paper itself could not be opened from this machine; the reference notes give the same
  conversion and values, e.g. phi = 0.3 -> 0.0739.)
"""

from __future__ import annotations

import functools
import math
from importlib.resources import files

import numpy as np
from scipy.interpolate import PchipInterpolator

from rbcsed.core.errors import ParameterError, check_range

SC_CLOSE_PACKING = math.pi / 6.0
"""Touching spheres in a simple cubic array: phi = pi/6 = 0.5236."""


def k_over_a2_from_drag(phi: float, drag_K: float) -> float:
    """Darcy permeability of a sphere array from the Zick-Homsy dimensionless drag: k/a^2 = 2 / (9 phi K).

    From F = 6 pi mu a K U and |grad P| = n F (Zick & Homsy 1982, J. Fluid Mech. 115:13; module docstring).

    Parameters
    ----------
    phi : float
        Solid volume fraction of the spheres, > 0.
    drag_K : float
        Dimensionless drag K = F / (6 pi mu a U), U the superficial velocity.

    Returns
    -------
    float
        k / a^2 (dimensionless, in units of the sphere radius squared).
    """
    return 2.0 / (9.0 * phi * drag_K)


def drag_from_k_over_a2(phi: float, k_over_a2: float) -> float:
    """Inverse of :func:`k_over_a2_from_drag`: K = 2 / (9 phi k/a^2).

    Parameters
    ----------
    phi : float
        Solid volume fraction of the spheres, > 0.
    k_over_a2 : float
        Darcy permeability over the sphere radius squared, k / a^2 (dimensionless), > 0.

    Returns
    -------
    float
        The Zick-Homsy dimensionless drag K.
    """
    return 2.0 / (9.0 * phi * k_over_a2)


def hasimoto_sc_drag(phi: float) -> float:
    """Dimensionless drag K of a dilute simple cubic array of spheres (Hasimoto's expansion).

    K = 1 / (1 - 1.7601 phi^(1/3) + phi - 1.5593 phi^2) (Hasimoto 1959, J. Fluid Mech. 5:317; Sangani & Acrivos
    1982, Int. J. Multiphase Flow 8:343). Within 1 % of Zick & Homsy up to phi ~ 0.07 only; diverges beyond
    phi ~ 0.3.

    Parameters
    ----------
    phi : float
        Solid volume fraction, in (0, 0.2].

    Returns
    -------
    float
        K (dimensionless).

    Raises
    ------
    ParameterError
        If ``phi`` is not a finite number in (0, 0.2].
    """
    phi = check_range("phi", phi, 0.0, 0.2, low_inclusive=False)
    return 1.0 / (1.0 - 1.7601 * phi ** (1.0 / 3.0) + phi - 1.5593 * phi**2)


@functools.cache
def zick_homsy_table() -> np.ndarray:
    """Zick & Homsy (1982) Table 2 as an array of rows (phi, K, k/a^2), from ``rbcsed/data/zick_homsy_1982_sc.csv``.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        One row per tabulated fraction: phi, the dimensionless drag K and k/a^2 (cached after the first call).
    """
    text = (files("rbcsed") / "data" / "zick_homsy_1982_sc.csv").read_text()
    rows = [ln for ln in text.splitlines() if ln and not ln.startswith("#")][1:]
    return np.array([[float(x) for x in ln.split(",")] for ln in rows])


@functools.cache
def _zick_homsy_interpolant() -> PchipInterpolator:
    # ln K is smooth and monotone in phi^(1/3) (the dilute expansion is a series in phi^(1/3)); anchor K(0) = 1.
    t = zick_homsy_table()
    x = np.concatenate([[0.0], t[:, 0] ** (1.0 / 3.0)])
    y = np.concatenate([[0.0], np.log(t[:, 1])])
    return PchipInterpolator(x, y)


def zick_homsy_sc_drag(phi: float) -> float:
    """Dimensionless drag K(phi) of a simple cubic array (Zick & Homsy 1982, Table 2).

    Interpolated monotonically (PCHIP) in ln K against phi^(1/3) between the tabulated values, with K(0) = 1; exact
    at the table's phi.

    Parameters
    ----------
    phi : float
        Solid volume fraction, in (0, pi/6] (:data:`SC_CLOSE_PACKING`, touching spheres).

    Returns
    -------
    float
        K (dimensionless).

    Raises
    ------
    ParameterError
        If ``phi`` is not a finite number in (0, pi/6].
    """
    phi = check_range("phi", phi, 0.0, SC_CLOSE_PACKING, low_inclusive=False)
    return float(math.exp(_zick_homsy_interpolant()(phi ** (1.0 / 3.0))))


def zick_homsy_sc_k_over_a2(phi: float) -> float:
    """Permeability k/a^2 of a simple cubic array of spheres: 2 / (9 phi K), K from :func:`zick_homsy_sc_drag`.

    Parameters
    ----------
    phi : float
        Solid volume fraction, in (0, pi/6].

    Returns
    -------
    float
        k / a^2 (dimensionless, a the sphere radius).

    Raises
    ------
    ParameterError
        If ``phi`` is not a finite number in (0, pi/6] (:func:`zick_homsy_sc_drag`).
    """
    return k_over_a2_from_drag(phi, zick_homsy_sc_drag(phi))


def van_der_hoef_drag(phi: float) -> float:
    """Normalised Stokes drag of random arrays of monodisperse spheres (van der Hoef, Beetstra & Kuipers 2005).

    Their fit (J. Fluid Mech. 528:233): F(phi) = 10 phi / (1-phi)^2 + (1-phi)^2 (1 + 1.5 sqrt(phi)).
    Fitted to lattice-Boltzmann data for 0.1 <= phi <= 0.6.

    Parameters
    ----------
    phi : float
        Solid volume fraction, in (0, 0.64].

    Returns
    -------
    float
        F_vdH = F_d / (6 pi mu a U) (dimensionless; module docstring for the normalisation).

    Raises
    ------
    ParameterError
        If ``phi`` is not a finite number in (0, 0.64].
    """
    phi = check_range("phi", phi, 0.0, 0.64, low_inclusive=False)
    return 10.0 * phi / (1.0 - phi) ** 2 + (1.0 - phi) ** 2 * (1.0 + 1.5 * math.sqrt(phi))


def van_der_hoef_k_over_a2(phi: float) -> float:
    """Permeability of random sphere arrays from the van der Hoef fit: k/a^2 = 2 (1 - phi) / (9 phi F(phi)).

    Parameters
    ----------
    phi : float
        Solid volume fraction, in (0, 0.64].

    Returns
    -------
    float
        k / a^2 (dimensionless, a the sphere radius).

    Raises
    ------
    ParameterError
        If ``phi`` is not a finite number in (0, 0.64] (:func:`van_der_hoef_drag`).
    """
    return 2.0 * (1.0 - phi) / (9.0 * phi * van_der_hoef_drag(phi))


def carman_kozeny_k_over_a2(phi: float, kozeny_constant: float) -> float:
    """Carman-Kozeny permeability of a sphere packing, in units of the sphere radius squared.

    k = d^2 (1-phi)^3 / (C phi^2), d = 2a, C = 180 (Carman 1937): k/a^2 = 4 (1-phi)^3 / (C phi^2), the law of
    :func:`rbcsed.models.carman_kozeny.carman_kozeny_k_um2` with phim = 1 and a^2/kappa0 = 4 / C (in units of the
    sphere radius squared).

    Parameters
    ----------
    phi : float
        Solid volume fraction, in (0, 1).
    kozeny_constant : float
        The Kozeny constant C (Carman 1937: 180).

    Returns
    -------
    float
        k / a^2 (dimensionless).

    Raises
    ------
    ParameterError
        If ``phi`` is not a finite number in (0, 1).
    """
    from rbcsed.models.carman_kozeny import carman_kozeny_k_um2

    phi = check_range("phi", phi, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    return float(carman_kozeny_k_um2(phi, 4.0 / kozeny_constant, 1.0))


def reference_k_over_a2(lattice: str, phi: float) -> float:
    """The published k/a^2 for ``lattice`` "sc" (Zick & Homsy) or "random" (van der Hoef et al.).

    Parameters
    ----------
    lattice : str
        ``"sc"`` (simple cubic array, :func:`zick_homsy_sc_k_over_a2`) or ``"random"`` (random array,
        :func:`van_der_hoef_k_over_a2`).
    phi : float
        Solid volume fraction: in (0, pi/6] for ``"sc"``, in (0, 0.64] for ``"random"``.

    Returns
    -------
    float
        k / a^2 (dimensionless, a the sphere radius).

    Raises
    ------
    ParameterError
        If ``lattice`` is neither ``"sc"`` nor ``"random"``, or ``phi`` is outside the law's range.
    """
    if lattice == "sc":
        return zick_homsy_sc_k_over_a2(phi)
    if lattice == "random":
        return van_der_hoef_k_over_a2(phi)
    raise ParameterError("lattice", lattice, "must be sc or random")
