$schema: "http://json-schema.org/draft-07/schema#"
title: rbcsed workflow configuration
description: >
  The configuration after the preset is applied (rbcsed.pipeline.config.resolve_config): schema defaults, then the preset
  chosen by `preset`, then the keys the user sets at the top level of config/config.yaml or with `--config`.
  Every number carries its unit in its key. Out-of-range values stop the workflow before any job, with a message
  naming the key, the value and the allowed range.
type: object
additionalProperties: false
properties:
  preset:
    type: string
    description: name of the preset applied (one of the keys of `presets` in config/config.yaml)
  results_dir:
    type: string
    minLength: 1
    default: results
    description: folder every output goes to (relative to the working directory, or absolute)
  simulate:
    type: boolean
    default: false
    description: >
      run the simulation branch (scene spec -> render -> LAMMPS -> health check -> analyses -> Carman-Kozeny).
      false: only the collapse-model part (h(t) curves, master curve, ESR fits) runs.
  sweep:
    type: object
    default: {}
    additionalProperties: false
    description: the parameter space of the simulations (one LAMMPS run per kind x phi x epsilon x seed)
    properties:
      kinds:
        type: array
        minItems: 1
        uniqueItems: true
        items: {enum: [equilibrium, sedimentation]}
        default: [equilibrium, sedimentation]
      phi:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: number, minimum: 0.05, maximum: 0.55}
        default: [0.15, 0.25, 0.35, 0.45]
        description: hematocrits (volume fractions of RBCs); the packing reaches 0.05-0.55
      epsilon_kBT:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: number, minimum: 0, maximum: 20}
        default: [2.5]
        description: aggregation strength in kBT (paper 2.5; 0 = no attraction); the Morse depth per vertex pair, or for attraction.potential gauss 1.291 kBT/um^2 of adhesion energy per kBT (rbcsed.components.adhesion)
      seeds:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 1, maximum: 2147483647}
        default: [1]
      controls:
        type: array
        default: []
        description: >
          extra (phi, epsilon_kBT) points outside the product, each run for every kind and seed (or its own seeds): e.g. the
          no-attraction control {phi: 0.25, epsilon_kBT: 0} at a few hematocrits only. A Carman-Kozeny fit is made
          for every epsilon with sedimentation runs at >= 3 hematocrits.
        items:
          type: object
          additionalProperties: false
          required: [phi, epsilon_kBT]
          properties:
            phi: {type: number, minimum: 0.05, maximum: 0.55}
            epsilon_kBT: {type: number, minimum: 0, maximum: 20}
            seeds:
              type: array
              minItems: 1
              uniqueItems: true
              items: {type: integer, minimum: 1, maximum: 2147483647}
              description: the seeds of this control (default the sweep's seeds)
  protocol:
    type: object
    default: {}
    additionalProperties: false
    description: how the scenes of one sweep point follow each other
    properties:
      sedimentation_from_equilibrium:
        type: boolean
        default: true
        description: >
          the paper's protocol: a sedimentation scene starts from the last frame of the equilibrium scene with the
          same phi, epsilon and seed (the gel forms at rest, then gravity is switched on). Needs `equilibrium` in
          sweep.kinds; otherwise (or false) every sedimentation scene starts from a new packing.
  mpi:
    type: object
    default: {}
    additionalProperties: false
    properties:
      ranks_per_run:
        type: integer
        minimum: 1
        maximum: 100000
        default: 2
        description: MPI ranks of one LAMMPS run (resources.tasks of the rules scene_run and scene_run_sedimentation)
      launcher:
        enum: [mpirun, srun]
        default: mpirun
        description: MPI launcher (resources.mpi of the LAMMPS rules); the SLURM profile sets srun
  resources:
    type: object
    default: {}
    additionalProperties: false
    description: cluster requests of the LAMMPS rules (the other rules get the profiles' default-resources)
    properties:
      scene_run_runtime_min:
        type: integer
        minimum: 1
        maximum: 100000
        default: 60
      scene_run_mem_mb_per_rank:
        type: integer
        minimum: 100
        maximum: 1000000
        default: 1000
  scene:
    type: object
    default: {}
    description: >
      shared settings of every scene in the layout of rbcsed.pipeline.scene.spec (box, cells, fluid, attraction, gravity,
      run, output, by_kind); checked by rbcsed.pipeline.scene.spec.from_workflow_config for every sweep point at load time
  analysis:
    type: object
    default: {}
    additionalProperties: false
    properties:
      contact_cutoff_um:
        type: [number, "null"]
        exclusiveMinimum: 0
        maximum: 10
        default: null
        description: contact distance between vertices of two cells for the percolation analysis (null = the analysis default)
  collapse:
    type: object
    default: {}
    additionalProperties: false
    description: the gel-collapse model (Darras et al., Eq. 5 and Suppl. S2); paper values as defaults
    properties:
      phim:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.86
      gamma:
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e+6
        default: 0.42
      drho_kg_per_m3: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 80.0}
      viscosity_Pa_s: {type: number, exclusiveMinimum: 0, maximum: 10, default: 1.2e-3}
      g_m_per_s2: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 9.81}
      h0_m: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.04}
      r_rbc_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-3, default: 4.0e-6}
      curves:
        type: object
        default: {}
        additionalProperties: false
        description: h(t) curves (Fig. 2-like), one per initial hematocrit, with its delay time t0
        properties:
          phi0:
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
            default: [0.35, 0.40, 0.45, 0.50]
          t0_s:
            type: array
            minItems: 1
            items: {type: number, minimum: 0}
            default: [600, 900, 1200, 1800]
            description: delay time per phi0 (same length as phi0)
          t_end_s: {type: number, exclusiveMinimum: 0, maximum: 1.0e+8, default: 14400}
          n_times: {type: integer, minimum: 2, maximum: 100000, default: 241}
      master_curve:
        type: object
        default: {}
        additionalProperties: false
        description: interface velocity against phi (Fig. 3a)
        properties:
          phi_min: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.2}
          phi_max: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.84}
          n_points: {type: integer, minimum: 2, maximum: 100000, default: 200}
  esr_recordings:
    type: array
    default: []
    description: ESR recordings to fit with the collapse model (CSV as `rbcsed collapse fit` reads)
    items:
      type: object
      additionalProperties: false
      required: [name, path, phi0]
      properties:
        name: {type: string, pattern: "^[A-Za-z0-9_.-]+$"}
        path: {type: string, minLength: 1}
        phi0: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        h0_m: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.04}
  esr_prediction:
    type: object
    default: {}
    additionalProperties: false
    description: ESR predicted from the Carman-Kozeny fit of the simulated k(phi)
    properties:
      phi0:
        type: array
        minItems: 1
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        default: [0.35, 0.40, 0.45, 0.50]
      t_s: {type: number, exclusiveMinimum: 0, default: 3600}
