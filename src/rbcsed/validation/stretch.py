"""Single-cell runs: the optical-tweezers stretching validation (Mills et al. 2004; Fedosov et al. 2010).

Protocol (Fedosov, Caswell, Karniadakis 2010, Biophys. J. 98:2215, "Mechanical properties"; after Mills, Qie,
Dao, Lim, Suresh 2004, Mech. Chem. Biosyst. 1:169): the cell lies in the x-y plane (disc axis z). A total force
+F is spread over the eps Nv vertices of largest x and -F over the eps Nv vertices of smallest x, eps = 0.02
(a contact patch of ~2 um diameter, as the silica beads of Mills). At mechanical equilibrium (energy minimum
of membrane energy minus the work of the forces) the axial diameter is D_A = max x - min x and the transverse
diameter D_T = 2 max_i sqrt((y_i - y_c)^2 + (z_i - z_c)^2), the largest extent perpendicular to the force.
Mills et al. read both diameters off the top-view image of the cell lying in the focal plane, i.e. the extents of
the projection on the disc plane; :func:`projected_extents_um` gives those (and the thickness) for comparison.

Two published variants of the protocol are options of :func:`stretch_curve` (defaults: Fedosov's):

- ``contact_diameter_um``: the force acts on the vertices within d_c/2 of the two rim points on the force axis,
  the contact disc of a bead of contact diameter d_c (Dao, Lim, Suresh 2003, J. Mech. Phys. Solids 51:2259 and
  Mills 2004: d_c = 2 um), instead of the eps Nv vertices of largest/smallest x;
- ``stress_free_reduced_volume``: the springs and local areas take their rest lengths and areas from an oblate
  spheroid of the cell's area and this reduced volume (the stress-free shape of Lim, Wortis, Mukhopadhyay 2008,
  Soft Matter 4:83 (v ~ 0.9-1); inferred from stretching data by Amoudruz, Economides, Arampatzis, Koumoutsakos
  2023, arXiv:2303.03404) instead of the biconcave mesh itself; area and volume targets stay the biconcave ones.

This module also writes the generic single-cell scene (data file + input from ``lammps_inputs/cell.lmp.j2``) used
by the verification tests and benchmarks.
"""

from __future__ import annotations

import csv
import math
import re
import tempfile
import time
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from rbcsed.components.membrane import (  # noqa: F401  (PUBLISHED_MODULI, published_moduli: re-exported)
    PUBLISHED_MODULI,
    MembraneCoefficients,
    MembraneModuli,
    cell_topology,
    membrane_block,
    membrane_coefficients,
    membrane_timestep_guard_us,
    published_moduli,
)
from rbcsed.components.mesh import CellMesh, biconcave_mesh, enclosed_volume, surface_area
from rbcsed.core import units
from rbcsed.core.constants import (
    EVANS_FUNG_R0_UM,
    SINGLE_CELL_BOX_HALF_UM,
    SINGLE_CELL_DT_US,
    SINGLE_CELL_VERTEX_MASS_PG,
)
from rbcsed.core.errors import ParameterError, SimulationFailed, check_range
from rbcsed.lammps.datafile import LammpsData
from rbcsed.lammps.render import render
from rbcsed.lammps.run import run_lammps

PATCH_FRACTION = 0.02
"""eps of Fedosov 2010: the fraction of vertices that carry the force at each end."""
FORCE_MAX_PN = 400.0
MIN_FORCE_TOL_PN = 1e-4
"""Equilibrium criterion of the stretching minimisation: two-norm of the residual force vector (all 3 Nv
components, rigid patches counted through their averaged force) below 1e-4 pN, 2e-6 of a 50 pN pull. Looser
stopping is not harmless: at Nv = 2000, 50 pN, 2e4 CG iterations left |F| = 0.26 pN and D_T 4.9 % too wide
(6.009 vs 5.730 um; docs/membrane.md, "Published protocol variants")."""


