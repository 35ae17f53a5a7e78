"""Compose a scene from its spec: which components it holds, the data file, the input script, the MDAnalysis topology.

A scene is a set of components (ARCHITECTURE.md, "Scenes hold only what they need"):

=============  =====================================================  ==========================================
component      present when                                           LAMMPS block (``lammps_inputs/blocks``)
=============  =====================================================  ==========================================
membrane       always (the cells)                                     ``membrane.lmp.j2``
contact        >= 2 cells (WCA between vertices of different cells)   ``contact.lmp.j2``
fluid          ``fluid.kind`` sdpd | morris                           ``fluid.lmp.j2``
coupling       with fluid (fluid-membrane no-slip, impermeability)    ``coupling.lmp.j2``
attraction     ``attraction.epsilon_kBT`` > 0                         ``attraction.lmp.j2``
gravity        kind sedimentation (``gravity.enabled``)               ``gravity.lmp.j2`` -> ``driving.lmp.j2``
thermostat     ``fluid.kind`` none (implicit solvent)                 ``thermostat.lmp.j2``
outputs        always                                                 ``outputs.lmp.j2``
restart        always                                                 ``restart.lmp.j2``
=============  =====================================================  ==========================================

A component that is off leaves no line in the rendered input (its block is not included, no pair sub-style is
declared) and no particles in the data file (no fluid: no fluid atoms, atom style ``molecular`` instead of
``hybrid sph molecular``). The rendered input's header lists the components present.

Atom types: without fluid 1 membrane vertices; with fluid 1 plasma outside the cells, 2 the cytoplasm inside them
(the same fluid, labelled so that leakage can be counted) and 3 membrane vertices (:func:`atom_types`). Atom IDs:
vertices first, cell after cell (molecule ID = cell ID), then fluid; the membrane-only topology file therefore
matches the membrane-only DCD frame for frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rbcsed.components import adhesion
from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.components.membrane import (
    MembraneModuli,
    cell_topology,
    membrane_block,
    membrane_coefficients,
    membrane_timestep_guard_us,
    published_moduli,
)
from rbcsed.core import units
from rbcsed.core.artifact import Artifact
from rbcsed.core.constants import RBC_EQUIVALENT_RADIUS_UM
from rbcsed.core.errors import ParameterError
from rbcsed.lammps.datafile import LammpsData
from rbcsed.lammps.env import plugin_path
from rbcsed.lammps.render import render
from rbcsed.pipeline.scene import layout
from rbcsed.pipeline.scene import timescales as T
from rbcsed.pipeline.scene.derived import SceneDerived, lattice_spacing_um
from rbcsed.pipeline.scene.packing import Packing, pack
from rbcsed.pipeline.scene.spec import SceneSpec
from rbcsed.pipeline.scene.timescales import TimeScales

CELL_DENSITY_PG_PER_UM3 = 1.1
"""RBC density ~1.10 g/cm^3 (plasma 1.0205 + drho 80 kg/m^3, reference notes): vertex mass = rho V_cell / Nv."""

CONTACT_EPSILON_KBT = 50.0
"""WCA strength of the cell-cell contact, 50 kBT: even through the centre of the largest triangle of another cell
(edge 1.32 x the mean, where the WCA energy is still 0.66 epsilon at sigma = 0.75 mean edge) a vertex meets a
barrier of 33 kBT."""

CONTACT_SIGMA_PER_EDGE = 0.75
"""Default WCA diameter of the cell-cell contact in mean edge lengths. A vertex passing through a triangle of edge
l comes within l / sqrt(3) of its corners, so every triangle is a barrier if 2^(1/6) sigma > l_max / sqrt(3);
the meshes of rbcsed.components.mesh have l_max <= 1.32 mean edge, i.e. sigma >= 0.68 mean edge (0.75 with a
10 % margin)."""

THERMALISE_DAMP_US = 50.0
"""Damping time of the thermalisation stage of an implicit-solvent run (lammps_inputs/scene.lmp.j2). Measured on the
demo's phi 0.25 scene: with 1 us the fast (spring) modes are at 310 K after 20 us but the slow shape modes are
overdamped and keep absorbing energy, so the weakly damped run then falls to ~260 K; with 50 us for 200 us the
membrane potential energy has plateaued and the run stays at 300-310 K."""

THERMALISE_DAMPING_TIMES = 4.0
"""Length of the thermalisation stage in units of its damping time (200 us; at most 1/10 of the run)."""


def thermalisation(dt_us: float, n_steps: int, series_every: int) -> dict:
    """The thermalisation stage of an implicit-solvent run.

    THERMALISE_DAMPING_TIMES damping times (at most a tenth of the run), a whole number of sampling intervals.

    Parameters
    ----------
    dt_us : float
        The timestep (us).
    n_steps : int
        The run's step count.
    series_every : int
        Steps between samples of the series; the stage lasts a multiple of it, at least one.

    Returns
    -------
    dict
        ``damp_us`` (:data:`THERMALISE_DAMP_US`) and ``steps`` (int).
    """
    steps = min(THERMALISE_DAMPING_TIMES * THERMALISE_DAMP_US / dt_us, 0.1 * n_steps)
    steps = max(series_every, int(round(steps / series_every)) * series_every)
    return {"damp_us": THERMALISE_DAMP_US, "steps": int(steps)}


LANGEVIN_DT_FRACTION = 0.1
"""The Langevin thermostat needs dt <= 0.1 damp to resolve its relaxation."""

ALL_COMPONENTS = ("membrane", "contact", "fluid", "coupling", "attraction", "gravity", "thermostat", "outputs",
                  "restart")

FLUID_EXCLUSION_PER_SIGMA = 1.05
"""Fluid sites closer than 1.05 sigma (WCA energy < 0.25 epsilon) to a membrane vertex are left empty."""

NEIGHBOR_SKIN_UM = 0.3
"""Neighbour-list skin (``neighbor 0.3 bin``): atoms move < skin/2 between list rebuilds (``check yes``)."""

FLUID_OUT_TYPE = 1
FLUID_IN_TYPE = 2


def atom_types(with_fluid: bool) -> dict:
    """The LAMMPS atom types of a scene, with or without fluid.

    Without fluid the vertices are type 1; with fluid the plasma outside the cells is 1, the cytoplasm inside them 2
    and the vertices 3 (fluid types first: pair_coeff needs I <= J, and the coupling block writes ``pair_coeff FLUID
    MEMBRANE``).

    Parameters
    ----------
    with_fluid : bool
        Whether the scene holds an explicit fluid.

    Returns
    -------
    dict
        ``membrane``, ``fluid_out`` (plasma), ``fluid_in`` (cytoplasm) and ``n_types``; the fluid types are None
        without fluid.
    """
    if with_fluid:
        return {"membrane": 3, "fluid_out": FLUID_OUT_TYPE, "fluid_in": FLUID_IN_TYPE, "n_types": 3}
    return {"membrane": 1, "fluid_out": None, "fluid_in": None, "n_types": 1}

FILES = layout.RENDERED
"""The files a rendered scene folder holds, by role (named once, in :mod:`rbcsed.pipeline.scene.layout`)."""
TOPOLOGY_ATOM_STYLE = "id resid type x y z"
"""MDAnalysis ``atom_style`` of ``topology.data``: ``Universe("topology.data", "traj.dcd", format="DATA",
atom_style=TOPOLOGY_ATOM_STYLE)``; residues are cells (resid = LAMMPS molecule ID = cell ID)."""


@dataclass
class Scene:
    """A composed scene: everything needed to write its directory."""

    spec: SceneSpec
    packing: Packing
    components: list
    data: LammpsData
    topology: LammpsData
    params: dict
    coeffs: object = None
    """The membrane coefficients (rbcsed.components.membrane.MembraneCoefficients): writes the per-triangle rest
    areas."""
    derived: dict = field(default_factory=dict)
    """What ``scene.json`` holds under ``derived``: :attr:`quantities` (``SceneDerived.to_json``) and the counts,
    time scales and component parameters."""
    quantities: SceneDerived | None = None
    """The scene's derived quantities (phi, plasma volume, drive, G, timestep), computed once
    (:mod:`rbcsed.pipeline.scene.derived`): the template, scene.json, the analysis metadata and the report read them."""

    def input_text(self) -> str:
        return render("scene.lmp.j2", **self.params)

    def record(self) -> SceneRecord:
        """The scene's record, what ``scene.json`` holds.

        Returns
        -------
        SceneRecord
        """
        return SceneRecord(spec=self.spec, components=list(self.components), derived=self.derived,
                           packing=self.packing.record, files=dict(FILES), topology_atom_style=TOPOLOGY_ATOM_STYLE)

    def write(self, out_dir: str | Path) -> SceneRecord:
        """Write the data file, input script, topology and the scene record ``scene.json`` into ``out_dir``.

        Parameters
        ----------
        out_dir : str or Path
            The scene folder (created if missing).

        Returns
        -------
        SceneRecord
            What ``scene.json`` holds.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        self.data.write(out / FILES["data"])
        self.coeffs.write_local_area_file(out / FILES["local_area"])
        self.topology.write(out / FILES["topology"])
        _atomic_write(out / FILES["input"], self.input_text())
        _atomic_write(out / FILES["packing"], json.dumps(self.packing.record, indent=2) + "\n")
        record = self.record()
        record.write(out / FILES["spec"], indent=2)
        return record


