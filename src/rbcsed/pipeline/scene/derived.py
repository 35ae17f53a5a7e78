"""The derived quantities of a scene, computed once.

:func:`rbcsed.pipeline.scene.compose.compose` builds one :class:`SceneDerived` per scene, and everything downstream
reads it: the input template (``lammps_inputs/scene.lmp.j2`` and its blocks: the drive's acceleration, the pressure
gradient column of ``permeability.dat``, the timestep), ``scene.json`` (``derived.*``), the permeability metadata
beside a run (:func:`rbcsed.pipeline.scene.run.permeability_metadata`, read by
:mod:`rbcsed.pipeline.analysis.permeability`) and the report. Nothing else computes a scene's phi, plasma volume,
drive or pressure gradient.

Definitions (LAMMPS units micro: um, us, pg; force pg um/us^2 = nN):

- ``phi_mesh``: the cells' enclosed mesh volumes over the box volume, sum_c V_c / L^3 (the packing's
  ``phi_achieved``, measured on the positions the scene starts from).
- the plasma: the fluid particles outside every cell (type 1) on the box's simple cubic lattice of constant
  a = L / round(L / dx) (``fluid_spacing_um``; the particle mass is rho0 a^3, so each particle's rest volume m / rho0
  is its lattice cell). ``plasma_volume_um3`` = N_plasma a^3 is the volume the plasma fills, and
  ``phi_hydrodynamic`` = 1 - V_plasma / L^3 the solid fraction the plasma sees (with the bounce-back coupling it is
  phi_mesh plus the lattice gap left at the membranes; with the skin coupling ~2x phi_mesh, docs/fluid.md).
- the drive (Darras et al. 2022, PRL 128:088101, Eq. 2: a sedimenting suspension far from the container's bottom,
  net force zero): every cell is pulled down by F_cell = A drho g V_cell (``gravity_force_per_cell_micro``), the
  plasma is pushed up by the total F = N_cells F_cell (``drive_force_total_micro``), each plasma particle with the
  acceleration a_p = F / (N_plasma m) (``plasma_acceleration_um_per_us2``); the cytoplasm is not driven.
- the driving pressure gradient G = F / V_plasma (``pressure_gradient_micro``, pg/(um^2 us^2) = 1e9 Pa/m): a mean
  pressure gradient pushes the fluid with G per unit fluid volume (rbcsed.models.darcy.drive_pressure_gradient), so the
  body force per unit plasma volume is the G of Darcy's law k = U eta / G (rbcsed.models.darcy.darcy_permeability_um2),
  with U the plasma's measured volume flux (``v_usup_z`` of the scene's permeability series).
- the timestep ``dt_us``, every limit ``dt_limits_us`` and which one limits it (``dt_limited_by``),
  :func:`rbcsed.pipeline.scene.compose.choose_timestep`.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class SceneDerived:
    """A scene's derived quantities (module docstring). Fields of a scene without fluid that need one are None
    (and the drive 0 without gravity)."""

    box_edge_um: float
    n_cells: int
    cell_volume_um3: float
    """Rest volume of one cell (the template mesh)."""
    phi_mesh: float
    """sum of the cells' enclosed mesh volumes / L^3 (packing.record["phi_achieved"])."""
    gravity_force_per_cell_micro: float
    """A drho g V_cell (nN), 0 without gravity."""
    dt_us: float
    dt_limited_by: str
    dt_limits_us: dict = field(default_factory=dict)
    fluid_spacing_um: float | None = None
    """Lattice constant of the fluid, L / round(L / spacing_um); the particle mass is rho0 a^3."""
    n_plasma: int = 0
    n_cytoplasm: int = 0
    fluid_particle_mass_pg: float | None = None
    fluid_density_pg_per_um3: float | None = None

    # --- the derived numbers ---------------------------------------------------------------------------------------
    @property
    def box_volume_um3(self) -> float:
        return self.box_edge_um**3

    @property
    def plasma_volume_um3(self) -> float | None:
        """N_plasma m / rho0 = N_plasma a^3: the volume the plasma fills at rest density."""
        if self.fluid_particle_mass_pg is None:
            return None
        return self.n_plasma * self.fluid_particle_mass_pg / self.fluid_density_pg_per_um3

    @property
    def phi_hydrodynamic(self) -> float | None:
        """1 - V_plasma / L^3: the solid fraction the plasma sees."""
        v = self.plasma_volume_um3
        return None if v is None else 1.0 - v / self.box_volume_um3

    @property
    def drive_force_total_micro(self) -> float:
        """N_cells F_cell: the total upward force on the plasma (and the cells' total weight)."""
        return self.n_cells * self.gravity_force_per_cell_micro

    @property
    def plasma_acceleration_um_per_us2(self) -> float:
        """F / (N_plasma m): the body acceleration of every plasma particle (0 without gravity or fluid)."""
        if not self.drive_force_total_micro or self.fluid_particle_mass_pg is None:
            return 0.0
        return plasma_acceleration_um_per_us2(self.drive_force_total_micro, self.n_plasma,
                                              self.fluid_particle_mass_pg)

    @property
    def pressure_gradient_micro(self) -> float:
        """G = F / V_plasma (pg/(um^2 us^2)): the driving pressure gradient of Darcy's law (0 without a drive)."""
        if not self.drive_force_total_micro or self.fluid_particle_mass_pg is None:
            return 0.0
        from rbcsed.models.darcy import drive_pressure_gradient

        return drive_pressure_gradient(self.drive_force_total_micro, self.plasma_volume_um3)

    def to_json(self) -> dict:
        """The keys written to ``scene.json`` under ``derived`` (every field and derived number, SI-free names).

        Returns
        -------
        dict
            Ready for :func:`json.dump`.
        """
        return {
            "box_edge_um": self.box_edge_um,
            "box_volume_um3": self.box_volume_um3,
            "n_cells": self.n_cells,
            "cell_volume_um3": self.cell_volume_um3,
            "phi_mesh": self.phi_mesh,
            "phi_hydrodynamic": self.phi_hydrodynamic,
            "fluid_spacing_um": self.fluid_spacing_um,
            "n_plasma": self.n_plasma,
            "n_cytoplasm": self.n_cytoplasm,
            "fluid_particle_mass_pg": self.fluid_particle_mass_pg,
            "plasma_volume_um3": self.plasma_volume_um3,
            "gravity_force_per_cell_micro": self.gravity_force_per_cell_micro,
            "drive_force_total_micro": self.drive_force_total_micro,
            "plasma_acceleration_um_per_us2": self.plasma_acceleration_um_per_us2,
            "pressure_gradient_micro": self.pressure_gradient_micro,
            "dt_us": self.dt_us,
            "dt_limited_by": self.dt_limited_by,
            "dt_limits_us": dict(self.dt_limits_us),
        }