# ----------------------------------------------------------------------------------------------- single-cell scene
def write_cell_input(workdir, mesh: CellMesh, coeffs: MembraneCoefficients, *, body: str, positions=None,
                     vertex_mass_pg: float, dt_us: float, box_half_um: float, maxdrift: float = 0.2,
                     thermo_every: int = 100, template: str = "cell.lmp.j2", **template_params) -> Path:
    """Write ``cell.data`` and ``in.cell`` for one cell (mesh vertices or ``positions``) into ``workdir``.

    ``body`` holds the run lines (fixes, ``run``/``minimize``); returns the input path. The per-triangle rest areas
    go to ``local_areas.txt`` beside them; the box is the cube [-box_half_um, box_half_um]^3, periodic.

    Parameters
    ----------
    workdir : str or pathlib.Path
        Folder of the run (created if missing).
    mesh : CellMesh
        The cell's mesh (topology, and positions unless ``positions`` is given).
    coeffs : MembraneCoefficients
        Membrane coefficients of the cell (bonds, angles, dihedrals, local areas).
    body : str
        LAMMPS commands of the run, inserted into the template.
    positions : array_like or None, optional
        Vertex positions, shape (Nv, 3), um; default None: ``mesh.vertices_um``.
    vertex_mass_pg : float
        Mass of a vertex, pg (the single-cell runs': ``rbcsed.core.constants.SINGLE_CELL_VERTEX_MASS_PG``, 0.2 pg).
    dt_us : float
        Timestep, us (``rbcsed.core.constants.SINGLE_CELL_DT_US``, 0.01 us, or a membrane guard).
    box_half_um : float
        Half edge of the cubic box, um (``rbcsed.core.constants.SINGLE_CELL_BOX_HALF_UM``, 12 um).
    maxdrift : float, optional
        ``maxdrift`` of the membrane's ``fix rbc/areavolume``: the largest relative deviation of a cell's area or
        volume from its target before the run stops as blown up; default 0.2.
    thermo_every : int, optional
        Steps between thermo lines; default 100.
    template : str, optional
        Template in ``lammps_inputs/``; default ``cell.lmp.j2``.
    **template_params
        Further template variables.

    Returns
    -------
    pathlib.Path
        The input file ``workdir/in.cell``.

    Raises
    ------
    jinja2.TemplateNotFound
        No template ``template`` in ``lammps_inputs/``.
    jinja2.UndefinedError
        The template uses a variable that is not given.
    """
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    x = mesh.vertices_um if positions is None else np.asarray(positions, float)
    bonds, angles, dihedrals = cell_topology(mesh, coeffs)
    LammpsData(
        box=np.array([[-box_half_um, box_half_um]] * 3), positions=x, types=1, masses=[vertex_mass_pg],
        molecule_ids=1, image=np.zeros((len(x), 3), dtype=int), bonds=bonds, angles=angles, dihedrals=dihedrals,
    ).write(workdir / "cell.data")
    coeffs.write_local_area_file(workdir / "local_areas.txt")
    text = render(
        template, boundary="p p p", data_file="cell.data",
        membrane=membrane_block(coeffs, maxdrift=maxdrift, local_area_file="local_areas.txt"),
        pair_cutoff=1.0, comm_cutoff=coeffs.min_comm_cutoff_um, skin=0.3, dt=dt_us, thermo_every=thermo_every,
        body=body, **template_params,
    )
    path = workdir / "in.cell"
    path.write_text(text)
    return path


