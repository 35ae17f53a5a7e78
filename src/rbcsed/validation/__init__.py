"""Validation harnesses: each component or method against a published result or an exact solution.

- :mod:`rbcsed.validation.stretch`: optical-tweezers stretching (Mills et al. 2004);
- :mod:`rbcsed.validation.poiseuille`: the fluid's viscosity from periodic Poiseuille flow;
- :mod:`rbcsed.validation.sphere_arrays`: fixed sphere arrays against Zick & Homsy (1982);
- :mod:`rbcsed.validation.coupling_shells`: arrays of membrane shells (no-slip at the membrane);
- :mod:`rbcsed.validation.bounceback_systems`: small systems exercising the bounce-back fix;
- :mod:`rbcsed.validation.frozen_cells`: k of any frozen configuration of cells;
- :mod:`rbcsed.validation.stokes_flow`: reference laws of Stokes flow through sphere arrays;
- :mod:`rbcsed.validation.lbm_reference`: the exact-Stokes lattice-Boltzmann reference (lbmpy, test extra).
"""
