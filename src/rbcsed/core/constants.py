"""The numbers the whole package shares: physiological conditions, the seed paper's values, the scenes' defaults.

Every default of a dataclass, a CLI option or the config schema that is one of these refers to this module, so a
value is written once. Units are in the names (LAMMPS ``units micro`` inside: um, us, pg; SI where a name says so).
The conversion factors between SI and micro units live in :mod:`rbcsed.core.units`, not here.

Sources
-------
- Darras et al., "Erythrocyte sedimentation: fracture and collapse of a high-volume-fraction soft-colloid gel"
  (the seed paper; PRL 128:088101, 2022), main text, Fig. 3a caption and the Supplement's "Details on the fitting
  process".
- Evans & Fung (1972), Microvasc. Res. 4:335: the RBC's biconcave shape (radius R0) and volume 94 um^3, hence the
  radius of its volume sphere.
- Trudnowski & Rico (1974) (reference notes): the specific gravity of plasma at 37 C.
"""

from __future__ import annotations

from rbcsed.core import units

# --- physiological conditions -----------------------------------------------------------------------------------
BODY_TEMPERATURE_K = 310.0
"""Body temperature, 37 C: the temperature of every scene, membrane and fluid unless a config says otherwise."""

# --- the seed paper's collapse-model fit (Fig. 3a caption: average over 16 samples) --------------------------------
PAPER_GAMMA = 0.42
"""gamma = kappa0 / R^2 of the collapse model, the paper's average."""
PAPER_GAMMA_ERR = 0.06
"""Its spread over the 16 samples."""
PAPER_PHIM = 0.86
"""phi_m, the maximal packing fraction of the collapse, the paper's average."""
PAPER_PHIM_ERR = 0.04
"""Its spread over the 16 samples."""

# --- the seed paper's physical parameters of the collapse model (Supplement, "Details on the fitting process") ------
PAPER_DRHO_KG_PER_M3 = 80.0
"""Density difference RBC - plasma."""
PAPER_G_M_PER_S2 = 9.81
"""Gravity."""
PAPER_VISCOSITY_PA_S = 1.2e-3
"""Plasma viscosity 1.2 mPa s (reference notes: 1.1-1.3 mPa s at 37 C)."""
PAPER_H0_M = 0.040
"""Initial height of the blood column in the ESR tube."""
PAPER_R_RBC_M = 4e-6
"""The RBC disk radius r_rbc of the collapse model (a = R r_rbc)."""

# --- plasma, the suspending fluid (SI, and in LAMMPS units micro for the fluid of the scenes and validations) -------
PLASMA_VISCOSITY_PA_S = PAPER_VISCOSITY_PA_S
"""Plasma viscosity 1.2 mPa s (seed paper; reference notes: 1.1-1.3 mPa s at 37 C)."""
PLASMA_DENSITY_KG_PER_M3 = 1020.5
"""Plasma specific gravity 1.0205 at 37 C (Trudnowski & Rico 1974, reference notes)."""
PLASMA_VISCOSITY_PG_PER_UM_US = PLASMA_VISCOSITY_PA_S * units.PA_S_TO_MICRO_VISCOSITY
"""The plasma viscosity in units micro, pg/(um us) (1.2)."""
PLASMA_DENSITY_PG_PER_UM3 = PLASMA_DENSITY_KG_PER_M3 * units.KG_PER_M3_TO_MICRO_DENSITY
"""The plasma density in units micro, pg/um^3 (1.0205)."""
# --- the synthetic ESR recording of the tests, benchmarks and `rbcsed collapse synth` (the fitting tests' choice) ---
# A sample made from the model at the paper's gamma and phim (PAPER_GAMMA, PAPER_PHIM): a 20-minute delay (the
# paper's delays grow with phi0, Suppl. Fig. S2c), a reading every 2 minutes for 6 hours, 0.2 mm Gaussian noise (the
# reading precision of a millimetre scale); outliers, when asked for, are 3 mm reading errors.
SYNTHETIC_PHI0 = 0.45
"""Initial hematocrit of the synthetic recording."""
SYNTHETIC_T0_S = 1200.0
"""Its delay before the collapse, s (20 min)."""
SYNTHETIC_NOISE_M = 2e-4
"""Standard deviation of the Gaussian noise on its heights, m (0.2 mm)."""
SYNTHETIC_T_START_S = 0.0
"""Its first reading, s (at filling)."""
SYNTHETIC_T_END_S = 21600.0
"""Its last reading, s (6 h)."""
SYNTHETIC_DT_S = 120.0
"""Its sampling interval, s (2 min)."""
SYNTHETIC_OUTLIER_M = 3e-3
"""The shift of its outliers, m (3 mm reading errors)."""