# ----------------------------------------------------------------------------------------------- the stretching test
def end_patches(x: np.ndarray, fraction: float = PATCH_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """0-based indices of the ceil(fraction Nv) vertices of smallest and of largest x (Fedosov 2010).

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (Nv, 3), um.
    fraction : float, optional
        Fedosov's eps, the fraction of vertices in each patch; default :data:`PATCH_FRACTION` (0.02). At least one
        vertex per patch.

    Returns
    -------
    left, right : numpy.ndarray
        Indices of the patch at smallest x and of the patch at largest x.
    """
    n = max(1, int(math.ceil(fraction * len(x))))
    order = np.argsort(x[:, 0], kind="stable")
    return order[:n], order[-n:]


def contact_patches(x: np.ndarray, contact_diameter_um: float) -> tuple[np.ndarray, np.ndarray]:
    """0-based indices of the vertices within d_c/2 of the rim points (min x, 0, 0) and (max x, 0, 0).

    Centred cell, disc in the x-y plane: the contact discs of two beads of contact diameter d_c (Dao et al. 2003,
    Mills et al. 2004: d_c = 2 um). A contact disc smaller than the mesh spacing holds the nearest vertex.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (Nv, 3), um.
    contact_diameter_um : float
        Contact diameter d_c, um, in (0, 4].

    Returns
    -------
    left, right : numpy.ndarray
        Indices of the contact disc at smallest x and of the one at largest x.

    Raises
    ------
    ParameterError
        ``contact_diameter_um`` is not in (0, 4] um.
    """
    d = check_range("contact_diameter_um", contact_diameter_um, 0.0, 4.0, low_inclusive=False, unit="um")
    xc = x - x.mean(axis=0)
    ends = []
    for k in (np.argmin(xc[:, 0]), np.argmax(xc[:, 0])):
        tip = np.array([xc[k, 0], 0.0, 0.0])
        idx = np.flatnonzero(np.linalg.norm(xc - tip, axis=1) <= 0.5 * d)
        if len(idx) == 0:  # a contact disc smaller than the mesh spacing: the nearest vertex
            idx = np.array([int(np.argmin(np.linalg.norm(xc - tip, axis=1)))])
        ends.append(idx)
    return ends[0], ends[1]


def oblate_reference_um(mesh: CellMesh, reduced_volume: float) -> np.ndarray:
    """Vertices of an oblate spheroid with the connectivity and area of ``mesh`` and a given reduced volume.

    Semi-axes a, a, q a (axis z), the same area as ``mesh`` and reduced volume v = V / (4 pi R_A^3 / 3),
    R_A = sqrt(A / (4 pi)): vertex i sits at the spheroid point of its unit-sphere parameter p_i
    (``mesh.sphere_points``), (a p_x, a p_y, q a p_z). q is found by bisection on the polyhedral v(q) (increasing in
    q, v(1) = sphere). A stress-free reference for the springs (Lim, Wortis, Mukhopadhyay 2008, Soft Matter 4:83;
    Amoudruz et al. 2023, arXiv:2303.03404).

    Parameters
    ----------
    mesh : CellMesh
        A mesh from :func:`rbcsed.components.mesh.biconcave_mesh` (with ``sphere_points``).
    reduced_volume : float
        Target reduced volume v, between v(q = 0.05) and 1 (the sphere).

    Returns
    -------
    numpy.ndarray
        Vertex positions of the spheroid, shape (Nv, 3), um.

    Raises
    ------
    ParameterError
        ``mesh`` has no ``sphere_points``, or ``reduced_volume`` is outside [v(0.05), v(1)] (as
        ``stress_free_reduced_volume``).
    """
    if mesh.sphere_points is None:
        raise ParameterError("mesh", "without sphere_points", "an oblate reference needs biconcave_mesh() output")
    p, tri = mesh.sphere_points, mesh.triangles

    def shape(q):
        return p * np.array([1.0, 1.0, q])

    def v_of(q):
        x = shape(q)
        area = surface_area(x, tri)
        return enclosed_volume(x, tri) / (4.0 / 3.0 * math.pi * (area / (4.0 * math.pi)) ** 1.5)

    v_min = v_of(0.05)
    v = check_range("stress_free_reduced_volume", reduced_volume, v_min, v_of(1.0), unit="")
    lo, hi = 0.05, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if v_of(mid) < v else (lo, mid)
    x = shape(0.5 * (lo + hi))
    return x * math.sqrt(mesh.area_um2 / surface_area(x, tri))


def stretch_coefficients(mesh: CellMesh, moduli: MembraneModuli | None = None,
                         stress_free_reduced_volume: float | None = None) -> MembraneCoefficients:
    """Membrane coefficients of the stretched cell.

    Those of ``mesh`` (stress-free biconcave springs), or with ``stress_free_reduced_volume`` the spring rest lengths
    l0_i (with lmax_i = l0_i / x0 and kp_i) and triangle rest areas Aj0 of :func:`oblate_reference_um`; bending, the
    global area A0 and the volume V0 stay those of ``mesh``.

    Parameters
    ----------
    mesh : CellMesh
        The cell's mesh.
    moduli : MembraneModuli or None, optional
        Membrane moduli; default None: ``MembraneModuli()``.
    stress_free_reduced_volume : float or None, optional
        Reduced volume of the oblate stress-free reference; default None: the biconcave mesh itself.

    Returns
    -------
    MembraneCoefficients
        The coefficients.

    Raises
    ------
    ParameterError
        ``stress_free_reduced_volume`` is given with ``moduli.stress_free`` false, or is out of range
        (:func:`oblate_reference_um`).
    """
    moduli = moduli or MembraneModuli()
    coeffs = membrane_coefficients(mesh, moduli)
    if stress_free_reduced_volume is None:
        return coeffs
    if not moduli.stress_free:
        raise ParameterError("stress_free", moduli.stress_free,
                             "an oblate stress-free reference needs stress_free=True")
    ref = CellMesh(vertices_um=oblate_reference_um(mesh, stress_free_reduced_volume), triangles=mesh.triangles,
                   sphere_points=mesh.sphere_points)
    ref_coeffs = membrane_coefficients(ref, moduli)
    coeffs.bond_coeffs = ref_coeffs.bond_coeffs
    coeffs.local_area0_um2 = ref_coeffs.local_area0_um2
    return coeffs


def projected_extents_um(x: np.ndarray) -> tuple[float, float, float]:
    """Extents of the cell along x (force), y and z (disc axis).

    What a top view of the disc shows (Mills et al. 2004 measured D_A and D_T on such images) is (x extent,
    y extent); z extent is the thickness.

    Parameters
    ----------
    x : array_like
        Vertex positions, shape (Nv, 3), um.

    Returns
    -------
    tuple of (float, float, float)
        Extents along x, y and z, um.
    """
    e = np.ptp(np.asarray(x, float), axis=0)
    return float(e[0]), float(e[1]), float(e[2])


def diameters_um(x: np.ndarray) -> tuple[float, float]:
    """(D_axial, D_transverse): the cell's diameters along and across the force (Fedosov 2010).

    Extent along x, and twice the largest distance from the x axis through the centre of mass.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (Nv, 3), um.

    Returns
    -------
    tuple of (float, float)
        D_A and D_T, um.
    """
    c = x.mean(axis=0)
    d_axial = float(x[:, 0].max() - x[:, 0].min())
    d_trans = float(2.0 * np.sqrt((x[:, 1] - c[1]) ** 2 + (x[:, 2] - c[2]) ** 2).max())
    return d_axial, d_trans


@dataclass
class StretchPoint:
    force_pN: float
    d_axial_um: float
    d_transverse_um: float
    area_rel_dev: float
    volume_rel_dev: float
    d_transverse_projected_um: float  # extent along y: the top-view width (projected_extents_um)
    thickness_um: float  # extent along z
    min_stop: str  # LAMMPS's stopping criterion of the last minimisation stage
    min_iterations: int  # FIRE + CG iterations
    force_norm_pN: float  # two-norm of the residual force vector at the end
    force_tol_pN: float

    @property
    def converged(self) -> bool:
        """True if the residual force two-norm is below the tolerance the point was computed with."""
        return bool(self.force_norm_pN < self.force_tol_pN)

    def to_json(self) -> dict:
        """The result as a dict ready for :func:`json.dump` (the one serialiser name of the package).

        Returns
        -------
        dict
        """
        return {"force_pN": self.force_pN, "d_axial_um": self.d_axial_um, "d_transverse_um": self.d_transverse_um}


def _stretch_body(left, right, force_pN, minimize_iters, rigid_patches, force_tol_pN):
    f_left = force_pN * units.PN_TO_MICRO_FORCE / len(left)  # total force F on each patch, shared equally
    f_right = force_pN * units.PN_TO_MICRO_FORCE / len(right)
    ids_l = " ".join(str(i + 1) for i in left)
    ids_r = " ".join(str(i + 1) for i in right)
    rigid = ("fix bead_l left aveforce 0.0 0.0 0.0\nfix bead_r right aveforce 0.0 0.0 0.0\n"
             if rigid_patches else "")
    ftol = force_tol_pN * units.PN_TO_MICRO_FORCE
    # etol = 0: each stage stops only when |F| (two-norm) < ftol or on its iteration limit. FIRE (Bitzek et al.
    # 2006; Guenole et al. 2020) first: at Nv = 2000 it converges in ~8e3 iterations where CG has not in 2e4.
    # Then CG from FIRE's end point: at Nv = 100 with point-like patches (50 pN on each of 2 vertices) FIRE stalls
    # near |F| ~ 1e-3 pN and CG converges (~1e4 iterations); when FIRE has converged CG stops after 1 iteration.
    # FIRE's step starts at the input timestep (SINGLE_CELL_DT_US: 0.01 us) and grows to at most 10x it (LAMMPS
    # default tmax); both stages use LAMMPS's default max displacement per iteration, dmax = 0.1 um.
    return f"""group left id {ids_l}
group right id {ids_r}
fix pull_l left addforce {-f_left!r} 0.0 0.0
fix pull_r right addforce {f_right!r} 0.0 0.0
fix_modify pull_l energy yes
fix_modify pull_r energy yes
{rigid}min_style fire
minimize 0.0 {ftol!r} {minimize_iters} {10 * minimize_iters}
min_style cg
min_modify line quadratic
minimize 0.0 {ftol!r} {minimize_iters} {10 * minimize_iters}
write_dump all custom final.dump id x y z modify sort id format float %.12g
"""


def minimization_stats(log_text: str) -> dict:
    """The "Minimization stats" blocks of a LAMMPS log.

    ``stop`` (stopping criterion of the last one), ``iterations`` and ``force_evaluations`` (summed over all), and
    the last one's final force two-norm and largest component, converted to pN (``force_norm_pN``,
    ``force_max_pN``).

    Parameters
    ----------
    log_text : str
        Text of the LAMMPS log.

    Returns
    -------
    dict
        ``stop`` (str), ``iterations`` (int), ``force_evaluations`` (int), ``force_norm_pN``, ``force_max_pN``
        (float, pN).

    Raises
    ------
    SimulationFailed
        Cause ``no_minimization``: the log has no "Minimization stats" block, or an incomplete one.
    """
    blocks = log_text.split("Minimization stats:")[1:]
    if not blocks:
        raise SimulationFailed("no_minimization", "the LAMMPS log has no 'Minimization stats' block")
    iterations = evaluations = 0
    for block in blocks:
        stop = re.search(r"Stopping criterion = (.+)", block)
        norm = re.search(r"Force two-norm initial, final = (\S+) (\S+)", block)
        fmax = re.search(r"Force max component initial, final = (\S+) (\S+)", block)
        its = re.search(r"Iterations, force evaluations = (\d+) (\d+)", block)
        if not (stop and norm and fmax and its):
            raise SimulationFailed("no_minimization", "incomplete 'Minimization stats' block in the LAMMPS log")
        iterations += int(its.group(1))
        evaluations += int(its.group(2))
    return {"stop": stop.group(1).strip(), "iterations": iterations, "force_evaluations": evaluations,
            "force_norm_pN": float(norm.group(2)) / units.PN_TO_MICRO_FORCE,
            "force_max_pN": float(fmax.group(2)) / units.PN_TO_MICRO_FORCE}


def read_dump_positions(path: Path, n: int) -> np.ndarray:
    """Positions of a ``dump custom id x y z`` snapshot sorted by id.

    Parameters
    ----------
    path : pathlib.Path
        The dump file (one snapshot).
    n : int
        Number of atoms.

    Returns
    -------
    numpy.ndarray
        Positions, shape (n, 3), in the dump's length unit (um).

    Raises
    ------
    ValueError
        The file has no ``ITEM: ATOMS id x y z`` line.
    """
    lines = Path(path).read_text().splitlines()
    i = lines.index("ITEM: ATOMS id x y z")
    data = np.loadtxt(lines[i + 1 : i + 1 + n])
    return data[np.argsort(data[:, 0])][:, 1:4]


def stretch_curve(forces_pN, *, nv: int = 500, moduli: MembraneModuli | None = None, mesh: CellMesh | None = None,
                  workdir=None, np_ranks: int = 1, minimize_iters: int = 20000, timeout_s: float = 1800.0,
                  patch_fraction: float = PATCH_FRACTION, rigid_patches: bool = False,
                  contact_diameter_um: float | None = None, stress_free_reduced_volume: float | None = None,
                  force_tol_pN: float, require_converged: bool = True) -> dict:
    """Equilibrium diameters of the stretched cell at each force; returns ``{"points": [...], "wall_s": ...}``.

    Each force is an independent energy minimisation from the rest shape, with the pulling forces' potential
    energy included (``fix addforce`` + ``fix_modify energy yes``): FIRE (Bitzek, Koskinen, Gaehler, Moseler,
    Gumbsch 2006, Phys. Rev. Lett. 97:170201; LAMMPS's FIRE 2.0, Guenole et al. 2020, Comput. Mater. Sci.
    175:109584), then conjugate gradients from its end point, each stage until the residual force two-norm is
    below ``force_tol_pN`` or for at most ``minimize_iters`` iterations. Each point records the last stopping
    criterion, the iterations and the residual norm (:attr:`StretchPoint.converged`); with ``require_converged``
    a point left above the tolerance raises :class:`rbcsed.core.errors.SimulationFailed` (cause ``not_converged``).
    Conjugate gradients alone with 2e4 iterations, used before, stopped on the iteration limit at Nv = 2000 with
    D_T 4.9 % off at 50 pN (docs/membrane.md). ``patch_fraction`` is Fedosov's eps; ``rigid_patches`` makes each
    patch move as one body (``fix aveforce``), like a bead (not Fedosov's protocol): at a given force D_T is
    unchanged and D_A 8-10 % shorter, so at a given D_A the cell is 7-9 % narrower (docs/membrane.md, "What is
    established about the D_T gap"). ``contact_diameter_um`` replaces the eps patches by bead contact discs
    (:func:`contact_patches`); ``stress_free_reduced_volume`` takes the springs' rest state from an oblate spheroid
    (:func:`stretch_coefficients`).

    Parameters
    ----------
    forces_pN : iterable of float
        Total stretching forces F, pN, each in [0, 400] (:data:`FORCE_MAX_PN`); at least one.
    nv : int, optional
        Vertices of the biconcave mesh built when ``mesh`` is None; default 500.
    moduli : MembraneModuli or None, optional
        Membrane moduli; default None: ``MembraneModuli()``.
    mesh : CellMesh or None, optional
        The cell's mesh; default None: ``biconcave_mesh(nv)``.
    workdir : str or pathlib.Path or None, optional
        Folder of the runs (one sub-folder ``F<force>pN`` per force); default None: a new temporary folder.
    np_ranks : int, optional
        MPI ranks of each LAMMPS run; default 1.
    minimize_iters : int, optional
        Iteration limit of each minimisation stage (integer >= 1); default 20000.
    timeout_s : float, optional
        Wall-time limit of each LAMMPS run, s; default 1800 s.
    patch_fraction : float, optional
        Fedosov's eps, in (0, 0.25]; default :data:`PATCH_FRACTION` (0.02).
    rigid_patches : bool, optional
        Move each patch as one body; default False.
    contact_diameter_um : float or None, optional
        Bead contact diameter, um; default None: the eps patches.
    stress_free_reduced_volume : float or None, optional
        Reduced volume of the oblate stress-free reference; default None: the biconcave mesh.
    force_tol_pN : float
        Residual force two-norm of convergence, pN, in (0, 1] (the validation's :data:`MIN_FORCE_TOL_PN`,
        1e-4 pN).
    require_converged : bool, optional
        Raise for a point left above ``force_tol_pN``; default True.

    Returns
    -------
    dict
        ``nv`` (vertex count), ``points`` (list of :class:`StretchPoint`, one per force), ``wall_s`` (wall time, s)
        and ``workdir`` (str).

    Raises
    ------
    ParameterError
        A force, ``patch_fraction``, ``force_tol_pN``, ``minimize_iters``, ``contact_diameter_um`` or the stress-free
        reference is out of range, or no force is given.
    SimulationFailed
        LAMMPS failed, its log has no minimisation statistics, or (with ``require_converged``) a minimisation did
        not converge (cause ``not_converged``).
    subprocess.TimeoutExpired
        A LAMMPS run exceeded ``timeout_s``.
    """
    forces = [check_range("force_pN", f, 0.0, FORCE_MAX_PN, unit="pN") for f in forces_pN]
    if not forces:
        raise ParameterError("forces", forces_pN, "give at least one force")
    mesh = mesh or biconcave_mesh(nv, radius_um=EVANS_FUNG_R0_UM)
    coeffs = stretch_coefficients(mesh, moduli, stress_free_reduced_volume)
    check_range("patch_fraction", patch_fraction, 0.0, 0.25, low_inclusive=False)
    check_range("force_tol_pN", force_tol_pN, 0.0, 1.0, low_inclusive=False, unit="pN")
    if int(minimize_iters) != minimize_iters or minimize_iters < 1:
        raise ParameterError("minimize_iters", minimize_iters, "must be an integer >= 1")
    if contact_diameter_um is None:
        left, right = end_patches(mesh.vertices_um, patch_fraction)
    else:
        left, right = contact_patches(mesh.vertices_um, contact_diameter_um)
    root = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix="rbcsed-stretch-"))
    points = []
    t0 = time.perf_counter()
    for f in forces:
        wd = root / f"F{f:g}pN"
        body = _stretch_body(left, right, f, int(minimize_iters), rigid_patches, force_tol_pN)
        inp = write_cell_input(wd, mesh, coeffs, body=body, vertex_mass_pg=SINGLE_CELL_VERTEX_MASS_PG,
                               dt_us=SINGLE_CELL_DT_US, box_half_um=SINGLE_CELL_BOX_HALF_UM, maxdrift=0.5,
                               thermo_every=1000)
        stats = minimization_stats(run_lammps(inp, wd, np=np_ranks, timeout_s=timeout_s).log_text())
        if require_converged and not stats["force_norm_pN"] < force_tol_pN:
            raise SimulationFailed("not_converged", f"stretching minimisation at {f:g} pN, Nv = {mesh.nv} stopped on "
                                   f"'{stats['stop']}' after {stats['iterations']} iterations with residual force "
                                   f"|F| = {stats['force_norm_pN']:.3g} pN > force_tol_pN = {force_tol_pN:g}; "
                                   f"raise minimize_iters (now {minimize_iters}) ({wd / 'log.lammps'})")
        x = read_dump_positions(wd / "final.dump", mesh.nv)
        da, dt_ = diameters_um(x)
        _, width, thick = projected_extents_um(x)
        points.append(StretchPoint(f, da, dt_, surface_area(x, mesh.triangles) / coeffs.area0_um2 - 1.0,
                                   enclosed_volume(x - x.mean(0), mesh.triangles) / coeffs.volume0_um3 - 1.0,
                                   width, thick, stats["stop"], stats["iterations"], stats["force_norm_pN"],
                                   force_tol_pN))
    return {"nv": mesh.nv, "points": points, "wall_s": time.perf_counter() - t0, "workdir": str(root)}


