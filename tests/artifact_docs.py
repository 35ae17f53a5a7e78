"""Complete, valid documents of the workflow's artifacts (rbcsed.core.artifact) for tests that write result files
by hand: each builder returns ``to_json()`` of an artifact object with plausible values, with ``over`` replacing
fields. The report and the commands read these files through their artifact classes, which refuse a document that
lacks a field."""

from __future__ import annotations

import math

from rbcsed.core.stats import HalfDrift
from rbcsed.models.carman_kozeny import CarmanKozenyFit
from rbcsed.models.esr_fit import CollapseFitRecord
from rbcsed.pipeline.analysis.percolation import STATIONARITY_OBSERVABLES, PercolationRecord
from rbcsed.pipeline.analysis.permeability import PermeabilityResult
from rbcsed.pipeline.scene.compose import FILES, TOPOLOGY_ATOM_STYLE, SceneRecord
from rbcsed.pipeline.scene.health import HealthRecord
from rbcsed.pipeline.scene.spec import SceneSpec
from rbcsed.pipeline.scene.timescales import TimeScales


def half_drift(drift: float = 0.0, drift_err: float = 0.1, mean: float = 0.5) -> HalfDrift:
    if not (math.isfinite(drift) and math.isfinite(drift_err)):
        sigma = math.nan
    else:
        sigma = abs(drift) / drift_err if drift_err > 0 else (0.0 if drift == 0 else math.inf)
    return HalfDrift(mean=mean, first_mean=mean - drift / 2, second_mean=mean + drift / 2, drift=drift,
                     drift_err=drift_err, drift_sigma=sigma, flagged=bool(sigma > 2.0), n_samples=40)


def percolation(**over) -> PercolationRecord:
    fields = dict(frames=40, p_percolating=0.5, ci_low=0.1, ci_high=0.9, largest_cluster_fraction_mean=0.8,
                  largest_cluster_fraction_err=0.02, n_independent=20.0, tau_int_frames=1.0, p_percolating_extent=0.5,
                  n_disagree=0, cutoff_um=1.2, axes="xy", mean_contacts=2.0, mean_contacts_err=0.1,
                  face_to_face_fraction=0.2, face_to_face_fraction_err=0.01, aligned_fraction=0.3,
                  aligned_fraction_err=0.01, weight_average_cluster_size=5.0, weight_average_cluster_size_err=0.5,
                  cluster_size_distribution={"1": 0.5, "2": 0.5}, rms_displacement_um=0.6, n_cells=12,
                  stationarity={name: half_drift() for name in STATIONARITY_OBSERVABLES})
    fields.update(over)
    return PercolationRecord(**fields)


def percolation_doc(**over) -> dict:
    return percolation(**over).to_json()


def permeability(**over) -> PermeabilityResult:
    fields = dict(phi=0.25, k_um2=0.76, k_err_um2=0.018, n_samples=400, n_blocks=16, sim_time_us=500.0,
                  equilibration_us=100.0, wall_s=90.0, steady=True, drift_sigma=0.5, k_stat_err_um2=0.009,
                  k_drift_um2=0.002, k_drift_err_um2=0.01, k_sys_err_um2=0.0, drift_flagged=False,
                  gravity_amplification=1000.0, reynolds=1e-4,
                  labels={"kind": "sedimentation", "seed": 1, "epsilon_kBT": 2.5, "phi_hydrodynamic": 0.33})
    fields.update(over)
    return PermeabilityResult(**fields)


def permeability_doc(**over) -> dict:
    return permeability(**over).to_json()


def carman_kozeny(**over) -> CarmanKozenyFit:
    fields = dict(a2_over_kappa0_um2=2.0, a2_over_kappa0_err_um2=0.1, phim=0.8, phim_err=0.01, correlation=0.5,
                  chi2=1.8, dof=2, chi2_red=0.9, n_points=4, phim_at_bound=False, gravity_amplification=None)
    fields.update(over)
    return CarmanKozenyFit(**fields)


def carman_kozeny_doc(**over) -> dict:
    return carman_kozeny(**over).to_json()


def collapse_fit(**over) -> CollapseFitRecord:
    fields = dict(gamma=0.42, gamma_err=0.02, phim=0.86, phim_err=0.01, t0_s=1200.0, t0_err_s=30.0,
                  rms_residual_m=2e-4)
    fields.update(over)
    return CollapseFitRecord(**fields)


def collapse_fit_doc(**over) -> dict:
    return collapse_fit(**over).to_json()


