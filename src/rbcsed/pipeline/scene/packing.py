"""Pack N rest-shape RBCs into a periodic cube at hematocrit phi (0.05-0.55) without overlaps, deterministically.

Method (random sequential addition, then compression, the rigid-body version of "shrink, place, grow"):

1. N = round(phi L^3 / V_cell) cells; the box edge is set to L = (N V_cell / phi)^(1/3) so that phi is exact.
2. The cells are placed at random positions and uniformly random orientations in a box L0 >= L large enough that
   their bounding spheres (radius R_b = max |vertex| + sigma/2) fill <= 20 % of it: random sequential addition of
   non-overlapping spheres, which cannot fail at that density (Widom 1966, RSA jams at 38 %).
3. If L0 > L, a preparatory LAMMPS run compresses the box affinely (``fix deform ... remap x``) while the cells,
   held rigid at their rest shape (``fix rigid molecule`` with its Langevin thermostat; ``fix rigid/small`` with
   ``langevin`` was measured not to be reproducible run to run), repel each other by a WCA potential of diameter
   sigma between vertices of different cells. Shrinking the box by L0/L is the same as growing the cells from L/L0
   of their size to full size in a box of edge L. Rigid cells jam near phi ~ 0.5 / (1 + A sigma / 2V)
   (:func:`rigid_phi_max`); up to there the rigid run goes all the way, beyond it a second run with deformable
   membranes (the membrane model of :mod:`rbcsed.components.membrane`, implicit solvent) compresses the rest of the
   way.
4. The result is checked: the minimum vertex-vertex distance between different cells (the membrane-membrane
   distance, recorded) must be >= sigma/2, and no vertex may lie inside another cell (winding number,
   :func:`rbcsed.core.geometry.inside_closed_surface`). The achieved phi is the sum of the cells' enclosed volumes
   over L^3.

Everything is a function of (spec, seed): numpy's PCG64 for placement and the seed of the Langevin thermostat.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from rbcsed.components.mesh import CellMesh
from rbcsed.core.errors import ParameterError, SimulationFailed
from rbcsed.core.geometry import PeriodicBox, image_flags, inside_closed_surface, minimum_image, unwrap
from rbcsed.pipeline.scene import layout
from rbcsed.pipeline.scene.spec import box_edge_for, cell_count

CONTACT_EPSILON_KBT = 50.0
"""WCA strength between cells in the deformable compression (the scenes' value, rbcsed.pipeline.scene.compose)."""

RSA_SPHERE_FRACTION = 0.20
"""Bounding-sphere volume fraction of the initial dilute placement."""


@dataclass
class Packing:
    """Cells in a periodic cube: unwrapped vertex positions (cell-major), their cell ids and the packing record."""

    positions_um: np.ndarray
    """(N * Nv, 3), unwrapped (each cell is contiguous in space; wrap with :meth:`wrapped`)."""
    n_cells: int
    box_edge_um: float
    template: CellMesh
    record: dict = field(default_factory=dict)

    @property
    def box(self) -> PeriodicBox:
        """The periodic cube of edge ``box_edge_um``."""
        return PeriodicBox.cube(self.box_edge_um)

    @property
    def cell_ids(self) -> np.ndarray:
        """Cell (LAMMPS molecule) id of every vertex, 1-based."""
        return np.repeat(np.arange(1, self.n_cells + 1), self.template.nv)

    def wrapped(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions wrapped into [0, L)^3, integer image flags) such that unwrapped = wrapped + image * L
        (:meth:`rbcsed.core.geometry.PeriodicBox.wrap_with_image_flags`)."""
        return self.box.wrap_with_image_flags(self.positions_um)

    def centres_um(self) -> np.ndarray:
        """Vertex centroid of each cell, shape (n_cells, 3), um (unwrapped)."""
        return self.positions_um.reshape(self.n_cells, -1, 3).mean(axis=1)


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """n rotation matrices uniform on SO(3) (uniform random unit quaternions, Shoemake 1992).

    Parameters
    ----------
    n : int
        Number of rotations.
    rng : numpy.random.Generator
        The random generator (consumed).

    Returns
    -------
    numpy.ndarray, shape (n, 3, 3)
        Rotation matrices.
    """
    return Rotation.random(n, random_state=rng).as_matrix()


def rsa_centres(n: int, box_um: float, min_separation_um: float, rng: np.random.Generator,
                max_tries: int = 200000) -> np.ndarray:
    """Random sequential addition of n points in a periodic cube, pairwise min-image distances > min_separation.

    Parameters
    ----------
    n : int
        Number of points.
    box_um : float
        Cube edge (um).
    min_separation_um : float
        Distance (um) every pair must exceed (minimum image).
    rng : numpy.random.Generator
        The random generator (consumed).
    max_tries : int, default 200000
        Trial positions allowed in total before giving up.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        The points (um), in [0, box_um)^3.

    Raises
    ------
    SimulationFailed
        Cause ``"packing_rsa"``: ``max_tries`` trials did not place all n points (bounding spheres too dense).
    """
    centres: list[np.ndarray] = []
    tries = 0
    while len(centres) < n:
        tries += 1
        if tries > max_tries:
            raise SimulationFailed("packing_rsa", f"could not place {n} cells in a {box_um:.2f} um box after "
                                   f"{max_tries} tries (bounding spheres too dense)")
        c = rng.uniform(0.0, box_um, 3)
        if centres:
            d = minimum_image(np.asarray(centres) - c, box_um)
            if np.min(np.einsum("ij,ij->i", d, d)) <= min_separation_um**2:
                continue
        centres.append(c)
    return np.asarray(centres)


def place_dilute(template: CellMesh, n_cells: int, box_um: float, sigma_um: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Unwrapped vertex positions of n non-overlapping cells (bounding spheres apart) at random orientations.

    The bounding sphere of a cell has radius R_b = max |vertex| + sigma/2; the centres are placed by
    :func:`rsa_centres` at least 2 R_b apart.

    Parameters
    ----------
    template : CellMesh
        The rest-shape cell, centred at the origin.
    n_cells : int
        Number of cells.
    box_um : float
        Cube edge (um) of the placement.
    sigma_um : float
        Contact (WCA) diameter sigma (um).
    rng : numpy.random.Generator
        The random generator (consumed).

    Returns
    -------
    numpy.ndarray, shape (n_cells * nv, 3)
        Vertex positions (um), cell-major, each cell whole.

    Raises
    ------
    SimulationFailed
        Cause ``"packing_rsa"`` if the bounding spheres do not fit (:func:`rsa_centres`).
    """
    r_bound = float(np.linalg.norm(template.vertices_um, axis=1).max()) + 0.5 * sigma_um
    centres = rsa_centres(n_cells, box_um, 2.0 * r_bound, rng)
    rots = random_rotations(n_cells, rng)
    return (np.einsum("nij,vj->nvi", rots, template.vertices_um) + centres[:, None, :]).reshape(-1, 3)


INITIAL_STRUCTURES = ("dispersed", "rouleaux")
"""Initial structures of a packing: cells placed one by one (``dispersed``), or pre-stacked face to face in short
rouleaux of ``rouleau_length`` cells (:func:`place_rouleaux`), the two starts of the equilibration check
(docs/scenes.md, "Equilibration")."""


def rouleau_spacing_um(template: CellMesh, sigma_um: float) -> float:
    """Centre-to-centre distance of two cells stacked face to face.

    The rest shape's thickness plus the contact distance 2^(1/6) sigma (the WCA minimum), so that the rims just
    touch.

    Parameters
    ----------
    template : CellMesh
        The rest-shape cell, axis z.
    sigma_um : float
        Contact (WCA) diameter sigma (um).

    Returns
    -------
    float
        The spacing along the rouleau axis (um).
    """
    return float(np.ptp(template.vertices_um[:, 2])) + 2.0 ** (1.0 / 6.0) * sigma_um


def place_rouleaux(template: CellMesh, n_cells: int, box_um: float, sigma_um: float, rng: np.random.Generator,
                   rouleau_length: int) -> np.ndarray:
    """Unwrapped vertex positions of n cells stacked in rouleaux of ``rouleau_length`` (the last one shorter).

    Each rouleau is a straight stack along its axis at :func:`rouleau_spacing_um`, the rouleaux placed by random
    sequential addition of their bounding spheres at uniformly random orientations.

    Parameters
    ----------
    template : CellMesh
        The rest-shape cell, centred at the origin, axis z.
    n_cells : int
        Number of cells.
    box_um : float
        Cube edge (um) of the placement.
    sigma_um : float
        Contact (WCA) diameter sigma (um).
    rng : numpy.random.Generator
        The random generator (consumed).
    rouleau_length : int
        Cells per rouleau, >= 1.

    Returns
    -------
    numpy.ndarray, shape (n_cells * nv, 3)
        Vertex positions (um), cell-major (rouleau by rouleau), each cell whole.

    Raises
    ------
    SimulationFailed
        Cause ``"packing_rsa"`` if the rouleaux' bounding spheres do not fit (:func:`rsa_centres`).
    """
    sizes = [rouleau_length] * (n_cells // rouleau_length) + ([n_cells % rouleau_length] if n_cells % rouleau_length
                                                              else [])
    r_bound = _rouleau_bound_um(template, sigma_um, rouleau_length)
    centres = rsa_centres(len(sizes), box_um, 2.0 * r_bound, rng)
    rots = random_rotations(len(sizes), rng)
    step = rouleau_spacing_um(template, sigma_um)
    cells = []
    for centre, rot, k in zip(centres, rots, sizes):
        for j in range(k):
            offset = np.array([0.0, 0.0, (j - 0.5 * (k - 1)) * step])
            cells.append((template.vertices_um + offset) @ rot.T + centre)
    return np.concatenate(cells)


def _rouleau_bound_um(template: CellMesh, sigma_um: float, rouleau_length: int) -> float:
    r_cell = float(np.max(np.hypot(template.vertices_um[:, 0], template.vertices_um[:, 1])))
    half = (0.5 * (rouleau_length - 1) * rouleau_spacing_um(template, sigma_um)
            + 0.5 * np.ptp(template.vertices_um[:, 2]))
    return float(math.hypot(r_cell, half)) + 0.5 * sigma_um


def dilute_box_edge(template: CellMesh, n_cells: int, sigma_um: float, box_um: float,
                    rouleau_length: int = 1) -> float:
    """Smallest box edge >= box_um in which the bounding spheres fill <= RSA_SPHERE_FRACTION.

    The bounding spheres are those of single cells, or of rouleaux of ``rouleau_length``; the box also fits one of
    them (edge >= 2 R_b + sigma).

    Parameters
    ----------
    template : CellMesh
        The rest-shape cell.
    n_cells : int
        Number of cells.
    sigma_um : float
        Contact (WCA) diameter sigma (um).
    box_um : float
        Smallest acceptable edge (um), e.g. the rigid stage's target box.
    rouleau_length : int, default 1
        Cells per rouleau; 1 for single cells.

    Returns
    -------
    float
        The box edge L0 (um) of the dilute placement.
    """
    if rouleau_length > 1:
        r_bound = _rouleau_bound_um(template, sigma_um, rouleau_length)
        n_bodies = -(-n_cells // rouleau_length)
    else:
        r_bound = float(np.linalg.norm(template.vertices_um, axis=1).max()) + 0.5 * sigma_um
        n_bodies = n_cells
    l_rsa = (n_bodies * 4.0 / 3.0 * math.pi * r_bound**3 / RSA_SPHERE_FRACTION) ** (1.0 / 3.0)
    return max(box_um, l_rsa, 2.0 * r_bound + sigma_um)


RIGID_EFFECTIVE_PHI_MAX = 0.5
"""Rigid rest-shape cells jam when their volume fraction, counted with a shell of half the contact diameter around
each membrane (V_eff = V + A sigma / 2), passes ~0.55 (measured: 642-vertex cells, sigma = 0.3 um, reached
phi = 0.45, V_eff fraction 0.55, and jammed before phi = 0.5); the rigid stage stops at 0.5 and the rest of the way
is a deformable compression."""


def rigid_phi_max(mesh: CellMesh, sigma_um: float) -> float:
    """Largest hematocrit the rigid compression is asked to reach: 0.5 / (1 + A sigma / (2 V)).

    The effective fraction counts a shell of half the contact diameter around each membrane (V_eff = V + A sigma / 2),
    :data:`RIGID_EFFECTIVE_PHI_MAX` = 0.5.

    Parameters
    ----------
    mesh : CellMesh
        The rest-shape cell, of area A (um^2) and volume V (um^3).
    sigma_um : float
        Contact (WCA) diameter sigma (um).

    Returns
    -------
    float
        The hematocrit (volume fraction) where the rigid stage stops.
    """
    return RIGID_EFFECTIVE_PHI_MAX / (1.0 + mesh.area_um2 * sigma_um / (2.0 * mesh.volume_um3))


def pack(template: CellMesh, phi: float, box_edge_um: float, seed: int, *, sigma_um: float, temperature_K: float,
         compress_steps: int = 4000, relax_steps: int = 500, moduli=None, initial_structure: str = "dispersed",
         rouleau_length: int = 3) -> Packing:
    """Pack cells of ``template`` at hematocrit ``phi`` in a periodic cube of edge ~``box_edge_um`` (see module),
    starting from single cells or from rouleaux (``initial_structure``, :data:`INITIAL_STRUCTURES`).

    Above :func:`rigid_phi_max` the rigid compression stops there and a second preparatory run compresses the box to
    the target with deformable membranes (:func:`_compress_deformable`, the membrane model with ``moduli``),
    so that the cells flatten against each other as real RBCs do at high hematocrit.

    Parameters
    ----------
    template : CellMesh
        The rest-shape cell (um, centred at the origin, axis z).
    phi : float
        Target hematocrit (cell volume fraction).
    box_edge_um : float
        Requested box edge (um): it sets N = round(phi L^3 / V_cell); the actual edge is (N V_cell / phi)^(1/3).
    seed : int
        Seed of the placement (numpy PCG64) and of the Langevin thermostats of the compression runs.
    sigma_um : float
        Contact (WCA) diameter sigma (um) between vertices of different cells; the packing must keep them >= sigma/2
        apart.
    compress_steps : int, default 4000
        Steps of each compression run (rigid, then deformable if needed).
    relax_steps : int, default 500
        Steps at the final box after each compression.
    moduli : MembraneModuli, optional
        Membrane moduli of the deformable stage; default ``MembraneModuli(temperature_K=temperature_K)``.
    temperature_K : float
        Temperature (K) of the deformable stage (thermostat, default moduli, WCA strength in kB T).
    initial_structure : str, default "dispersed"
        ``"rouleaux"`` to start from rouleaux (:func:`place_rouleaux`); any other value places single cells.
    rouleau_length : int, default 3
        Cells per rouleau (``"rouleaux"`` only).

    Returns
    -------
    Packing
        The cells, with ``record``: cell count, box edges (requested, final, initial), phi requested / achieved /
        of the rest volumes, the minimum membrane distance (um), overlapping vertices, which compression stages
        ran, the largest cell-volume deviation, the seed and the wall time (s).

    Raises
    ------
    ParameterError
        ``initial_structure`` is not one of :data:`INITIAL_STRUCTURES`.
    SimulationFailed
        Cause ``"packing_rsa"`` if the dilute placement fails (:func:`rsa_centres`), ``"packing_jammed"`` if the
        rigid compression fails or the result has vertices inside other cells or a membrane distance < sigma/2,
        ``"packing_deformable"`` if the deformable compression fails.
    """
    if initial_structure not in INITIAL_STRUCTURES:
        raise ParameterError("initial_structure", initial_structure, "must be one of " + ", ".join(INITIAL_STRUCTURES))
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    v_cell = template.volume_um3
    n = cell_count(phi, box_edge_um, v_cell)
    L = float(box_edge_for(phi, n, v_cell))
    L_rigid = float(box_edge_for(min(phi, rigid_phi_max(template, sigma_um)), n, v_cell))
    if initial_structure == "rouleaux":
        L0 = float(dilute_box_edge(template, n, sigma_um, L_rigid, rouleau_length))
        x = place_rouleaux(template, n, L0, sigma_um, rng, rouleau_length)
    else:
        L0 = float(dilute_box_edge(template, n, sigma_um, L_rigid))
        x = place_dilute(template, n, L0, sigma_um, rng)
    compressed = L0 > L_rigid * (1.0 + 1e-12)
    if compressed:
        x = _compress_rigid(x, template.nv, L0, L_rigid, sigma_um, seed, compress_steps, relax_steps)
        x = restore_rest_shapes(x, template)
    deformed = L_rigid > L * (1.0 + 1e-12)
    if deformed:
        x = _compress_deformable(x, template, L_rigid, L, sigma_um, seed, compress_steps, relax_steps, moduli,
                                 temperature_K)
    packing = Packing(x, n, L, template)
    dmin = min_membrane_distance_um(packing)
    overlaps = count_overlaps(packing)
    volumes = cell_volumes_um3(packing)
    packing.record = {
        "n_cells": n,
        "vertices_per_cell": template.nv,
        "cell_volume_um3": v_cell,
        "cell_area_um2": template.area_um2,
        "box_edge_requested_um": box_edge_um,
        "box_edge_um": L,
        "initial_box_edge_um": L0,
        "phi_requested": phi,
        "phi_achieved": float(volumes.sum() / L**3),
        "phi_rest_volumes": n * v_cell / L**3,
        "min_membrane_distance_um": dmin,
        "contact_sigma_um": sigma_um,
        "overlapping_vertices": overlaps,
        "compressed_rigid": compressed,
        "compressed_deformable": deformed,
        "max_cell_volume_deviation": float(np.max(np.abs(volumes / v_cell - 1.0))),
        "compress_steps": compress_steps,
        "initial_structure": initial_structure,
        "rouleau_length": rouleau_length if initial_structure == "rouleaux" else None,
        "seed": seed,
        "wall_s": time.perf_counter() - t0,
    }
    if overlaps or dmin < 0.5 * sigma_um:
        problems = ([f"{overlaps} vertices inside other cells"] if overlaps else []) + (
            [f"a minimum membrane distance of {dmin:.3g} um (< sigma/2 = {0.5 * sigma_um:.3g} um)"]
            if dmin < 0.5 * sigma_um else [])
        raise SimulationFailed(
            "packing_jammed",
            f"packing at phi = {phi:g} left {' and '.join(problems)} after run.pack_steps = {compress_steps}: "
            f"increase run.pack_steps or lower phi")
    return packing


def cell_volumes_um3(p: Packing) -> np.ndarray:
    """Enclosed volume of each (possibly deformed) cell, divergence theorem on its unwrapped vertices.

    Parameters
    ----------
    p : Packing
        The packing (template triangles, outward oriented).

    Returns
    -------
    numpy.ndarray, shape (n_cells,)
        Volumes (um^3).
    """
    x = p.positions_um.reshape(p.n_cells, p.template.nv, 3)
    x = x - x.mean(axis=1, keepdims=True)
    t = x[:, p.template.triangles]
    return np.einsum("cti,cti->ct", t[:, :, 0], np.cross(t[:, :, 1], t[:, :, 2])).sum(axis=1) / 6.0


# --- checks ------------------------------------------------------------------------------------------------------
MIN_DISTANCE_SEARCH_START_UM = 2.0
"""First search radius of :func:`min_membrane_distance_um` (um): an algorithm setting, not a physical input."""


def min_membrane_distance_um(p: Packing) -> float:
    """Minimum min-image distance between vertices of different cells (inf for a single cell).

    The search radius starts at :data:`MIN_DISTANCE_SEARCH_START_UM` and doubles until a pair of vertices of
    different cells is found.

    Parameters
    ----------
    p : Packing
        The packing.

    Returns
    -------
    float
        The distance (um); inf for fewer than two cells; half the box edge if no pair was found before the search
        radius reached half the box edge.
    """
    if p.n_cells < 2:
        return math.inf
    xw = p.box.wrap(p.wrapped()[0])  # guard against x == L after rounding
    tree = cKDTree(xw, boxsize=p.box_edge_um)
    ids = p.cell_ids
    r = MIN_DISTANCE_SEARCH_START_UM
    while r < 0.5 * p.box_edge_um:
        pairs = tree.query_pairs(r, output_type="ndarray")
        pairs = pairs[ids[pairs[:, 0]] != ids[pairs[:, 1]]]
        if len(pairs):
            d = p.box.minimum_image(xw[pairs[:, 0]] - xw[pairs[:, 1]])
            return float(np.sqrt(np.einsum("ij,ij->i", d, d).min()))
        r *= 2.0
    return 0.5 * p.box_edge_um


def count_overlaps(p: Packing) -> int:
    """Number of vertices lying inside another cell; 0 for a valid packing.

    Winding-number test, :func:`rbcsed.core.geometry.inside_closed_surface`, exact for any closed, outward-oriented
    surface, deformed or not; only vertices within a cell's bounding sphere are tested against it.

    Parameters
    ----------
    p : Packing
        The packing.

    Returns
    -------
    int
        Number of vertices found inside another cell (a vertex inside two other cells counts twice).
    """
    box = p.box
    xw = box.wrap(p.wrapped()[0])
    tree = cKDTree(xw, boxsize=box.lengths_um)
    ids = p.cell_ids
    nv = p.template.nv
    count = 0
    for i in range(p.n_cells):
        cell = p.positions_um[i * nv:(i + 1) * nv]
        centre = cell.mean(axis=0)
        r_bound = float(np.linalg.norm(cell - centre, axis=1).max())
        near = np.asarray(tree.query_ball_point(box.wrap(centre), r_bound), dtype=int)
        near = near[ids[near] != i + 1]
        if len(near):
            count += int(inside_closed_surface(xw[near], cell, p.template.triangles, box_um=box).sum())
    return count


def kabsch_rotation(body: np.ndarray, lab: np.ndarray) -> np.ndarray:
    """Rotation R minimising sum |lab_i - R body_i|^2 for centred point sets (Kabsch 1976, Acta Cryst. A32:922).

    Parameters
    ----------
    body : numpy.ndarray, shape (n, 3)
        Reference points, centred.
    lab : numpy.ndarray, shape (n, 3)
        The same points after a motion, centred.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        The proper rotation R (det +1), so that lab_i ~ R body_i.
    """
    u, _, vt = np.linalg.svd(body.T @ lab)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def restore_rest_shapes(x: np.ndarray, template: CellMesh) -> np.ndarray:
    """Each cell replaced by the rest mesh under its best-fit rigid motion (centroid + Kabsch rotation).

    The rigid run keeps shapes only up to the affine remap of its last ``fix deform`` step (a relative strain of
    ~1e-3 per step for short runs), which would bias the volumes; this puts back the exact rest shape.

    Parameters
    ----------
    x : numpy.ndarray, shape (N * nv, 3)
        Unwrapped vertex positions (um), cell-major.
    template : CellMesh
        The rest-shape cell.

    Returns
    -------
    numpy.ndarray, shape (N * nv, 3)
        The rest shapes at each cell's centroid and best-fit orientation (um).
    """
    nv = template.nv
    body = template.vertices_um - template.vertices_um.mean(axis=0)
    cells = x.reshape(-1, nv, 3)
    out = np.empty_like(cells)
    for i, cell in enumerate(cells):
        c = cell.mean(axis=0)
        out[i] = c + body @ kabsch_rotation(body, cell - c).T
    return out.reshape(-1, 3)


# --- the preparatory compression run ----------------------------------------------------------------------------
def _compress_rigid(x: np.ndarray, nv: int, L0: float, L: float, sigma: float, seed: int,
                    compress_steps: int, relax_steps: int) -> np.ndarray:
    """Compress rigid cells from box L0 to L in LAMMPS (lj units, lengths in um); return unwrapped positions."""
    from rbcsed.lammps.env import import_lammps

    n_atoms = len(x)
    mol = np.repeat(np.arange(1, n_atoms // nv + 1), nv)
    xw, image = PeriodicBox.cube(L0).wrap_with_image_flags(x)
    xw = xw.tolist()
    rc = 2.0 ** (1.0 / 6.0) * sigma
    with tempfile.TemporaryDirectory(prefix="rbcsed-pack-") as tmp:
        data = Path(tmp) / "pack.data"
        with open(data, "w") as fh:
            fh.write(f"rbcsed packing\n\n{n_atoms} atoms\n1 atom types\n\n"
                     f"0 {L0!r} xlo xhi\n0 {L0!r} ylo yhi\n0 {L0!r} zlo zhi\n\n"
                     f"Masses\n\n1 {1.0 / nv!r}\n\nAtoms # molecular\n\n")
            for i in range(n_atoms):
                fh.write(f"{i + 1} {mol[i]} 1 {xw[i][0]!r} {xw[i][1]!r} {xw[i][2]!r} "
                         f"{image[i, 0]} {image[i, 1]} {image[i, 2]}\n")
        lmp = import_lammps().lammps(cmdargs=["-log", os.environ.get("RBCSED_PACK_LOG", "none"), "-screen", "none",
                                              "-nocite"])
        try:
            lmp.commands_string(_compression_script(str(data), L, sigma, rc, seed, compress_steps, relax_steps))
            pos, img, ids, img_bits = _gather_positions(lmp)
        except Exception as exc:
            raise SimulationFailed("packing_jammed", f"rigid compression to box {L:.3f} um failed (cells jammed?): "
                                   f"{exc}") from None
        finally:
            lmp.close()
    return _unwrap_gathered(pos, img, ids, L, nv, img_bits)


def _gather_positions(lmp):
    """Positions, image flags, ids and the image-flag bit width of every atom of a LAMMPS instance (all ranks)."""
    pos = np.array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)
    img = np.array(lmp.gather_atoms("image", 0, 1), dtype=np.int64)
    ids = np.array(lmp.gather_atoms("id", 0, 1), dtype=np.int64)
    img_bits = 21 if lmp.extract_setting("imageint") == 8 else 10
    return pos, img, ids, img_bits


def _compression_script(data: str, L: float, sigma: float, rc: float, seed: int, compress_steps: int,
                        relax_steps: int) -> str:
    """LAMMPS commands of the compression run: rigid cells, WCA between cells, affine box shrink, then relax."""
    return f"""
units lj
atom_style molecular
boundary p p p
read_data {data}
pair_style lj/cut {rc!r}
pair_coeff * * 10.0 {sigma!r} {rc!r}
pair_modify shift yes
neighbor {0.3 * sigma!r} bin
neigh_modify every 1 delay 0 check yes exclude molecule/intra all
comm_modify cutoff {4.5 + rc!r}
fix cells all rigid molecule langevin 0.1 0.1 0.05 {seed}
fix shrink all deform 1 x final 0 {L!r} y final 0 {L!r} z final 0 {L!r} remap x
timestep 0.001
thermo 500
thermo_style custom step temp pe press
run {compress_steps}
unfix shrink
run {relax_steps}
"""


def _compress_deformable(x: np.ndarray, mesh: CellMesh, L_from: float, L_to: float, sigma: float, seed: int,
                         compress_steps: int, relax_steps: int, moduli, temperature_K: float) -> np.ndarray:
    """Compress deformable cells (the membrane model, implicit solvent with a Langevin thermostat, WCA
    contact between cells) from box ``L_from`` to ``L_to`` in LAMMPS units micro; return unwrapped positions."""
    from rbcsed.components.membrane import (
        MembraneModuli,
        cell_topology,
        membrane_block,
        membrane_coefficients,
        membrane_timestep_guard_us,
    )
    from rbcsed.core import units
    from rbcsed.lammps.datafile import LammpsData
    from rbcsed.lammps.env import import_lammps, plugin_path

    nv = mesh.nv
    n_cells = len(x) // nv
    coeffs = membrane_coefficients(mesh, moduli or MembraneModuli(temperature_K=temperature_K))
    mass = 1.1 * mesh.volume_um3 / nv
    dt = membrane_timestep_guard_us(mesh, coeffs, mass)
    xw, image = PeriodicBox.cube(L_from).wrap_with_image_flags(x)
    bonds, angles, diheds = cell_topology(mesh, coeffs, n_cells)
    data = LammpsData(box=np.array([[0.0, L_from]] * 3), positions=xw, types=1, masses=[mass],
                      atom_style="molecular", molecule_ids=np.repeat(np.arange(1, n_cells + 1), nv), image=image,
                      bonds=bonds, angles=angles, dihedrals=diheds, n_bond_types=coeffs.n_bond_types,
                      n_angle_types=len(coeffs.local_area0_um2),
                      n_dihedral_types=len(coeffs.theta0_rad))
    eps = CONTACT_EPSILON_KBT * units.kbt_micro(temperature_K)
    rc = 2.0 ** (1.0 / 6.0) * sigma
    with tempfile.TemporaryDirectory(prefix="rbcsed-grow-") as tmp:
        path = data.write(Path(tmp) / "grow.data")
        local_area = coeffs.write_local_area_file(Path(tmp) / "local_area.txt")
        lmp = import_lammps().lammps(cmdargs=["-log", os.environ.get("RBCSED_PACK_LOG", "none"), "-screen", "none",
                                              "-nocite"])
        try:
            lmp.commands_string(f"""
units micro
atom_style molecular
boundary p p p
newton on
read_data {path}
group membrane type 1
{membrane_block(coeffs, plugin=str(plugin_path()), maxdrift=0.5, seed=seed, local_area_file=str(local_area))}
pair_style lj/cut {rc!r}
pair_coeff * * {eps!r} {sigma!r} {rc!r}
pair_modify shift yes
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes exclude molecule/intra all
comm_modify cutoff {coeffs.min_comm_cutoff_um + 0.5!r}
fix integrate all nve
fix bath all langevin {temperature_K!r} {temperature_K!r} 1.0 {seed} zero yes
fix shrink all deform 1 x final 0 {L_to!r} y final 0 {L_to!r} z final 0 {L_to!r} remap x
timestep {dt!r}
thermo 500
thermo_style custom step temp pe press f_rbc_av[6] f_rbc_av[7]
run {compress_steps}
unfix shrink
run {relax_steps}
""")
            pos, img, ids, img_bits = _gather_positions(lmp)
        except Exception as exc:
            raise SimulationFailed("packing_deformable", f"deformable compression to box {L_to:.3f} um failed: "
                                   f"{exc}") from None
        finally:
            lmp.close()
    return _unwrap_gathered(pos, img, ids, L_to, nv, img_bits)


def _unwrap_gathered(pos: np.ndarray, img: np.ndarray, ids: np.ndarray, L: float, nv: int,
                     img_bits: int = 10) -> np.ndarray:
    """Unwrapped positions in atom-ID order from gathered LAMMPS x and packed image flags; each cell shifted so
    that its centre lies in the box. LAMMPS packs the three image flags in one integer, ``img_bits`` bits each
    (10 in a 32-bit imageint, 21 in a 64-bit one), offset by IMGMAX = 2^(img_bits - 1) (lmptype.h)."""
    mask, imgmax = (1 << img_bits) - 1, 1 << (img_bits - 1)
    ix = (img & mask) - imgmax
    iy = ((img >> img_bits) & mask) - imgmax
    iz = (img >> (2 * img_bits)) - imgmax
    unwrapped = unwrap(pos, np.column_stack([ix, iy, iz]), L)
    out = np.empty_like(unwrapped)
    out[ids - 1] = unwrapped
    cells = out.reshape(-1, nv, 3)
    shift = image_flags(cells.mean(axis=1), L) * L  # the image whose centre is in the box
    return (cells - shift[:, None, :]).reshape(-1, 3)


# --- the paper's protocol: a sedimentation scene starts from the end of its equilibrium scene -------------------
START_MATCH_SECTIONS = ("box", "cells", "attraction")
"""The spec sections (with ``seed`` and ``temperature_K``) that a scene must share with the equilibrium scene it
starts from: same cells, same hematocrit and box, same attraction (Darras et al. 2022: the gel forms at rest, then
gravity is switched on)."""


def packing_from_scene(scene_dir: str | Path, spec, template: CellMesh, *, new_noise: bool = False) -> Packing:
    """The cells of the last frame of a finished scene (``final.K.dump`` of its last segment) as a :class:`Packing`:
    the start of a scene that continues it, e.g. a sedimentation scene from the end of the equilibrium one.

    Parameters
    ----------
    scene_dir : str or Path
        A scene folder that has run: its ``scene.json`` (:class:`rbcsed.pipeline.scene.compose.SceneRecord`),
        ``health.json`` (:class:`rbcsed.pipeline.scene.health.HealthRecord`) and ``run/final.K.dump``.
    spec : rbcsed.pipeline.scene.spec.SceneSpec
        The spec of the scene that continues it.
    template : CellMesh
        The cell template of both.
    new_noise : bool, default False
        A continuation with a fresh thermostat stream: the seed may differ (everything else must match).

    Returns
    -------
    Packing
        The cells, with the packing record of the finished scene updated (``start: scene``).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        For a scene that is not finished and healthy, or whose spec differs from ``spec`` in any of
        :data:`START_MATCH_SECTIONS`, the seed or the temperature (naming the first differing field); an
        :class:`rbcsed.core.inputs.InputError` for an unusable record.
    """
    from rbcsed.core.errors import ParameterError
    from rbcsed.pipeline.scene.compose import SceneRecord
    from rbcsed.pipeline.scene.health import HealthRecord

    scene_dir = Path(scene_dir)
    health_path, spec_path = scene_dir / layout.HEALTH, scene_dir / layout.RENDERED["spec"]
    if not spec_path.is_file() or not health_path.is_file():
        raise ParameterError("--start-from", str(scene_dir), "must be a scene folder that has run (scene.json and "
                                                            "health.json)")
    health = HealthRecord.read(health_path)
    if not health.healthy:
        raise ParameterError("--start-from", str(scene_dir), f"must be a healthy finished scene (health.json "
                                                            f"status {health.status!r})")
    resolved = SceneRecord.read(spec_path)
    theirs, ours = resolved.spec.to_json(), spec.to_json()
    for key in ("temperature_K",) if new_noise else ("seed", "temperature_K"):
        if theirs[key] != ours[key]:
            raise ParameterError(f"--start-from {key}", theirs[key], f"must equal this scene's {ours[key]}")
    for section in START_MATCH_SECTIONS:
        for key, value in ours[section].items():
            if theirs[section].get(key) != value:
                raise ParameterError(f"--start-from {section}.{key}", theirs[section].get(key),
                                     f"must equal this scene's {value}")
    dumps = sorted((scene_dir / "run").glob("final.*.dump"), key=lambda p: int(p.name.split(".")[1]))
    if not dumps:
        raise ParameterError("--start-from", str(scene_dir), "must hold run/final.K.dump (the last frame)")
    ids, mol, x = _read_final_dump(dumps[-1])
    derived = resolved.derived
    L = float(derived["box_edge_um"])
    n_cells, nv = int(derived["n_cells"]), template.nv
    mem = mol > 0
    if int(mem.sum()) != n_cells * nv:
        raise ParameterError("--start-from", str(dumps[-1]), f"must hold {n_cells} x {nv} membrane vertices, "
                                                            f"has {int(mem.sum())}")
    positions = x[mem][np.argsort(ids[mem])]
    packing = Packing(positions, n_cells, L, template)
    volumes = cell_volumes_um3(packing)
    record = dict(resolved.packing)
    record.update({
        "start": "scene", "start_from": str(scene_dir.resolve()), "start_frame": str(dumps[-1].name),
        "phi_achieved": float(volumes.sum() / L**3), "min_membrane_distance_um": min_membrane_distance_um(packing),
        "overlapping_vertices": count_overlaps(packing),
        "max_cell_volume_deviation": float(np.max(np.abs(volumes / template.volume_um3 - 1.0))),
    })
    packing.record = record
    return packing


def _read_final_dump(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ids, molecule ids, unwrapped positions) of a ``write_dump ... id type mol x y z ix iy iz`` file."""
    lines = path.read_text().splitlines()
    box_at = next(i for i, line in enumerate(lines) if line.startswith("ITEM: BOX BOUNDS"))
    lo_hi = np.array([lines[box_at + 1 + k].split()[:2] for k in range(3)], dtype=float)
    atoms_at = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    cols = lines[atoms_at].split()[2:]
    data = np.loadtxt(lines[atoms_at + 1:], ndmin=2)
    c = {name: data[:, k] for k, name in enumerate(cols)}
    edge = lo_hi[:, 1] - lo_hi[:, 0]
    x = unwrap(np.stack([c[a] for a in "xyz"], axis=1), np.stack([c["i" + a] for a in "xyz"], axis=1), edge)
    return c["id"].astype(np.int64), c["mol"].astype(np.int64), x