# ----------------------------------------------------------------------------------------------- Mills 2004 data
def mills_2004() -> dict:
    """Mills et al. 2004 (Mech. Chem. Biosyst. 1:169, Fig. 8) mean diameters vs force, packaged in rbcsed/data."""
    text = (files("rbcsed") / "data" / "mills_2004_stretching.csv").read_text()
    rows = [r for r in csv.reader(ln for ln in text.splitlines() if ln and not ln.startswith("#"))]
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return {name: body[:, k] for k, name in enumerate(header)}


def mills_interpolated(force_pN: float) -> tuple[float, float]:
    """Mills (axial, transverse) diameters at ``force_pN``.

    Linear interpolation of the Mills et al. 2004 mean curves, linear extrapolation of the last segment above
    193.1 pN.

    Parameters
    ----------
    force_pN : float
        Total stretching force, pN.

    Returns
    -------
    tuple of (float, float)
        D_A and D_T of Mills et al. 2004, um.
    """
    m = mills_2004()
    f, da, dt = m["force_pN"], m["d_axial_um"], m["d_transverse_um"]

    def lin(y):
        if force_pN <= f[-1]:
            return float(np.interp(force_pN, f, y))
        return float(y[-1] + (y[-1] - y[-2]) / (f[-1] - f[-2]) * (force_pN - f[-1]))

    return lin(da), lin(dt)