@dataclass
class SceneRecord(Artifact):
    """``scene.json``: the record of a rendered scene (one dataclass per artifact, :mod:`rbcsed.core.artifact`).

    ``spec`` is the scene's validated spec; ``components`` the components it holds (module docstring);
    ``derived`` everything computed from the spec once: the :class:`rbcsed.pipeline.scene.derived.SceneDerived`
    quantities, the counts, ``n_steps``, the ``time_scales`` (:class:`rbcsed.pipeline.scene.timescales.TimeScales`,
    also as :attr:`time_scales`), ``start`` (``packing`` or ``scene``: the end of a finished scene) and the
    component parameters; ``packing`` the packing's record; ``files`` the scene folder's file names;
    ``topology_atom_style`` the MDAnalysis ``atom_style`` of the topology."""

    SCHEMA = "scene.schema.json"
    SCHEMA_VERSION = 2
    WHAT = "scene record"

    spec: SceneSpec
    components: list
    derived: dict
    packing: dict
    files: dict
    topology_atom_style: str

    @property
    def time_scales(self) -> TimeScales:
        """The scene's time scales (``derived.time_scales``)."""
        return TimeScales.from_json(self.derived["time_scales"])

    @classmethod
    def from_json(cls, data, *, source="JSON document") -> SceneRecord:
        """Build the record from a parsed ``scene.json`` (schema-checked, then the spec validated).

        Parameters
        ----------
        data : dict
            The document.
        source : str or Path
            Where it came from, named in an error.

        Returns
        -------
        SceneRecord

        Raises
        ------
        rbcsed.core.inputs.InputError
            If the document breaks the schema or its spec is not a valid scene spec (names the key).
        """
        from rbcsed.core.inputs import InputError

        cls.validate(data, source=source)
        try:
            spec = SceneSpec.from_json(data["spec"])
        except ParameterError as exc:
            raise InputError(source, f"key spec.{exc.name}", exc.allowed, exc.value, show_value=True) from None
        return cls(**{**cls._fields_from_json(data), "spec": spec})


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


