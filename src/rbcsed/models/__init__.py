"""Continuum models fed by the simulations.

- :mod:`rbcsed.models.collapse`: the gel-collapse model h(t) (Darras et al., Eq. 5, Suppl. Eqs. S1-S4);
- :mod:`rbcsed.models.esr_fit`: fitting measured ESR curves with it;
- :mod:`rbcsed.models.darcy`: Darcy's law k = U eta / G, the one definition of the permeability;
- :mod:`rbcsed.models.carman_kozeny`: the Carman-Kozeny fit of the simulated k(phi);
- :mod:`rbcsed.models.esr_prediction`: from the Carman-Kozeny parameters to the ESR they predict.
"""
