"""RBC membrane mechanics: physical moduli -> LAMMPS model coefficients (Fedosov et al. 2010).

Sources: Fedosov, Caswell, Karniadakis 2010, "A multiscale red blood cell model with accurate mechanics,
rheology, and dynamics", Biophys. J. 98:2215 (below "F-BJ") and "Systematic coarse-graining of spectrin-level red
blood cell models", Comput. Methods Appl. Mech. Eng. 199:1937 (below "F-CMAME").

Energy of one cell (F-BJ Eqs. 1-5):

    U = sum_bonds [U_WLC + U_POW] + sum_edges kb [1 - cos(theta_j - theta0)]
        + ka (A - A0)^2 / (2 A0) + sum_triangles kd (A_j - A_j0)^2 / (2 A_j0) + kv (V - V0)^2 / (2 V0)

    U_WLC = kBT lmax / (4 p) (3x^2 - 2x^3) / (1 - x),  x = l / lmax;   U_POW = kp / ((m - 1) l^(m-1))

Linear shear modulus of the spring network (F-BJ Eq. 6, F-CMAME Eq. 13), x0 = l0 / lmax:

    mu0 = sqrt(3) kBT / (4 p lmax x0) [x0 / (2 (1-x0)^3) - 1 / (4 (1-x0)^2) + 1/4]
          + sqrt(3) kp (m + 1) / (4 l0^(m+1))

and the zero-force condition at l0 (F-CMAME, stress-free model) kp = l0^m (kBT/p) [1/(4(1-x0)^2) - 1/4 + x0].
Together these give kBT/p in closed form (:func:`wlc_force_scale_N`). Bending: kb = 2 kc / sqrt(3) (F-BJ Eq. 7,
Helfrich energy of a triangulated sphere), spontaneous angle theta0 of a sphere of Nv vertices,
cos theta0 = (sqrt(3) (Nv - 2) - 5 pi) / (sqrt(3) (Nv - 2) - 3 pi) (F-BJ, below Eq. 7).

Bending stress-free mode (default, this project's choice): each edge keeps as theta0 its own angle in the mesh,
so that the Evans-Fung rest shape is the energy minimum of every term; with ``bending_stress_free=False`` one
theta0 for all edges (Fedosov's sphere value above, or ``spontaneous_angle_rad``).

Stress-free mode (F-CMAME Sec. 3.3): every spring keeps its own rest length l0_i from the mesh, lmax_i = l0_i / x0,
and kp_i from the zero-force condition at l0_i; kBT/p is computed once from the mean edge length.

Optional membrane viscosity (F-BJ Eqs. 9-10): dissipative bond forces -gammaT v_ij - gammaC (v_ij.e_ij) e_ij with
their random partner; the 2-D membrane viscosity is eta_m = sqrt(3) gammaT + sqrt(3) gammaC / 4 (F-BJ Eq. 15),
with gammaC = gammaT / 3 as in F-BJ.

In LAMMPS: bonds are ``bond_style rbc/wlcpow`` (this project's plugin), bending ``dihedral_style fourier`` (one
term, real phase, see :data:`LAMMPS_PHASE_SIGN`), area and volume ``fix rbc/areavolume`` with the triangles stored
as angles (``angle_style zero``). Everything here is in SI unless a name says otherwise; coefficients for LAMMPS
are in ``units micro`` (um, pg, us; see :mod:`rbcsed.core.units`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from rbcsed.components.mesh import CellMesh, triangle_areas
from rbcsed.core import units
from rbcsed.core.constants import BODY_TEMPERATURE_K
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.lammps.datafile import Topology

# --- physiological defaults ----------------------------------------------------------------------------------------
DEFAULT_SHEAR_MODULUS_N_PER_M = 6.3e-6
"""Fedosov 2010 (F-BJ) healthy RBC: Y0 = 18.9 uN/m with mu0 = Y0/3 = 6.3 uN/m. The stretching validation of
this project (``rbcsed validate stretch``, docs/membrane.md) is what supports this value."""
DEFAULT_BENDING_RIGIDITY_J = 2.4e-19
"""Fedosov 2010 (F-BJ): kc = 2.4e-19 J (~57 kBT at 310 K)."""
DEFAULT_X0 = 1.0 / 2.2
"""l0 / lmax = 1/2.2 (F-BJ, F-CMAME)."""
DEFAULT_POW_EXPONENT = 2.0
"""The exponent m of the POW repulsion U_POW = kp / ((m - 1) l^(m-1)), m = 2 (F-BJ)."""
DEFAULT_GLOBAL_AREA_MODULUS_N_PER_M = 5e-3
DEFAULT_LOCAL_AREA_MODULUS_N_PER_M = 1e-4
DEFAULT_VOLUME_MODULUS_PA = 5e4
DEFAULT_TEMPERATURE_K = BODY_TEMPERATURE_K

LAMMPS_PHASE_SIGN = 1.0
"""``dihedral_style fourier`` E = K [1 + cos(phi - d)]; for quadruples ordered (c, a, b, d) by
:func:`rbcsed.components.mesh.dihedrals`, LAMMPS's signed angle is phi = theta + pi (mod 2 pi) with theta the
(convex-positive) bending angle of :func:`bending_angles`, so kb [1 - cos(theta - theta0)] = kb [1 + cos(phi - d)]
with d = +theta0. Measured: with d = -theta0 LAMMPS gives kb [1 - cos(theta + theta0)] instead; the sign is checked
against the analytic energy by tests/test_membrane_forces.py."""


@dataclass(frozen=True)
class MembraneModuli:
    """Physical membrane parameters (SI)."""

    shear_modulus_N_per_m: float = DEFAULT_SHEAR_MODULUS_N_PER_M
    bending_rigidity_J: float = DEFAULT_BENDING_RIGIDITY_J
    x0: float = DEFAULT_X0
    pow_exponent: float = DEFAULT_POW_EXPONENT
    global_area_modulus_N_per_m: float = DEFAULT_GLOBAL_AREA_MODULUS_N_PER_M
    local_area_modulus_N_per_m: float = DEFAULT_LOCAL_AREA_MODULUS_N_PER_M
    volume_modulus_Pa: float = DEFAULT_VOLUME_MODULUS_PA
    temperature_K: float = DEFAULT_TEMPERATURE_K
    spontaneous_angle_rad: float | None = None  # None: Fedosov's sphere value for the mesh's Nv
    stress_free: bool = True
    bending_stress_free: bool = True  # theta0 per edge from the mesh (rest shape = energy minimum)
    membrane_viscosity_Pa_s_m: float = 0.0  # 2-D membrane viscosity eta_m (0: no viscous bonds)

    def __post_init__(self):
        check_range("shear_modulus_N_per_m", self.shear_modulus_N_per_m, 0, 1e-2, low_inclusive=False, unit="N/m")
        check_range("bending_rigidity_J", self.bending_rigidity_J, 0, 1e-15, unit="J")
        check_range("x0", self.x0, 0, 1, low_inclusive=False, high_inclusive=False)
        check_range("pow_exponent", self.pow_exponent, 1, 12, low_inclusive=False)
        check_range("global_area_modulus_N_per_m", self.global_area_modulus_N_per_m, 0, 10, unit="N/m")
        check_range("local_area_modulus_N_per_m", self.local_area_modulus_N_per_m, 0, 10, unit="N/m")
        check_range("volume_modulus_Pa", self.volume_modulus_Pa, 0, 1e9, unit="Pa")
        check_range("temperature_K", self.temperature_K, 0, 1000, unit="K")
        check_range("membrane_viscosity_Pa_s_m", self.membrane_viscosity_Pa_s_m, 0, 1e-3, unit="Pa s m")
        if self.spontaneous_angle_rad is not None:
            check_range("spontaneous_angle_rad", self.spontaneous_angle_rad, -0.5 * math.pi, 0.5 * math.pi)

    def scaled(self, **factors) -> MembraneModuli:
        """A copy with some moduli multiplied, e.g. ``scaled(shear_modulus_N_per_m=10)``.

        Parameters
        ----------
        **factors : float
            Field name -> factor: each named field of :class:`MembraneModuli` is multiplied by its factor (it
            keeps its unit: N/m, J, Pa, K, ...); the other fields are copied unchanged.

        Returns
        -------
        MembraneModuli
            The new set, validated like any other.

        Raises
        ------
        KeyError
            If a name is not a field of :class:`MembraneModuli`.
        ParameterError
            If a scaled value leaves its allowed range (checked on construction).
        """
        d = asdict(self)
        for k, f in factors.items():
            d[k] = d[k] * f
        return MembraneModuli(**d)


PUBLISHED_MODULI = {
    "fedosov2010": {},
    "economides2021": {
        "shear_modulus_N_per_m": 4.058e-6,
        "x0": 0.416,
        "local_area_modulus_N_per_m": 4.058e-6,
        "bending_rigidity_J": 5.906e-19,
    },
}
"""Published membrane parameter sets for the stretching validation (changes to :class:`MembraneModuli`).
``fedosov2010``: the defaults (F-BJ: mu0 = 6.3 uN/m, x0 = 1/2.2, kc = 2.4e-19 J). ``economides2021``: the WLC
spring network calibrated by Bayesian inference on the Mills 2004 stretching data (both diameters) by Economides,
Amoudruz, Litvinov, Alexeev, Nizzero, Hadjidoukas, Rossinelli, Koumoutsakos 2021 (Phys. Rev. Applied 15:034062),
values as packaged by the same group (dpdprops ``KantorWLCRBCDefaultParams``: mu0 = 4.058 uN/m, x0 = 0.416
"from UQ paper", local area modulus = mu0, kc = 5.906e-19 J). Bending keeps this project's per-edge theta0 (rest
shape exact): with F-BJ's single theta0 and this kc the Nv = 2000 cell relaxes at zero force to 7.98 x 8.16 um
and D_T misses Mills by 14 % at 50 pN (docs/membrane.md)."""

SCENE_MODULI_SET = "economides2021"
"""The set the scenes use by default (``cells.moduli_set``): the one that meets the project's stretching bar (both
diameters within 10 % of Mills et al. 2004 at every force, at 500 and 2000 vertices, docs/membrane.md "Verdict");
the F-BJ defaults of :class:`MembraneModuli` miss the transverse diameter by 17-23 %."""


SCENE_VOLUME_MODULUS_PA = 2.5e3
"""The scenes' volume modulus kv (F-BJ Eq. 5's penalty on the enclosed volume, the incompressible cytoplasm), 20x
below F-BJ's 5e4 Pa (:data:`DEFAULT_VOLUME_MODULUS_PA`, kept for the stretching validation). kv is a penalty, not a
measured modulus: it must hold the volume, and nothing else. At 5e4 Pa the cell's breathing mode is the stiffest
mode of the membrane (94 % of omega_max^2 of the 162-vertex cell; exact Hessian omega_max 9.71 against 2.89 / us at
2.5e3 Pa) and sets the time step of every scene. At 2.5e3 Pa the membrane guard rises 3.1x (0.0509 to 0.159 us),
the thermal volume fluctuation is sqrt(kBT / (kv V0)) = 1.4e-4, and a pressure of 1-4 Pa (a cell's weight at 500 g
over its face, a stretched cell's tension over its radius) changes the volume by 0.04-0.16 %. Measured: the bead
stretching curve stays within 10 % of Mills 2004 (docs/membrane.md), the scenes' worst volume deviation stays below
the health limit (docs/scenes.md section 6)."""


def published_moduli(name: str, **changes) -> MembraneModuli:
    """The :data:`PUBLISHED_MODULI` set ``name`` as :class:`MembraneModuli`.

    Parameters
    ----------
    name : str
        A key of :data:`PUBLISHED_MODULI` (``"fedosov2010"`` or ``"economides2021"``).
    **changes
        Other fields of :class:`MembraneModuli`, e.g. ``temperature_K`` (K); they take precedence over the
        published values.

    Returns
    -------
    MembraneModuli
        The published values, the defaults of :class:`MembraneModuli` for the fields the set leaves out, and
        ``changes``.

    Raises
    ------
    ParameterError
        If ``name`` is not a published set (reported as ``moduli_set``), or a value is out of its range.
    TypeError
        If ``changes`` names a field that :class:`MembraneModuli` does not have.
    """
    if name not in PUBLISHED_MODULI:
        raise ParameterError("moduli_set", name, f"must be one of {sorted(PUBLISHED_MODULI)}")
    return MembraneModuli(**{**PUBLISHED_MODULI[name], **changes})


# --- formulas -------------------------------------------------------------------------------------------------------
def _b1(x0: float) -> float:
    return x0 / (2.0 * (1.0 - x0) ** 3) - 1.0 / (4.0 * (1.0 - x0) ** 2) + 0.25


def _b2(x0: float) -> float:
    return 1.0 / (4.0 * (1.0 - x0) ** 2) - 0.25 + x0


def wlc_force_scale_N(shear_modulus_N_per_m: float, rest_length_m: float, x0: float, m: float) -> float:
    """kBT/p (N) of the WLC-POW spring that gives the linear shear modulus mu0.

    F-BJ Eq. 6 with kp from the zero-force condition at l0:

        kBT/p = 4 l0 mu0 / (sqrt(3) [B1(x0) + (m+1) B2(x0)])

    with B1(x0) = x0 / (2 (1-x0)^3) - 1 / (4 (1-x0)^2) + 1/4 (the WLC bracket of mu0) and
    B2(x0) = 1 / (4 (1-x0)^2) - 1/4 + x0 (the bracket of kp, :func:`pow_coefficient`).

    Parameters
    ----------
    shear_modulus_N_per_m : float
        Target linear shear modulus mu0 (N/m).
    rest_length_m : float
        Spring rest length l0 (m).
    x0 : float
        l0 / lmax (dimensionless, between 0 and 1).
    m : float
        Exponent of the POW repulsion (F-BJ: 2, :data:`DEFAULT_POW_EXPONENT`).

    Returns
    -------
    float
        kBT/p, the force scale of the WLC spring (N).
    """
    return 4.0 * rest_length_m * shear_modulus_N_per_m / (math.sqrt(3.0) * (_b1(x0) + (m + 1.0) * _b2(x0)))


def pow_coefficient(force_scale: float, rest_length: float, x0: float, m: float) -> float:
    """POW coefficient kp that makes the spring force zero at l0 (F-CMAME, stress-free model).

        kp = l0^m (kBT/p) [1/(4(1-x0)^2) - 1/4 + x0]

    Parameters
    ----------
    force_scale : float or numpy.ndarray
        kBT/p, in any force unit.
    rest_length : float or numpy.ndarray
        Rest length l0, in any length unit; an array gives one kp per spring.
    x0 : float
        l0 / lmax.
    m : float
        POW exponent (F-BJ: 2, :data:`DEFAULT_POW_EXPONENT`).

    Returns
    -------
    float or numpy.ndarray
        kp. Units: force x length^m in whatever units ``force_scale`` and ``rest_length`` carry.
    """
    return rest_length**m * force_scale * _b2(x0)


def linear_shear_modulus(force_scale: float, lmax: float, kp: float, x0: float, m: float) -> float:
    """mu0 of F-BJ Eq. 6 from the spring constants (kBT/p = ``force_scale``, lmax, kp), l0 = x0 lmax.

    Parameters
    ----------
    force_scale : float
        kBT/p (force unit F).
    lmax : float
        Maximum spring length (length unit L).
    kp : float
        POW coefficient (F L^m).
    x0 : float
        l0 / lmax.
    m : float
        POW exponent (F-BJ: 2, :data:`DEFAULT_POW_EXPONENT`).

    Returns
    -------
    float
        Linear shear modulus mu0 in F/L (N/m for N and m; pg/us^2 for LAMMPS micro units).
    """
    l0 = x0 * lmax
    return math.sqrt(3.0) * force_scale / (4.0 * l0) * _b1(x0) + math.sqrt(3.0) * kp * (m + 1.0) / (4.0 * l0 ** (m + 1))


def bending_constant_J(bending_rigidity_J: float) -> float:
    """Dihedral bending constant kb = 2 kc / sqrt(3) (F-BJ Eq. 7).

    Parameters
    ----------
    bending_rigidity_J : float
        Helfrich bending rigidity kc (J).

    Returns
    -------
    float
        kb (J).
    """
    return 2.0 * bending_rigidity_J / math.sqrt(3.0)


def fedosov_spontaneous_angle_rad(nv: int) -> float:
    """Spontaneous angle theta0 of a triangulated sphere with Nv vertices (F-BJ, below Eq. 7).

        cos theta0 = (sqrt3 (Nv-2) - 5 pi) / (sqrt3 (Nv-2) - 3 pi)

    Parameters
    ----------
    nv : int
        Number of vertices Nv.

    Returns
    -------
    float
        theta0 (rad).

    Raises
    ------
    ValueError
        From ``math.acos`` for Nv <= 9, where the ratio lies outside [-1, 1].
    """
    s = math.sqrt(3.0) * (nv - 2)
    return math.acos((s - 5.0 * math.pi) / (s - 3.0 * math.pi))


def viscous_gammas(membrane_viscosity_Pa_s_m: float) -> tuple[float, float]:
    """Dissipative bond coefficients (gammaT, gammaC) of a 2-D membrane viscosity eta_m.

    F-BJ Eq. 15 and the choice below it:

        eta_m = sqrt(3) gammaT + sqrt(3) gammaC / 4,   gammaC = gammaT / 3

    Parameters
    ----------
    membrane_viscosity_Pa_s_m : float
        eta_m (Pa s m); 0 gives (0, 0), no viscous bonds.

    Returns
    -------
    tuple of float
        (gammaT, gammaC) in N s/m.
    """
    gamma_t = membrane_viscosity_Pa_s_m / (math.sqrt(3.0) * (1.0 + 1.0 / 12.0))
    return gamma_t, gamma_t / 3.0


# --- coefficients for one cell --------------------------------------------------------------------------------------
@dataclass
class MembraneCoefficients:
    """LAMMPS (units micro) coefficients of one cell mesh. Bond type k (1-based) has ``bond_coeffs[k-1]`` =
    (ks, lmax, kp, m); edge e of the mesh uses type ``bond_type_of_edge[e]``."""

    bond_coeffs: np.ndarray  # (n_bond_types, 4): ks [pg um/us^2], lmax [um], kp [pg um^(m+1)/us^2], m
    bond_type_of_edge: np.ndarray  # (n_edges,) 1-based
    dihedral_K: float  # kb, pg um^2/us^2
    theta0_rad: np.ndarray  # (n_dihedral_types,) spontaneous angle of each dihedral type
    dihedral_type_of_quad: np.ndarray  # (n_dihedrals,) 1-based, quadruple k of mesh.dihedrals
    ka: float  # pg/us^2
    kd: float
    kv: float  # pg/(um us^2)
    area0_um2: float
    volume0_um3: float
    local_area0_um2: np.ndarray  # (n_angle_types,) rest area Aj0 of each triangle type
    angle_type_of_triangle: np.ndarray  # (n_triangles,) 1-based
    kbt: float  # pg um^2/us^2
    gamma_t: float = 0.0  # pg/us
    gamma_c: float = 0.0

    @property
    def dihedral_phase_deg(self) -> np.ndarray:
        """Phase d (deg) of ``dihedral_style fourier`` per dihedral type."""
        return np.degrees(LAMMPS_PHASE_SIGN * self.theta0_rad)

    def local_area0_of_triangle(self) -> np.ndarray:
        """Rest area Aj0 (um^2) of every triangle of the mesh, shape (n_triangles,)."""
        return self.local_area0_um2[self.angle_type_of_triangle - 1]

    def write_local_area_file(self, path, type_offset: int = 0):
        """Write the ``local_area_file`` of ``fix rbc/areavolume``: one line "type Aj0" per triangle type.

        The file starts with a comment line naming the columns (angle type, rest area Aj0 in um^2).

        Parameters
        ----------
        path : str or pathlib.Path
            File to write (overwritten).
        type_offset : int, default 0
            Added to the 1-based triangle (angle) types.

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        from pathlib import Path

        lines = [f"{k + 1 + type_offset} {float(a)!r}" for k, a in enumerate(self.local_area0_um2)]
        Path(path).write_text("# angle type, rest area Aj0 (um^2): rbcsed.components.membrane\n"
                              + "\n".join(lines) + "\n")
        return Path(path)

    def theta0_of_quad(self) -> np.ndarray:
        """Spontaneous angle theta0 (rad) of every dihedral quadruple of the mesh, shape (n_dihedrals,)."""
        return self.theta0_rad[self.dihedral_type_of_quad - 1]

    def dihedral_coeff_lines(self, type_offset: int = 0) -> list[str]:
        """The ``dihedral_coeff`` lines of ``dihedral_style fourier``, one per dihedral type.

        Each line is ``dihedral_coeff TYPE 1 K 1 d``: one Fourier term of strength K = kb (pg um^2/us^2),
        multiplicity 1 and phase d (deg, :attr:`dihedral_phase_deg`).

        Parameters
        ----------
        type_offset : int, default 0
            Added to the 1-based dihedral types.

        Returns
        -------
        list of str
        """
        return [f"dihedral_coeff {k + 1 + type_offset} 1 {float(self.dihedral_K)!r} 1 {float(d)!r}"
                for k, d in enumerate(self.dihedral_phase_deg)]

    @property
    def n_bond_types(self) -> int:
        """Number of bond types (one per edge in stress-free mode, else 1)."""
        return len(self.bond_coeffs)

    def bond_coeff_lines(self, type_offset: int = 0) -> list[str]:
        """The ``bond_coeff`` lines of ``bond_style rbc/wlcpow``, one per bond type: ``bond_coeff TYPE ks lmax kp m``.

        Parameters
        ----------
        type_offset : int, default 0
            Added to the 1-based bond types.

        Returns
        -------
        list of str
            Values in LAMMPS micro units (see the fields of :class:`MembraneCoefficients`).
        """
        return [f"bond_coeff {k + 1 + type_offset} " + " ".join(repr(float(v)) for v in c)
                for k, c in enumerate(self.bond_coeffs)]

    @property
    def max_bond_length_um(self) -> float:
        """Largest lmax: no spring can get longer (the WLC bond errors out at x = 1)."""
        return float(self.bond_coeffs[:, 1].max())

    @property
    def min_comm_cutoff_um(self) -> float:
        """Ghost cutoff that keeps every bond, triangle and dihedral partner of an owned atom on this rank: lmax.

        With ``newton on`` LAMMPS stores a bond with one of its atoms and an angle (our triangles) or a dihedral
        with its atom 2 (LAMMPS manual, read_data / newton). Our quadruples are (c, a, b, d) around the shared edge
        a-b (:func:`rbcsed.components.mesh.dihedrals`), so atom 2 = a is bonded to c, b and d; every triangle's
        atom 2 is bonded to the other two. All partners therefore lie within one spring of the storing atom, and no
        spring can exceed lmax (the WLC force diverges there). Too short a cutoff ends in "Bond/Dihedral atoms
        missing" (LAMMPS_NOTES); the 1-vs-2-rank tests (tests/test_membrane_mpi.py, tests/test_scene_run.py) run
        at it."""
        return self.max_bond_length_um


def membrane_coefficients(mesh: CellMesh, moduli: MembraneModuli) -> MembraneCoefficients:
    """Model coefficients of one cell of ``mesh`` with ``moduli`` (see the module docstring for the equations).

    Parameters
    ----------
    mesh : CellMesh
        The rest mesh (um). Its mean edge length sets kBT/p; in the stress-free modes its edge lengths,
        bending angles and triangle areas are the rest values.
    moduli : MembraneModuli
        Physical parameters (SI): e.g. ``MembraneModuli()`` (the F-BJ values) or :func:`published_moduli`.

    Returns
    -------
    MembraneCoefficients
        LAMMPS ``units micro`` coefficients: one bond type per edge (``stress_free``) or one for all edges at the
        mean length, one dihedral type per edge (``bending_stress_free``) or one theta0, one angle type per
        triangle (``stress_free``) or one mean triangle area.
    """
    mod = moduli
    m = float(mod.pow_exponent)
    lengths_um = mesh.edge_lengths_um()
    mean_l0_um = float(lengths_um.mean())
    ks_N = wlc_force_scale_N(mod.shear_modulus_N_per_m, mean_l0_um * units.UM_TO_M, mod.x0, m)
    ks = ks_N * units.N_TO_MICRO_FORCE
    if mod.stress_free:
        l0 = lengths_um
        bond_type_of_edge = np.arange(1, len(l0) + 1)
    else:
        l0 = np.array([mean_l0_um])
        bond_type_of_edge = np.ones(len(lengths_um), dtype=np.int64)
    lmax = l0 / mod.x0
    kp = pow_coefficient(ks, l0, mod.x0, m)
    coeffs = np.column_stack([np.full(len(l0), ks), lmax, kp, np.full(len(l0), m)])
    n_quads = len(mesh.dihedrals)
    if mod.bending_stress_free:
        theta0 = bending_angles(mesh.vertices_um, mesh.dihedrals)  # every dihedral at rest in the mesh shape
        dihedral_type_of_quad = np.arange(1, n_quads + 1)
    else:
        th = fedosov_spontaneous_angle_rad(mesh.nv) if mod.spontaneous_angle_rad is None else mod.spontaneous_angle_rad
        theta0 = np.array([th])
        dihedral_type_of_quad = np.ones(n_quads, dtype=np.int64)
    gamma_t, gamma_c = viscous_gammas(mod.membrane_viscosity_Pa_s_m)
    area, vol = mesh.area_um2, mesh.volume_um3
    kg_per_s_to_micro = units.KG_TO_PG / units.S_TO_US  # friction N s/m = kg/s -> pg/us
    return MembraneCoefficients(
        bond_coeffs=coeffs,
        bond_type_of_edge=bond_type_of_edge,
        dihedral_K=bending_constant_J(mod.bending_rigidity_J) * units.J_TO_MICRO_ENERGY,
        theta0_rad=theta0,
        dihedral_type_of_quad=dihedral_type_of_quad,
        ka=mod.global_area_modulus_N_per_m * units.N_PER_M_TO_MICRO,
        kd=mod.local_area_modulus_N_per_m * units.N_PER_M_TO_MICRO,
        kv=mod.volume_modulus_Pa * units.PA_TO_MICRO_PRESSURE,
        area0_um2=area,
        volume0_um3=vol,
        local_area0_um2=triangle_areas(mesh.vertices_um, mesh.triangles) if mod.stress_free
        else np.array([area / len(mesh.triangles)]),
        angle_type_of_triangle=np.arange(1, len(mesh.triangles) + 1) if mod.stress_free
        else np.ones(len(mesh.triangles), dtype=np.int64),
        kbt=units.kbt_micro(mod.temperature_K),
        gamma_t=gamma_t * kg_per_s_to_micro,
        gamma_c=gamma_c * kg_per_s_to_micro,
    )

# --- reference energies in numpy (the tests compare LAMMPS with these) ----------------------------------------------
def wlcpow_energy(lengths: np.ndarray, ks: np.ndarray, lmax: np.ndarray, kp: np.ndarray, m: np.ndarray) -> np.ndarray:
    """U_WLC + U_POW per bond (F-BJ Eqs. 2-3); nan where l >= lmax.

    Parameters
    ----------
    lengths : numpy.ndarray
        Bond lengths l (um for micro coefficients).
    ks : numpy.ndarray
        kBT/p of each bond (or a scalar).
    lmax : numpy.ndarray
        Maximum length of each bond (units of ``lengths``).
    kp : numpy.ndarray
        POW coefficient of each bond.
    m : numpy.ndarray
        POW exponent of each bond.

    Returns
    -------
    numpy.ndarray
        Energy of each bond in the units of ``ks`` x length (pg um^2/us^2 with the coefficients of
        :class:`MembraneCoefficients`); nan where l >= lmax.
    """
    x = lengths / lmax
    u = ks * lmax / 4.0 * (3 * x**2 - 2 * x**3) / (1 - x) + kp / ((m - 1) * lengths ** (m - 1))
    return np.where(x < 1, u, np.nan)


def bending_angles(x: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Signed angle theta between the outward normals of the two triangles of each quadruple (c, a, b, d).

    The triangles are (a, b, c) and (b, a, d); theta is positive where the surface is convex (wing d below the
    plane of abc).

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3).
    quads : numpy.ndarray
        Quadruples (c, a, b, d) of vertex indices, shape (n, 4), as made by
        :func:`rbcsed.components.mesh.dihedrals`.

    Returns
    -------
    numpy.ndarray
        theta (rad, in [-pi, pi]), shape (n,).
    """
    c, a, b, d = (x[quads[:, k]] for k in range(4))
    n1 = np.cross(b - a, c - a)
    n2 = np.cross(a - b, d - b)
    n1 /= np.linalg.norm(n1, axis=1)[:, None]
    n2 /= np.linalg.norm(n2, axis=1)[:, None]
    cos_t = np.clip(np.einsum("ij,ij->i", n1, n2), -1.0, 1.0)
    sign = np.where(np.einsum("ij,ij->i", d - a, n1) <= 0.0, 1.0, -1.0)
    return sign * np.arccos(cos_t)


def bending_energy(x: np.ndarray, quads: np.ndarray, kb: float, theta0_rad) -> float:
    """Bending energy sum_j kb [1 - cos(theta_j - theta0_j)] (F-BJ Eq. 7).

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (nv, 3).
    quads : numpy.ndarray
        Quadruples (c, a, b, d), shape (n, 4).
    kb : float
        Bending constant (an energy, e.g. ``MembraneCoefficients.dihedral_K`` in pg um^2/us^2).
    theta0_rad : float or numpy.ndarray
        Spontaneous angle (rad), scalar or one per quadruple.

    Returns
    -------
    float
        The energy, in the units of ``kb``.
    """
    return float(np.sum(kb * (1.0 - np.cos(bending_angles(x, quads) - theta0_rad))))


def area_volume_energy(x: np.ndarray, tri: np.ndarray, c: MembraneCoefficients) -> dict:
    """The three constraint energies of one cell (F-BJ Eq. 5): global area, local area, volume.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions of the cell (um), shape (nv, 3).
    tri : numpy.ndarray
        Its outward-oriented triangles, shape (nt, 3), in the order of the triangle types of ``c``.
    c : MembraneCoefficients
        Coefficients of the cell (units micro).

    Returns
    -------
    dict
        ``"area_global"``: ka (A - A0)^2 / (2 A0); ``"area_local"``: sum_j kd (A_j - A_j0)^2 / (2 A_j0);
        ``"volume"``: kv (V - V0)^2 / (2 V0), with V about the vertex centroid; in pg um^2/us^2.
    """
    from rbcsed.components.mesh import enclosed_volume

    at = triangle_areas(x, tri)
    area = at.sum()
    vol = enclosed_volume(x - x.mean(axis=0), tri)
    return {
        "area_global": 0.5 * c.ka * (area - c.area0_um2) ** 2 / c.area0_um2,
        "area_local": float(np.sum(0.5 * c.kd * (at - c.local_area0_of_triangle()) ** 2 / c.local_area0_of_triangle())),
        "volume": 0.5 * c.kv * (vol - c.volume0_um3) ** 2 / c.volume0_um3,
    }


# --- topology of many cells -----------------------------------------------------------------------------------------
def cell_topology(mesh: CellMesh, coeffs: MembraneCoefficients, n_cells: int = 1, atom_offset: int = 0,
                  bond_type_offset: int = 0, angle_type_offset: int = 0, dihedral_type_offset: int = 0):
    """Bonds, triangles-as-angles and dihedrals of ``n_cells`` copies of ``mesh``.

    The atoms are numbered consecutively from ``atom_offset`` (0-based), cell after cell. Every copy uses the same
    per-edge bond types (stress-free rest lengths are per edge of the mesh).

    Parameters
    ----------
    mesh : CellMesh
        The cell mesh; each copy has ``mesh.nv`` atoms.
    coeffs : MembraneCoefficients
        Coefficients of ``mesh``: the types of its edges, triangles and quadruples.
    n_cells : int, default 1
        Number of copies.
    atom_offset : int, default 0
        0-based index of the first atom of the first cell.
    bond_type_offset : int, default 0
        Added to the 1-based bond types.
    angle_type_offset : int, default 0
        Added to the 1-based triangle (angle) types.
    dihedral_type_offset : int, default 0
        Added to the 1-based dihedral types.

    Returns
    -------
    tuple of Topology
        ``(bonds, angles, dihedrals)``, three :class:`Topology` objects (0-based atom indices, 1-based types).
    """
    edges, tri, quads = mesh.edges, mesh.triangles, mesh.dihedrals
    offs = atom_offset + mesh.nv * np.arange(n_cells)
    bonds = Topology((edges[None] + offs[:, None, None]).reshape(-1, 2),
                     np.tile(coeffs.bond_type_of_edge + bond_type_offset, n_cells))
    angles = Topology((tri[None] + offs[:, None, None]).reshape(-1, 3),
                      np.tile(coeffs.angle_type_of_triangle + angle_type_offset, n_cells))
    dihed = Topology((quads[None] + offs[:, None, None]).reshape(-1, 4),
                     np.tile(coeffs.dihedral_type_of_quad + dihedral_type_offset, n_cells))
    return bonds, angles, dihed


# --- timestep guard -------------------------------------------------------------------------------------------------
def membrane_stiffest_frequency_per_us(mesh: CellMesh, coeffs: MembraneCoefficients, vertex_mass_pg: float) -> float:
    """Upper bound of the highest angular frequency (1/us) of the membrane's linearised dynamics at rest.

    omega_max^2 = lambda_max(H) / m, with H the Hessian of U at the rest shape. lambda_max of a sum is at most the
    sum of the lambda_max, and each term is bounded by its largest Gershgorin row sum (3x3 blocks):
      springs:     2 sum_j k_ij per vertex, k = U''(l0) = ks [1/(2 (1-x0)^3) + 1] / lmax + m kp / l0^(m+1);
      bending:     kb g g^T per edge, |dtheta/dx| <= 1/h_c + 1/h_d (h = triangle heights over the shared edge):
                   2 kb sum_(edges at i) (1/h_c + 1/h_d)^2;
      local area:  (kd/Aj0) g g^T per triangle, |dA_j/dx_k| = |opposite edge| / 2:
                   sum_(triangles at i) (kd/Aj0) (l_opp,i / 2) (perimeter / 2);
      global area: (ka/A0) |dA/dx|^2 and volume (kv/V0) |dV/dx|^2 (rank-one terms, exact for the mesh).

    Parameters
    ----------
    mesh : CellMesh
        The rest mesh (um).
    coeffs : MembraneCoefficients
        Its coefficients (units micro).
    vertex_mass_pg : float
        Mass m of one membrane vertex (pg).

    Returns
    -------
    float
        The upper bound of omega_max (rad/us).
    """
    x, tri = mesh.vertices_um, mesh.triangles
    nv = mesh.nv
    # springs
    e = mesh.edges
    ks, lmax, kp, m = (coeffs.bond_coeffs[coeffs.bond_type_of_edge - 1, k] for k in range(4))
    l0 = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    xr = l0 / lmax
    k_spring = ks * (0.5 / (1 - xr) ** 3 + 1.0) / lmax + m * kp / l0 ** (m + 1)
    row = np.zeros(nv)
    np.add.at(row, e[:, 0], 2 * k_spring)
    np.add.at(row, e[:, 1], 2 * k_spring)
    # bending
    q = mesh.dihedrals
    c, a, b, d = (x[q[:, k]] for k in range(4))
    ab = np.linalg.norm(b - a, axis=1)
    h_c = np.linalg.norm(np.cross(b - a, c - a), axis=1) / ab
    h_d = np.linalg.norm(np.cross(b - a, d - a), axis=1) / ab
    bend = 2 * coeffs.dihedral_K * (1 / h_c + 1 / h_d) ** 2
    for k in range(4):
        np.add.at(row, q[:, k], bend)
    # local area
    per = np.zeros(len(tri))
    opp = np.zeros((len(tri), 3))
    for k in range(3):
        opp[:, k] = np.linalg.norm(x[tri[:, (k + 2) % 3]] - x[tri[:, (k + 1) % 3]], axis=1)
    per = opp.sum(axis=1)
    for k in range(3):
        np.add.at(row, tri[:, k], coeffs.kd / coeffs.local_area0_of_triangle() * 0.5 * opp[:, k] * 0.5 * per)
    # global area and volume gradients
    grad_a = np.zeros_like(x)
    grad_v = np.zeros_like(x)
    xc = x - x.mean(axis=0)
    n = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
    nhat = n / np.linalg.norm(n, axis=1)[:, None]
    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        np.add.at(grad_a, tri[:, k], 0.5 * np.cross(nhat, x[tri[:, k2]] - x[tri[:, k1]]))
        np.add.at(grad_v, tri[:, k], np.cross(xc[tri[:, k1]], xc[tri[:, k2]]) / 6.0)
    lam = row.max() + coeffs.ka / coeffs.area0_um2 * np.sum(grad_a**2) + coeffs.kv / coeffs.volume0_um3 * np.sum(
        grad_v**2)
    return float(np.sqrt(lam / vertex_mass_pg))


def membrane_timestep_guard_us(mesh: CellMesh, coeffs: MembraneCoefficients, vertex_mass_pg: float,
                               safety: float = 0.25) -> float:
    """Largest timestep (us) allowed for velocity-Verlet on the membrane: dt = safety * 2 / omega_max.

    Velocity Verlet is stable for omega dt < 2 (linear stability of the leapfrog map); ``safety`` = 0.25 keeps
    ~12 steps per period of the stiffest mode, so that the integration is also accurate. omega_max comes from
    :func:`membrane_stiffest_frequency_per_us` (an upper bound, so the guard is conservative). Large deformations
    stiffen WLC springs (x -> 1), which the safety factor covers up to moderate strain.

    Parameters
    ----------
    mesh : CellMesh
        The rest mesh (um).
    coeffs : MembraneCoefficients
        Its coefficients (units micro).
    vertex_mass_pg : float
        Mass of one membrane vertex (pg), > 0.
    safety : float, default 0.25
        Fraction of the stability limit 2 / omega_max, in (0, 1].

    Returns
    -------
    float
        The timestep guard (us).

    Raises
    ------
    ParameterError
        If ``vertex_mass_pg`` <= 0 or ``safety`` is not in (0, 1].
    """
    check_range("vertex_mass_pg", vertex_mass_pg, 0, None, low_inclusive=False, unit="pg")
    check_range("safety", safety, 0, 1, low_inclusive=False)
    return safety * 2.0 / membrane_stiffest_frequency_per_us(mesh, coeffs, vertex_mass_pg)


def check_timestep(dt_us: float, guard_us: float, factor: float = 1.0) -> float:
    """Check a timestep against the membrane guard.

    Raise :class:`ParameterError` if ``dt_us`` exceeds ``factor`` times the membrane guard.

    Parameters
    ----------
    dt_us : float
        The timestep (us).
    guard_us : float
        The membrane timestep guard (us), e.g. from :func:`membrane_timestep_guard_us`.
    factor : float, default 1.0
        Allowed multiple of the guard.

    Returns
    -------
    float
        ``dt_us``, unchanged.

    Raises
    ------
    ParameterError
        If ``dt_us`` is not > 0 (NaN included) or exceeds ``factor * guard_us``.
    """
    if not dt_us > 0 or dt_us > factor * guard_us:
        raise ParameterError("dt_us", dt_us, f"must be > 0 and <= {factor * guard_us:.4g} us (membrane timestep "
                             "guard from its stiffest mode and the vertex mass)")
    return dt_us


# --- the LAMMPS block -----------------------------------------------------------------------------------------------
def membrane_block(coeffs: MembraneCoefficients, *, group: str = "membrane", fix_id: str = "rbc_av",
                   plugin: str | None = None, maxdrift: float = 0.2, bond_type_offset: int = 0,
                   local_area_file: str | None = None, dihedral_type_offset: int = 0, seed: int = 12345) -> str:
    """LAMMPS lines of the membrane component (``lammps_inputs/blocks/membrane.lmp.j2``) for cells of one mesh.

    To be rendered after ``read_data`` (the data file has no coefficient sections); the scene keeps its own pair
    styles and integrators. Viscous bonds are switched on when the moduli carry a membrane viscosity
    (``coeffs.gamma_t > 0``; needs ``comm_modify vel yes``). With per-triangle rest areas (stress-free mode) the
    fix reads them from ``local_area_file`` (write it with ``coeffs.write_local_area_file``); angle types are the
    triangle types 1..n of ``cell_topology`` (no offset), and every angle of the scene must be a triangle.

    Parameters
    ----------
    coeffs : MembraneCoefficients
        Coefficients of the cells' mesh (units micro).
    group : str, default "membrane"
        LAMMPS group of the membrane vertices (the atoms of ``fix rbc/areavolume``).
    fix_id : str, default "rbc_av"
        ID of the ``fix rbc/areavolume``.
    plugin : str, optional
        Path of the compiled plugin to ``plugin load``; default :func:`rbcsed.lammps.env.plugin_path`.
    maxdrift : float, default 0.2
        The fix's ``maxdrift``: the run stops with an error when a cell's |A/A0 - 1| or |V/V0 - 1| exceeds it.
    bond_type_offset : int, default 0
        Added to the 1-based bond types of the ``bond_coeff`` lines.
    local_area_file : str, optional
        The per-triangle rest-area file; required when ``coeffs`` has more than one triangle type.
    dihedral_type_offset : int, default 0
        Added to the 1-based dihedral types of the ``dihedral_coeff`` lines.
    seed : int, default 12345
        Random seed of the viscous bonds' noise (used only with ``coeffs.gamma_t > 0``).

    Returns
    -------
    str
        The rendered LAMMPS lines.

    Raises
    ------
    ValueError
        If ``coeffs`` has per-triangle rest areas and no ``local_area_file`` is given.
    """
    per_triangle = len(coeffs.local_area0_um2) > 1
    if per_triangle and not local_area_file:
        raise ValueError("stress-free local areas need local_area_file (coeffs.write_local_area_file(path))")
    from rbcsed.lammps.env import plugin_path
    from rbcsed.lammps.render import render

    return render(
        "blocks/membrane.lmp.j2",
        plugin=str(plugin or plugin_path()),
        group=group,
        fix_id=fix_id,
        bond_coeff_lines=coeffs.bond_coeff_lines(bond_type_offset),
        visc=coeffs.gamma_t > 0,
        gamma_t=coeffs.gamma_t,
        gamma_c=coeffs.gamma_c,
        kbt=coeffs.kbt,
        seed=seed,
        local_area_file=local_area_file if per_triangle else None,
        dihedral_coeff_lines=coeffs.dihedral_coeff_lines(dihedral_type_offset),
        A0=coeffs.area0_um2,
        V0=coeffs.volume0_um3,
        ka=coeffs.ka,
        kd=coeffs.kd,
        kv=coeffs.kv,
        local_area=float(coeffs.local_area0_um2[0]),
        maxdrift=maxdrift,
    )
