"""Cell-cell attraction: the pair potentials between vertices of different cells, their calibration to an adhesion
energy per contact area, and the contact distance of the cluster analysis.

Two potentials (``attraction.potential``), each added to the WCA excluded-volume core of the contact block:

* ``morse`` (the model of the earlier sessions): U(r) = eps [exp(-2 (r - r0)/w) - 2 exp(-(r - r0)/w)] for
  r < cutoff (Morse 1929; RBC aggregation: Fedosov et al. 2011, PNAS 108:35), eps = ``epsilon_kBT`` per vertex
  pair. Its minimum r0 = 0.3 um lies inside the WCA core (~0.8 um), so the attraction presses the vertices of one
  mesh into the holes of the other: the energy of two cells in face-to-face contact depends on the registry of
  the two meshes by 37 kBT out of a binding of 92 kBT (``benchmarks/adhesion_corrugation.py``): the cells lock at
  first contact (an egg box) and cannot slide into rouleaux.
* ``gauss`` (the default of the presets): a soft Gaussian repulsion plus a wider Gaussian attraction,
  U(r) = A_r exp(-r^2 / (2 s_r^2)) - A_a exp(-r^2 / (2 s_a^2)) - U_shift for r < cutoff (energy shifted to 0 at
  the cutoff). Summed over two parallel vertex sheets of area density n, a pair potential gives the adhesion
  energy per area W(h) = n^2 int_h^cutoff U(r) 2 pi r dr at surface gap h; for Gaussians W(h) has a closed form
  (:func:`gauss_adhesion_energy_per_area_kBT_per_um2`), with its minimum at the gap h0 where
  A_r exp(-h0^2 / (2 s_r^2)) = A_a exp(-h0^2 / (2 s_a^2)) (``gap_um``, up to the shift). The registry
  corrugation of such a sheet sum is the Fourier component of U at the mesh's reciprocal vector G ~ 2 pi / l
  (l the edge): for a Gaussian of width s it is exp(-G^2 s^2 / 2) of the mean, 1e-3 for s = 0.5 um and
  l = 0.98 um, independent of the gap. The equilibrium gap (~1.0 um between nearest vertices) lies outside the
  WCA range (0.83 um), so the steep core, which is what makes a mesh corrugated, carries no load at rest; it stays
  the backstop of the excluded volume (no vertex through another cell's triangle).

Calibration of ``gauss`` (:data:`GAUSS_ADHESION_KBT_PER_UM2_PER_EPSILON_KBT`): the adhesion energy per area is
proportional to ``epsilon_kBT``, the sweep's aggregation strength, which keeps its meaning: at the same epsilon
two rigid 162-vertex template cells in face-to-face contact bind as strongly as with the reference Morse model
(92 kBT at 2.5 kBT). The per-vertex-pair amplitudes then follow from the mesh's vertex density (A ~ 1 / n^2), so a
finer mesh keeps the adhesion per area, not per pair. The source of the value is this project's reference model,
not a measurement: the joint paper (Dasanna et al. 2022, PRE 105:024610) is not in this repository and its
adhesion energy per area is not checked here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rbcsed.core import units

POTENTIALS = ("morse", "gauss")

GAUSS_ADHESION_KBT_PER_UM2_PER_EPSILON_KBT = 1.291
"""Adhesion energy per area of the ``gauss`` potential per kBT of ``epsilon_kBT`` (kBT/um^2 per kBT): 3.23
kBT/um^2 (1.4e-8 J/m^2 at 310 K) at epsilon 2.5 kBT, i.e. the 92 kBT binding over an effective contact area of
28.5 um^2 (of the 48 um^2 disc: the biconcave faces touch at the rim). Calibrated so that two rigid 162-vertex
template cells stacked face to face bind by the same energy as with the reference Morse model (r0 0.3 um, width
0.5 um, cutoff 1.2 um, 2.5 kBT per pair: 92 kBT) at the presets' gauss shape (s_r 0.5 um, s_a 0.8 um, gap 1.2 um,
cutoff 2.4 um); re-measured by ``benchmarks/adhesion_corrugation.py`` and ``tests/test_adhesion.py``."""

CONTACT_HALF_DEPTH = 0.5
"""``gauss``: two cells count as in contact (cluster analysis) while their nearest vertices are closer than the gap
at which the sheet adhesion energy W(h) has risen to this fraction of its depth, on the far side of its minimum."""


@dataclass(frozen=True)
class GaussAmplitudes:
    """Per-vertex-pair amplitudes (kBT) of the ``gauss`` potential of one mesh."""

    repulsion_kBT: float
    attraction_kBT: float
    adhesion_kBT_per_um2: float
    vertex_density_per_um2: float


def gauss_pair_energy_kBT(r_um, *, repulsion_kBT: float, repulsion_width_um: float, attraction_kBT: float,
                          attraction_width_um: float, cutoff_um: float):
    """U(r) of the ``gauss`` potential (kBT), shifted to 0 at the cutoff, 0 beyond (module docstring).

        U(r) = A_r exp(-r^2 / (2 s_r^2)) - A_a exp(-r^2 / (2 s_a^2)) - U_shift   for r < rc

    Parameters
    ----------
    r_um : float or array_like
        Vertex-vertex distances (um).
    repulsion_kBT : float
        Amplitude A_r of the Gaussian repulsion per vertex pair (kBT).
    repulsion_width_um : float
        Its width s_r (um).
    attraction_kBT : float
        Amplitude A_a of the Gaussian attraction per vertex pair (kBT).
    attraction_width_um : float
        Its width s_a (um).
    cutoff_um : float
        Cutoff rc (um).

    Returns
    -------
    numpy.ndarray
        U(r) (kBT), the shape of ``r_um``.
    """
    r = np.asarray(r_um, dtype=float)

    def u(x):
        return (repulsion_kBT * np.exp(-x**2 / (2.0 * repulsion_width_um**2))
                - attraction_kBT * np.exp(-x**2 / (2.0 * attraction_width_um**2)))

    return np.where(r < cutoff_um, u(r) - u(cutoff_um), 0.0)


def gauss_pair_force_kBT_per_um(r_um, *, repulsion_kBT: float, repulsion_width_um: float, attraction_kBT: float,
                                attraction_width_um: float, cutoff_um: float):
    """-dU/dr of the ``gauss`` potential (kBT/um; > 0 repulsive), 0 beyond the cutoff.

    Parameters
    ----------
    r_um : float or array_like
        Vertex-vertex distances (um).
    repulsion_kBT : float
        Amplitude A_r of the Gaussian repulsion per vertex pair (kBT).
    repulsion_width_um : float
        Its width s_r (um).
    attraction_kBT : float
        Amplitude A_a of the Gaussian attraction per vertex pair (kBT).
    attraction_width_um : float
        Its width s_a (um).
    cutoff_um : float
        Cutoff rc (um).

    Returns
    -------
    numpy.ndarray
        The force (kBT/um), the shape of ``r_um``.
    """
    r = np.asarray(r_um, dtype=float)
    f = (repulsion_kBT * r / repulsion_width_um**2 * np.exp(-r**2 / (2.0 * repulsion_width_um**2))
         - attraction_kBT * r / attraction_width_um**2 * np.exp(-r**2 / (2.0 * attraction_width_um**2)))
    return np.where(r < cutoff_um, f, 0.0)


def morse_pair_energy_kBT(r_um, *, epsilon_kBT: float, r0_um: float, width_um: float, cutoff_um: float):
    """U(r) of the Morse potential (kBT), unshifted (as LAMMPS pair morse without pair_modify shift).

        U(r) = eps [exp(-2 (r - r0)/w) - 2 exp(-(r - r0)/w)]   for r < cutoff, 0 beyond (Morse 1929)

    Parameters
    ----------
    r_um : float or array_like
        Vertex-vertex distances (um).
    epsilon_kBT : float
        Depth eps per vertex pair (kBT).
    r0_um : float
        Position r0 of the minimum (um).
    width_um : float
        Width w (um), 1 / alpha of LAMMPS pair morse.
    cutoff_um : float
        Cutoff (um).

    Returns
    -------
    numpy.ndarray
        U(r) (kBT), the shape of ``r_um``.
    """
    r = np.asarray(r_um, dtype=float)
    s = (r - r0_um) / width_um
    return np.where(r < cutoff_um, epsilon_kBT * (np.exp(-2.0 * s) - 2.0 * np.exp(-s)), 0.0)


def morse_pair_force_kBT_per_um(r_um, *, epsilon_kBT: float, r0_um: float, width_um: float, cutoff_um: float):
    """-dU/dr of the Morse potential (kBT/um; > 0 repulsive), 0 beyond the cutoff.

    Parameters
    ----------
    r_um : float or array_like
        Vertex-vertex distances (um).
    epsilon_kBT : float
        Depth eps per vertex pair (kBT).
    r0_um : float
        Position r0 of the minimum (um).
    width_um : float
        Width w (um), 1 / alpha of LAMMPS pair morse.
    cutoff_um : float
        Cutoff (um).

    Returns
    -------
    numpy.ndarray
        The force (kBT/um), the shape of ``r_um``.
    """
    r = np.asarray(r_um, dtype=float)
    s = (r - r0_um) / width_um
    return np.where(r < cutoff_um, 2.0 * epsilon_kBT / width_um * (np.exp(-2.0 * s) - np.exp(-s)), 0.0)


def gauss_adhesion_energy_per_area_kBT_per_um2(gap_um, *, density_per_um2: float, repulsion_kBT: float,
                                               repulsion_width_um: float, attraction_kBT: float,
                                               attraction_width_um: float, cutoff_um: float):
    """Adhesion energy per area W(h) of two parallel vertex sheets of density n at gap h (kBT/um^2).

        W(h) = n^2 int_h^rc (U(r) - U(rc)) 2 pi r dr

    in closed form: 2 pi A s^2 [exp(-h^2 / 2 s^2) - exp(-rc^2 / 2 s^2)] per Gaussian, minus U(rc) pi (rc^2 - h^2);
    0 beyond rc.

    Parameters
    ----------
    gap_um : float or array_like
        Gap h between the sheets (um).
    density_per_um2 : float
        Vertex density n of each sheet (1/um^2).
    repulsion_kBT : float
        Amplitude A_r of the Gaussian repulsion per vertex pair (kBT).
    repulsion_width_um : float
        Its width s_r (um).
    attraction_kBT : float
        Amplitude A_a of the Gaussian attraction per vertex pair (kBT).
    attraction_width_um : float
        Its width s_a (um).
    cutoff_um : float
        Cutoff rc (um).

    Returns
    -------
    numpy.ndarray
        W(h) (kBT/um^2), the shape of ``gap_um``; negative where the sheets attract.
    """
    h = np.asarray(gap_um, dtype=float)
    rc = cutoff_um

    def sheet(amplitude, s):
        return 2.0 * math.pi * amplitude * s**2 * (np.exp(-h**2 / (2 * s**2)) - math.exp(-rc**2 / (2 * s**2)))

    u_rc = (repulsion_kBT * math.exp(-rc**2 / (2 * repulsion_width_um**2))
            - attraction_kBT * math.exp(-rc**2 / (2 * attraction_width_um**2)))
    w = sheet(repulsion_kBT, repulsion_width_um) - sheet(attraction_kBT, attraction_width_um) \
        - u_rc * math.pi * (rc**2 - h**2)
    return np.where(h < rc, density_per_um2**2 * w, 0.0)


_GAPS_UM = np.linspace(0.0, 3.0, 3001)


def gauss_amplitudes(adhesion_kBT_per_um2: float, density_per_um2: float, *, repulsion_width_um: float,
                     attraction_width_um: float, gap_um: float, cutoff_um: float) -> GaussAmplitudes:
    """The per-pair amplitudes of the ``gauss`` potential for a given adhesion energy per area.

    The amplitudes make the sheet adhesion energy (the depth of W(h)) ``adhesion_kBT_per_um2`` for a mesh of
    ``density_per_um2`` vertices per area, with the ratio A_r / A_a that puts the unshifted minimum at ``gap_um``:
    A_r / A_a = exp(h0^2 (1 / (2 s_r^2) - 1 / (2 s_a^2))). The depth is the minimum of W(h) on gaps 0-3 um
    (step 1 nm).

    Parameters
    ----------
    adhesion_kBT_per_um2 : float
        Target depth of W(h) (kBT/um^2).
    density_per_um2 : float
        Vertex density n of the mesh (1/um^2, :func:`mesh_vertex_density_per_um2`).
    repulsion_width_um : float
        Width s_r of the repulsion (um).
    attraction_width_um : float
        Width s_a of the attraction (um).
    gap_um : float
        Gap h0 of the unshifted minimum (um).
    cutoff_um : float
        Cutoff rc (um).

    Returns
    -------
    GaussAmplitudes
        A_r and A_a per vertex pair (kBT), with the adhesion energy and vertex density they were made for.

    Raises
    ------
    ValueError
        If W(h) has no attractive minimum (depth <= 0) for this gap, these widths and this cutoff.
    """
    ratio = math.exp(gap_um**2 * (1.0 / (2 * repulsion_width_um**2) - 1.0 / (2 * attraction_width_um**2)))
    unit = gauss_adhesion_energy_per_area_kBT_per_um2(
        _GAPS_UM, density_per_um2=density_per_um2, repulsion_kBT=ratio, repulsion_width_um=repulsion_width_um,
        attraction_kBT=1.0, attraction_width_um=attraction_width_um, cutoff_um=cutoff_um)
    depth = -float(unit.min())
    if depth <= 0.0:
        raise ValueError("gauss potential without an attractive minimum (check gap_um and the widths)")
    scale = adhesion_kBT_per_um2 / depth
    return GaussAmplitudes(repulsion_kBT=ratio * scale, attraction_kBT=scale,
                           adhesion_kBT_per_um2=adhesion_kBT_per_um2, vertex_density_per_um2=density_per_um2)


def gauss_contact_distance_um(*, repulsion_width_um: float, attraction_width_um: float, gap_um: float,
                              cutoff_um: float) -> float:
    """The gap beyond the minimum of W(h) at which W has risen to :data:`CONTACT_HALF_DEPTH` of its depth.

    This is the contact distance of the cluster analysis for the ``gauss`` potential (independent of the
    strength). W(h) is evaluated on gaps 0-3 um (step 1 nm).

    Parameters
    ----------
    repulsion_width_um : float
        Width s_r of the repulsion (um).
    attraction_width_um : float
        Width s_a of the attraction (um).
    gap_um : float
        Gap h0 of the unshifted minimum (um).
    cutoff_um : float
        Cutoff rc (um).

    Returns
    -------
    float
        The contact distance (um); ``cutoff_um`` if W does not rise that far within the gaps evaluated.
    """
    w = gauss_adhesion_energy_per_area_kBT_per_um2(
        _GAPS_UM, density_per_um2=1.0, repulsion_width_um=repulsion_width_um, attraction_width_um=attraction_width_um,
        cutoff_um=cutoff_um, attraction_kBT=1.0,
        repulsion_kBT=math.exp(gap_um**2 * (1 / (2 * repulsion_width_um**2) - 1 / (2 * attraction_width_um**2))))
    i = int(np.argmin(w))
    far = np.nonzero(w[i:] >= CONTACT_HALF_DEPTH * w[i])[0]
    return float(_GAPS_UM[i + far[0]]) if far.size else float(cutoff_um)


def mesh_vertex_density_per_um2(mesh) -> float:
    """Vertices per membrane area of a cell mesh (the n of the sheet sum).

    Parameters
    ----------
    mesh : rbcsed.components.mesh.CellMesh
        The cell mesh (um).

    Returns
    -------
    float
        nv / area (1/um^2).
    """
    v = mesh.vertices_um[mesh.triangles]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum()
    return mesh.nv / float(area)


def attraction_parameters(attraction, mesh, temperature_K: float) -> dict:
    """Everything the attraction block (lammps_inputs/blocks/attraction.lmp.j2), the time scales and ``scene.json``
    need, for either potential; energies in kBT and in LAMMPS micro units.

    Parameters
    ----------
    attraction : rbcsed.pipeline.scene.spec.AttractionSpec
        The attraction settings: ``potential``, ``epsilon_kBT``, ``cutoff_um``, and ``r0_um``, ``width_um``
        (morse) or ``repulsion_width_um``, ``attraction_width_um``, ``gap_um`` (gauss). Any potential other than
        ``"morse"`` is treated as ``gauss``.
    mesh : rbcsed.components.mesh.CellMesh
        The cell mesh; its vertex density sets the ``gauss`` amplitudes (unused for ``morse``).
    temperature_K : float
        Temperature (K) of kBT.

    Returns
    -------
    dict
        Always ``potential``, ``epsilon_kBT``, ``cutoff_um``, ``contact_distance_um``. Morse: ``D0_micro``
        (epsilon kBT, pg um^2/us^2), ``alpha_per_um`` (1 / width), ``r0_um``, ``width_um``. Gauss: the widths,
        ``gap_um``, ``vertex_density_per_um2``, the adhesion energy per area (``adhesion_energy_kBT_per_um2``,
        ``adhesion_energy_J_per_m2``), the per-pair amplitudes (``repulsion_kBT_per_pair``,
        ``attraction_kBT_per_pair``) and the LAMMPS coefficients of ``pair gauss`` (``gauss_A_micro``,
        ``gauss_B_per_um2``) and ``pair gauss/cut`` (``gausscut_H_micro``, ``gausscut_sigma_um``).

    Raises
    ------
    ValueError
        Gauss only: W(h) has no attractive minimum (:func:`gauss_amplitudes`).
    """
    kbt = units.kbt_micro(temperature_K)
    a = attraction
    common = {"potential": a.potential, "epsilon_kBT": a.epsilon_kBT, "cutoff_um": a.cutoff_um,
              "contact_distance_um": contact_distance_um(a)}
    if a.potential == "morse":
        return {**common, "D0_micro": a.epsilon_kBT * kbt, "alpha_per_um": 1.0 / a.width_um, "r0_um": a.r0_um,
                "width_um": a.width_um}
    n = mesh_vertex_density_per_um2(mesh)
    amp = gauss_amplitudes(a.epsilon_kBT * GAUSS_ADHESION_KBT_PER_UM2_PER_EPSILON_KBT, n,
                           repulsion_width_um=a.repulsion_width_um, attraction_width_um=a.attraction_width_um,
                           gap_um=a.gap_um, cutoff_um=a.cutoff_um)
    return {**common, "repulsion_width_um": a.repulsion_width_um, "attraction_width_um": a.attraction_width_um,
            "gap_um": a.gap_um, "vertex_density_per_um2": n,
            "adhesion_energy_kBT_per_um2": amp.adhesion_kBT_per_um2,
            "adhesion_energy_J_per_m2": (amp.adhesion_kBT_per_um2 * units.BOLTZMANN_J_PER_K * temperature_K
                                         * units.PER_UM2_TO_PER_M2),
            "repulsion_kBT_per_pair": amp.repulsion_kBT, "attraction_kBT_per_pair": amp.attraction_kBT,
            # LAMMPS pair gauss: E = -A exp(-B r^2); pair gauss/cut: E = H / (s sqrt(2 pi)) exp(-(r - rmh)^2 / 2 s^2)
            "gauss_A_micro": amp.attraction_kBT * kbt, "gauss_B_per_um2": 1.0 / (2.0 * a.attraction_width_um**2),
            "gausscut_H_micro": amp.repulsion_kBT * kbt * a.repulsion_width_um * math.sqrt(2.0 * math.pi),
            "gausscut_sigma_um": a.repulsion_width_um}


def contact_distance_um(attraction) -> float:
    """The contact distance of the cluster analysis: the Morse cutoff (the range over which the cells attract), or
    for ``gauss`` the half-depth gap of :func:`gauss_contact_distance_um`. It depends on the potential's shape, not
    on its strength, so runs at epsilon 0 and 2.5 are analysed alike.

    Parameters
    ----------
    attraction : rbcsed.pipeline.scene.spec.AttractionSpec
        The attraction settings (``potential``, ``cutoff_um``; for ``gauss`` also the widths and ``gap_um``).

    Returns
    -------
    float
        The contact distance (um).
    """
    if attraction.potential == "morse":
        return float(attraction.cutoff_um)
    return gauss_contact_distance_um(repulsion_width_um=attraction.repulsion_width_um,
                                     attraction_width_um=attraction.attraction_width_um, gap_um=attraction.gap_um,
                                     cutoff_um=attraction.cutoff_um)


def pair_energy_kBT(r_um, params: dict):
    """U(r) (kBT) of the attraction described by :func:`attraction_parameters`.

    Parameters
    ----------
    r_um : float or array_like
        Vertex-vertex distances (um).
    params : dict
        The result of :func:`attraction_parameters`.

    Returns
    -------
    numpy.ndarray
        U(r) (kBT), the shape of ``r_um``: :func:`morse_pair_energy_kBT` or :func:`gauss_pair_energy_kBT`.
    """
    if params["potential"] == "morse":
        return morse_pair_energy_kBT(r_um, epsilon_kBT=params["epsilon_kBT"], r0_um=params["r0_um"],
                                     width_um=params["width_um"], cutoff_um=params["cutoff_um"])
    return gauss_pair_energy_kBT(r_um, repulsion_kBT=params["repulsion_kBT_per_pair"],
                                 repulsion_width_um=params["repulsion_width_um"],
                                 attraction_kBT=params["attraction_kBT_per_pair"],
                                 attraction_width_um=params["attraction_width_um"], cutoff_um=params["cutoff_um"])


def pair_force_kBT_per_um(r_um, params: dict):
    """-dU/dr (kBT/um, > 0 repulsive) of the attraction described by :func:`attraction_parameters`.

    Parameters
    ----------
    r_um : float or array_like
        Vertex-vertex distances (um).
    params : dict
        The result of :func:`attraction_parameters`.

    Returns
    -------
    numpy.ndarray
        The force (kBT/um), the shape of ``r_um``.
    """
    if params["potential"] == "morse":
        return morse_pair_force_kBT_per_um(r_um, epsilon_kBT=params["epsilon_kBT"], r0_um=params["r0_um"],
                                           width_um=params["width_um"], cutoff_um=params["cutoff_um"])
    return gauss_pair_force_kBT_per_um(r_um, repulsion_kBT=params["repulsion_kBT_per_pair"],
                                       repulsion_width_um=params["repulsion_width_um"],
                                       attraction_kBT=params["attraction_kBT_per_pair"],
                                       attraction_width_um=params["attraction_width_um"],
                                       cutoff_um=params["cutoff_um"])


# --- the face-to-face landscape of two rigid template cells (benchmarks/adhesion_corrugation.py, tests) ----------
REGISTRY_ANGLES_RAD = np.linspace(0.0, 0.4 * np.pi, 25)
"""Rotations of the upper cell about the stacking axis, 0-72 degrees. The Fibonacci-spiral mesh
(:func:`rbcsed.components.mesh.fibonacci_sphere`) has no rotational symmetry, so the scan samples registries:
at 162 vertices the edge (0.98 um) spans ~15 degrees at the rim, so 72 degrees covers ~5 vertex spacings."""


def pair_energy_with_core_kBT(a_um, b_um, params: dict, *, sigma_um: float, core_epsilon_kBT: float) -> float:
    """Attraction (``params`` of :func:`attraction_parameters`) + WCA core (the contact block: diameter
    ``sigma_um``, strength ``core_epsilon_kBT``) energy (kBT) between the vertex sets ``a_um`` and ``b_um``.

    The WCA core is 4 eps [(sigma/r)^12 - (sigma/r)^6] + eps for r < 2^(1/6) sigma; every pair of one vertex of
    each set counts.

    Parameters
    ----------
    a_um : numpy.ndarray
        Vertex positions of the first cell (um), shape (n, 3).
    b_um : numpy.ndarray
        Vertex positions of the second cell (um), shape (m, 3).
    params : dict
        The result of :func:`attraction_parameters`.
    sigma_um : float
        WCA diameter sigma (um).
    core_epsilon_kBT : float
        WCA strength eps (kBT).

    Returns
    -------
    float
        The total energy (kBT).
    """
    from scipy.spatial.distance import cdist

    r = cdist(a_um, b_um)
    rc_wca = 2.0 ** (1.0 / 6.0) * sigma_um
    r = r[r < max(params["cutoff_um"], rc_wca)]
    wca = np.where(r < rc_wca, 4 * core_epsilon_kBT * ((sigma_um / r) ** 12 - (sigma_um / r) ** 6)
                   + core_epsilon_kBT, 0.0)
    return float(pair_energy_kBT(r, params).sum() + wca.sum())


def face_to_face_landscape(mesh, params: dict, *, sigma_um: float, core_epsilon_kBT: float,
                           angles_rad=REGISTRY_ANGLES_RAD) -> dict:
    """Two rigid cells of ``mesh`` (axis z) stacked face to face, the upper one turned about the common axis by each
    angle (for an axisymmetric shape only the registry of the two meshes changes), the energy at the best gap:
    the binding (deepest minimum, kBT), the registry corrugation (max - min over the angles, kBT) and the range of
    the nearest vertex-vertex distance at the minima (um).

    The best gap is searched over 116 centre-to-centre distances, from the cell thickness minus 0.3 um to the
    thickness plus 2.0 um.

    Parameters
    ----------
    mesh : rbcsed.components.mesh.CellMesh
        The cell mesh (um, axis z); it is centred on its vertex centroid.
    params : dict
        The result of :func:`attraction_parameters`.
    sigma_um : float
        WCA diameter of the contact block (um).
    core_epsilon_kBT : float
        WCA strength (kBT).
    angles_rad : array_like, default REGISTRY_ANGLES_RAD
        Rotations of the upper cell (rad).

    Returns
    -------
    dict
        ``binding_kBT``, ``corrugation_kBT``, ``corrugation_over_binding`` and ``nearest_vertex_distance_um``
        ([min, max] over the angles).
    """
    from scipy.spatial.distance import cdist

    v = mesh.vertices_um - mesh.vertices_um.mean(axis=0)
    thickness_um = float(np.ptp(v[:, 2]))
    gaps_um = thickness_um + np.linspace(-0.3, 2.0, 116)
    energies, nearest = [], []
    for theta in angles_rad:
        c, s = np.cos(theta), np.sin(theta)
        upper = v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        e = [pair_energy_with_core_kBT(v, upper + [0.0, 0.0, g], params, sigma_um=sigma_um,
                                       core_epsilon_kBT=core_epsilon_kBT) for g in gaps_um]
        i = int(np.argmin(e))
        energies.append(e[i])
        nearest.append(float(cdist(v, upper + [0.0, 0.0, gaps_um[i]]).min()))
    e = np.array(energies)
    return {"binding_kBT": float(-e.min()), "corrugation_kBT": float(e.max() - e.min()),
            "corrugation_over_binding": float((e.max() - e.min()) / -e.min()),
            "nearest_vertex_distance_um": [min(nearest), max(nearest)]}