# --- physics of the components --------------------------------------------------------------------------------------
def membrane_moduli(spec: SceneSpec) -> MembraneModuli:
    """The spec's published moduli set scaled by its rigidity factors, with the scene's volume penalty.

    The set is ``cells.moduli_set`` (default economides2021: the set validated against the Mills et al. 2004
    stretching data), scaled by its rigidity factors, with the scene's volume penalty (``cells.volume_modulus_Pa``),
    at the scene temperature.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec.

    Returns
    -------
    MembraneModuli

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the moduli set is unknown or a scaled modulus leaves its allowed range.
    """
    base = published_moduli(spec.cells.moduli_set, temperature_K=spec.temperature_K,
                            volume_modulus_Pa=spec.cells.volume_modulus_Pa)
    return base.scaled(shear_modulus_N_per_m=spec.cells.shear_modulus_scale,
                       bending_rigidity_J=spec.cells.bending_rigidity_scale)


def attraction_parameters(spec: SceneSpec, mesh) -> dict:
    """The attraction's coefficients (kBT and LAMMPS micro units) for either potential.

    See :func:`rbcsed.components.adhesion.attraction_parameters`; morse: D0 = epsilon kBT, alpha = 1 / width.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (its ``attraction`` and temperature).
    mesh : rbcsed.components.mesh.CellMesh
        The cell template (its vertex density sets the gauss amplitudes).

    Returns
    -------
    dict
        The coefficients of :func:`rbcsed.components.adhesion.attraction_parameters`.

    Raises
    ------
    ValueError
        Gauss only: the pair potential has no attractive minimum.
    """
    return adhesion.attraction_parameters(spec.attraction, mesh, spec.temperature_K)


def contact_parameters(spec: SceneSpec, edge_um: float) -> dict:
    """WCA cell-cell contact: sigma = contact_sigma_um or 0.75 x mean edge; cutoff 2^(1/6) sigma.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``cells.contact_sigma_um``, the temperature).
    edge_um : float
        The mean edge of the cell mesh (um).

    Returns
    -------
    dict
        ``sigma_um`` and ``cutoff_um`` (um), ``epsilon_kBT`` (:data:`CONTACT_EPSILON_KBT`) and ``epsilon_micro``
        (pg um^2/us^2).
    """
    sigma = spec.cells.contact_sigma_um or CONTACT_SIGMA_PER_EDGE * edge_um
    return {
        "sigma_um": sigma,
        "cutoff_um": 2.0 ** (1.0 / 6.0) * sigma,
        "epsilon_kBT": CONTACT_EPSILON_KBT,
        "epsilon_micro": CONTACT_EPSILON_KBT * units.kbt_micro(spec.temperature_K),
    }


def gravity_force_per_cell_micro(spec: SceneSpec, cell_volume_um3: float) -> float:
    """F = amplification drho g V_cell in micro force units (nN).

    drho kg/m^3 -> pg/um^3 (x 1e-3), g m/s^2 -> um/us^2 (x 1e-6). Paper values give 0.074 pN for V = 94 um^3
    (Darras et al. 2022, Eq. 2).

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (its ``gravity``: amplification, drho, g; used whether gravity is enabled or not).
    cell_volume_um3 : float
        The volume of one cell (um^3).

    Returns
    -------
    float
        The gravity force on one cell (nN).
    """
    g = spec.gravity
    return (g.amplification * g.drho_kg_per_m3 * units.KG_PER_M3_TO_MICRO_DENSITY
            * g.g_m_per_s2 * units.M_PER_S2_TO_MICRO_ACCELERATION * cell_volume_um3)


def capillary_number(spec: SceneSpec, force_cell_micro: float) -> float:
    """Ca = eta v_Stokes / mu0 of one cell settling under the (amplified) gravity.

    Viscous stress over membrane shear modulus. Ca << 1: cells keep their shape (the real sedimentation, Ca ~
    1e-4); Ca ~ 1: strongly deformed. mu0 of the spec's moduli set (:func:`membrane_moduli`); v in um/us = m/s.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (the physical plasma viscosity, the moduli set).
    force_cell_micro : float
        The gravity force on one cell (nN); 0 without gravity.

    Returns
    -------
    float
        The capillary number; 0 without a force.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the spec's moduli cannot be built (:func:`membrane_moduli`).
    """
    if not force_cell_micro:
        return 0.0
    eta = plasma_viscosity_pg_per_um_us(spec)
    v_m_per_s = T.stokes_velocity_um_per_us(force_cell_micro, eta, radius_um=RBC_EQUIVALENT_RADIUS_UM)
    mu0 = membrane_moduli(spec).shear_modulus_N_per_m
    return eta * units.MICRO_VISCOSITY_TO_PA_S * v_m_per_s / mu0