def plasma_acceleration_um_per_us2(force_total_micro: float, n_plasma: int, particle_mass_pg: float) -> float:
    """a = F / (N_plasma m): the acceleration that gives the plasma the total force F (um/us^2).

    A scene without a plasma particle cannot carry the drive: refused (rbcsed.core.errors.ParameterError).

    Parameters
    ----------
    force_total_micro : float
        The total force F on the plasma, N_cells F_cell (micro force units, pg um/us^2 = nN).
    n_plasma : int
        N_plasma, the number of plasma particles (fluid outside every cell).
    particle_mass_pg : float
        The mass m of one fluid particle (pg).

    Returns
    -------
    float
        The body acceleration of every plasma particle (um/us^2).

    Raises
    ------
    rbcsed.core.errors.ParameterError
        If ``n_plasma`` < 1 (box too full of cells or fluid spacing too coarse).
    """
    from rbcsed.core.errors import ParameterError

    if n_plasma < 1:
        raise ParameterError("plasma particles", n_plasma, "must be >= 1 to carry the drive (box too full of cells "
                                                           "or fluid spacing too coarse)")
    return force_total_micro / (n_plasma * particle_mass_pg)


def lattice_spacing_um(box_edge_um: float, spacing_um: float) -> float:
    """The fluid lattice constant of a periodic box: L / n with n = round(L / spacing_um) (at least 1).

    An integer number of sites fits along the box edge (rbcsed.pipeline.scene.compose.fluid_lattice).

    Parameters
    ----------
    box_edge_um : float
        The box edge L (um).
    spacing_um : float
        The requested fluid spacing (um).

    Returns
    -------
    float
        The lattice constant a = L / n (um).
    """
    n = max(1, int(round(box_edge_um / spacing_um)))
    return box_edge_um / n