def health(**over) -> HealthRecord:
    fields = dict(status="ok", healthy=True, scene=SceneSpec().to_json(),
                  components=["membrane", "contact", "thermostat", "outputs", "restart"], n_steps=10, dt_us=0.01,
                  dt_limited_by="membrane_guard", dt_limits_us={"membrane_guard": 0.01},
                  segments=[{"segment": 0, "start_step": 0}], wall_s=1.0, nan_or_lost_atoms=False,
                  area_drift_max=0.001, volume_drift_max=0.001, energy_drift_rel=0.0)
    fields.update(over)
    return HealthRecord(**fields)


def health_doc(**over) -> dict:
    return health(**over).to_json()


def time_scales(**over) -> TimeScales:
    fields = dict(dynamics="langevin", time_mapping_S=1.0, tau_membrane_us=2312.0, tau_settling_us=None,
                  tau_momentum_us=2000.0, tau_viscous_us=None, tau_cell_motion_us=3580.0,
                  run_time_unit="tau_cell_motion", run_time_unit_us=3580.0, dt_simulated_us=0.16,
                  dt_physical_us=0.16, n_steps=200, simulated_time_us=32.0, simulated_time_over_tau_membrane=0.0138,
                  simulated_time_over_run_unit=0.0089, mapped_inertial_time_us=2000.0, reynolds=0.0,
                  capillary_number=0.0, gravity_over_adhesion=0.0)
    fields.update(over)
    return TimeScales(**fields)


def scene(spec: SceneSpec | None = None, **derived_over) -> SceneRecord:
    """A scene record as `rbcsed scene render` writes it for an implicit-solvent equilibrium scene (the numbers of
    a 6-cell, 162-vertex scene in a 13.9 um box); ``derived_over`` replaces keys of ``derived``."""
    spec = spec or SceneSpec()
    derived = {
        "box_edge_um": 13.9, "box_volume_um3": 13.9**3, "n_cells": 6, "cell_volume_um3": 89.36, "phi_mesh": 0.2,
        "phi_hydrodynamic": None, "fluid_spacing_um": None, "n_plasma": 0, "n_cytoplasm": 0,
        "fluid_particle_mass_pg": None, "plasma_volume_um3": None, "gravity_force_per_cell_micro": 0.0,
        "drive_force_total_micro": 0.0, "plasma_acceleration_um_per_us2": 0.0, "pressure_gradient_micro": 0.0,
        "dt_us": 0.16, "dt_limited_by": "membrane_guard", "dt_limits_us": {"membrane_guard": 0.16, "langevin": 200.0},
        "n_membrane_atoms": 972, "n_fluid_atoms": 0, "vertex_mass_pg": 0.61, "cell_area_um2": 130.1,
        "mean_edge_um": 0.98, "n_steps": 200, "viscosity_simulated_pg_per_um_us": None,
        "time_scales": time_scales().to_json(), "start": "packing",
        "contact": {"sigma_um": 0.74, "cutoff_um": 0.83, "epsilon_kBT": 50.0, "epsilon_micro": 2.1e-7},
        "attraction": None, "gravity_force_per_cell_pN": 0.0, "capillary_number": 0.0, "fluid": None,
        "coupling": None, "max_bond_length_um": 3.12, "atom_style": "molecular",
        "types": {"membrane": 1, "fluid_out": None, "fluid_in": None, "n_types": 1}}
    derived.update(derived_over)
    return SceneRecord(spec=spec, components=["membrane", "contact", "thermostat", "outputs", "restart"],
                       derived=derived, packing={"n_cells": 6, "phi_achieved": 0.2}, files=dict(FILES),
                       topology_atom_style=TOPOLOGY_ATOM_STYLE)


def scene_doc(spec: SceneSpec | None = None, **derived_over) -> dict:
    return scene(spec, **derived_over).to_json()


def permeability_meta_doc(**over) -> dict:
    """A ``permeability_meta.json`` document (rbcsed.pipeline.analysis.permeability.PermeabilityMetadata): every
    field, optional ones null, then ``over`` (fields or labels)."""
    doc = {"schema_version": 1, "phi": 0.3, "viscosity_pg_per_um_us": 1.2, "dt_us": 0.01, "wall_s": 10.0,
           "gravity_amplification": 1.0, "body_force_density_micro": None, "equilibration_us": None,
           "density_kg_per_m3": None}
    doc.update(over)
    return doc