def relative_errors(points) -> list[dict]:
    """Relative deviation of each simulated diameter from Mills 2004 at the same force.

    Parameters
    ----------
    points : iterable of StretchPoint
        Simulated points (:func:`stretch_curve`).

    Returns
    -------
    list of dict
        ``force_pN``, ``err_axial`` and ``err_transverse`` (D_sim / D_Mills - 1) per point.
    """
    out = []
    for p in points:
        ma, mt = mills_interpolated(p.force_pN)
        out.append({"force_pN": p.force_pN, "err_axial": p.d_axial_um / ma - 1.0,
                    "err_transverse": p.d_transverse_um / mt - 1.0})
    return out


def stretch_guard_dt(mesh: CellMesh, moduli: MembraneModuli, vertex_mass_pg: float):
    """Membrane timestep guard (us) of a single cell with these moduli (see rbcsed.components.membrane).

    Parameters
    ----------
    mesh : CellMesh
        The cell's mesh.
    moduli : MembraneModuli
        Membrane moduli.
    vertex_mass_pg : float
        Mass of a vertex, pg (the single-cell runs': ``rbcsed.core.constants.SINGLE_CELL_VERTEX_MASS_PG``).

    Returns
    -------
    float
        Largest stable velocity-Verlet timestep, us (:func:`rbcsed.components.membrane.membrane_timestep_guard_us`).
    """
    return membrane_timestep_guard_us(mesh, membrane_coefficients(mesh, moduli), vertex_mass_pg)


def shape_rmsd_um(x: np.ndarray, ref: np.ndarray) -> float:
    """RMS distance (um) between ``x`` and ``ref`` after removing translation and rotation.

    The change of shape of a cell. The optimal rotation is Kabsch's (Kabsch 1976, Acta Cryst. A32:922), without
    reflection.

    Parameters
    ----------
    x : numpy.ndarray
        Vertex positions, shape (Nv, 3), um.
    ref : numpy.ndarray
        Reference positions of the same vertices, shape (Nv, 3), um.

    Returns
    -------
    float
        RMSD, um.
    """
    a = x - x.mean(axis=0)
    b = ref - ref.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    return float(np.sqrt(np.mean(np.sum((a @ rot - b) ** 2, axis=1))))