# --- the RBC and the scenes ----------------------------------------------------------------------------------------
EVANS_FUNG_R0_UM = 3.91
"""R0, the radius of the Evans & Fung (1972) biconcave RBC (A ~ 134.1 um^2, V ~ 94.1 um^3): the size of every cell
mesh (rbcsed.components.mesh, where the shape's coefficients C0, C2, C4 are)."""
RBC_EQUIVALENT_RADIUS_UM = 2.82
"""Radius of the sphere of an RBC's volume (94 um^3, Evans & Fung 1972): the length of Re, Stokes drag and
settling estimates, and the a of k / a^2."""
CONTACT_CUTOFF_UM = 1.2
"""Two cells are in contact when two of their vertices are closer than this (the Morse attraction's range; the
percolation and structure analyses' default)."""
FLUID_SPACING_UM = 1.0
"""The scenes' fluid particle spacing dx (the resolution every fluid validation is run at by default)."""
FLUID_PROBE_VELOCITY_UM_PER_US = 0.1
"""The largest expected velocity V given to a fluid (rbcsed.components.fluid.plasma) built only for what V does not
change (particle mass, density, kinematic viscosity: a probe before the flow's own velocity is known), and to the
plain fluids of the tests; V sets only its sound speed and timestep. The value plasma() assumed before V was
required."""

# --- the ESR reading and the seed paper's attraction ---------------------------------------------------------------
ESR_READING_TIME_S = 3600.0
"""The ESR is the plasma layer read after one hour (the Westergren method; ICSH 2017 recommendations)."""
PAPER_ATTRACTION_KBT = 2.5
"""The attraction depth of the seed paper's simulations (Darras et al. 2022, Fig. 1c: rouleaux at 2.5 kBT): the
epsilon its statements about the simulations refer to."""

# --- the validation harnesses (rbcsed.validation): the values their callers pass ---------------------------------
SCENE_DT_US = 0.0504
"""The timestep of the 162-vertex cell scenes at dx = 1 um (their membrane guard,
rbcsed.pipeline.scene.compose.choose_timestep): the frozen-membrane checks (rbcsed.validation.coupling_shells,
rbcsed.validation.frozen_cells) run at, or are capped at, the scenes' step, which matters for the friction's
stability."""
SPHERE_ARRAY_REYNOLDS = 0.05
"""Target particle Reynolds number U 2a / nu of the driven sphere-array and membrane-shell checks
(rbcsed.validation.sphere_arrays, rbcsed.validation.coupling_shells); the validation's choice, in the Stokes regime
(the half-force check, rbcsed.validation.sphere_arrays.linear_regime, confirms that k does not change)."""
POISEUILLE_PEAK_VELOCITY_UM_PER_US = 0.05
"""Peak velocity of the reverse Poiseuille viscosity check (rbcsed.validation.poiseuille); the validation's choice:
25x the SDPD thermal velocity of a 1 pg particle at body temperature, Mach 0.1 with the automatic sound speed."""
SINGLE_CELL_VERTEX_MASS_PG = 0.2
"""Vertex mass of the single-cell runs (rbcsed.validation.stretch.write_cell_input: stretching, membrane
verification); the validation's choice (an energy minimisation does not depend on it)."""
SINGLE_CELL_DT_US = 0.01
"""Timestep of the single-cell runs (rbcsed.validation.stretch.write_cell_input): the stretching minimiser's initial
FIRE step; the validation's choice."""
SINGLE_CELL_BOX_HALF_UM = 12.0
"""Half edge of the periodic cube of the single-cell runs (rbcsed.validation.stretch.write_cell_input), wide enough
for a cell stretched by 200 pN; the validation's choice."""
RANDOM_CELLS_MIN_GAP_UM = 0.6
"""Smallest distance between vertices of two cells in the random frozen-cell configurations
(rbcsed.validation.frozen_cells.random_configuration); the validation's choice (about half a mean membrane edge of
the 162-vertex cells)."""
