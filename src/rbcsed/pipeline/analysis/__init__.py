"""Analyses that turn scene trajectories and run outputs into the paper's results.

- :mod:`rbcsed.pipeline.analysis.percolation`: cell clusters under periodic boundaries and whether the largest one
  percolates (Darras et al. 2022, PRL 128:088101, Fig. 1e); the generic
  :func:`~rbcsed.pipeline.analysis.percolation.wrapping` and the MDAnalysis analysis class
  :class:`~rbcsed.pipeline.analysis.percolation.Percolation`.
- :mod:`rbcsed.pipeline.analysis.structure`: per-frame structure of the suspension (contacts per cell, face-to-face
  rouleau order, cluster-size distribution, RMS displacement of the cells), computed inside the percolation analysis.
- :mod:`rbcsed.pipeline.analysis.snapshot`: a rendered picture of one frame (cells shaded, coloured by cluster, box
  outline).
- :mod:`rbcsed.pipeline.analysis.universe`: opening (and, for tests, writing) a scene's membrane topology + DCD.
- :mod:`rbcsed.pipeline.analysis.permeability`: k of one sedimentation run from its time series (Fig. 3b), table k(phi).
- :mod:`rbcsed.pipeline.analysis.convergence`: statistical error of k and p against simulated time and wall time.

The fits on top of these live in :mod:`rbcsed.models.carman_kozeny` and :mod:`rbcsed.models.esr_prediction`.
"""
