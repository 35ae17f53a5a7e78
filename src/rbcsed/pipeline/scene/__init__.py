"""RBC suspension scenes per hematocrit: spec -> packing -> composed LAMMPS scene -> run -> health.

- :mod:`rbcsed.pipeline.scene.spec`: the typed, validated scene spec (YAML in/out, ``from_workflow_config``);
- :mod:`rbcsed.pipeline.scene.packing`: cells placed without overlaps at hematocrit 0.05-0.55, deterministic per seed;
- :mod:`rbcsed.pipeline.scene.compose`: which components a scene holds; data file, input script, MDAnalysis topology;
- :mod:`rbcsed.pipeline.scene.run`: restartable LAMMPS runs, results written only when healthy;
- :mod:`rbcsed.pipeline.scene.health`: the health record of a run.
"""