# --- timestep ------------------------------------------------------------------------------------------------------
def plasma_parameters(spec: SceneSpec, L: float, spacing_um: float, acceleration_um_per_us2: float,
                      force_cell: float, mesh, coeffs, vertex_mass: float):
    """The fluid's parameters (:func:`rbcsed.components.fluid.plasma`), or None for an implicit solvent.

    ``spacing_um`` is the lattice constant of the box (:func:`rbcsed.pipeline.scene.derived.lattice_spacing_um`), so
    that the particle mass rho0 a^3 is the rest mass of a lattice cell; ``acceleration_um_per_us2`` the plasma
    particles' body acceleration
    (:attr:`rbcsed.pipeline.scene.derived.SceneDerived.plasma_acceleration_um_per_us2`). The fluid is simulated with
    the time-mapped viscosity eta / S (:func:`simulated_viscosity_pg_per_um_us`). The sound speed must keep the
    Mach number <= 0.1 for the largest flow velocity of the simulation, estimated as twice the Stokes velocity of
    one free cell under the (amplified) gravity ``force_cell`` at that viscosity (a gel sediments slower), and at
    least 1e-3 um/us.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``fluid``, temperature, seed).
    L : float
        The box edge (um), the flow's length scale.
    spacing_um : float
        The fluid lattice constant a (um).
    acceleration_um_per_us2 : float
        The plasma particles' body acceleration (um/us^2).
    force_cell : float
        The gravity force on one cell (nN), for the velocity estimate.
    mesh : rbcsed.components.mesh.CellMesh
        The cell template.
    coeffs : rbcsed.components.membrane.MembraneCoefficients
        The membrane coefficients.
    vertex_mass : float
        The mass of a membrane vertex (pg); with ``mesh`` and ``coeffs`` it sets the membrane timestep guard.

    Returns
    -------
    rbcsed.components.fluid.FluidParameters or None
        The fluid, run on the plugin's pair style (``plugin_pair``); None for ``fluid.kind`` none.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If :func:`rbcsed.components.fluid.plasma` refuses the parameters.
    """
    if spec.fluid.kind == "none":
        return None
    from rbcsed.components.fluid import plasma
    from rbcsed.core.constants import PLASMA_DENSITY_PG_PER_UM3

    eta_sim = simulated_viscosity_pg_per_um_us(spec)
    v_max = max(1e-3, 2.0 * T.stokes_velocity_um_per_us(force_cell, eta_sim, radius_um=RBC_EQUIVALENT_RADIUS_UM))
    # eta_sim through Pa s and back (x 1e-3 x 1e3), the arithmetic by which LAMMPS got it until now: its last bit
    # (0.24000000000000002 at S = 5) is kept so that the demo's trajectories stay those of tests/data/demo_tables;
    # drop the round trip when a physics change regenerates those tables
    fluid = plasma(spec.fluid.kind, spacing_um=spacing_um, max_velocity_um_per_us=v_max,
                   length_scale_um=L, body_acceleration_um_per_us2=acceleration_um_per_us2,
                   viscosity_pg_per_um_us=eta_sim * units.MICRO_VISCOSITY_TO_PA_S * units.PA_S_TO_MICRO_VISCOSITY,
                   density_pg_per_um3=PLASMA_DENSITY_PG_PER_UM3, temperature_K=spec.temperature_K,
                   membrane_dt_guard_us=membrane_timestep_guard_us(mesh, coeffs, vertex_mass), seed=spec.seed)
    # the scene loads the plugin before its pair_style line: Morris runs on the plugin's rbc/morris (the same
    # forces as sph/taitwater/morris, a cheaper loop)
    return replace(fluid, plugin_pair=True)


def plasma_viscosity_pg_per_um_us(spec: SceneSpec) -> float:
    """The physical plasma viscosity of the spec in the simulation's units (the config gives it in mPa s).

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``fluid.viscosity_mPa_s``).

    Returns
    -------
    float
        eta (pg/(um us)).
    """
    return spec.fluid.viscosity_mPa_s * units.MILLIPA_S_TO_MICRO_VISCOSITY


def simulated_viscosity_pg_per_um_us(spec: SceneSpec) -> float:
    """The plasma (and cytoplasm) viscosity the simulation uses: the physical one over the time mapping S.

    See :mod:`rbcsed.pipeline.scene.timescales`.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``fluid.viscosity_mPa_s``, ``fluid.time_mapping_S``).

    Returns
    -------
    float
        eta / S (pg/(um us)).
    """
    return plasma_viscosity_pg_per_um_us(spec) / spec.fluid.time_mapping_S


def scene_time_scales(spec: SceneSpec, mesh, vertex_mass: float, force_cell: float, dt_us: float, fluid,
                      contact: dict, attraction: dict | None) -> TimeScales:
    """The scene's :class:`~rbcsed.pipeline.scene.timescales.TimeScales`.

    tau_membrane of the spec's moduli and plasma, settling, momentum and viscous times, the run's step count from
    ``run.duration_tau`` (or ``run.n_steps``), and the dimensionless numbers. Refuses a time mapping S beyond its
    guards (``fluid.time_mapping_S``).

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec.
    mesh : rbcsed.components.mesh.CellMesh
        The cell template (its diameter and vertex count).
    vertex_mass : float
        The mass of a membrane vertex (pg).
    force_cell : float
        The gravity force on one cell (nN); 0 without gravity.
    dt_us : float
        The simulated timestep (us); the physical one is S dt_us.
    fluid : rbcsed.components.fluid.FluidParameters or None
        The fluid; None for an implicit solvent (Langevin dynamics).
    contact : dict
        The contact's parameters (:func:`contact_parameters`).
    attraction : dict or None
        The attraction's parameters (:func:`attraction_parameters`), or None if the scene has no attraction.

    Returns
    -------
    TimeScales

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the time mapping S exceeds its guards (:func:`rbcsed.pipeline.scene.timescales.check_time_mapping`), or
        the moduli cannot be built (:func:`membrane_moduli`).
    """
    S = spec.fluid.time_mapping_S
    eta = plasma_viscosity_pg_per_um_us(spec)
    cell_mass = vertex_mass * mesh.nv
    diameter = 2.0 * float(np.max(np.hypot(mesh.vertices_um[:, 0], mesh.vertices_um[:, 1])))
    mu0 = membrane_moduli(spec).shear_modulus_N_per_m
    tau_mem = T.membrane_relaxation_time_us(eta, diameter, mu0)
    a = RBC_EQUIVALENT_RADIUS_UM
    v_stokes = T.stokes_velocity_um_per_us(force_cell, eta, radius_um=a) if force_cell else 0.0
    tau_settle = diameter / v_stokes if v_stokes > 0 else None
    if fluid is not None:
        rho = fluid.density_pg_per_um3
        tau_mom = T.stokes_momentum_time_us(cell_mass, eta, radius_um=a)
        tau_visc = T.viscous_time_us(eta, rho, radius_um=a)
        reynolds = T.particle_reynolds(rho, v_stokes, eta, radius_um=a)
        T.check_time_mapping(S, tau_membrane_us=tau_mem, tau_momentum_us=tau_mom, tau_viscous_us=tau_visc,
                             reynolds=reynolds)
        tau_motion, unit_name, unit_us = None, "tau_membrane", tau_mem
        dynamics, inertial = "stokes", S**2 * max(tau_mom, tau_visc)
    else:
        tau_mom = spec.fluid.langevin_damp_us
        tau_visc, reynolds = None, 0.0
        tau_motion = T.cell_motion_time_us(cell_mass, spec.fluid.langevin_damp_us, spec.temperature_K,
                                           distance_um=T.CELL_MOTION_DISTANCE_UM)
        unit_name, unit_us, dynamics, inertial = "tau_cell_motion", tau_motion, "langevin", tau_mom
    dt_phys = S * dt_us
    every = math.lcm(spec.output.series_every, spec.output.trajectory_every)
    n_steps = (T.steps_for_duration(spec.run.duration_tau, unit_us, dt_phys, multiple_of=every)
               if spec.run.duration_tau is not None else spec.run.fixed_steps)
    ratio = None
    if attraction is not None and force_cell:
        kbt = units.kbt_micro(spec.temperature_K)
        f_adh = T.face_to_face_force_micro(
            mesh.vertices_um, lambda r: kbt * adhesion.pair_force_kBT_per_um(r, attraction),
            cutoff_um=attraction["cutoff_um"], contact_cutoff_um=contact["cutoff_um"])
        ratio = force_cell / f_adh if f_adh > 0 else None
    elif attraction is not None:
        ratio = 0.0
    t_sim = n_steps * dt_phys
    return TimeScales(
        dynamics=dynamics, time_mapping_S=S, tau_membrane_us=tau_mem, tau_settling_us=tau_settle,
        tau_momentum_us=tau_mom, tau_viscous_us=tau_visc, tau_cell_motion_us=tau_motion, run_time_unit=unit_name,
        run_time_unit_us=unit_us, dt_simulated_us=dt_us, dt_physical_us=dt_phys, n_steps=n_steps,
        simulated_time_us=t_sim, simulated_time_over_tau_membrane=t_sim / tau_mem,
        simulated_time_over_run_unit=t_sim / unit_us, mapped_inertial_time_us=inertial,
        reynolds=S**2 * reynolds, capillary_number=capillary_number(spec, force_cell), gravity_over_adhesion=ratio)


