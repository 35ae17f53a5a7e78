"""Quantitative check of the fluid-membrane coupling: simple cubic arrays of triangulated membrane spheres.

The scenes couple the plasma (SPH, types 1 = plasma outside the cells and 2 = cytoplasm inside) to the membrane
vertices (type 3) only through ``lammps_inputs/blocks/coupling.lmp.j2``: WCA repulsion for impermeability and
``pair dpd/tstat`` friction for no-slip (:func:`rbcsed.components.fluid.coupling_parameters`). The vertices are not
in the SPH sums. This module measures how well that coupling imposes no-slip, with the yardstick of the
frozen-particle sphere arrays (:mod:`rbcsed.validation.sphere_arrays`): a single sphere in a periodic cube (simple
cubic array), here a triangulated membrane shell whose vertices are frozen, and Zick & Homsy's (1982, J. Fluid Mech.
115:13, Table 2) permeability k/a^2 = 2/(9 phi K).

Set-up (the scene's, component by component):

- shell: ``nv`` points of the golden-angle spiral (:func:`rbcsed.components.mesh.fibonacci_sphere`) at radius
  ``R_v``, triangulated by their convex hull, outward oriented; ``nv`` chosen so that the mean edge is the scene's
  (162-vertex RBC: ~1.1 um, 500-vertex: ~0.6 um at spacing 1 um). The vertices are frozen (never integrated, v = 0).
- fluid: the scene's lattice (sites (i + 1/2) dx) minus the sites within ``max(dx/2, 1.05 sigma)`` of a vertex
  (``rbcsed.pipeline.scene.compose.FLUID_EXCLUSION_PER_SIGMA``, sigma = 0.75 mean edge); sites inside the shell are
  cytoplasm (type 2), as in the scenes (``cytoplasm=False`` removes them instead). Plasma and cytoplasm share one
  Morris pair_coeff (type range 1*2), so -- as in the scenes -- they also interact by SPH across the membrane.
- coupling: ``pair_style hybrid/overlay`` of the fluid and :func:`rbcsed.components.fluid.coupling_parameters`, the
  scene's coupling block verbatim.
- drive: ``blocks/driving.lmp.j2`` mode uniform, every *plasma* particle gets m g, the frozen vertices share minus
  the total (net force zero); the cytoplasm is not driven (as in ``blocks/gravity.lmp.j2``).

Radius rule (one rule, not fitted per case): the **volume rule** of :mod:`rbcsed.validation.sphere_arrays`, applied
to the plasma: each plasma particle stands for its lattice cell dx^3, so the solid (cell) volume fraction is
phi = 1 - N_plasma dx^3 / V and a = (3 phi V / 4 pi)^(1/3). Because fluid sites are removed out to 1.05 sigma from
the vertices, a ~ R_v + 1.05 sigma. The measured k is also turned into the implied hydrodynamic radius a_h (the
radius whose Zick & Homsy permeability equals the measured k, :func:`hydrodynamic_radius_um`), reported as the
offset a_h - R_v of the no-slip surface beyond the vertex surface.

Darcy convention as in :mod:`rbcsed.validation.sphere_arrays` (:func:`rbcsed.models.darcy.darcy_permeability_um2`):
k = (1 - phi) nu <v_plasma> / g (Darras et al., Fig. 3b). Leakage (:mod:`rbcsed.components.coupling`): plasma particles
that end inside the shell (winding number, :func:`rbcsed.core.geometry.inside_closed_surface`) and cytoplasm particles
that end outside it, normalised per viscous time L^2 rho / eta by the fluid within one sphere diameter of the
membrane.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from rbcsed.components.fluid import (
    BODY_PLASMA,
    WCA_SIGMA_PER_EDGE,
    CouplingParameters,
    FluidParameters,
    coupling_parameters,
    plasma,
)
from rbcsed.core import units
from rbcsed.core.constants import (
    FLUID_PROBE_VELOCITY_UM_PER_US,
)
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.geometry import image_flags, inside_closed_surface, minimum_image, wrap
from rbcsed.core.inputs import read_ave_time
from rbcsed.core.stats import block_average
from rbcsed.lammps.render import render
from rbcsed.lammps.run import run_lammps
from rbcsed.models.darcy import darcy_permeability_um2
from rbcsed.plugin import ensure_plugin
from rbcsed.validation.sphere_arrays import (
    AgainstReference,
    lattice_sites,
    particle_reynolds_number,
    relaxation_time_us,
)
from rbcsed.validation.stokes_flow import zick_homsy_sc_k_over_a2

PLASMA_TYPE, CYTOPLASM_TYPE, MEMBRANE_TYPE = 1, 2, 3
SCENE_EXCLUSION_PER_SIGMA = 1.05
"""= rbcsed.pipeline.scene.compose.FLUID_EXCLUSION_PER_SIGMA (checked by the tests): fluid sites closer than
1.05 sigma to a vertex are left empty when a scene is composed (sigma = rbcsed.components.fluid.WCA_SIGMA_PER_EDGE
mean edges)."""
SCENE_EXCLUSION_PER_EDGE = SCENE_EXCLUSION_PER_SIGMA * WCA_SIGMA_PER_EDGE
"""The scenes' fluid exclusion radius around a vertex in mean membrane edges (1.05 x 0.75), for
:func:`shell_array`."""
PHI_RANGE = (0.02, 0.35)
EDGE_RANGE_UM = (0.3, 2.0)


# --- geometry -------------------------------------------------------------------------------------------------------

def vertices_for_edge(radius_um: float, edge_um: float) -> int:
    """Vertex count of a sphere triangulation of mean edge ~``edge_um``.

    A closed triangulation of nv vertices has 2 nv - 4 triangles; equating their equilateral area
    (sqrt(3)/4) l^2 (2 nv - 4) with 4 pi R^2 gives nv = 8 pi R^2 / (sqrt(3) l^2) + 2. (The hull of the spiral points
    has edges ~5 % longer than equilateral.)

    Parameters
    ----------
    radius_um : float
        Sphere radius R (um).
    edge_um : float
        Target mean edge l (um).

    Returns
    -------
    int
        nv, rounded, at least 12.
    """
    return max(12, int(round(8.0 * math.pi * radius_um**2 / (math.sqrt(3.0) * edge_um**2) + 2.0)))


def membrane_sphere(nv: int, radius_um: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated sphere of radius ``radius_um`` centred at the origin, triangles oriented outward.

    Golden-angle spiral points (Gonzalez 2010) triangulated by their convex hull (every spiral point is a hull
    vertex).

    Parameters
    ----------
    nv : int
        Number of vertices (:func:`vertices_for_edge`).
    radius_um : float
        Sphere radius (um).

    Returns
    -------
    vertices : numpy.ndarray, shape (nv, 3)
        Vertex positions (um).
    triangles : numpy.ndarray of int64, shape (2 nv - 4, 3)
        Vertex indices of each triangle, outward oriented.
    """
    from scipy.spatial import ConvexHull

    from rbcsed.components.mesh import fibonacci_sphere, orient_outward

    p = fibonacci_sphere(int(nv))
    tri = orient_outward(p, ConvexHull(p).simplices.astype(np.int64))
    return p * radius_um, tri


