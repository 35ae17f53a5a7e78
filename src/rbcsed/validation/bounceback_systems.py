"""Small LAMMPS systems that exercise the plugin's ``fix rbc/bounceback`` (bounce-back of fluid particles on moving
membrane triangles): momentum conservation and leakage (tests/test_bounceback.py).

System: a periodic cube of side ``box_um`` holding one spherical membrane shell (golden-spiral points triangulated
by their convex hull, :func:`rbcsed.validation.coupling_shells.membrane_sphere`), its edges harmonic springs at their
rest lengths (one bond type per 1 % class of rest length), its area and volume held by the plugin's fix
rbc/areavolume (so that the shell does not fold up: a self-intersecting surface has no inside), the triangles the
angles of the data file (``angle_style zero``), and a fluid (SPH: Morris or SDPD,
:func:`rbcsed.components.fluid.plasma`) on the lattice (i + 1/2) dx, inside (cytoplasm, type 2) and outside
(plasma, type 1), minus the sites within ``gap_per_spacing`` dx of a vertex. The fluid couples to the membrane only
through the bounce-back (no WCA, no friction): every non-crossing is the fix's.

Motion: the shell starts with the velocity ``shell_velocity_um_per_us`` and the fluid with random velocities of
standard deviation ``fluid_velocity_um_per_us`` (or an equal and opposite body force, ``drive_um_per_us2`` on the
shell, net force zero: a sedimenting shell), so that fluid particles hit moving, deforming triangles every step.

Leakage: fluid particles whose side of the membrane (winding number, :func:`rbcsed.core.geometry.inside_closed_surface`)
at any dumped frame differs from their side at step 0.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rbcsed.components.fluid import BODY_PLASMA, plasma
from rbcsed.core.constants import (
    BODY_TEMPERATURE_K,
    FLUID_PROBE_VELOCITY_UM_PER_US,
    FLUID_SPACING_UM,
    PLASMA_DENSITY_PG_PER_UM3,
)
from rbcsed.core.errors import check_range
from rbcsed.core.units import PA_S_TO_MICRO_VISCOSITY
from rbcsed.lammps.datafile import LammpsData, Topology
from rbcsed.lammps.run import run_lammps
from rbcsed.pipeline.scene import layout
from rbcsed.plugin import ensure_plugin

PLASMA_TYPE, CYTOPLASM_TYPE, MEMBRANE_TYPE = 1, 2, 3
SYSTEM_GAP_PER_SPACING = 0.3
"""Fluid sites within this many spacings of a vertex are left out of the test system of :func:`run_system` (the
validation's choice: no particle starts on the shell)."""
SYSTEM_VERTEX_MASS_PG = 20.0
"""Vertex mass of the test system's shell (pg) in :func:`run_system`; the validation's choice."""


@dataclass(frozen=True)
class BounceResult:
    n_fluid: int
    n_vertices: int
    steps: int
    collisions: float
    rescues: float
    leaked: int
    """Fluid particles on the other side of the membrane than at step 0, at any dumped frame."""
    momentum_drift_rel: float
    """max_t |P(t) - P(0)| / (sum_i m_i |v_i(0)|): total momentum change relative to the momentum scale."""
    momentum_scale: float
    dt_us: float
    ranks: int


def _edges(tri: np.ndarray) -> np.ndarray:
    e = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def build_system(*, box_um: float, radius_um: float, n_vertices: int = 162, spacing_um: float,
                 gap_per_spacing: float, vertex_mass_pg: float):
    """The bounce-back test system: one spherical membrane shell in a periodic cube of fluid (module docstring).

    The shell (:func:`rbcsed.validation.coupling_shells.membrane_sphere`, centred in the box) has one harmonic bond
    type per 1 % class of edge rest length; the fluid sites (i + 1/2) dx closer than ``gap_per_spacing`` dx to a
    vertex are left out, those inside the shell are cytoplasm (type 2), the others plasma (type 1), with the mass
    and density of the Morris plasma at ``spacing_um`` (:func:`rbcsed.components.fluid.plasma`). The atoms are the
    fluid first, then the vertices (type 3, molecule 1); the triangles are the data file's angles.

    Parameters
    ----------
    box_um : float
        Side of the periodic cube (um), >= 4 ``spacing_um``.
    radius_um : float
        Shell radius (um), between 2 ``spacing_um`` and 0.45 ``box_um``.
    n_vertices : int, default 162
        Vertices of the shell.
    spacing_um : float
        Fluid lattice spacing dx (um), > 0.
    gap_per_spacing : float
        Fluid sites within this many dx of a vertex are removed.
    vertex_mass_pg : float
        Mass of a membrane vertex (pg).

    Returns
    -------
    tuple of (LammpsData, numpy.ndarray, numpy.ndarray)
        The data (``atom_style hybrid sph molecular``), the bond rest lengths per bond type (um; type i + 1 at
        index i), and the triangles (0-based vertex indices of the data's atoms, i.e. counted after the fluid).

    Raises
    ------
    ParameterError
        If ``box_um`` < 4 ``spacing_um``, ``radius_um`` is outside [2 ``spacing_um``, 0.45 ``box_um``], or
        ``spacing_um`` is not > 0.
    """
    from rbcsed.core.geometry import inside_closed_surface
    from rbcsed.validation.coupling_shells import membrane_sphere

    box_um = check_range("box_um", box_um, 4.0 * spacing_um, None, unit="um")
    radius_um = check_range("radius_um", radius_um, 2.0 * spacing_um, 0.45 * box_um, unit="um")
    verts, tri = membrane_sphere(n_vertices, radius_um)
    verts = verts + box_um / 2.0
    n = int(round(box_um / spacing_um))
    g = (np.arange(n) + 0.5) * spacing_um
    sites = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    d = np.linalg.norm(sites[:, None, :] - verts[None, :, :], axis=2).min(axis=1)
    sites = sites[d > gap_per_spacing * spacing_um]
    inside = inside_closed_surface(sites, verts, tri, box_um=box_um)
    edges = _edges(tri)
    rest = np.linalg.norm(verts[edges[:, 0]] - verts[edges[:, 1]], axis=1)
    classes = np.round(np.log(rest / rest.min()) / math.log(1.01)).astype(int)
    uniq, btype = np.unique(classes, return_inverse=True)
    r0 = np.array([rest[btype == k].mean() for k in range(len(uniq))])
    nf = len(sites)
    fluid = plasma("morris", spacing_um=spacing_um, max_velocity_um_per_us=FLUID_PROBE_VELOCITY_UM_PER_US,
                   body_acceleration_um_per_us2=0.0, **BODY_PLASMA)
    data = LammpsData(
        box=np.array([[0.0, box_um]] * 3), positions=np.vstack([sites, verts]),
        types=np.concatenate([np.where(inside, CYTOPLASM_TYPE, PLASMA_TYPE), np.full(len(verts), MEMBRANE_TYPE)]),
        masses=np.array([fluid.particle_mass_pg, fluid.particle_mass_pg, vertex_mass_pg]),
        atom_style="hybrid sph molecular",
        molecule_ids=np.concatenate([np.zeros(nf, int), np.ones(len(verts), int)]),
        sph_rho=fluid.density_pg_per_um3, sph_cv=1.0,
        bonds=Topology(edges + nf, btype + 1), angles=Topology(tri + nf, 1),
        title="rbcsed bounce-back test: 1 plasma, 2 cytoplasm, 3 membrane vertices")
    return data, r0, tri


INPUT = """# rbcsed: fix rbc/bounceback test system (rbcsed.validation.bounceback_systems)
units           micro
atom_style      hybrid sph molecular
boundary        p p p
newton          on
atom_modify     map array
read_data       system.data
plugin load     {plugin}
group           fluid type 1 2
group           membrane type 3
bond_style      harmonic
{bond_coeffs}
angle_style     zero nocoeff
angle_coeff     *
fix             shape membrane rbc/areavolume A0 {A0} V0 {V0} ka {ka} kd {kd} kv {kv}
pair_style      hybrid/overlay {pair_style}
pair_coeff      1*2 1*2 {pair_name} {pair_coeff}
pair_coeff      * 3 none
special_bonds   lj/coul 1.0 1.0 1.0
neighbor        {skin} bin
neigh_modify    every 1 delay 0 check yes
comm_modify     vel yes cutoff {comm_cutoff}
velocity        fluid create {v_fluid_temp} {seed} dist gaussian mom no rot no loop geom
velocity        membrane set {vs} 0.0 0.0
fix             fluid_integrate fluid sph
fix             membrane_integrate membrane nve
{drive}
fix             bb fluid rbc/bounceback vertices moving position {position}
timestep        {dt}
variable        px equal mass(all)*vcm(all,x)
variable        py equal mass(all)*vcm(all,y)
variable        pz equal mass(all)*vcm(all,z)
thermo_style    custom step v_px v_py v_pz f_bb[1] f_bb[2] f_bb[3] f_bb[7]
thermo_modify   norm no flush yes format float %.17g
thermo          {every}
dump            frames all custom {every} frames.dump id type xu yu zu
dump_modify     frames sort id format float %.12g
run             {steps}
"""


def run_system(*, fluid_kind: str = "morris", box_um: float, radius_um: float, steps: int = 1000,
               shell_velocity_um_per_us: float, fluid_velocity_um_per_us: float, drive_um_per_us2: float,
               viscosity_Pa_s: float, correct_position: bool = True, np_ranks: int = 1, every: int = 50,
               workdir: str | Path | None = None, timeout_s: float = 600) -> BounceResult:
    """Run the test system with ``fix rbc/bounceback`` (no thermostat) and measure momentum drift and leakage.

    The system is :func:`build_system` at the scenes' spacing ``FLUID_SPACING_UM`` (module docstring), with
    :data:`SYSTEM_GAP_PER_SPACING` and :data:`SYSTEM_VERTEX_MASS_PG`. A fluid viscosity below plasma's (e.g. 1/10)
    makes the random fluid motion last many steps (more collisions per run). ``correct_position=False``
    runs the fix with ``position no``: velocities are reflected but the crossed particles stay where they are -- a
    broken reflection that the leakage count must catch.

    Parameters
    ----------
    fluid_kind : str, default "morris"
        SPH fluid: ``"morris"`` or ``"sdpd"`` (:func:`rbcsed.components.fluid.plasma`).
    box_um : float
        Side of the periodic cube (um).
    radius_um : float
        Shell radius (um).
    steps : int, default 1000
        Steps to run.
    shell_velocity_um_per_us : float
        Initial velocity of the shell along x (um/us).
    fluid_velocity_um_per_us : float
        Standard deviation of the fluid's random initial velocities per component (um/us).
    drive_um_per_us2 : float
        Acceleration of the shell's vertices along z (um/us^2), balanced by an equal and opposite total force on the
        fluid (net force zero: a sedimenting shell); 0: no drive.
    viscosity_Pa_s : float
        Dynamic viscosity of the fluid (Pa s).
    correct_position : bool, default True
        False renders the fix with ``position no`` (see above).
    np_ranks : int, default 1
        MPI ranks.
    every : int, default 50
        Steps between thermo rows (momentum, fix tallies) and dumped frames.
    workdir : str or pathlib.Path, optional
        Folder kept with the run's files; default a temporary folder.
    timeout_s : float, default 600
        Wall-time limit of the LAMMPS run (s).

    Returns
    -------
    BounceResult
        Fluid particles and vertices, steps, the fix's collisions and rescues (its vector elements 2 and 3 at the
        end), the leaked fluid particles over the dumped frames, the largest total momentum change over the thermo
        rows divided by the momentum scale (total mass x the larger of the two initial speeds, plus the shell's mass
        x |drive| x the run time), that scale, the timestep (us) and the ranks.

    Raises
    ------
    ParameterError
        If :func:`build_system` or :func:`rbcsed.components.fluid.plasma` refuses a parameter.
    PluginNotBuilt
        If the rbcsed LAMMPS plugin is missing or stale (:func:`rbcsed.plugin.ensure_plugin`).
    SimulationFailed
        If LAMMPS exits with an error (:func:`rbcsed.lammps.run.run_lammps`).
    """
    from rbcsed.core.geometry import inside_closed_surface

    data, r0, tri = build_system(box_um=box_um, radius_um=radius_um, spacing_um=FLUID_SPACING_UM,
                                 gap_per_spacing=SYSTEM_GAP_PER_SPACING, vertex_mass_pg=SYSTEM_VERTEX_MASS_PG)
    nf = int(np.sum(data.types != MEMBRANE_TYPE))
    vmax = max(1.0, shell_velocity_um_per_us + 4.0 * fluid_velocity_um_per_us)  # um/us: sets c0 and dt
    fluid = plasma(fluid_kind, spacing_um=FLUID_SPACING_UM, max_velocity_um_per_us=vmax,
                   body_acceleration_um_per_us2=0.0, viscosity_pg_per_um_us=viscosity_Pa_s * PA_S_TO_MICRO_VISCOSITY,
                   density_pg_per_um3=PLASMA_DENSITY_PG_PER_UM3, temperature_K=BODY_TEMPERATURE_K)
    if fluid_kind == "sdpd":
        pair_style, pair_coeff = fluid.pair_style_args, (f"{fluid.density_pg_per_um3!r} "
                                                         f"{fluid.sound_speed_um_per_us!r} "
                                                         f"{fluid.smoothing_length_um!r}")
    else:
        pair_style, pair_coeff = fluid.pair_style_args, (f"{fluid.density_pg_per_um3!r} "
                                                         f"{fluid.sound_speed_um_per_us!r} "
                                                         f"{fluid.viscosity_pg_per_um_us!r} "
                                                         f"{fluid.smoothing_length_um!r}")
    # velocity create takes a temperature: kB T = m sigma_v^2 (units micro: kB in pg um^2 / (us^2 K))
    from rbcsed.core.units import kbt_micro

    t_equiv = fluid.particle_mass_pg * fluid_velocity_um_per_us**2 / kbt_micro(1.0)
    k_spring = 500.0  # pg/us^2 (harmonic K: E = K (r - r0)^2)
    bond_coeffs = "\n".join(f"bond_coeff      {i + 1} {k_spring!r} {float(r)!r}" for i, r in enumerate(r0))
    from rbcsed.components.mesh import enclosed_volume, surface_area

    verts0 = data.positions[nf:]
    shape = {"A0": repr(float(surface_area(verts0, tri))), "V0": repr(float(enclosed_volume(verts0, tri))),
             "ka": 2000.0, "kd": 500.0, "kv": 2000.0}  # pg/us^2, pg/us^2, pg/(um us^2): the shell keeps its shape
    drive = ""
    if drive_um_per_us2:
        n_v = len(data.positions) - nf
        f_v = float(drive_um_per_us2 * data.masses[MEMBRANE_TYPE - 1])
        f_f = -f_v * n_v / nf
        drive = (f"fix             drive_membrane membrane addforce 0.0 0.0 {f_v!r}\n"
                 f"fix             drive_fluid fluid addforce 0.0 0.0 {f_f!r}")
    text = INPUT.format(plugin=ensure_plugin(), pair_name=fluid.pair_style, **shape, bond_coeffs=bond_coeffs,
                        pair_style=pair_style, pair_coeff=pair_coeff,
                        skin=0.3, comm_cutoff=fluid.smoothing_length_um + 1.0, v_fluid_temp=repr(t_equiv),
                        seed=4711, vs=repr(shell_velocity_um_per_us), drive=drive,
                        position="yes" if correct_position else "no", dt=repr(fluid.dt_us), every=every,
                        steps=steps)
    with tempfile.TemporaryDirectory(prefix="rbcsed-bb-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        data.write(wd / "system.data")
        (wd / "in.bb").write_text(text)
        res = run_lammps(wd / "in.bb", wd, np=np_ranks, timeout_s=timeout_s)
        thermo = _thermo(res.log_text())
        frames = _frames(wd / "frames.dump")
    nv = len(data.positions) - nf
    side0 = None
    leaked = np.zeros(nf, bool)
    for pos in frames:
        verts = pos[nf:]
        side = inside_closed_surface(pos[:nf], verts, tri, box_um=box_um)
        if side0 is None:
            side0 = side
        leaked |= side != side0
    p = thermo[:, 1:4]
    # momentum scale: total mass x the largest speed set at step 0, plus the momentum the drive gives the shell
    m_total = nf * fluid.particle_mass_pg + nv * data.masses[MEMBRANE_TYPE - 1]
    m_shell = nv * data.masses[MEMBRANE_TYPE - 1]
    scale = float(m_total * max(shell_velocity_um_per_us, fluid_velocity_um_per_us)
                  + m_shell * abs(drive_um_per_us2) * steps * fluid.dt_us)
    drift = float(np.max(np.linalg.norm(p - p[0], axis=1)) / scale)
    return BounceResult(n_fluid=nf, n_vertices=nv, steps=steps, collisions=float(thermo[-1, 5]),
                        rescues=float(thermo[-1, 6]), leaked=int(leaked.sum()), momentum_drift_rel=drift,
                        momentum_scale=scale, dt_us=fluid.dt_us, ranks=np_ranks)


def _thermo(log: str) -> np.ndarray:
    rows, on = [], False
    for line in log.splitlines():
        parts = line.split()
        if parts[:2] == ["Step", "v_px"]:
            on = True
            continue
        if on:
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                on = False
    return np.array(rows)


def _frames(path: Path) -> list[np.ndarray]:
    lines = Path(path).read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        if lines[i].startswith("ITEM: NUMBER OF ATOMS"):
            n = int(lines[i + 1])
            j = i + 2
            while not lines[j].startswith("ITEM: ATOMS"):
                j += 1
            arr = np.loadtxt(lines[j + 1: j + 1 + n], ndmin=2)
            arr = arr[np.argsort(arr[:, 0])]
            out.append(arr[:, 2:5])
            i = j + 1 + n
        else:
            i += 1
    return out


# --- leakage of a whole scene over a long run --------------------------------------------------------------------
@dataclass(frozen=True)
class SceneLeakage:
    """Fluid particles of a bounce-back scene that crossed a membrane during a run, checked on dumped frames."""

    ranks: int
    steps: int
    """Steps the run was asked for."""
    steps_done: int
    """Step of the last frame checked."""
    check_every: int
    frames_checked: int
    crossings: int
    """Distinct fluid particles whose cell (winding number: which cell holds it, or none) at some checked frame
    differs from their cell at step 0 (the frame after the scene's set-up minimisation)."""
    crossings_per_frame_max: int
    particles: int
    """Fluid particles (plasma + cytoplasm)."""
    n_cells: int
    phi: float
    box_um: float
    dt_us: float
    collisions: float
    """Bounces of the fix over the run (its vector element 2)."""
    rescues: float
    unresolved: float
    status: str
    """The scene's health status (ok | failed | incomplete)."""
    scene_check: dict
    """The scene's own end-of-run check (rbcsed.pipeline.scene.health.leakage_record: side at the end against the fluid
    type written at composition); when the health record has none (a failed run), the same check on the last frame
    the run wrote (``final.*.dump``), or {} if there is no such frame."""
    wall_s: float


def _cell_owner(atoms: dict, triangles: np.ndarray, derived: dict) -> np.ndarray:
    """Index of the cell holding each fluid particle (-1: plasma), sorted by atom ID (winding number)."""
    from rbcsed.core.geometry import inside_any_cell

    n_cells = derived["n_cells"]
    nv = derived["n_membrane_atoms"] // n_cells
    mem = atoms["type"] == derived["types"]["membrane"]
    xm = atoms["x"][mem].reshape(n_cells, nv, 3)
    return inside_any_cell(atoms["x"][~mem], [(xm[c], triangles) for c in range(n_cells)],
                           box_um=derived["box_edge_um"])


def scene_leakage(spec, *, np_ranks: int = 1, check_every: int = 5000, packing=None, correct_position: bool = True,
                  fluid_kick_um_per_us: float, fix_only: bool = False, frozen_cells: bool = False,
                  workdir: str | Path | None = None,
                  timeout_s: float | None = None) -> SceneLeakage:
    """Run the sedimentation scene of ``spec`` (its ``fluid.coupling`` must be ``bounceback``) and count the fluid
    particles that crossed a membrane: every ``check_every`` steps all atoms are dumped and each fluid particle's
    cell is found by winding number (:func:`rbcsed.core.geometry.inside_any_cell`); any change from step 0 is a
    crossing.

    ``correct_position=False`` renders the fix with ``position no`` (velocities reflected, crossed particles left
    where they are: a broken reflection that this count and the scene's own check must catch).
    ``fluid_kick_um_per_us`` > 0 gives the fluid random Gaussian velocities of that standard deviation per component
    after the set-up (``velocity create``, zero net momentum), so that a short run hits the membranes often (a
    sedimenting scene's fluid moves ~1e-3 um/us and, 0.35 dx from the triangles at the start, barely reaches them
    in a few hundred steps). ``fix_only`` zeroes the fluid-membrane pair forces (the thin WCA core and the friction
    of rbc/noslip: epsilon = gamma = 0), so that only the fix keeps the fluid out, as in :func:`run_system` (with
    the friction on, the fluid near a membrane moves with it and a short run has few collisions). ``frozen_cells``
    stops integrating the membrane vertices and renders the fix with ``vertices frozen``: static cells, which a
    kicked fluid cannot blow up (a vertex is lighter than a fluid particle).

    Parameters
    ----------
    spec : rbcsed.pipeline.scene.spec.SceneSpec
        The scene; ``fluid.coupling`` must be ``bounceback`` and ``run`` a fixed step count.
    np_ranks : int, default 1
        MPI ranks.
    check_every : int, default 5000
        Steps between the checked frames (and the fix tallies), in [1, the run's steps].
    packing : rbcsed.pipeline.scene.packing.Packing, optional
        The cells' packing, passed to :func:`rbcsed.pipeline.scene.compose.compose`; default None, the scene packs
        its own.
    correct_position : bool, default True
        False renders the fix with ``position no`` (see above).
    fluid_kick_um_per_us : float
        Standard deviation of the fluid's random velocities per component after the set-up (um/us), in [0, 10];
        0: no kick.
    fix_only : bool, default False
        Zero the fluid-membrane pair forces (see above).
    frozen_cells : bool, default False
        Freeze the membrane vertices (see above).
    workdir : str or pathlib.Path, optional
        Folder kept with the scene and its run; default a temporary folder.
    timeout_s : float, optional
        Wall-time limit of the run (s); default None, no limit.

    Returns
    -------
    SceneLeakage
        The crossings (distinct particles, and the most in one frame), the frames checked and the last one's step,
        the fix's collisions, rescues and unresolved crossings (its vector elements 2, 3 and 7 at the last tally),
        the scene's health status and its own leakage check, and the scene's size, phi, box, timestep and wall time.

    Raises
    ------
    ParameterError
        If ``spec.fluid.coupling`` is not ``bounceback``, ``spec.run`` has no fixed step count, ``check_every`` is
        outside [1, steps], ``fluid_kick_um_per_us`` is outside [0, 10] um/us, or the scene cannot be composed.
    RuntimeError
        If the rendered scene input has no ``fix rbc/bounceback ... vertices moving`` line, or (``frozen_cells``)
        no membrane integration line.
    """
    import time

    from rbcsed.components.cellshape import cell_template
    from rbcsed.core.errors import ParameterError
    from rbcsed.pipeline.scene.compose import compose
    from rbcsed.pipeline.scene.health import leakage_record, read_final_dump
    from rbcsed.pipeline.scene.run import run_scene

    if spec.fluid.coupling != "bounceback":
        raise ParameterError("fluid.coupling", spec.fluid.coupling, "must be bounceback for scene_leakage")
    steps = spec.run.fixed_steps
    if steps is None:
        raise ParameterError("run.n_steps", steps, "must be set (a fixed step count) for scene_leakage")
    check_every = int(check_range("check_every", check_every, 1, steps))
    kick = check_range("fluid_kick_um_per_us", fluid_kick_um_per_us, 0.0, 10.0, unit="um/us")
    scene = compose(spec, packing=packing)
    triangles = cell_template(spec.cells.vertices_per_cell).triangles
    with tempfile.TemporaryDirectory(prefix="rbcsed-leak-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        scene_dir = wd / "scene"
        resolved = scene.write(scene_dir)
        derived = resolved.derived
        text = (scene_dir / layout.RENDERED["input"]).read_text()
        fix_line = "rbc/bounceback vertices moving"
        if fix_line not in text:
            raise RuntimeError("the scene input has no fix rbc/bounceback line to check")
        if frozen_cells:
            integrate = "fix             membrane_integrate membrane nve"
            if integrate not in text:
                raise RuntimeError("the scene input has no membrane integration line to remove")
            text = text.replace(integrate, "# (frozen cells) " + integrate).replace(
                fix_line, fix_line.replace("moving", "frozen"))
            fix_line = fix_line.replace("moving", "frozen")
        if not correct_position:
            text = text.replace(fix_line, fix_line + " position no")
        run_line = next(ln for ln in text.splitlines() if ln.startswith("run "))
        extra = (f"dump            leak_check all custom {check_every} run/leak.*.dump id type mol x y z ix iy iz\n"
                 f"dump_modify     leak_check sort id format float %.10g\n"
                 f"fix             leak_bb all ave/time {check_every} 1 {check_every} f_rbc_bounceback[2] "
                 f"f_rbc_bounceback[3] f_rbc_bounceback[7] file run/bounceback.dat\n")
        if fix_only:
            lines = text.splitlines()
            for k, ln in enumerate(lines):
                parts = ln.split()
                if parts[:1] == ["pair_coeff"] and len(parts) == 8 and parts[3] == "rbc/noslip":
                    parts[4] = parts[6] = "0.0"  # epsilon, gamma
                    lines[k] = " ".join(parts)
            text = "\n".join(lines) + "\n"
        if kick > 0.0:
            from rbcsed.core.units import kbt_micro

            t_equiv = scene.params["fluid"]["particle_mass_pg"] * kick**2 / kbt_micro(1.0)
            extra = f"velocity        fluid create {t_equiv!r} 4711 dist gaussian\n" + extra
        text = text.replace(run_line + "\n", extra + run_line + "\n", 1)
        (scene_dir / layout.RENDERED["input"]).write_text(text)
        t0 = time.perf_counter()
        health = run_scene(scene_dir, np=np_ranks, timeout_s=timeout_s)
        wall = time.perf_counter() - t0
        frames = sorted((scene_dir / "run").glob("leak.*.dump"), key=lambda p: int(p.name.split(".")[1]))
        owner0, ever, per_frame, last = None, None, [], 0
        for f in frames:
            try:
                atoms = read_final_dump(f, derived["box_edge_um"])
            except (StopIteration, ValueError):  # a frame cut short by a crash
                continue
            owner = _cell_owner(atoms, triangles, derived)
            if owner0 is None:
                owner0, ever = owner, np.zeros(len(owner), bool)
            moved = owner != owner0
            ever |= moved
            per_frame.append(int(moved.sum()))
            last = int(f.name.split(".")[1])
        tallies = np.zeros(3)
        bb = scene_dir / "run" / "bounceback.dat"
        if bb.exists():
            rows = [ln.split() for ln in bb.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
            if rows:
                tallies = np.array([float(v) for v in rows[-1][1:4]])
        scene_check = health.leakage or {}
        finals = sorted((scene_dir / "run").glob("final.*.dump"))
        if not scene_check and finals:  # a failed run still wrote its last frame: the same check on it
            scene_check = leakage_record(read_final_dump(finals[-1], derived["box_edge_um"]), triangles, derived)
    return SceneLeakage(
        ranks=np_ranks, steps=steps, steps_done=last, check_every=check_every, frames_checked=len(per_frame),
        crossings=int(ever.sum()) if ever is not None else 0, crossings_per_frame_max=max(per_frame, default=0),
        particles=int(derived["n_fluid_atoms"]), n_cells=int(derived["n_cells"]),
        phi=float(derived.get("phi_achieved") or spec.box.phi), box_um=float(derived["box_edge_um"]),
        dt_us=float(derived["dt_us"]), collisions=float(tallies[0]), rescues=float(tallies[1]),
        unresolved=float(tallies[2]), status=str(health.status), scene_check=dict(scene_check), wall_s=wall)


def demo_leakage_spec(L_um: float, phi: float, steps: int = 100000, check_every: int = 5000, seed: int = 1):
    """The scene of the long leakage check (benchmarks/leakage_long.py): the demo preset with bounce-back coupling.

    The demo preset's sedimentation scene (config/config.yaml: 162-vertex cells, Morris plasma, S = 5, gravity
    x 500; epsilon 2.5 kBT) with ``fluid.coupling: bounceback`` in a box of ``L_um``, a fixed step count and few
    outputs (thermo every 1000 steps, trajectory every ``check_every``, series every 10, one restart at the end).

    Parameters
    ----------
    L_um : float
        Box edge (um).
    phi : float
        Hematocrit (cell volume fraction).
    steps : int, default 100000
        Fixed step count of the run.
    check_every : int, default 5000
        Steps between trajectory frames.
    seed : int, default 1
        Random seed of the scene.

    Returns
    -------
    rbcsed.pipeline.scene.spec.SceneSpec
        The scene spec, for :func:`scene_leakage`.

    Raises
    ------
    ParameterError
        If the configuration cannot be loaded or the scene spec refuses the values.
    """
    from rbcsed.pipeline.config import load_config
    from rbcsed.pipeline.scene.spec import from_workflow_config

    cfg = load_config(check_scenes=False)
    spec = from_workflow_config(cfg["scene"], kind="sedimentation", phi=phi, epsilon_kBT=2.5, seed=seed)
    return spec.with_overrides({
        "box": {"L_um": L_um}, "fluid": {"coupling": "bounceback"},
        "run": {"n_steps": steps, "duration_tau": None},
        "output": {"thermo_every": 1000, "trajectory_every": check_every, "series_every": 10,
                   "restart_every": steps},
    })
