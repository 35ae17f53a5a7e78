"""The workflow's stages: configuration, scenes, analyses, report, provenance.

- :mod:`rbcsed.pipeline.config`: the workflow configuration (YAML, presets, defaults, validation);
- :mod:`rbcsed.pipeline.scene`: spec -> packing -> composed LAMMPS scene -> run -> health;
- :mod:`rbcsed.pipeline.analysis`: trajectories and run outputs -> percolation, structure, k;
- :mod:`rbcsed.pipeline.report`: tables and figures; :mod:`rbcsed.pipeline.paper_comparison`;
- :mod:`rbcsed.pipeline.provenance`: where a results folder came from.
"""