def mean_edge_um(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Mean edge length of a triangulation (:func:`rbcsed.components.mesh.mesh_quality`).

    Parameters
    ----------
    vertices : numpy.ndarray, shape (nv, 3)
        Vertex positions (um).
    triangles : numpy.ndarray, shape (nt, 3)
        Vertex indices of each triangle.

    Returns
    -------
    float
        The mean edge (um).
    """
    from rbcsed.components.mesh import mesh_quality

    return mesh_quality(vertices, triangles).mean_edge_um


@dataclass(frozen=True)
class ShellArray:
    """One frozen membrane shell in a periodic cube of ``resolution`` lattice spacings, with its fluid."""

    resolution: int
    spacing_um: float
    vertex_radius_um: float
    vertices_um: np.ndarray  # (nv, 3), in box coordinates
    triangles: np.ndarray
    fluid_um: np.ndarray  # (n_fluid, 3)
    fluid_inside: np.ndarray  # bool: cytoplasm
    edge_um: float
    exclusion_um: float
    phi_target: float

    @property
    def box_um(self) -> float:
        """Box edge L = resolution x spacing (um)."""
        return self.resolution * self.spacing_um

    @property
    def n_plasma(self) -> int:
        return int(np.sum(~self.fluid_inside))

    @property
    def n_cytoplasm(self) -> int:
        return int(np.sum(self.fluid_inside))

    @property
    def phi(self) -> float:
        """Volume rule: phi = 1 - N_plasma dx^3 / V (each plasma particle stands for its lattice cell)."""
        return 1.0 - self.n_plasma * self.spacing_um**3 / self.box_um**3

    @property
    def radius_um(self) -> float:
        """Volume-rule radius a = (3 phi V / (4 pi))^(1/3)."""
        return (3.0 * self.phi * self.box_um**3 / (4.0 * math.pi)) ** (1.0 / 3.0)

    def geometry(self) -> dict:
        """The array's geometry as a flat dict (resolution, spacing, vertices, edge, radii, particle counts, phi)."""
        return {"resolution": self.resolution, "spacing_um": self.spacing_um, "n_vertices": len(self.vertices_um),
                "edge_um": self.edge_um, "vertex_radius_um": self.vertex_radius_um,
                "exclusion_um": self.exclusion_um, "n_plasma": self.n_plasma, "n_cytoplasm": self.n_cytoplasm,
                "phi": self.phi, "radius_um": self.radius_um, "phi_target": self.phi_target}


def _fill(resolution, spacing_um, vertex_radius_um, edge_um, cytoplasm, exclusion_per_edge):
    from scipy.spatial import cKDTree

    box = resolution * spacing_um
    nv = vertices_for_edge(vertex_radius_um, edge_um)
    verts, tri = membrane_sphere(nv, vertex_radius_um)
    verts = verts + box / 2.0
    edge = mean_edge_um(verts, tri)
    exclusion = max(0.5 * spacing_um, exclusion_per_edge * edge)
    sites = lattice_sites(resolution, spacing_um)
    d, _ = cKDTree(verts, boxsize=box).query(wrap(sites, box), k=1)
    sites = sites[d > exclusion]
    inside = inside_closed_surface(sites, verts, tri, box_um=box)
    if not cytoplasm:
        sites, inside = sites[~inside], inside[~inside]
    return verts, tri, sites, inside, edge, exclusion


def shell_array(phi: float, resolution: int, edge_um: float, *, spacing_um: float, cytoplasm: bool = True,
                exclusion_per_edge: float) -> ShellArray:
    """SC array of one membrane shell at volume-rule fraction ~``phi``.

    The vertex radius is found (a few fixed-point steps R_v += a_target - a) so that the volume-rule radius matches
    a_target = (3 phi / (4 pi))^(1/3) L; the result is compared with Zick & Homsy at the *realised* phi. Fluid sites
    closer than ``exclusion_per_edge`` mean edges to a vertex are left empty (the scenes: 1.05 sigma,
    sigma = ``WCA_SIGMA_PER_EDGE`` mean edges: :data:`SCENE_EXCLUSION_PER_EDGE`).

    Parameters
    ----------
    phi : float
        Target volume-rule solid fraction, in [0.02, 0.35] (:data:`PHI_RANGE`).
    resolution : int
        Box edge in lattice spacings, an integer >= 8.
    edge_um : float
        Target mean membrane edge (um), in [0.3, 2.0] (:data:`EDGE_RANGE_UM`).
    spacing_um : float
        Fluid lattice spacing dx (um).
    cytoplasm : bool, default True
        Keep the fluid sites inside the shell as cytoplasm (type 2); False removes them.
    exclusion_per_edge : float
        Fluid exclusion radius around each vertex in mean edges (the scenes': :data:`SCENE_EXCLUSION_PER_EDGE`,
        1.05 x 0.75); at least dx/2 in any case.

    Returns
    -------
    ShellArray
        The fixed-point iterate (at most 4) whose volume-rule radius is closest to a_target.

    Raises
    ------
    ParameterError
        If ``phi`` or ``edge_um`` is out of range, ``resolution`` is not an integer >= 8, or the box is too coarse
        (the first vertex radius guess below 2 edges).
    """
    phi = check_range("phi", phi, *PHI_RANGE)
    edge_um = check_range("edge_um", edge_um, *EDGE_RANGE_UM, unit="um")
    if not isinstance(resolution, (int, np.integer)) or resolution < 8:
        raise ParameterError("resolution", resolution, "must be an integer number of spacings >= 8")
    box = resolution * spacing_um
    a_target = (3.0 * phi / (4.0 * math.pi)) ** (1.0 / 3.0) * box
    r_v = a_target - exclusion_per_edge * edge_um
    if r_v < 2.0 * edge_um:
        raise ParameterError("resolution", resolution,
                             f"too coarse for phi {phi} and edge {edge_um} um: vertex radius {r_v:.2f} um "
                             f"< 2 edges")
    best = None
    for _ in range(4):
        verts, tri, sites, inside, edge, excl = _fill(resolution, spacing_um, r_v, edge_um, cytoplasm,
                                                           exclusion_per_edge)
        arr = ShellArray(resolution, spacing_um, r_v, verts, tri, sites, inside, edge, excl, phi)
        if best is None or abs(arr.radius_um - a_target) < abs(best.radius_um - a_target):
            best = arr
        if abs(arr.radius_um - a_target) < 0.02 * spacing_um:
            break
        r_v += a_target - arr.radius_um
    return best


def write_shell_data(path: str | Path, array: ShellArray, density_pg_per_um3: float) -> Path:
    """LAMMPS data file, ``atom_style sph`` (id type rho esph cv x y z): 1 plasma, 2 cytoplasm, 3 vertices.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write (overwritten).
    array : ShellArray
        The shell array; the vertices are wrapped into the box.
    density_pg_per_um3 : float
        SPH density rho of every particle (pg/um^3).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    types = np.concatenate([np.where(array.fluid_inside, CYTOPLASM_TYPE, PLASMA_TYPE),
                            np.full(len(array.vertices_um), MEMBRANE_TYPE)])
    x = np.vstack([array.fluid_um, wrap(array.vertices_um, array.box_um)])
    b = array.box_um
    head = ["rbcsed coupling check: 1 plasma, 2 cytoplasm, 3 frozen membrane vertices", "",
            f"{len(types)} atoms", "3 atom types", "",
            f"0.0 {b!r} xlo xhi", f"0.0 {b!r} ylo yhi", f"0.0 {b!r} zlo zhi", "", "Atoms # sph", ""]
    rows = [f"{i + 1} {t} {density_pg_per_um3!r} 0.0 1.0 {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}"
            for i, (t, p) in enumerate(zip(types, x))]
    path.write_text("\n".join(head + rows) + "\n")
    return path


# --- the run --------------------------------------------------------------------------------------------------------

INPUT = """# rbcsed: coupling check, SC array of one frozen membrane shell (rbcsed.validation.coupling_shells)
# components: fluid ({kind}), coupling (scene block), driving (uniform on plasma, net force zero)
units           micro
atom_style      sph
dimension       3
boundary        p p p
atom_modify     map array
comm_modify     vel yes
read_data       shell.data
group           plasma type {plasma}
group           cytoplasm type {cyto}
group           fluid type {plasma} {cyto}
group           membrane type {memb}
{plugin_line}
pair_style      hybrid/overlay {fluid_style} {coupling_style}
{fluid_block}
pair_coeff      {memb} {memb} none
{coupling_block}
mass            {memb} 1.0
velocity        all set 0.0 0.0 0.0
{drive_block}
neighbor        {skin} bin
neigh_modify    every 1 delay 0 check yes
variable        vx_plasma equal vcm(plasma,x)
{cyto_var}
thermo_style    custom step time v_vx_plasma{cyto_thermo}
thermo          {thermo}
thermo_modify   norm no flush yes
run             {relax}
fix             velocity_series all ave/time {every} 1 {every} v_vx_plasma{cyto_thermo} file velocity.dat
run             {sample}
write_dump      fluid custom final.dump id type x y z modify sort id
"""


def render_input(array: ShellArray, fluid: FluidParameters, coupling: CouplingParameters, acceleration: float,
                 relax_steps: int, sample_steps: int, every: int = 10) -> str:
    """The LAMMPS input of the (skin-coupling) shell check: :data:`INPUT` with the scene's blocks filled in.

    Fluid (``blocks/fluid.lmp.j2`` over plasma and cytoplasm), the scene's coupling block
    (``blocks/coupling.lmp.j2``) and the uniform drive of the plasma (``blocks/driving.lmp.j2``, net force zero).

    Parameters
    ----------
    array : ShellArray
        The shell array (decides whether the cytoplasm velocity is recorded).
    fluid : FluidParameters
        The fluid.
    coupling : CouplingParameters
        The fluid-membrane coupling (:func:`rbcsed.components.fluid.coupling_parameters`).
    acceleration : float
        Body acceleration g of the plasma along x (um/us^2).
    relax_steps : int
        Steps before sampling.
    sample_steps : int
        Steps sampled into ``velocity.dat``.
    every : int, default 10
        Sampling interval (steps) of the velocity series.

    Returns
    -------
    str
        The input script.

    Raises
    ------
    PluginNotBuilt
        If the coupling needs the plugin (``coupling.plugin_style``) and it is missing or stale
        (:func:`rbcsed.plugin.ensure_plugin`).
    """
    fluid_block = render("blocks/fluid.lmp.j2", fluid=fluid.template_params(), fluid_group="fluid",
                         fluid_types=f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}", pair_hybrid=True)
    coupling_block = render("blocks/coupling.lmp.j2", coupling=coupling.template_params())
    drive = {"mode": "uniform", "acceleration_um_per_us2": acceleration, "direction": "x"}
    drive_block = render("blocks/driving.lmp.j2", drive=drive, fluid_group="plasma", solid_group="membrane")
    plugin_line = f"plugin load {ensure_plugin()}" if coupling.plugin_style else ""
    return INPUT.format(plugin_line=plugin_line, kind=fluid.kind, plasma=PLASMA_TYPE, cyto=CYTOPLASM_TYPE,
                        memb=MEMBRANE_TYPE,
                        fluid_style=fluid.pair_style_args, coupling_style=coupling.pair_style_args,
                        fluid_block=fluid_block, coupling_block=coupling_block, drive_block=drive_block,
                        skin=0.3 * fluid.spacing_um, thermo=max(1, (relax_steps + sample_steps) // 10),
                        relax=relax_steps, sample=sample_steps, every=every,
                        cyto_var="variable        vx_cyto equal vcm(cytoplasm,x)" if array.n_cytoplasm else "",
                        cyto_thermo=" v_vx_cyto" if array.n_cytoplasm else "")


def read_dump(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ids, types, positions) of a ``write_dump ... custom id type x y z`` file.

    Parameters
    ----------
    path : str or pathlib.Path
        The dump file (one frame).

    Returns
    -------
    ids : numpy.ndarray of int, shape (N,)
        Atom ids.
    types : numpy.ndarray of int, shape (N,)
        Atom types.
    positions : numpy.ndarray, shape (N, 3)
        Positions (um), as written (wrapped).

    Raises
    ------
    StopIteration
        If the file has no ``ITEM: ATOMS`` line.
    """
    lines = Path(path).read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    data = np.loadtxt(lines[start:], ndmin=2)
    return data[:, 0].astype(int), data[:, 1].astype(int), data[:, 2:5]


@dataclass(frozen=True)
class CouplingCheckResult(AgainstReference):
    """k/a^2 of a membrane-shell SC array against Zick & Homsy, with leakage and cost."""

    variant: str
    phi: float
    resolution: int
    edge_um: float
    n_vertices: int
    cytoplasm: bool
    vertex_radius_um: float
    radius_um: float
    k_over_a2: float
    k_over_a2_err: float
    k_over_a2_reference: float
    hydrodynamic_radius_um: float
    noslip_offset_um: float
    dpd_cutoff_um: float
    dpd_gamma: float
    reynolds: float
    leak_plasma_in: int
    leak_cytoplasm_out: int
    leakage_per_viscous_time: float
    steps: int
    ms_per_step: float
    pair_percent: float
    wall_s: float
    drift_rel: float
    cytoplasm_velocity_ratio: float
    dt_us: float
    cpu_ms_per_step: float


def hydrodynamic_radius_um(k_um2: float, box_um: float) -> float:
    """The sphere radius a_h of an SC array of period ``box_um`` whose Zick & Homsy permeability equals ``k_um2``.

    k = (k/a^2)_ZH(phi(a_h)) a_h^2 with phi(a) = 4 pi a^3 / (3 L^3); k falls monotonically with a over the table
    (phi 0.027-0.5235), so the root is found by Brent's method. Returns nan outside it.

    Parameters
    ----------
    k_um2 : float
        Measured Darcy permeability k (um^2).
    box_um : float
        Period L of the array (um).

    Returns
    -------
    float
        a_h (um); nan if ``k_um2`` lies outside the permeabilities of the table's range.
    """
    from scipy.optimize import brentq

    def k_of(a):
        return zick_homsy_sc_k_over_a2(4.0 * math.pi * a**3 / (3.0 * box_um**3)) * a * a

    lo = (3.0 * 0.027 / (4.0 * math.pi)) ** (1.0 / 3.0) * box_um
    hi = (3.0 * 0.5235 / (4.0 * math.pi)) ** (1.0 / 3.0) * box_um
    if not k_of(hi) <= k_um2 <= k_of(lo):
        return float("nan")
    return float(brentq(lambda a: k_of(a) - k_um2, lo, hi, xtol=1e-6))


def measure_shell(array: ShellArray, *, variant: str = "scene", dpd_cutoff_um: float | None = None,
                  gamma_rule: str = "slip_length", gamma_factor: float = 1.0, membrane_dt_guard_us: float | None,
                  wca_sigma_um: float | None = None, reynolds: float, relax_times: float = 6.0,
                  sample_times: float = 1.0, np_ranks: int = 1, workdir: str | Path | None = None,
                  timeout_s: float = 7200) -> CouplingCheckResult:
    """Drive plasma through the shell array with the scene's coupling (optionally with another dpd/tstat cutoff and
    friction rule, :func:`rbcsed.components.fluid.coupling_parameters`) and measure k/a^2, leakage and cost per step.

    Drive and fluid as :func:`rbcsed.validation.sphere_arrays.setup_run`: the acceleration g = Re nu^2 / (k_ref 2a)
    gives the target particle Reynolds number for the reference permeability; relaxation ``relax_times`` x
    :func:`rbcsed.validation.sphere_arrays.relaxation_time_us`, then ``sample_times`` of the mean plasma velocity.

    Parameters
    ----------
    array : ShellArray
        The shell array (:func:`shell_array`); a is its volume-rule radius.
    variant : str, default "scene"
        Label of the result.
    dpd_cutoff_um : float, optional
        Friction cutoff rc (um); default the coupling rule's (the kernel support h).
    gamma_rule : str, default "slip_length"
        Friction rule of :func:`rbcsed.components.fluid.coupling_parameters`, one of
        :data:`rbcsed.components.fluid.GAMMA_RULES`.
    gamma_factor : float, default 1.0
        Factor on the rule's friction gamma (experiments only).
    membrane_dt_guard_us : float or None
        Upper bound of the timestep (us), e.g. the scenes' membrane guard ``rbcsed.core.constants.SCENE_DT_US``
        (0.0504 us); None: the fluid's own limits.
    wca_sigma_um : float, optional
        WCA sigma (um); default ``WCA_SIGMA_PER_EDGE`` mean edges.
    reynolds : float
        Target particle Reynolds number.
    relax_times : float, default 6.0
        Relaxation before sampling, in relaxation times.
    sample_times : float, default 1.0
        Sampling, in relaxation times (at least 400 steps).
    np_ranks : int, default 1
        MPI ranks of the LAMMPS run.
    workdir : str or pathlib.Path, optional
        Folder that keeps the run's files; default a temporary folder, removed afterwards.
    timeout_s : float, default 7200
        Wall-time limit of the LAMMPS run (s).

    Returns
    -------
    CouplingCheckResult
        k/a^2 (block-averaged, with its standard error) against Zick & Homsy at the array's phi, the hydrodynamic
        radius and the no-slip offset a_h - R_v (um), the coupling's cutoff and friction, Reynolds number, leakage,
        steps, cost per step (ms) and the first-to-second-half drift of k.

    Raises
    ------
    ParameterError
        If the fluid or coupling parameters are refused (:func:`rbcsed.components.fluid.plasma`,
        :func:`rbcsed.components.fluid.coupling_parameters`).
    PluginNotBuilt
        If the coupling needs the plugin and it is missing or stale.
    SimulationFailed
        If the LAMMPS run fails (:func:`rbcsed.lammps.run.run_lammps`, cause diagnosed from the log).
    subprocess.TimeoutExpired
        If the run takes longer than ``timeout_s``.
    InputError
        If the run's velocity series is unusable (:func:`rbcsed.core.inputs.read_ave_time`).
    """
    a = array.radius_um
    k_ref = zick_homsy_sc_k_over_a2(array.phi) * a * a
    probe = plasma("morris", spacing_um=array.spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA)
    nu = probe.kinematic_viscosity_um2_per_us
    g = reynolds * nu**2 / (k_ref * 2.0 * a)
    v_pore = 5.0 * k_ref * g / (nu * (1.0 - array.phi))
    fluid = plasma("morris", spacing_um=array.spacing_um, max_velocity_um_per_us=v_pore, length_scale_um=a,
                   body_acceleration_um_per_us2=g, membrane_dt_guard_us=membrane_dt_guard_us,
                   **BODY_PLASMA)
    coupling = coupling_parameters(fluid, fluid_types=f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}",
                                   membrane_types=str(MEMBRANE_TYPE), membrane_edge_um=array.edge_um,
                                   dpd_cutoff_um=dpd_cutoff_um, gamma_rule=gamma_rule, wca_sigma_um=wca_sigma_um)
    if gamma_factor != 1.0:  # experiments only: scale the rule's friction
        coupling = replace(coupling, dpd_gamma=coupling.dpd_gamma * gamma_factor)
    tau = relaxation_time_us(array.box_um, k_ref, nu)
    every = 10
    relax = max(every, round(relax_times * tau / fluid.dt_us / every) * every)
    sample = max(40 * every, round(sample_times * tau / fluid.dt_us / every) * every)
    with tempfile.TemporaryDirectory(prefix="rbcsed-coupling-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        write_shell_data(wd / "shell.data", array, fluid.density_pg_per_um3)
        (wd / "in.shell").write_text(render_input(array, fluid, coupling, g, relax, sample, every))
        t0 = time.perf_counter()
        res = run_lammps(wd / "in.shell", wd, np=np_ranks, timeout_s=timeout_s)
        wall = time.perf_counter() - t0
        cols = read_ave_time(wd / "velocity.dat", "velocity series")
        _, types, x_end = read_dump(wd / "final.dump")
        cpu_ms = _cpu_ms_per_step(res)
    v = cols["v_vx_plasma"]
    v_cyto = float(cols["v_vx_cyto"].mean() / v.mean()) if "v_vx_cyto" in cols else 0.0
    k_series = darcy_permeability_um2((1.0 - array.phi) * v, fluid.viscosity_pg_per_um_us,
                                      fluid.density_pg_per_um3 * g) / (a * a)
    est = block_average(k_series)
    half = len(k_series) // 2
    drift = float(k_series[half:].mean() / k_series[:half].mean() - 1.0)
    leak = leakage(array, types, x_end, (relax + sample) * fluid.dt_us, fluid)
    a_h = hydrodynamic_radius_um(est.mean * a * a, array.box_um)
    u_sup = est.mean * a * a * g / nu
    return CouplingCheckResult(
        variant=variant, phi=array.phi, resolution=array.resolution, edge_um=array.edge_um,
        n_vertices=len(array.vertices_um), cytoplasm=bool(array.n_cytoplasm), vertex_radius_um=array.vertex_radius_um,
        radius_um=a, k_over_a2=est.mean, k_over_a2_err=est.stderr,
        k_over_a2_reference=zick_homsy_sc_k_over_a2(array.phi), hydrodynamic_radius_um=a_h,
        noslip_offset_um=a_h - array.vertex_radius_um, dpd_cutoff_um=coupling.dpd_cutoff_um,
        dpd_gamma=coupling.dpd_gamma, reynolds=particle_reynolds_number(u_sup, a, nu),
        leak_plasma_in=leak["plasma_in"], leak_cytoplasm_out=leak["cytoplasm_out"],
        leakage_per_viscous_time=leak["normalised"], steps=relax + sample,
        ms_per_step=units.S_TO_MS * res.timing.get("loop_s", float("nan")) / max(1, res.timing.get("steps", 1)),
        pair_percent=res.timing.get("Pair", float("nan")), wall_s=wall, drift_rel=drift,
        cytoplasm_velocity_ratio=v_cyto, dt_us=fluid.dt_us, cpu_ms_per_step=cpu_ms,
    )


def _cpu_ms_per_step(result) -> float:
    """CPU ms per step of a 1-rank run: LAMMPS loop time x its "% CPU use" / steps (robust to a shared machine)."""
    import re

    cpu = re.findall(r"([0-9.]+)% CPU use with", result.log_text())
    t = result.timing
    if not cpu or "loop_s" not in t:
        return float("nan")
    return units.S_TO_MS * t["loop_s"] * float(cpu[-1]) / 100.0 / t["steps"]


def leakage(array: ShellArray, types_end: np.ndarray, x_end: np.ndarray, elapsed_us: float,
            fluid: FluidParameters) -> dict:
    """Fluid that crossed the (frozen) shell during the run.

    Plasma now inside, cytoplasm now outside (winding number, :func:`rbcsed.core.geometry.inside_closed_surface`),
    and the normalised figure (fluid within one sphere diameter of the membrane, per viscous time L^2 rho / eta;
    :func:`rbcsed.components.coupling.normalised_leakage`).

    Parameters
    ----------
    array : ShellArray
        The shell array; its initial fluid positions give the number of particles near the membrane.
    types_end : numpy.ndarray of int, shape (n_fluid,)
        Type of every fluid particle at the end (1 plasma, 2 cytoplasm).
    x_end : numpy.ndarray, shape (n_fluid, 3)
        Fluid positions at the end (um).
    elapsed_us : float
        Duration of the run (us), > 0.
    fluid : FluidParameters
        The fluid (density and viscosity of the viscous time).

    Returns
    -------
    dict
        ``plasma_in`` and ``cytoplasm_out`` (int counts) and ``normalised`` (float, crossed fraction of the near
        fluid per viscous time).

    Raises
    ------
    ValueError
        If no fluid particle is near the membrane or ``elapsed_us`` <= 0 (:func:`normalised_leakage`).
    """
    from rbcsed.components.coupling import count_near_membranes, normalised_leakage, viscous_time_us

    inside = inside_closed_surface(x_end, array.vertices_um, array.triangles, box_um=array.box_um)
    plasma_in = int(np.sum(inside & (types_end == PLASMA_TYPE)))
    cyto_out = int(np.sum(~inside & (types_end == CYTOPLASM_TYPE)))
    near = count_near_membranes(array.fluid_um, array.vertices_um, 2.0 * array.vertex_radius_um,
                                box_um=array.box_um)
    t_visc = viscous_time_us(array.box_um, fluid.density_pg_per_um3, fluid.viscosity_pg_per_um_us)
    return {"plasma_in": plasma_in, "cytoplasm_out": cyto_out,
            "normalised": normalised_leakage(plasma_in + cyto_out, near, elapsed_us, t_visc)}


# --- bounce-back coupling (plugin fix rbc/bounceback) ---------------------------------------------------------------
#
# The membrane is impermeable at its own triangles (fix rbc/bounceback, vertices frozen), so the fluid fills the
# lattice up to a thin gap at the membrane and the reference radius is the vertex radius a = R_v itself:
# phi = 4 pi R_v^3 / (3 L^3). k is Darcy's with the plasma's actual volume flux, U = sum_i (m_i / rho_i) v_i / L^3
# (each SPH particle's own volume), k = nu U / g (= (1 - phi) nu <v> / g of rbcsed.validation.sphere_arrays for a
# fluid at its rest density). An optional short-range skin (WCA + friction, pair rbc/noslip) can be added for
# robustness.

BOUNCEBACK_GAP_PER_SPACING = 0.25
"""Lattice sites closer than this many spacings to the membrane sphere (|r - R_v|) are left empty when the fluid is
laid out, so that no particle starts on a triangle; the SPH fluid closes the gap within a few steps."""


def bounceback_shell_array(phi: float, resolution: int, edge_um: float, *, spacing_um: float, gap_per_spacing: float,
                           scene_exclusion: bool = False) -> ShellArray:
    """SC array of one membrane shell of vertex radius R_v = (3 phi / (4 pi))^(1/3) L, for the bounce-back coupling.

    ``phi`` is the vertex-sphere fraction; the fluid is on the lattice minus the sites within ``gap_per_spacing`` dx
    of the sphere r = R_v; inside is cytoplasm (winding number). ``scene_exclusion``: instead, the scenes'
    bounce-back rule (rbcsed.pipeline.scene.compose.fluid_lattice with faces: no site within
    ``rbcsed.components.fluid.BOUNCEBACK_LATTICE_GAP_PER_SPACING`` dx (0.35 dx) of a vertex, a triangle centroid or
    an edge midpoint).

    Parameters
    ----------
    phi : float
        Vertex-sphere fraction 4 pi R_v^3 / (3 L^3), in [0.02, 0.35] (:data:`PHI_RANGE`).
    resolution : int
        Box edge in lattice spacings, an integer >= 8.
    edge_um : float
        Target mean membrane edge (um), in [0.3, 2.0] (:data:`EDGE_RANGE_UM`).
    spacing_um : float
        Fluid lattice spacing dx (um).
    gap_per_spacing : float
        Empty gap around the sphere r = R_v, in spacings (e.g. :data:`BOUNCEBACK_GAP_PER_SPACING`, 0.25), in
        [0, 0.5]; ignored with ``scene_exclusion``.
    scene_exclusion : bool, default False
        Use the scenes' exclusion rule instead of the spherical gap.

    Returns
    -------
    ShellArray
        The array; its ``exclusion_um`` is the gap used (um).

    Raises
    ------
    ParameterError
        If ``phi``, ``edge_um`` or ``gap_per_spacing`` is out of range, ``resolution`` is not an integer >= 8, or the
        vertex radius is below 2 edges.
    """
    phi = check_range("phi", phi, *PHI_RANGE)
    edge_um = check_range("edge_um", edge_um, *EDGE_RANGE_UM, unit="um")
    gap_per_spacing = check_range("gap_per_spacing", gap_per_spacing, 0.0, 0.5)
    if not isinstance(resolution, (int, np.integer)) or resolution < 8:
        raise ParameterError("resolution", resolution, "must be an integer number of spacings >= 8")
    box = resolution * spacing_um
    r_v = (3.0 * phi / (4.0 * math.pi)) ** (1.0 / 3.0) * box
    if r_v < 2.0 * edge_um:
        raise ParameterError("resolution", resolution,
                             f"too coarse for phi {phi}: vertex radius {r_v:.2f} um < 2 edges")
    nv = vertices_for_edge(r_v, edge_um)
    verts, tri = membrane_sphere(nv, r_v)
    verts = verts + box / 2.0
    sites = lattice_sites(resolution, spacing_um)
    if scene_exclusion:
        from scipy.spatial import cKDTree

        from rbcsed.components.fluid import BOUNCEBACK_LATTICE_GAP_PER_SPACING

        t = verts[tri]
        samples = np.vstack([verts, t.mean(axis=1), 0.5 * (t[:, 0] + t[:, 1]), 0.5 * (t[:, 1] + t[:, 2]),
                             0.5 * (t[:, 2] + t[:, 0])])
        d, _ = cKDTree(wrap(samples, box), boxsize=box).query(wrap(sites, box), k=1)
        gap_per_spacing = BOUNCEBACK_LATTICE_GAP_PER_SPACING
        sites = sites[d > gap_per_spacing * spacing_um]
    else:
        r = np.linalg.norm(sites - box / 2.0, axis=1)
        sites = sites[np.abs(r - r_v) > gap_per_spacing * spacing_um]
    inside = inside_closed_surface(sites, verts, tri, box_um=box)
    return ShellArray(resolution, spacing_um, r_v, verts, tri, sites, inside, mean_edge_um(verts, tri),
                      gap_per_spacing * spacing_um, phi)


def write_bounceback_data(path: str | Path, array: ShellArray, density_pg_per_um3: float,
                          particle_mass_pg: float) -> Path:
    """``atom_style hybrid sph molecular`` data file: 1 plasma, 2 cytoplasm, 3 vertices (molecule 1).

    The triangles are written as angles (outward ordered), the vertices wrapped into the box with image flags.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write.
    array : ShellArray
        The shell array (:func:`bounceback_shell_array`).
    density_pg_per_um3 : float
        SPH density rho of every particle (pg/um^3).
    particle_mass_pg : float
        Mass of a fluid particle (pg); the vertices get mass 1.

    Returns
    -------
    pathlib.Path
        The written file (:meth:`rbcsed.lammps.datafile.LammpsData.write`).
    """
    from rbcsed.lammps.datafile import LammpsData, Topology

    nf = len(array.fluid_um)
    b = array.box_um
    data = LammpsData(
        box=np.array([[0.0, b]] * 3), positions=np.vstack([array.fluid_um, wrap(array.vertices_um, b)]),
        types=np.concatenate([np.where(array.fluid_inside, CYTOPLASM_TYPE, PLASMA_TYPE),
                              np.full(len(array.vertices_um), MEMBRANE_TYPE)]),
        masses=np.array([particle_mass_pg, particle_mass_pg, 1.0]), atom_style="hybrid sph molecular",
        molecule_ids=np.concatenate([np.zeros(nf, int), np.ones(len(array.vertices_um), int)]),
        image=np.vstack([np.zeros((nf, 3), int), image_flags(array.vertices_um, b)]),
        sph_rho=density_pg_per_um3, sph_cv=1.0, angles=Topology(array.triangles + nf, 1),
        title="rbcsed coupling check (bounce-back): 1 plasma, 2 cytoplasm, 3 frozen membrane vertices")
    return data.write(path)


BOUNCEBACK_TITLE = ("coupling check, SC array of one frozen membrane shell, bounce-back "
                    "(rbcsed.validation.coupling_shells)")
"""The title line of the bounce-back checks' inputs (shell arrays and flat sheets)."""
BOUNCEBACK_FLUX = """variable        vol_vx atom mass/c_rho_atom*vx
compute         flux plasma reduce sum v_vol_vx
variable        u_sup equal c_flux/vol
"""
"""The plasma's volume flux along x, sum_i (m_i / rho_i) v_i (``c_flux``), and the superficial velocity ``v_u_sup``."""
BOUNCEBACK_TAIL = """variable        vx_plasma equal vcm(plasma,x)
variable        vx_cyto equal vcm(cytoplasm,x)
thermo_style    custom step time v_u_sup v_vx_plasma v_vx_cyto f_bb[2] f_bb[3] f_bb[7]
thermo          {thermo}
thermo_modify   norm no flush yes
run             {relax}
fix             velocity_series all ave/time {every} 1 {every} v_u_sup v_vx_plasma v_vx_cyto file velocity.dat
run             {sample}
write_dump      fluid custom final.dump id type x y z modify sort id
"""
"""The shell check's velocities, thermo and runs, after :data:`BOUNCEBACK_FLUX`."""


def render_bounceback_input(fluid: FluidParameters, *, fluid_block: str, skin_style: str, skin_block: str,
                            drive_block: str, skin_um: float, body: str) -> str:
    """The LAMMPS input of a bounce-back check: ``lammps_inputs/frozen_membranes.lmp.j2`` with ``body`` after it.

    The membrane (type 3, vertices frozen, triangles as angles) reflects the fluid (types 1 and 2) through the
    plugin's ``fix bb fluid rbc/bounceback vertices frozen``; data file ``shell.data``.

    Parameters
    ----------
    fluid : FluidParameters
        The fluid (its pair style; the ghost cutoff is its smoothing length + 1 um).
    fluid_block : str
        The fluid's pair_coeff (and integration) lines.
    skin_style : str
        The skin's pair sub-style with its cutoff (``"rbc/noslip <cutoff>"``), or "" for no skin.
    skin_block : str
        The fluid-membrane pair_coeff line.
    drive_block : str
        The drive's lines.
    skin_um : float
        Neighbour-list skin (um).
    body : str
        The harness's own lines (flux variables, thermo, runs).

    Returns
    -------
    str
        The input script.

    Raises
    ------
    PluginNotBuilt
        If the rbcsed LAMMPS plugin is missing or stale (:func:`rbcsed.plugin.ensure_plugin`).
    """
    return render("frozen_membranes.lmp.j2", title=BOUNCEBACK_TITLE, data_file="shell.data", plugin=ensure_plugin(),
                  plasma=PLASMA_TYPE, cyto=CYTOPLASM_TYPE, memb=MEMBRANE_TYPE, fluid_style=fluid.pair_style_args,
                  coupling_style=skin_style, fluid_block=fluid_block, coupling_block=skin_block, bounceback_fix="bb",
                  drive_block=drive_block, skin=skin_um, comm_cutoff=fluid.smoothing_length_um + 1.0, body=body)


def measure_bounceback_shell(array: ShellArray, *, skin_sigma_um: float | None = None,
                             skin_gamma_factor: float = 0.0, friction_cutoff_um: float | None = None,
                             cross_membrane_sph: bool = True, membrane_dt_guard_us: float | None, reynolds: float,
                             relax_times: float = 6.0, sample_times: float = 1.0, np_ranks: int = 1,
                             workdir: str | Path | None = None, timeout_s: float = 7200) -> CouplingCheckResult:
    """k/a^2 of a frozen membrane shell with bounce-back, a = R_v, against Zick & Homsy at phi = 4 pi R_v^3 / (3 L^3).

    ``skin_sigma_um``: None = no skin (the fluid meets the membrane only through bounce-back); else a WCA core of
    that sigma plus the slip-length friction of :func:`rbcsed.components.fluid.coupling_parameters` x
    ``skin_gamma_factor`` (0: WCA only), with cutoff ``friction_cutoff_um`` (default: the kernel support h), in one
    pair rbc/noslip. ``cross_membrane_sph``: plasma and cytoplasm share one SPH pair (as in the scenes); False: they
    do not see each other.

    Parameters
    ----------
    array : ShellArray
        The shell array (:func:`bounceback_shell_array`); a = its vertex radius R_v.
    skin_sigma_um : float, optional
        WCA sigma of the skin (um); default None, no skin.
    skin_gamma_factor : float, default 0.0
        Factor on the slip-length friction of the skin; 0: WCA only.
    friction_cutoff_um : float, optional
        Cutoff of the skin's friction (um); default the kernel support h.
    cross_membrane_sph : bool, default True
        Plasma and cytoplasm interact by SPH across the membrane.
    membrane_dt_guard_us : float or None
        Upper bound of the timestep (us), e.g. the scenes' membrane guard ``rbcsed.core.constants.SCENE_DT_US``
        (0.0504 us); None: the fluid's own limits.
    reynolds : float
        Target particle Reynolds number.
    relax_times : float, default 6.0
        Relaxation before sampling, in relaxation times.
    sample_times : float, default 1.0
        Sampling, in relaxation times (at least 400 steps).
    np_ranks : int, default 1
        MPI ranks of the LAMMPS run.
    workdir : str or pathlib.Path, optional
        Folder that keeps the run's files; default a temporary folder, removed afterwards.
    timeout_s : float, default 7200
        Wall-time limit of the LAMMPS run (s).

    Returns
    -------
    CouplingCheckResult
        k/a^2 from the plasma's volume flux (block-averaged, with its standard error) against Zick & Homsy, the
        hydrodynamic radius and no-slip offset a_h - R_v (um), the skin's cutoff and friction (0 without skin),
        Reynolds number, leakage, the cytoplasm-to-plasma velocity ratio, steps and cost per step (ms).

    Raises
    ------
    ParameterError
        If the fluid or skin parameters are refused (:func:`rbcsed.components.fluid.plasma`,
        :func:`rbcsed.components.fluid.coupling_parameters`).
    PluginNotBuilt
        If the plugin (fix rbc/bounceback) is missing or stale.
    SimulationFailed
        If the LAMMPS run fails (:func:`rbcsed.lammps.run.run_lammps`, cause diagnosed from the log).
    subprocess.TimeoutExpired
        If the run takes longer than ``timeout_s``.
    InputError
        If the run's velocity series is unusable (:func:`rbcsed.core.inputs.read_ave_time`).
    """
    a = array.vertex_radius_um
    box = array.box_um
    phi = 4.0 * math.pi * a**3 / (3.0 * box**3)
    k_ref = zick_homsy_sc_k_over_a2(phi) * a * a
    probe = plasma("morris", spacing_um=array.spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA)
    nu = probe.kinematic_viscosity_um2_per_us
    g = reynolds * nu**2 / (k_ref * 2.0 * a)
    v_pore = 5.0 * k_ref * g / (nu * (1.0 - phi))
    fluid = plasma("morris", spacing_um=array.spacing_um, max_velocity_um_per_us=v_pore, length_scale_um=a,
                   body_acceleration_um_per_us2=g, membrane_dt_guard_us=membrane_dt_guard_us,
                   **BODY_PLASMA)
    fluid_types = f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}" if cross_membrane_sph else None
    if fluid_types:
        fluid_block = render("blocks/fluid.lmp.j2", fluid=fluid.template_params(), fluid_group="fluid",
                             fluid_types=fluid_types, pair_hybrid=True)
    else:
        fluid_block = "\n".join(
            render("blocks/fluid.lmp.j2", fluid=fluid.template_params(), fluid_group="fluid", fluid_types=str(t),
                   pair_hybrid=True) for t in (PLASMA_TYPE, CYTOPLASM_TYPE))
        fluid_block = fluid_block.replace("fix             fluid_integrate fluid sph", "", 1)
        fluid_block += f"\npair_coeff      {PLASMA_TYPE} {CYTOPLASM_TYPE} none"
    skin_style = ""
    skin_block = f"pair_coeff      {PLASMA_TYPE}*{CYTOPLASM_TYPE} {MEMBRANE_TYPE} none"
    dpd_cutoff = dpd_gamma = 0.0
    if skin_sigma_um is not None:
        base = coupling_parameters(fluid, fluid_types=f"{PLASMA_TYPE}*{CYTOPLASM_TYPE}",
                                   membrane_types=str(MEMBRANE_TYPE), membrane_edge_um=array.edge_um,
                                   wca_sigma_um=skin_sigma_um, dpd_cutoff_um=friction_cutoff_um)
        dpd_cutoff, dpd_gamma = base.dpd_cutoff_um, base.dpd_gamma * skin_gamma_factor
        skin_style = f"rbc/noslip {max(base.wca_cutoff_um, dpd_cutoff)!r}"
        skin_block = (f"pair_coeff      {PLASMA_TYPE}*{CYTOPLASM_TYPE} {MEMBRANE_TYPE} rbc/noslip "
                      f"{base.wca_epsilon!r} {skin_sigma_um!r} {dpd_gamma!r} {dpd_cutoff!r}")
    drive = {"mode": "uniform", "acceleration_um_per_us2": g, "direction": "x"}
    drive_block = render("blocks/driving.lmp.j2", drive=drive, fluid_group="plasma", solid_group="membrane")
    tau = relaxation_time_us(box, k_ref, nu)
    every = 10
    relax = max(every, round(relax_times * tau / fluid.dt_us / every) * every)
    sample = max(40 * every, round(sample_times * tau / fluid.dt_us / every) * every)
    tail = BOUNCEBACK_TAIL.format(thermo=max(1, (relax + sample) // 10), relax=relax, sample=sample, every=every)
    text = render_bounceback_input(fluid, fluid_block=fluid_block, skin_style=skin_style, skin_block=skin_block,
                                   drive_block=drive_block, skin_um=0.3 * fluid.spacing_um,
                                   body=BOUNCEBACK_FLUX + tail)
    with tempfile.TemporaryDirectory(prefix="rbcsed-coupling-bb-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        write_bounceback_data(wd / "shell.data", array, fluid.density_pg_per_um3, fluid.particle_mass_pg)
        (wd / "in.shell").write_text(text)
        t0 = time.perf_counter()
        res = run_lammps(wd / "in.shell", wd, np=np_ranks, timeout_s=timeout_s)
        wall = time.perf_counter() - t0
        cols = read_ave_time(wd / "velocity.dat", "velocity series")
        _, types, x_end = read_dump(wd / "final.dump")
        cpu_ms = _cpu_ms_per_step(res)
    u = cols["v_u_sup"]
    v_cyto = float(cols["v_vx_cyto"].mean() / cols["v_vx_plasma"].mean())
    k_series = darcy_permeability_um2(u, fluid.viscosity_pg_per_um_us, fluid.density_pg_per_um3 * g) / (a * a)
    est = block_average(k_series)
    half = len(k_series) // 2
    drift = float(k_series[half:].mean() / k_series[:half].mean() - 1.0)
    leak = leakage(array, types, x_end, (relax + sample) * fluid.dt_us, fluid)
    a_h = hydrodynamic_radius_um(est.mean * a * a, box)
    return CouplingCheckResult(
        variant="bounceback" + ("" if skin_sigma_um is None else f" + skin sigma {skin_sigma_um:g} um, "
                                                                 f"friction x {skin_gamma_factor:g}")
        + ("" if cross_membrane_sph else ", no cross-membrane SPH"),
        phi=phi, resolution=array.resolution, edge_um=array.edge_um, n_vertices=len(array.vertices_um),
        cytoplasm=bool(array.n_cytoplasm), vertex_radius_um=a, radius_um=a, k_over_a2=est.mean,
        k_over_a2_err=est.stderr, k_over_a2_reference=zick_homsy_sc_k_over_a2(phi), hydrodynamic_radius_um=a_h,
        noslip_offset_um=a_h - a, dpd_cutoff_um=dpd_cutoff, dpd_gamma=dpd_gamma,
        reynolds=particle_reynolds_number(float(u.mean()), a, nu), leak_plasma_in=leak["plasma_in"],
        leak_cytoplasm_out=leak["cytoplasm_out"], leakage_per_viscous_time=leak["normalised"], steps=relax + sample,
        ms_per_step=units.S_TO_MS * res.timing.get("loop_s", float("nan")) / max(1, res.timing.get("steps", 1)),
        pair_percent=res.timing.get("Pair", float("nan")), wall_s=wall, drift_rel=drift,
        cytoplasm_velocity_ratio=v_cyto, dt_us=fluid.dt_us, cpu_ms_per_step=cpu_ms)


def _last_thermo_value(log: str, column: str) -> float:
    header, value = None, float("nan")
    for line in log.splitlines():
        parts = line.split()
        if column in parts:
            header = parts
            continue
        if header and len(parts) == len(header):
            try:
                value = float(parts[header.index(column)])
            except ValueError:
                header = None
    return value


# --- flat membranes: slip length ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SlipResult:
    """Body-force (Poiseuille) flow of plasma between two frozen flat membranes with the bounce-back coupling."""

    gap_um: float
    """membrane-to-membrane distance H"""
    effective_gap_um: float
    """H_eff: distance between the no-slip planes that give the measured flux"""
    slip_length_um: float
    """b = (H_eff - H) / 2 (> 0: the fluid slips; < 0: the no-slip plane lies inside the slab)"""
    spacing_um: float
    flux_um2_per_us: float
    leak: int
    steps: int
    dt_us: float

    @property
    def slip_per_spacing(self) -> float:
        return self.slip_length_um / self.spacing_um


def flat_sheet(nx: int, ny: int, lx_um: float, ly_um: float, z_um: float) -> tuple[np.ndarray, np.ndarray]:
    """Periodic triangulated plane z = ``z_um``, triangles oriented with normal +z.

    Rows j of ``nx`` vertices at y = j ly/ny, x = (i + (j mod 2)/2) lx/nx (ny even), two triangles per vertex.

    Parameters
    ----------
    nx : int
        Vertices per row.
    ny : int
        Number of rows, even.
    lx_um, ly_um : float
        Periodic lengths of the plane along x and y (um).
    z_um : float
        Height of the plane (um).

    Returns
    -------
    vertices : numpy.ndarray, shape (nx ny, 3)
        Vertex positions (um).
    triangles : numpy.ndarray of int64, shape (2 nx ny, 3)
        Vertex indices of each triangle (periodic across the box edges), normal +z.

    Raises
    ------
    ParameterError
        If ``ny`` is odd.
    """
    if ny % 2:
        raise ParameterError("ny", ny, "must be even (the rows alternate their offset)")
    ex, ey = lx_um / nx, ly_um / ny
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    verts = np.column_stack([((i + 0.5 * (j % 2)) * ex).ravel(), (j * ey).ravel(), np.full(nx * ny, z_um)])

    def vid(ii, jj):
        return (jj % ny) * nx + (ii % nx)

    tris = []
    for jj in range(ny):
        for ii in range(nx):
            if jj % 2 == 0:  # even row: the next row is offset by +ex/2
                a, b, c, d = vid(ii, jj), vid(ii + 1, jj), vid(ii, jj + 1), vid(ii - 1, jj + 1)
            else:
                a, b, c, d = vid(ii, jj), vid(ii + 1, jj), vid(ii + 1, jj + 1), vid(ii, jj + 1)
            tris.append((a, b, c))
            tris.append((a, c, d))
    tri = np.array(tris, dtype=np.int64)
    # orient every triangle to +z using the minimum-image edge vectors
    e1 = verts[tri[:, 1]] - verts[tri[:, 0]]
    e2 = verts[tri[:, 2]] - verts[tri[:, 0]]
    for e in (e1, e2):
        e[:, :2] = minimum_image(e[:, :2], (lx_um, ly_um))
    flip = np.cross(e1, e2)[:, 2] < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return verts, tri


FLAT_INPUT_TAIL = """variable        flux_z equal c_flux/(lx*ly)
thermo_style    custom step time v_flux_z f_bb[2] f_bb[7]
thermo          {thermo}
thermo_modify   norm no flush yes
run             {relax}
fix             flux_series all ave/time {every} 1 {every} v_flux_z file flux.dat
run             {sample}
write_dump      fluid custom final.dump id type x y z modify sort id
"""
"""The flat-sheet check's flux per unit area, thermo and runs, after :data:`BOUNCEBACK_FLUX`."""


def measure_flat_slip(gap_um: float, *, spacing_um: float, edge_um: float, skin_sigma_um: float,
                      friction_cutoff_um: float, gamma_factor: float = 1.0, lattice_gap_per_spacing: float,
                      acceleration_um_per_us2: float, relax_viscous_times: float = 1.5,
                      sample_viscous_times: float = 0.5, membrane_dt_guard_us: float | None, np_ranks: int = 1,
                      workdir: str | Path | None = None, timeout_s: float = 3600) -> SlipResult:
    """Slip length of the bounce-back coupling on a flat membrane: plasma (type 1) between two frozen triangulated
    planes a distance ``gap_um`` apart, the other fluid (type 2, undriven, no SPH contact with the plasma) beyond
    them; every plasma particle gets m g along x. The plasma's volume flux per unit width Q = sum_i V_i v_i / (Lx Ly)
    (V_i = m / rho_i) is compared with plane Poiseuille flow between no-slip planes H_eff apart, restricted to the
    slab of width H (the fluid exists only there):

        Q = g / (2 nu) (H_eff^2 H / 4 - H^3 / 12)    ->    H_eff,   b = (H_eff - H) / 2.

    Parameters
    ----------
    gap_um : float
        Requested membrane-to-membrane distance H (um), rounded to a whole number of spacings.
    spacing_um : float
        Fluid lattice spacing dx (um).
    edge_um : float
        Target membrane edge (um); adapted so that the sheets fill the box.
    skin_sigma_um : float
        WCA sigma of the rbc/noslip skin (um).
    friction_cutoff_um : float
        Cutoff of the skin's friction (um).
    gamma_factor : float, default 1.0
        Factor on the slip-length friction of :func:`rbcsed.components.fluid.coupling_parameters`.
    lattice_gap_per_spacing : float
        Lattice sites closer than this many spacings to a plane are left empty (e.g.
        :data:`BOUNCEBACK_GAP_PER_SPACING`, 0.25).
    acceleration_um_per_us2 : float
        Body acceleration g of the plasma along x (um/us^2).
    relax_viscous_times : float, default 1.5
        Relaxation before sampling, in viscous times H^2 / nu.
    sample_viscous_times : float, default 0.5
        Sampling, in viscous times H^2 / nu (at least 400 steps).
    membrane_dt_guard_us : float or None
        Upper bound of the timestep (us), e.g. the scenes' membrane guard ``rbcsed.core.constants.SCENE_DT_US``
        (0.0504 us); None: the fluid's own limits.
    np_ranks : int, default 1
        MPI ranks of the LAMMPS run.
    workdir : str or pathlib.Path, optional
        Folder that keeps the run's files; default a temporary folder, removed afterwards.
    timeout_s : float, default 3600
        Wall-time limit of the LAMMPS run (s).

    Returns
    -------
    SlipResult
        H and H_eff (um), the slip length b (um), the mean flux Q (um^2/us), the number of fluid particles that
        ended on the other side of a membrane, the steps and the timestep (us).

    Raises
    ------
    ParameterError
        If the fluid parameters are refused (:func:`rbcsed.components.fluid.plasma`).
    PluginNotBuilt
        If the plugin (fix rbc/bounceback, pair rbc/noslip) is missing or stale.
    SimulationFailed
        If the LAMMPS run fails (:func:`rbcsed.lammps.run.run_lammps`, cause diagnosed from the log).
    subprocess.TimeoutExpired
        If the run takes longer than ``timeout_s``.
    InputError
        If the run's flux series is unusable (:func:`rbcsed.core.inputs.read_ave_time`).
    """
    from rbcsed.lammps.datafile import LammpsData, Topology

    nx = max(4, int(round(11.0 * spacing_um / edge_um)))
    lx = nx * edge_um
    n_site_x = int(round(lx / spacing_um))
    lx = n_site_x * spacing_um  # the fluid lattice fills the box exactly; the edge adapts (~edge_um)
    ny = 2 * max(2, int(round(lx / (edge_um * math.sqrt(3.0)))))
    ly = lx
    n_gap = int(round(gap_um / spacing_um))
    lz = 2.0 * n_gap * spacing_um
    z1, z2 = 0.25 * lz + 0.5 * spacing_um, 0.75 * lz + 0.5 * spacing_um
    h = z2 - z1
    va, ta = flat_sheet(nx, ny, lx, ly, z1)
    vb, tb = flat_sheet(nx, ny, lx, ly, z2)
    verts = np.vstack([va, vb])
    tri = np.vstack([ta, tb + len(va)])
    g1 = (np.arange(n_site_x) + 0.5) * spacing_um
    gz = (np.arange(int(round(lz / spacing_um))) + 0.5) * spacing_um
    sites = np.stack(np.meshgrid(g1, g1, gz, indexing="ij"), axis=-1).reshape(-1, 3)
    z = sites[:, 2]
    keep = (np.abs(z - z1) > lattice_gap_per_spacing * spacing_um) & (np.abs(z - z2) > lattice_gap_per_spacing
                                                                      * spacing_um)
    sites = sites[keep]
    is_plasma = (sites[:, 2] > z1) & (sites[:, 2] < z2)
    nu_probe = plasma("morris", spacing_um=spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                      body_acceleration_um_per_us2=0.0, **BODY_PLASMA).kinematic_viscosity_um2_per_us
    g = acceleration_um_per_us2
    v_max = g * h * h / (8.0 * nu_probe)
    fluid = plasma("morris", spacing_um=spacing_um, max_velocity_um_per_us=max(v_max, 1e-3), length_scale_um=h,
                   body_acceleration_um_per_us2=g, membrane_dt_guard_us=membrane_dt_guard_us,
                   **BODY_PLASMA)
    nu = fluid.kinematic_viscosity_um2_per_us
    nf = len(sites)
    data = LammpsData(
        box=np.array([[0.0, lx], [0.0, ly], [0.0, lz]]), positions=np.vstack([sites, verts]),
        types=np.concatenate([np.where(is_plasma, PLASMA_TYPE, CYTOPLASM_TYPE), np.full(len(verts), MEMBRANE_TYPE)]),
        masses=np.array([fluid.particle_mass_pg, fluid.particle_mass_pg, 1.0]), atom_style="hybrid sph molecular",
        molecule_ids=np.concatenate([np.zeros(nf, int), np.repeat([1, 2], len(va))]),
        sph_rho=fluid.density_pg_per_um3, sph_cv=1.0, angles=Topology(tri + nf, 1),
        title="rbcsed flat-membrane slip check: 1 plasma, 2 outer fluid, 3 frozen membrane vertices")
    base = coupling_parameters(fluid, fluid_types="1*2", membrane_types="3", membrane_edge_um=edge_um,
                               wca_sigma_um=skin_sigma_um, dpd_cutoff_um=friction_cutoff_um)
    gamma = base.dpd_gamma * gamma_factor
    fluid_block = "\n".join(render("blocks/fluid.lmp.j2", fluid=fluid.template_params(), fluid_group="fluid",
                                   fluid_types=str(t), pair_hybrid=True) for t in (PLASMA_TYPE, CYTOPLASM_TYPE))
    fluid_block += f"\npair_coeff      {PLASMA_TYPE} {CYTOPLASM_TYPE} none"
    skin_block = (f"pair_coeff      {PLASMA_TYPE}*{CYTOPLASM_TYPE} {MEMBRANE_TYPE} rbc/noslip {base.wca_epsilon!r} "
                  f"{skin_sigma_um!r} {gamma!r} {friction_cutoff_um!r}")
    drive_block = (f"fix             drive_fluid plasma addforce {fluid.particle_mass_pg * g!r} 0.0 0.0")
    t_visc = h * h / nu
    every = 10
    relax = max(every, round(relax_viscous_times * t_visc / fluid.dt_us / every) * every)
    sample = max(40 * every, round(sample_viscous_times * t_visc / fluid.dt_us / every) * every)
    tail = FLAT_INPUT_TAIL.format(thermo=max(1, (relax + sample) // 10), relax=relax, sample=sample, every=every)
    text = render_bounceback_input(fluid, fluid_block=fluid_block,
                                   skin_style=f"rbc/noslip {max(base.wca_cutoff_um, friction_cutoff_um)!r}",
                                   skin_block=skin_block, drive_block=drive_block, skin_um=0.3 * spacing_um,
                                   body=BOUNCEBACK_FLUX + tail)
    with tempfile.TemporaryDirectory(prefix="rbcsed-slip-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        data.write(wd / "shell.data")
        (wd / "in.slip").write_text(text)
        run_lammps(wd / "in.slip", wd, np=np_ranks, timeout_s=timeout_s)
        flux = read_ave_time(wd / "flux.dat", "flux series")["v_flux_z"]
        _, types, x_end = read_dump(wd / "final.dump")
    q = float(flux.mean())  # sum_i V_i v_i / (Lx Ly)
    # H_eff^2 = (4 / H) (2 nu Q / g + H^3 / 12)
    h_eff = math.sqrt(4.0 / h * (2.0 * nu * q / g + h**3 / 12.0))
    zf = wrap(x_end[:, 2], lz)
    inside_now = (zf > z1) & (zf < z2)
    leak = int(np.sum(inside_now != (types == PLASMA_TYPE)))
    return SlipResult(gap_um=h, effective_gap_um=h_eff, slip_length_um=0.5 * (h_eff - h), spacing_um=spacing_um,
                      flux_um2_per_us=q, leak=leak, steps=relax + sample, dt_us=fluid.dt_us)
