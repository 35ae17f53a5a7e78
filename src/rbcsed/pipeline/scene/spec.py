"""The scene spec: a typed, validated description of one simulation of an RBC suspension.

One spec is one point of the paper's sweeps (Darras et al. 2022, PRL 128:088101, and the joint paper Dasanna et al.
2022, PRE 105:024610): a periodic cubic box of edge ``L`` holding deformable RBCs at hematocrit ``phi``, with or
without an explicit plasma, with or without inter-cell attraction, in equilibrium or sedimenting under gravity.

Every field carries its unit in its name. Every value is checked when the spec is built (``SceneSpec.from_json``,
``SceneSpec.validate``): an out-of-range value raises :class:`rbcsed.core.errors.ParameterError` naming the allowed
range, before anything expensive runs. YAML in and out (``load_spec``, ``dump_spec``) round-trips exactly.

Sections (YAML keys)::

    kind: equilibrium | sedimentation
    seed: 1
    box:        {L_um, phi}
    cells:      {vertices_per_cell, moduli_set, shear_modulus_scale, bending_rigidity_scale, volume_modulus_Pa,
                 contact_sigma_um}
    fluid:      {kind: sdpd|morris|none, spacing_um, viscosity_mPa_s, langevin_damp_us, time_mapping_S}
    attraction: {epsilon_kBT, potential: morse|gauss, r0_um, width_um, cutoff_um, repulsion_width_um,
                 attraction_width_um, gap_um}
    gravity:    {enabled, drho_kg_per_m3, g_m_per_s2, amplification}
    temperature_K: 310.0
    run:        {duration_tau | n_steps, dt_us, pack_steps, initial_structure, rouleau_length}
    output:     {thermo_every, trajectory_every, series_every, restart_every}
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rbcsed.components.membrane import PUBLISHED_MODULI, SCENE_MODULI_SET, SCENE_VOLUME_MODULUS_PA
from rbcsed.core import units
from rbcsed.core.constants import (
    BODY_TEMPERATURE_K,
    CONTACT_CUTOFF_UM,
    FLUID_SPACING_UM,
    PAPER_DRHO_KG_PER_M3,
    PAPER_G_M_PER_S2,
    PAPER_VISCOSITY_PA_S,
)
from rbcsed.core.errors import ParameterError, check_range

KINDS = ("equilibrium", "sedimentation")
FLUID_KINDS = ("sdpd", "morris", "none")

PHI_MIN = 0.05
PHI_MAX = 0.55
"""Hematocrits the packing reaches (0.05-0.55). Above ~0.6 deformable cells no longer fit without
flattening (the gel's final compaction phi_m = 0.86 of the paper is reached only by sedimentation)."""

VERTICES_MIN = 100
VERTICES_MAX = 5000
"""Membrane resolutions the mesh generator offers: ~100 (coarsest) to >= 3000."""

EPSILON_MAX_KBT = 20.0
"""Deeper attraction than ~10-20 kBT per vertex pair glues cells irreversibly (outside the paper's sweep 0-10)."""


def _int_range(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
        raise ParameterError(name, value, "must be an integer")
    check_range(name, value, low, high)
    return int(value)


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ParameterError(name, value, "must be one of " + ", ".join(allowed))
    return value


@dataclass
class BoxSpec:
    """Periodic cubic box of edge ``L_um`` holding cells at volume fraction ``phi`` (hematocrit).

    The number of cells is ``round(phi L^3 / V_cell)``; the box edge is then adjusted (a fraction of a percent for
    boxes of tens of cells) so that the hematocrit is exactly ``phi`` (see :mod:`rbcsed.pipeline.scene.packing`).
    """

    L_um: float = 20.0
    phi: float = 0.25

    def validate(self) -> None:
        check_range("box.L_um", self.L_um, 8.0, 200.0, unit="um")
        check_range("box.phi", self.phi, PHI_MIN, PHI_MAX)


@dataclass
class CellSpec:
    """The RBC membranes: mesh resolution and rigidity relative to the physiological moduli.

    ``moduli_set`` names the published membrane parameters (rbcsed.components.membrane.PUBLISHED_MODULI; default
    ``economides2021``, the set validated against Mills et al. 2004, :mod:`rbcsed.validation.stretch`;
    ``fedosov2010`` for F-BJ's). ``shear_modulus_scale`` multiplies mu0 (and the WLC spring constants),
    ``bending_rigidity_scale`` multiplies kc; a "rigidity sweep" (joint paper) scales both. ``volume_modulus_Pa`` is
    the penalty kv that holds each cell's volume (F-BJ Eq. 5; default
    rbcsed.components.membrane.SCENE_VOLUME_MODULUS_PA, 2.5 kPa: stiff enough to hold the volume to ~0.1 %, soft
    enough that the breathing mode does not set the time step). ``contact_sigma_um`` is the WCA diameter of the
    repulsion between vertices of different cells (None: 0.7 x the mean edge length, so that no vertex slips
    through a triangle).
    """

    vertices_per_cell: int = 162
    moduli_set: str = SCENE_MODULI_SET
    shear_modulus_scale: float = 1.0
    bending_rigidity_scale: float = 1.0
    volume_modulus_Pa: float = SCENE_VOLUME_MODULUS_PA
    contact_sigma_um: float | None = None

    def validate(self) -> None:
        self.vertices_per_cell = _int_range("cells.vertices_per_cell", self.vertices_per_cell, VERTICES_MIN,
                                            VERTICES_MAX)
        if self.moduli_set not in PUBLISHED_MODULI:
            raise ParameterError("cells.moduli_set", self.moduli_set, f"must be one of {sorted(PUBLISHED_MODULI)}")
        check_range("cells.shear_modulus_scale", self.shear_modulus_scale, 0.01, 100.0)
        check_range("cells.bending_rigidity_scale", self.bending_rigidity_scale, 0.01, 100.0)
        check_range("cells.volume_modulus_Pa", self.volume_modulus_Pa, 500.0, 1e6, unit="Pa")
        if self.contact_sigma_um is not None:
            check_range("cells.contact_sigma_um", self.contact_sigma_um, 0.05, 2.0, unit="um")


@dataclass
class FluidSpec:
    """The plasma: explicit SDPD (thermal, as in the paper), deterministic SPH Morris, or ``none``.

    ``none`` is an implicit solvent: membrane vertices feel a Langevin thermostat of damping time
    ``langevin_damp_us`` and no hydrodynamics (right for equilibrium structure, where hydrodynamics does not change
    the Boltzmann distribution). The default damping is weak (2 ms): a cell then moves ballistically at its thermal
    speed, the fastest decorrelation of the cell positions the membrane's timestep allows
    (:mod:`rbcsed.pipeline.scene.timescales`; docs/scenes.md "Time scales"). ``spacing_um`` is the fluid particle
    spacing.
    ``coupling``: the fluid-membrane coupling, ``bounceback`` (the default: the plugin's fix rbc/bounceback on the
    membrane triangles, the fluid reaches the membrane) or ``skin`` (WCA skin + friction, the no-slip
    surface ~0.8 um outside the vertices); rbcsed.components.fluid.coupling_parameters, docs/fluid.md.

    ``time_mapping_S`` (explicit fluid only): the plasma and cytoplasm viscosities are divided by S in the
    simulation and every time is mapped back, t_phys = S t_sim (Stokes-flow time mapping,
    :mod:`rbcsed.pipeline.scene.timescales`); ``viscosity_mPa_s`` stays the physical viscosity. An S beyond the
    Stokes-limit guards is refused when the scene is composed.
    """

    kind: str = "none"
    spacing_um: float = FLUID_SPACING_UM
    viscosity_mPa_s: float = PAPER_VISCOSITY_PA_S * units.PA_S_TO_MILLIPA_S
    langevin_damp_us: float = 2000.0
    time_mapping_S: float = 1.0
    coupling: str = "bounceback"

    def validate(self) -> None:
        _choice("fluid.kind", self.kind, FLUID_KINDS)
        _choice("fluid.coupling", self.coupling, ("skin", "bounceback"))
        check_range("fluid.spacing_um", self.spacing_um, 0.2, 2.0, unit="um")
        check_range("fluid.viscosity_mPa_s", self.viscosity_mPa_s, 0.5, 10.0, unit="mPa s")
        check_range("fluid.langevin_damp_us", self.langevin_damp_us, 1e-3, 1e5, low_inclusive=False, unit="us")
        check_range("fluid.time_mapping_S", self.time_mapping_S, 1.0, 100.0)
        if self.kind == "none" and self.time_mapping_S != 1.0:
            raise ParameterError("fluid.time_mapping_S", self.time_mapping_S,
                                 "must be 1 for fluid.kind none (an implicit solvent has no viscosity to map)")


@dataclass
class AttractionSpec:
    """Attraction between vertices of different cells (the aggregating effect of fibrinogen), on top of the WCA
    excluded-volume core (:mod:`rbcsed.components.adhesion` has the formulas, the calibration and the measurements).

    ``potential``:

    * ``morse``: U(r) = epsilon [exp(-2 (r - r0)/w) - 2 exp(-(r - r0)/w)] for r < cutoff (Morse 1929; used for RBC
      aggregation by Fedosov et al. 2011, PNAS 108:35 and the joint paper Dasanna et al. 2022), depth
      ``epsilon_kBT`` per vertex pair, minimum at ``r0_um``, width ``width_um`` (= 1/alpha). Corrugated on the mesh
      scale at 162 vertices (cells lock at first contact: ``benchmarks/adhesion_corrugation.py``).
    * ``gauss`` (opt-in; 2.45x the equilibrium step cost of ``morse``, the presets' choice): a soft Gaussian
      repulsion of width ``repulsion_width_um`` plus a Gaussian attraction of width ``attraction_width_um``,
      shifted to 0 at ``cutoff_um``, their ratio putting the sheet
      adhesion minimum at the surface gap ``gap_um``; the adhesion energy per area is proportional to
      ``epsilon_kBT`` (:data:`rbcsed.components.adhesion.GAUSS_ADHESION_KBT_PER_UM2_PER_EPSILON_KBT`: the same
      face-to-face binding as ``morse`` at the same epsilon for 162-vertex cells), the per-pair amplitudes follow
      from the mesh's vertex density.

    ``epsilon_kBT``: the sweep's aggregation strength, paper default 2.5; 0 leaves the component out of the scene.
    """

    epsilon_kBT: float = 2.5
    potential: str = "morse"
    r0_um: float = 0.3
    width_um: float = 0.5
    cutoff_um: float = CONTACT_CUTOFF_UM
    repulsion_width_um: float = 0.5
    attraction_width_um: float = 0.8
    gap_um: float = 1.2

    def validate(self) -> None:
        check_range("attraction.epsilon_kBT", self.epsilon_kBT, 0.0, EPSILON_MAX_KBT, unit="kBT")
        _choice("attraction.potential", self.potential, ("morse", "gauss"))
        check_range("attraction.r0_um", self.r0_um, 0.05, 1.0, unit="um")
        check_range("attraction.width_um", self.width_um, 0.05, 2.0, unit="um")
        check_range("attraction.cutoff_um", self.cutoff_um, self.r0_um, 3.0, low_inclusive=False, unit="um")
        check_range("attraction.repulsion_width_um", self.repulsion_width_um, 0.1, 1.5, unit="um")
        check_range("attraction.attraction_width_um", self.attraction_width_um, self.repulsion_width_um, 2.0,
                    low_inclusive=False, unit="um")
        check_range("attraction.gap_um", self.gap_um, 0.5, 2.0, unit="um")
        if self.potential == "gauss":
            check_range("attraction.cutoff_um", self.cutoff_um, 2.5 * self.attraction_width_um, 3.0, unit="um")
            if self.cutoff_um <= self.gap_um:
                raise ParameterError("attraction.cutoff_um", self.cutoff_um,
                                     f"must be > attraction.gap_um = {self.gap_um:g} um")

    @property
    def enabled(self) -> bool:
        return self.epsilon_kBT > 0.0


@dataclass
class GravitySpec:
    """Gravity on the cells (and the opposite, equal total force on the plasma: net zero force in the box).

    Force per cell F = amplification x drho g V_cell (paper: drho = 80 kg/m^3, g = 9.81 m/s^2). The real force
    (~0.07 pN per cell) is buried in thermal noise over simulation times, so it is amplified *explicitly* by
    ``amplification``, which must keep the flow in the linear (Stokes) regime (the mapped Reynolds
    number is checked when the scene is composed: :func:`rbcsed.pipeline.scene.timescales.check_time_mapping`).
    """

    enabled: bool = False
    drho_kg_per_m3: float = PAPER_DRHO_KG_PER_M3
    g_m_per_s2: float = PAPER_G_M_PER_S2
    amplification: float = 1.0

    def validate(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ParameterError("gravity.enabled", self.enabled, "must be true or false")
        check_range("gravity.drho_kg_per_m3", self.drho_kg_per_m3, 0.0, 1000.0, low_inclusive=False,
                    unit="kg/m^3")
        check_range("gravity.g_m_per_s2", self.g_m_per_s2, 0.0, 100.0, low_inclusive=False, unit="m/s^2")
        check_range("gravity.amplification", self.amplification, 1.0, 1e8)


DEFAULT_N_STEPS = 1000
"""Step count of a run that gives neither ``run.duration_tau`` nor ``run.n_steps``."""


@dataclass
class RunSpec:
    """Run length and timestep.

    ``duration_tau``: the run length in physical time, in units of the scene's governing time scale
    (:mod:`rbcsed.pipeline.scene.timescales`): tau_membrane = eta D0 / mu0 with an explicit fluid, tau_cell_motion
    (the time a free cell needs to move 1 um in the Langevin dynamics) in implicit solvent. The step count is
    derived from it when the scene is composed. ``n_steps`` instead gives the step count directly; give one of the
    two (neither: 1000 steps). ``dt_us`` None: the guarded timestep (membrane stiffest mode, fluid sound speed,
    viscosity and body force); a user value above the guard is refused when the scene is rendered. ``pack_steps``:
    length of the preparatory compression run that brings the cells to the target hematocrit."""

    n_steps: int | None = None
    duration_tau: float | None = None
    dt_us: float | None = None
    pack_steps: int = 4000
    initial_structure: str = "dispersed"
    """The packing's start (rbcsed.pipeline.scene.packing.INITIAL_STRUCTURES): single cells, or short rouleaux of
    ``rouleau_length`` cells stacked face to face (the second start of the equilibration check)."""
    rouleau_length: int = 3

    def validate(self) -> None:
        if self.n_steps is not None and self.duration_tau is not None:
            raise ParameterError("run.n_steps", self.n_steps,
                                 f"must not be given together with run.duration_tau = {self.duration_tau} "
                                 "(the step count is derived from the duration)")
        if self.duration_tau is not None:
            check_range("run.duration_tau", self.duration_tau, 0.0, 1e4, low_inclusive=False)
        if self.n_steps is not None:
            self.n_steps = _int_range("run.n_steps", self.n_steps, 1, 10**9)
        self.pack_steps = _int_range("run.pack_steps", self.pack_steps, 100, 10**7)
        _choice("run.initial_structure", self.initial_structure, ("dispersed", "rouleaux"))
        self.rouleau_length = _int_range("run.rouleau_length", self.rouleau_length, 2, 20)
        if self.dt_us is not None:
            check_range("run.dt_us", self.dt_us, 0.0, 10.0, low_inclusive=False, unit="us")

    @property
    def fixed_steps(self) -> int:
        """The step count when no ``duration_tau`` is given: ``n_steps``, or :data:`DEFAULT_N_STEPS`."""
        return DEFAULT_N_STEPS if self.n_steps is None else int(self.n_steps)


@dataclass
class OutputSpec:
    """Output intervals in steps: thermo lines, membrane trajectory frames, time-series samples (``fix ave/time``
    of diagnostics and of the permeability series), restart files."""

    thermo_every: int = 100
    trajectory_every: int = 500
    series_every: int = 10
    restart_every: int = 1000

    def validate(self) -> None:
        for name in ("thermo_every", "trajectory_every", "series_every", "restart_every"):
            setattr(self, name, _int_range(f"output.{name}", getattr(self, name), 1, 10**9))
        for name in ("trajectory_every", "series_every"):
            if self.restart_every % getattr(self, name):
                raise ParameterError("output.restart_every", self.restart_every,
                                     f"must be a multiple of output.{name} = {getattr(self, name)} (a resumed run "
                                     "continues the outputs from a restart step)")


_SECTIONS = {
    "box": BoxSpec,
    "cells": CellSpec,
    "fluid": FluidSpec,
    "attraction": AttractionSpec,
    "gravity": GravitySpec,
    "run": RunSpec,
    "output": OutputSpec,
}


@dataclass
class SceneSpec:
    """One scene: kind, seed, temperature and the sections above."""

    kind: str = "equilibrium"
    seed: int = 1
    temperature_K: float = BODY_TEMPERATURE_K
    box: BoxSpec = field(default_factory=BoxSpec)
    cells: CellSpec = field(default_factory=CellSpec)
    fluid: FluidSpec = field(default_factory=FluidSpec)
    attraction: AttractionSpec = field(default_factory=AttractionSpec)
    gravity: GravitySpec = field(default_factory=GravitySpec)
    run: RunSpec = field(default_factory=RunSpec)
    output: OutputSpec = field(default_factory=OutputSpec)

    def validate(self) -> SceneSpec:
        """Check every field and the consistency between sections; return self."""
        _choice("kind", self.kind, KINDS)
        self.seed = _int_range("seed", self.seed, 1, 2**31 - 1)
        check_range("temperature_K", self.temperature_K, 270.0, 330.0, unit="K")
        for name in _SECTIONS:
            getattr(self, name).validate()
        if self.kind == "equilibrium" and self.gravity.enabled:
            raise ParameterError("gravity.enabled", True, "must be false for kind equilibrium (no driving)")
        if self.kind == "sedimentation" and not self.gravity.enabled:
            raise ParameterError("gravity.enabled", False, "must be true for kind sedimentation")
        if self.kind == "sedimentation" and self.fluid.kind == "none":
            raise ParameterError("fluid.kind", "none",
                                 "must be sdpd or morris for kind sedimentation (the plasma must flow up)")
        if self.box.L_um < 2.0 * self.attraction.cutoff_um + 8.0:
            raise ParameterError("box.L_um", self.box.L_um,
                                 f"must be >= 8 um (one cell diameter) + 2 x attraction.cutoff_um = "
                                 f"{2.0 * self.attraction.cutoff_um + 8.0:g} um")
        return self

    # --- JSON / YAML ---------------------------------------------------------------------------------------------
    def to_json(self) -> dict:
        """The spec as nested dicts ready for :func:`json.dump` (and :func:`yaml.safe_dump`).

        Returns
        -------
        dict
            Every section and field.
        """
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> SceneSpec:
        """Build and validate a spec from nested dicts; unknown keys are refused (typos must not pass silently).

        Parameters
        ----------
        data : dict
            The spec in its YAML layout: top-level ``kind``, ``seed``, ``temperature_K`` and the section mappings
            (``box``, ``cells``, ``fluid``, ``attraction``, ``gravity``, ``run``, ``output``); missing keys take the
            defaults.

        Returns
        -------
        SceneSpec
            The validated spec.

        Raises
        ------
        ParameterError
            ``data`` or a section is not a mapping, a key is unknown, a numeric field is given as a string or a boolean
            (or None where None is not allowed), or :meth:`validate` refuses a value.
        """
        if not isinstance(data, dict):
            raise ParameterError("scene spec", type(data).__name__, "must be a mapping")
        top = {f.name for f in dataclasses.fields(cls)}
        _refuse_unknown("scene spec", data, top)
        kwargs: dict = {}
        for key, value in data.items():
            if key in _SECTIONS:
                section_cls = _SECTIONS[key]
                if not isinstance(value, dict):
                    raise ParameterError(key, value, "must be a mapping")
                _refuse_unknown(key, value, {f.name for f in dataclasses.fields(section_cls)})
                _refuse_wrong_types(key, section_cls, value)
                kwargs[key] = section_cls(**value)
            else:
                kwargs[key] = value
        _refuse_wrong_types("", cls, {k: v for k, v in data.items() if k not in _SECTIONS})
        return cls(**kwargs).validate()

    def with_overrides(self, overrides: dict) -> SceneSpec:
        """A new spec: this one with the nested ``overrides`` merged in, validated.

        Parameters
        ----------
        overrides : dict
            Nested mapping in the spec's layout; its values replace this spec's (mappings are merged key by key).

        Returns
        -------
        SceneSpec
            The new, validated spec (this one is unchanged).

        Raises
        ------
        ParameterError
            The merged spec is refused by :meth:`from_json`.
        """
        return SceneSpec.from_json(_deep_merge(self.to_json(), overrides))

    # --- derived quantities --------------------------------------------------------------------------------------
    @property
    def components_wanted(self) -> dict:
        """Which optional physics the spec asks for (compose.py turns this into template blocks)."""
        return {
            "fluid": self.fluid.kind != "none",
            "attraction": self.attraction.enabled,
            "gravity": self.gravity.enabled,
            "thermostat": self.fluid.kind == "none",
        }

    def label(self) -> str:
        """A short file-name-safe label, e.g. ``sedimentation_phi0.300_eps2.5_seed1``."""
        return f"{self.kind}_phi{self.box.phi:.3f}_eps{self.attraction.epsilon_kBT:g}_seed{self.seed}"


def _refuse_wrong_types(where: str, section_cls, values: dict) -> None:
    """A number given as a string (``phi: '0.15'``) or as a boolean is refused, naming the field: checks convert
    but the spec would keep the raw value)."""
    types = {f.name: str(f.type) for f in dataclasses.fields(section_cls)}
    for name, value in values.items():
        declared = types.get(name, "")
        numeric = "float" in declared or "int" in declared
        if numeric and (isinstance(value, (str, bool)) or (value is None and "None" not in declared)):
            raise ParameterError(f"{where}.{name}" if where else name, value,
                                 f"must be a number, not {type(value).__name__}")


def _refuse_unknown(where: str, data: dict, allowed: set) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ParameterError(f"{where} key", unknown[0], "must be one of " + ", ".join(sorted(allowed)))


def _deep_merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for key, value in (over or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def load_spec(path: str | Path) -> SceneSpec:
    """Read and validate a spec from YAML (or JSON, a subset of YAML).

    Parameters
    ----------
    path : str or pathlib.Path
        The spec file; an empty file gives the default spec.

    Returns
    -------
    SceneSpec
        The validated spec.

    Raises
    ------
    ParameterError
        The file is not valid YAML, or its content is refused by :meth:`SceneSpec.from_json`.
    OSError
        The file cannot be read.
    """
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ParameterError("scene spec file", str(path), f"must be valid YAML ({exc})") from None
    return SceneSpec.from_json(data or {})


def dump_spec(spec: SceneSpec, path: str | Path | None = None) -> str:
    """The spec as YAML text (written atomically to ``path`` if given).

    Parameters
    ----------
    spec : SceneSpec
        The spec to write.
    path : str or pathlib.Path or None, optional
        Destination file (its parent directories are created; written to ``<name>.tmp`` and renamed); default None:
        nothing is written.

    Returns
    -------
    str
        The YAML text, keys in field order.
    """
    text = yaml.safe_dump(spec.to_json(), sort_keys=False)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return text


def from_workflow_config(
    config_scene_section: dict | None,
    *,
    kind: str,
    phi: float,
    epsilon_kBT: float,
    seed: int,
) -> SceneSpec:
    """The spec of one scene of a sweep, from the workflow config's ``scene`` section.

    The section holds the shared settings in the spec's own layout (``box: {L_um}``, ``cells``, ``fluid``, ...), and
    optionally per-kind overrides under ``by_kind: {equilibrium: {...}, sedimentation: {...}}``. The sweep
    variables (kind, phi, epsilon, seed) come from the arguments and win over the section. For kind
    ``sedimentation`` gravity is switched on; for ``equilibrium`` it is off. A sedimentation scene whose merged
    settings leave ``fluid.kind`` at ``none`` (or unset) gets the ``morris`` fluid.

    Parameters
    ----------
    config_scene_section : dict or None
        The workflow config's ``scene`` section (None: defaults only).
    kind : str
        ``equilibrium`` or ``sedimentation``.
    phi : float
        Hematocrit (``box.phi``).
    epsilon_kBT : float
        Attraction depth per vertex pair (``attraction.epsilon_kBT``), kBT.
    seed : int
        Random seed of the scene.

    Returns
    -------
    SceneSpec
        The validated spec.

    Raises
    ------
    ParameterError
        ``kind`` is not a known kind; the section, ``by_kind``, a ``by_kind`` entry or one of their sections is not
        a mapping; ``by_kind`` names an unknown kind; or the merged spec is refused by :meth:`SceneSpec.from_json`.
    """
    if not isinstance(config_scene_section, (dict, type(None))):
        raise ParameterError("scene", config_scene_section, "must be a mapping of sections")
    section = dict(config_scene_section or {})
    by_kind = section.pop("by_kind", {}) or {}
    _choice("kind", kind, KINDS)
    if not isinstance(by_kind, dict):
        raise ParameterError("by_kind", by_kind, "must be a mapping kind -> overrides")
    _refuse_unknown("by_kind", by_kind, set(KINDS))
    # a section that is not a mapping (``box: 12``) would be replaced by the sweep's overrides below: refuse it
    for where, part in [("", section)] + [(f"by_kind.{k}.", v) for k, v in by_kind.items()]:
        if not isinstance(part, (dict, type(None))):
            raise ParameterError(where.rstrip("."), part, "must be a mapping of sections")
        for key in _SECTIONS:
            if part and key in part and not isinstance(part[key], dict):
                raise ParameterError(f"{where}{key}", part[key],
                                     f"must be a mapping of {key} settings ({key}: {{...}})")
    merged = _deep_merge(section, by_kind.get(kind, {}) or {})
    merged = _deep_merge(merged, {
        "kind": kind,
        "seed": seed,
        "box": {"phi": phi},
        "attraction": {"epsilon_kBT": epsilon_kBT},
        "gravity": {"enabled": kind == "sedimentation"},
    })
    if kind == "sedimentation" and merged.get("fluid", {}).get("kind", "none") == "none":
        merged = _deep_merge(merged, {"fluid": {"kind": "morris"}})
    return SceneSpec.from_json(merged)


def cell_count(phi: float, L_um: float, cell_volume_um3: float) -> int:
    """Number of cells N = round(phi L^3 / V_cell), at least 1.

    Parameters
    ----------
    phi : float
        Hematocrit (cell volume fraction).
    L_um : float
        Box edge L, um.
    cell_volume_um3 : float
        Volume V_cell of one cell, um^3.

    Returns
    -------
    int
        N >= 1.
    """
    return max(1, int(round(phi * L_um**3 / cell_volume_um3)))


def box_edge_for(phi: float, n_cells: int, cell_volume_um3: float) -> float:
    """Box edge L = (N V_cell / phi)^(1/3) that gives exactly hematocrit phi with N cells of volume V_cell.

    Parameters
    ----------
    phi : float
        Hematocrit (cell volume fraction).
    n_cells : int
        Number of cells N.
    cell_volume_um3 : float
        Volume V_cell of one cell, um^3.

    Returns
    -------
    float
        Box edge L, um.
    """
    return (n_cells * cell_volume_um3 / phi) ** (1.0 / 3.0)


__all__ = [
    "SceneSpec", "BoxSpec", "CellSpec", "FluidSpec", "AttractionSpec", "GravitySpec", "RunSpec", "OutputSpec",
    "load_spec", "dump_spec", "from_workflow_config", "cell_count", "box_edge_for", "KINDS", "FLUID_KINDS",
    "PHI_MIN", "PHI_MAX",
]