def plasma_coupling(spec: SceneSpec, fluid, edge_um: float):
    """The scene's fluid-membrane coupling (:func:`rbcsed.components.fluid.coupling_parameters`), or None.

    The coupling acts between the plasma and cytoplasm types and the membrane type; None without fluid.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``fluid.coupling``, seed).
    fluid : rbcsed.components.fluid.FluidParameters or None
        The fluid (:func:`plasma_parameters`).
    edge_um : float
        The mean edge of the cell mesh (um).

    Returns
    -------
    rbcsed.components.fluid.CouplingParameters or None

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If :func:`rbcsed.components.fluid.coupling_parameters` refuses the coupling.
    """
    if fluid is None:
        return None
    from rbcsed.components.fluid import coupling_parameters

    return coupling_parameters(fluid, fluid_types=f"{FLUID_OUT_TYPE}*{FLUID_IN_TYPE}",
                               membrane_types=str(atom_types(True)["membrane"]), membrane_edge_um=edge_um,
                               seed=spec.seed + 1, method=spec.fluid.coupling, bounceback_group="fluid",
                               separate_fluids=f"{FLUID_OUT_TYPE} {FLUID_IN_TYPE}")


def choose_timestep(spec: SceneSpec, mesh, coeffs, vertex_mass: float, fluid,
                    coupling=None) -> tuple[float, str, dict]:
    """(dt_us, what limits it, every limit): the smallest limit of the scene's timestep.

    The smallest of the membrane guard, the fluid's Morris limits, the fluid-membrane friction's stability limit
    (rbcsed.components.fluid.coupling_timestep_limit_us; ``coupling`` defaults to :func:`plasma_coupling`) and, in
    implicit solvent, 0.1 x the Langevin damping time. A user ``run.dt_us`` above it is refused.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``run.dt_us``, ``fluid.langevin_damp_us``).
    mesh : rbcsed.components.mesh.CellMesh
        The cell template.
    coeffs : rbcsed.components.membrane.MembraneCoefficients
        The membrane coefficients.
    vertex_mass : float
        The mass of a membrane vertex (pg).
    fluid : rbcsed.components.fluid.FluidParameters or None
        The fluid; None for an implicit solvent.
    coupling : rbcsed.components.fluid.CouplingParameters, optional
        The fluid-membrane coupling; default None, :func:`plasma_coupling`.

    Returns
    -------
    tuple
        ``(dt_us, limited_by, limits)``: the timestep (us), the name of the limit that sets it (``"user (below
        every limit)"`` for a user ``run.dt_us``) and ``{name: limit (us)}``.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If ``run.dt_us`` exceeds the smallest limit, or the coupling cannot be built.
    """
    limits = {"membrane_guard": membrane_timestep_guard_us(mesh, coeffs, vertex_mass)}
    if fluid is not None:
        from rbcsed.components.fluid import coupling_timestep_limit_us

        limits.update(fluid.dt_limits_us)
        edge = mean_edge_um(mesh)
        coupling = coupling or plasma_coupling(spec, fluid, edge)
        limits["coupling_friction"] = coupling_timestep_limit_us(coupling, fluid, membrane_edge_um=edge,
                                                                 vertex_mass_pg=vertex_mass)
    else:
        limits["langevin"] = LANGEVIN_DT_FRACTION * spec.fluid.langevin_damp_us
    limited_by = min(limits, key=limits.get)
    dt = limits[limited_by]
    if spec.run.dt_us is None:
        return dt, limited_by, limits
    if spec.run.dt_us > dt:
        raise ParameterError("run.dt_us", spec.run.dt_us,
                             f"must be <= {dt:.4g} us, the {limited_by.replace('_', ' ')} limit "
                             f"({', '.join(f'{k} {v:.4g} us' for k, v in sorted(limits.items()))})")
    return float(spec.run.dt_us), "user (below every limit)", limits


