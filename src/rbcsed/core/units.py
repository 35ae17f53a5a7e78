"""The LAMMPS ``units micro`` system and the conversions from SI (the only place they are written).

The shared physical and paper values are in :mod:`rbcsed.core.constants`.

LAMMPS ``units micro`` (LAMMPS manual, ``units`` command):
  mass pg = 1e-15 kg, length um = 1e-6 m, time us = 1e-6 s,
  energy pg um^2/us^2 = 1e-15 J, force pg um/us^2 = 1e-9 N = 1 nN (so 1 pN = 1e-3 micro force units),
  pressure pg/(um us^2) = 1e3 Pa, dynamic viscosity pg/(um us) = 1e-3 Pa s (so plasma 1.2 mPa s = 1.2),
  density pg/um^3 = 1e3 kg/m^3 (so water 1000 kg/m^3 = 1.0), temperature K.

Python code keeps SI unless a name says otherwise (``_um``, ``_us``, ``_pN``, ``_micro``...). Every conversion
factor, also SI <-> the mm, h, ms... of tables, plots and logs, is a named constant here: code elsewhere writes
``x_m * units.M_TO_MM``, never ``x_m * 1e3`` (tests/test_constants.py).
"""

from __future__ import annotations

BOLTZMANN_J_PER_K = 1.380649e-23
"""Boltzmann constant (exact, SI 2019)."""

# --- SI -> LAMMPS micro -------------------------------------------------------------------------------
M_TO_UM = 1e6
S_TO_US = 1e6
KG_TO_PG = 1e15
J_TO_MICRO_ENERGY = 1e15
N_TO_MICRO_FORCE = 1e9
PN_TO_MICRO_FORCE = 1e-3
PA_TO_MICRO_PRESSURE = 1e-3
PA_S_TO_MICRO_VISCOSITY = 1e3
"""Viscosity: 1 Pa s = 1 kg/(m s) = 1e15 pg / (1e6 um 1e6 us) = 1e3 pg/(um us)."""
MICRO_VISCOSITY_TO_PA_S = 1e-3
"""Viscosity pg/(um us) (the ``_pg_per_um_us`` names) -> Pa s."""
MILLIPA_S_TO_MICRO_VISCOSITY = 1.0
"""Viscosity mPa s (the config's ``_mPa_s`` names) -> pg/(um us): 1 mPa s = 1e-3 kg/(m s) = 1 pg/(um us). A factor
of one, written so that the simulation's micro viscosity is never an mPa s number by coincidence."""
KG_PER_M3_TO_MICRO_DENSITY = 1e-3
N_PER_M_TO_MICRO = 1e3
"""Surface tension / 2D modulus: 1 N/m = 1 kg/s^2 = 1e15 pg / 1e12 us^2 = 1e3 pg/us^2."""
M_PER_S2_TO_MICRO_ACCELERATION = 1e-6
"""Acceleration: 1 m/s^2 = 1e6 um / 1e12 us^2 = 1e-6 um/us^2."""

# --- SI <-> the prefixed units of inputs, tables, plots and logs (mm, um, mPa s, ms, min, h) -------------------
# Multiply by X_TO_Y to go from X to Y; divide by S_PER_HOUR / S_PER_MIN to go from s to h / min.
M_TO_MM = 1e3
"""m -> mm (heights and plasma layers in tables, plots and CLI output)."""
MM_TO_M = 1e-3
"""mm -> m (heights given in mm)."""
UM_TO_M = 1e-6
"""um -> m (x 1e-6: not the same arithmetic as / M_TO_UM)."""
UM2_TO_M2 = 1e-12
"""um^2 -> m^2 (a permeability-type A = a^2 / kappa0 in um^2 to SI)."""
PER_UM2_TO_PER_M2 = 1e12
"""A quantity per um^2 -> per m^2 (e.g. an adhesion energy J/um^2 -> J/m^2)."""
MILLIPA_S_TO_PA_S = 1e-3
"""Viscosity mPa s (milli-, the ``_mPa_s`` names) -> Pa s."""
PA_S_TO_MILLIPA_S = 1e3
"""Viscosity Pa s -> mPa s (the ``_mPa_s`` names)."""
S_TO_MS = 1e3
"""s -> ms (wall-clock time per step)."""
S_PER_MIN = 60.0
"""Seconds in a minute (s -> min: divide; min -> s: multiply)."""
S_PER_HOUR = 3600.0
"""Seconds in an hour (s -> h: divide; h -> s: multiply); also the 1 h of the ESR reading."""
LUPS_PER_MLUPS = 1e6
"""Lattice updates per second in one MLUPS (LUPS -> MLUPS: divide)."""

BOLTZMANN_MICRO = BOLTZMANN_J_PER_K * J_TO_MICRO_ENERGY
"""Boltzmann constant in micro energy per K (1.380649e-8)."""

def kbt_micro(temperature_K: float) -> float:
    """Thermal energy kB T in LAMMPS micro energy units (1e-15 J).

    Parameters
    ----------
    temperature_K : float
        Temperature T (K).

    Returns
    -------
    float
        kB T (pg um^2/us^2).
    """
    return BOLTZMANN_MICRO * temperature_K
