"""Physical components of a scene, each one physical idea with its parameters and its LAMMPS block.

- :mod:`rbcsed.components.membrane`: RBC membrane mechanics (Fedosov et al. 2010) -> model coefficients;
- :mod:`rbcsed.components.mesh`: the triangulated Evans-Fung rest shape;
- :mod:`rbcsed.components.cellshape`: that rest shape as a scene needs it (cached mesh, edge length);
- :mod:`rbcsed.components.fluid`: plasma and cytoplasm as SDPD / Morris particle fluids;
- :mod:`rbcsed.components.coupling`: the fluid-membrane coupling's leakage measures;
- :mod:`rbcsed.components.adhesion`: the cell-cell attraction and its calibration.
"""