# --- composition ----------------------------------------------------------------------------------------------------
def components_of(spec: SceneSpec, n_cells: int) -> list:
    """The components a scene holds, in input order (module table).

    Contact and attraction act between cells, so a single cell has neither.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (``components_wanted``).
    n_cells : int
        The number of cells.

    Returns
    -------
    list of str
        Component names of :data:`ALL_COMPONENTS`, always starting with ``membrane`` and ending with ``outputs``,
        ``restart``.
    """
    want = spec.components_wanted
    components = ["membrane"]
    if n_cells >= 2:
        components.append("contact")
    if want["fluid"]:
        components += ["fluid", "coupling"]
    if want["attraction"] and n_cells >= 2:
        components.append("attraction")
    if want["gravity"]:
        components.append("gravity")
    if want["thermostat"]:
        components.append("thermostat")
    return components + ["outputs", "restart"]


def lattice_exclusion_um(spacing_um: float, coupling) -> float:
    """Radius around the membranes left empty of fluid sites.

    With the skin coupling max(0.5 dx, ``FLUID_EXCLUSION_PER_SIGMA`` sigma) from every vertex (no site inside the
    WCA core); with the bounce-back coupling the coupling's ``fluid_exclusion_um`` (0.35 dx) from vertices, triangle
    centroids and edge midpoints.

    Parameters
    ----------
    spacing_um : float
        The fluid lattice constant dx (um).
    coupling : rbcsed.components.fluid.CouplingParameters
        The fluid-membrane coupling (its ``bounceback_group``, ``fluid_exclusion_um``, ``wca_sigma_um``).

    Returns
    -------
    float
        The exclusion radius (um).
    """
    if coupling.bounceback_group:
        return coupling.fluid_exclusion_um
    return max(0.5 * spacing_um, FLUID_EXCLUSION_PER_SIGMA * coupling.wca_sigma_um)


def compose(spec: SceneSpec, *, packing: Packing | None = None) -> Scene:
    """Build the scene of ``spec``.

    Parameters
    ----------
    spec : SceneSpec
        The scene's spec (validated here).
    packing : Packing, optional
        The cells to start from; packed from the spec if not given.

    Returns
    -------
    Scene
        Everything its folder holds; :meth:`Scene.write` writes it, ``scene.json`` as a :class:`SceneRecord`.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If the spec cannot make a scene (a timestep above its guard, no plasma to carry the drive, ...).
    """
    spec.validate()
    mesh = cell_template(spec.cells.vertices_per_cell)
    edge = mean_edge_um(mesh)
    contact = contact_parameters(spec, edge)
    if packing is None:
        packing = pack(mesh, spec.box.phi, spec.box.L_um, spec.seed, sigma_um=contact["sigma_um"],
                       compress_steps=spec.run.pack_steps, moduli=membrane_moduli(spec),
                       temperature_K=spec.temperature_K, initial_structure=spec.run.initial_structure,
                       rouleau_length=spec.run.rouleau_length)
    L = packing.box_edge_um
    n_cells = packing.n_cells
    coeffs = membrane_coefficients(mesh, membrane_moduli(spec))
    vertex_mass = CELL_DENSITY_PG_PER_UM3 * mesh.volume_um3 / mesh.nv

    force_cell = gravity_force_per_cell_micro(spec, mesh.volume_um3) if spec.gravity.enabled else 0.0
    # the fluid: the lattice first (its gap at the membranes is the coupling's, which does not depend on the drive),
    # then the scene's derived quantities (the drive of the plasma particles it holds), then the fluid's parameters
    # and coupling with that drive, and last the timestep
    types = atom_types(spec.fluid.kind != "none")
    fluid_x, fluid_types, probe_fluid, spacing = np.zeros((0, 3)), np.zeros(0, dtype=np.int64), None, None
    if spec.fluid.kind != "none":
        spacing = lattice_spacing_um(L, spec.fluid.spacing_um)
        probe_fluid = plasma_parameters(spec, L, spacing, 0.0, force_cell, mesh, coeffs, vertex_mass)
        probe = plasma_coupling(spec, probe_fluid, edge)
        exclusion = lattice_exclusion_um(spacing, probe)
        fluid_x, inside = fluid_lattice(packing, spacing, exclusion_um=exclusion, faces=bool(probe.bounceback_group))
        fluid_types = np.where(inside, FLUID_IN_TYPE, FLUID_OUT_TYPE)
    derived = SceneDerived(
        box_edge_um=L, n_cells=n_cells, cell_volume_um3=mesh.volume_um3,
        phi_mesh=float(packing.record["phi_achieved"]), gravity_force_per_cell_micro=force_cell,
        dt_us=math.nan, dt_limited_by="", fluid_spacing_um=spacing,
        n_plasma=int(np.sum(fluid_types == FLUID_OUT_TYPE)), n_cytoplasm=int(np.sum(fluid_types == FLUID_IN_TYPE)),
        fluid_particle_mass_pg=probe_fluid.particle_mass_pg if probe_fluid is not None else None,
        fluid_density_pg_per_um3=probe_fluid.density_pg_per_um3 if probe_fluid is not None else None)
    fluid = plasma_parameters(spec, L, spacing, derived.plasma_acceleration_um_per_us2, force_cell, mesh, coeffs,
                              vertex_mass)
    coupling = plasma_coupling(spec, fluid, edge)
    if fluid is not None:  # the lattice's gap and the particle mass do not depend on the drive
        assert lattice_exclusion_um(spacing, coupling) == exclusion
        assert fluid.particle_mass_pg == derived.fluid_particle_mass_pg
    dt, limited_by, limits = choose_timestep(spec, mesh, coeffs, vertex_mass, fluid, coupling)
    derived = replace(derived, dt_us=dt, dt_limited_by=limited_by, dt_limits_us=dict(limits))

    # particles
    x_mem, img_mem = packing.wrapped()
    mol = packing.cell_ids
    bonds, angles, diheds = cell_topology(mesh, coeffs, n_cells)
    n_fluid = len(fluid_x)
    atom_style = "hybrid sph molecular" if fluid is not None else "molecular"
    masses = ([fluid.particle_mass_pg] * 2 if fluid is not None else []) + [vertex_mass]
    box = np.array([[0.0, L]] * 3)
    data = LammpsData(
        box=box,
        positions=np.vstack([x_mem, fluid_x]),
        types=np.concatenate([np.full(len(x_mem), types["membrane"]), fluid_types]),
        masses=masses,
        atom_style=atom_style,
        molecule_ids=np.concatenate([mol, np.zeros(n_fluid, dtype=np.int64)]),
        image=np.vstack([img_mem, np.zeros((n_fluid, 3), dtype=np.int64)]),
        sph_rho=(np.concatenate([np.full(len(x_mem), fluid.density_pg_per_um3),
                                 np.full(n_fluid, fluid.density_pg_per_um3)]) if fluid is not None else None),
        bonds=bonds, angles=angles, dihedrals=diheds,
        n_bond_types=coeffs.n_bond_types, n_angle_types=len(coeffs.local_area0_um2),
        n_dihedral_types=len(coeffs.theta0_rad),
        title=f"rbcsed scene {spec.label()}: {n_cells} cells x {mesh.nv} vertices, {n_fluid} fluid particles",
    )
    topology = LammpsData(
        box=box, positions=x_mem, types=1, masses=[vertex_mass],
        atom_style="molecular", molecule_ids=mol, image=img_mem, bonds=bonds, n_bond_types=coeffs.n_bond_types,
        title=f"rbcsed membrane topology {spec.label()} (MDAnalysis atom_style '{TOPOLOGY_ATOM_STYLE}')",
    )

    components = components_of(spec, n_cells)
    attraction = attraction_parameters(spec, mesh)
    scales = scene_time_scales(spec, mesh, vertex_mass, force_cell, dt, fluid, contact,
                               attraction if "attraction" in components else None)
    start = packing.record.get("start", "packing")  # "scene": the end of a finished scene (--start-from)
    params = _template_params(spec, components, coeffs, contact, attraction, fluid, derived, types, coupling,
                              scales.n_steps, start=start)
    record = derived.to_json()
    record.update({
        "n_membrane_atoms": int(len(x_mem)),
        "n_fluid_atoms": int(n_fluid),
        "vertex_mass_pg": vertex_mass,
        "cell_area_um2": mesh.area_um2,
        "mean_edge_um": edge,
        "n_steps": scales.n_steps,
        "viscosity_simulated_pg_per_um_us": simulated_viscosity_pg_per_um_us(spec) if fluid is not None else None,
        "time_scales": scales.to_json(),
        "start": start,
        "contact": contact,
        "attraction": attraction if "attraction" in components else None,
        "gravity_force_per_cell_pN": force_cell / units.PN_TO_MICRO_FORCE if force_cell else 0.0,
        "capillary_number": capillary_number(spec, force_cell),
        "fluid": params["fluid"],
        "coupling": spec.fluid.coupling if fluid is not None else None,
        "max_bond_length_um": coeffs.max_bond_length_um,
        "atom_style": atom_style,
        "types": types,
    })
    return Scene(spec, packing, components, data, topology, params, coeffs, record, derived)


def fluid_lattice(packing: Packing, spacing_um: float, exclusion_um: float,
                  faces: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Fluid particles on a simple cubic lattice of ``spacing_um`` filling the periodic box, minus the membranes.

    The lattice constant is adjusted so that an integer number of sites fits; the sites within ``exclusion_um`` of
    a membrane vertex are removed (with ``faces``, also of a triangle centroid or edge midpoint: for an edge l,
    every site closer than ~sqrt(exclusion^2 - (0.29 l)^2) to a triangle goes, which the bounce-back coupling needs
    because the start-up minimisation moves the membranes without bouncing the fluid). Returns (positions, inside),
    ``inside`` marking the sites inside a cell (cytoplasm).

    Parameters
    ----------
    packing : Packing
        The cells (box, template mesh, vertex positions).
    spacing_um : float
        The requested lattice spacing (um).
    exclusion_um : float
        The radius around the membrane points left empty (um; :func:`lattice_exclusion_um`).
    faces : bool, default False
        Also exclude around triangle centroids and edge midpoints (bounce-back coupling).

    Returns
    -------
    tuple of numpy.ndarray
        ``(positions, inside)``: the sites (n, 3) in um and, per site, whether it lies inside a cell (bool).
    """
    from scipy.spatial import cKDTree

    from rbcsed.core.geometry import inside_any_cell

    box = packing.box
    L = packing.box_edge_um
    n = max(1, int(round(L / spacing_um)))
    a = L / n
    g = (np.arange(n) + 0.5) * a
    sites = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    xm = box.wrap(packing.wrapped()[0])
    if faces:  # triangle centroids and edge midpoints of every cell (unwrapped per cell, then wrapped)
        nv_ = packing.template.nv
        tri = packing.template.triangles
        pts = [xm]
        for i in range(packing.n_cells):
            v = packing.positions_um[i * nv_:(i + 1) * nv_]
            t = v[tri]
            pts += [t.mean(axis=1), 0.5 * (t[:, 0] + t[:, 1]), 0.5 * (t[:, 1] + t[:, 2]), 0.5 * (t[:, 2] + t[:, 0])]
        xm = box.wrap(np.vstack(pts))
    tree = cKDTree(xm, boxsize=L)
    d, _ = tree.query(box.wrap(sites), k=1)
    sites = sites[d > exclusion_um]
    nv = packing.template.nv
    cells = [(packing.positions_um[i * nv:(i + 1) * nv], packing.template.triangles) for i in range(packing.n_cells)]
    inside = inside_any_cell(sites, cells, box_um=L) >= 0
    return sites, inside


def _template_params(spec, components, coeffs, contact, attraction, fluid, derived: SceneDerived, types, coupling,
                     n_steps, start: str = "packing") -> dict:
    """What ``scene.lmp.j2`` reads; every derived quantity (timestep, drive, pressure gradient) from ``derived``."""
    has = set(components)
    dt, L = derived.dt_us, derived.box_edge_um
    substyles = []
    if coupling is not None:
        coupling = coupling.template_params()
        # fluid, then the coupling's "rbc/noslip" (Morris) or "lj/cut ... dpd/tstat ..." (SDPD); in the latter the
        # cell-cell contact shares that lj/cut instance (every lj/cut pair_coeff line carries its own cutoff)
        substyles += [fluid.pair_style_args, coupling["pair_style_args"]]
    if "contact" in has and not any(s.startswith("lj/cut") for s in substyles):
        substyles.append(f"lj/cut {contact['cutoff_um']!r}")
    if "attraction" in has and attraction["potential"] == "morse":
        substyles.append(f"morse {attraction['cutoff_um']!r}")
    elif "attraction" in has:  # gauss: the attraction (pair gauss) and the soft repulsion (pair gauss/cut)
        substyles += [f"gauss {attraction['cutoff_um']!r}", f"gauss/cut {attraction['cutoff_um']!r}"]
    pair_cut = max([contact["cutoff_um"], attraction["cutoff_um"] if "attraction" in has else 0.0,
                    fluid.smoothing_length_um if fluid is not None else 0.0])
    # ghost shell: bond partners (<= lmax) and pair partners, each plus the neighbour skin (the ghost cutoff is
    # the dominant communication cost on 2 ranks: benchmarks/mpi_scaling.py)
    comm_cutoff = max(coeffs.min_comm_cutoff_um, pair_cut) + NEIGHBOR_SKIN_UM
    speed_limit = 0.2 * min(contact["sigma_um"], fluid.spacing_um if fluid is not None else math.inf) / dt
    drive = None
    if "gravity" in has:
        drive = {"mode": "uniform", "direction": "z",
                 "acceleration_um_per_us2": derived.plasma_acceleration_um_per_us2}
    membrane_text = membrane_block(coeffs, group="membrane", fix_id="rbc_av", plugin=str(plugin_path()),
                                   maxdrift=0.2, seed=spec.seed, local_area_file=FILES["local_area"])
    every = spec.output
    return {
        "label": spec.label(),
        "components": components,
        "spec_summary": f"kind {spec.kind}, phi {spec.box.phi:g}, L {L:.4f} um, {derived.n_cells} cells x "
                        f"{spec.cells.vertices_per_cell} vertices, fluid {spec.fluid.kind}, epsilon "
                        f"{spec.attraction.epsilon_kBT:g} kBT, seed {spec.seed}",
        "atom_style": "hybrid sph molecular" if fluid is not None else "molecular",
        "plugin": str(plugin_path()),
        "data_file": FILES["data"],
        "membrane": membrane_text,
        "membrane_types": str(types["membrane"]),
        "fluid_types": f"{FLUID_OUT_TYPE}*{FLUID_IN_TYPE}",
        "fluid_group": "fluid",
        "plasma_type": str(types["fluid_out"]),
        "solid_group": "membrane",
        "pair_substyles": substyles,
        "pair_hybrid": True,
        # the fluid block's timestep line and comment are the scene's (the fluid's own limits are among derived's)
        "fluid": (dict(fluid.template_params(), dt_us=dt, dt_limited_by=derived.dt_limited_by,
                       dt_limits_us=dict(derived.dt_limits_us)) if fluid is not None else None),
        "coupling": coupling,
        "contact": contact,
        "attraction": attraction,
        "gravity": {
            "amplification": spec.gravity.amplification, "drho_kg_per_m3": spec.gravity.drho_kg_per_m3,
            "g_m_per_s2": spec.gravity.g_m_per_s2, "force_per_cell_micro": derived.gravity_force_per_cell_micro,
            "force_per_cell_pN": derived.gravity_force_per_cell_micro / units.PN_TO_MICRO_FORCE,
        },
        "drive": drive,
        "thermostat": {"temperature_K": spec.temperature_K, "damp_us": spec.fluid.langevin_damp_us,
                       "seed": spec.seed, "thermalise": thermalisation(dt, n_steps, spec.output.series_every)},
        "comm_cutoff_um": comm_cutoff,
        "comm_vel": coupling is not None,
        "skin_um": NEIGHBOR_SKIN_UM,
        # a fresh packing starts from the rest mesh and is minimised first; a scene that starts from the end of another
        # (the paper's protocol) is already a state of the same membrane model, and minimising it would move the
        # membranes over fluid sites placed around them (no bounce-back during a minimisation)
        "minimize": (None if start == "scene" else {"ftol": 1e-10, "iterations": 300, "evaluations": 3000}),
        "dt_us": dt,
        "dt_limited_by": derived.dt_limited_by,
        "n_steps": n_steps,
        "output": {
            "thermo_every": every.thermo_every, "trajectory_every": every.trajectory_every,
            "series_every": every.series_every,
        },
        "restart": {"every": every.restart_every, "file_a": "run/restart.a", "file_b": "run/restart.b"},
        "halt": {
            "bond_length_um": 0.97 * coeffs.max_bond_length_um,
            "speed_um_per_us": speed_limit,
            "drift": 0.1,
            "every": every.series_every,
        },
        "derived": derived.to_json(),
        "has": {c: c in has for c in ALL_COMPONENTS},
    }
