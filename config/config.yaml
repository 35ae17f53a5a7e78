# rbcsed workflow configuration. Read by the Snakefile, checked against workflow/schemas/config.schema.yaml.
#
# Resolution order (later wins): schema defaults < presets[preset] < the keys set at the top level of this file
# or with `snakemake --config key=value`. So: pick a preset below, and put your own settings at the top level.
#   snakemake --cores all                          # demo preset (what `make run` does)
#   snakemake --cores 2 --config preset=study      # the paper's results on one machine (115 min measured)
#   snakemake --cores 2 --config preset=paper -n   # show the paper study
#   snakemake --config preset=tiny                 # the tiny test study
# Check a configuration without running anything: rbcsed config check config/config.yaml [--preset paper]

preset: demo

# --- user keys (apply on top of every preset) -----------------------------------------------------------------
# ESR recordings to fit with the collapse model (CSV: a time column t_s|t_min|t_h and a height column
# h_m|h_mm|dh_m|dh_mm, as `rbcsed collapse fit` reads). None by default: then the report shows the ESR predicted
# from the Carman-Kozeny fit of the simulations.
esr_recordings: []
#  - {name: donor1_hct45, path: data/donor1_hct45.csv, phi0: 0.45, h0_m: 0.04}

presets:
  # A small but complete study for a laptop (2 cores, <= 20 min): 4 hematocrits x 2 kinds, one seed, a 20 um box
  # of 162-vertex cells (9-40 cells). Equilibrium in implicit solvent (weak Langevin friction: the cells move
  # ballistically at their thermal speed) for two tau_cell_motion (tau_cell_motion: the time a free cell needs to move
  # 1 um, ~3.6 ms of Langevin time); sedimentation in the cheap deterministic SPH (Morris) plasma, started from the end of the
  # equilibrium scene (the paper's protocol), time-mapped by S = 5 (viscosity / 5, t_phys = 5 t_sim), for 1.25
  # tau_membrane (2.9 ms), with the bounce-back fluid-membrane coupling (the plasma reaches the membrane). The scenes'
  # volume penalty (cells.volume_modulus_Pa, 2.5 kPa; docs/membrane.md) lets the step be 3x F-BJ's. It does not
  # resolve the paper's numbers: 20 um is 2.5 cell diameters, so percolation is strongly finite-size, and at 1 um
  # fluid spacing the plasma between the cells is barely resolved.
  demo:
    simulate: true
    sweep:
      kinds: [equilibrium, sedimentation]
      phi: [0.15, 0.25, 0.35, 0.45]
      epsilon_kBT: [2.5]
      seeds: [1]
    mpi: {ranks_per_run: 2, launcher: mpirun}
    resources: {scene_run_runtime_min: 30, scene_run_mem_mb_per_rank: 1000}
    scene:
      box: {L_um: 20.0}
      cells: {vertices_per_cell: 162}
      fluid: {kind: none, spacing_um: 1.0, coupling: bounceback}   # coupling: the sedimentation scenes' (docs/fluid.md)
      attraction: {potential: morse, r0_um: 0.3, width_um: 0.5, cutoff_um: 1.2}   # gauss: smooth, 2.45x the step cost (docs/scenes.md section 8)
      gravity: {amplification: 500.0}   # capillary number ~0.16: cells keep their shape (docs/scenes.md)
      run: {duration_tau: 2.0, pack_steps: 2000}   # 2 tau_cell_motion (~45,400 steps of 0.159 us)
      output: {thermo_every: 1000, trajectory_every: 320, series_every: 10, restart_every: 1600}   # a frame per 51 us
      by_kind:
        sedimentation:
          fluid: {kind: morris, time_mapping_S: 5.0}   # guard: S <= 5.8 (mapped inertial time <= 0.1 tau_membrane)
          run: {duration_tau: 1.25}   # 1.25 tau_membrane = 2.9 ms physical (~4,000 steps of 0.145 us)
          output: {trajectory_every: 160, restart_every: 800}   # a frame per 116 us physical

  # The paper's simulation results on one 2-core machine (target <= 2 h wall time): equilibrium and
  # sedimentation at phi 0.15-0.40, epsilon 2.5 kBT, two seeds, and the no-attraction control (epsilon 0, one seed)
  # at phi 0.25 and 0.35; a 34 um box (66-176 cells of 162 vertices; the largest the 2 h allows: 30 um took 64 min,
  # 34 um 115 min with a benchmark beside it; cost ~ box volume), the demo's models and run lengths (2
  # tau_cell_motion of Langevin equilibrium, then 1.25 tau_membrane of time-mapped Morris sedimentation from its last
  # frame). One MPI rank per run, two runs at a time (`snakemake --cores 2`). Cost and results: docs/scenes.md
  # section 9.
  study:
    simulate: true
    sweep:
      kinds: [equilibrium, sedimentation]
      phi: [0.15, 0.20, 0.25, 0.30, 0.35, 0.40]
      epsilon_kBT: [2.5]
      seeds: [1, 2]
      controls: [{phi: 0.25, epsilon_kBT: 0.0, seeds: [1]}, {phi: 0.35, epsilon_kBT: 0.0, seeds: [1]}]
    mpi: {ranks_per_run: 1, launcher: mpirun}
    resources: {scene_run_runtime_min: 120, scene_run_mem_mb_per_rank: 2000}
    scene:
      box: {L_um: 34.0}
      cells: {vertices_per_cell: 162}
      fluid: {kind: none, spacing_um: 1.0, coupling: bounceback}
      attraction: {potential: morse, r0_um: 0.3, width_um: 0.5, cutoff_um: 1.2}
      gravity: {amplification: 500.0}
      run: {duration_tau: 2.0, pack_steps: 3000}
      output: {thermo_every: 1000, trajectory_every: 320, series_every: 10, restart_every: 1600}
      by_kind:
        sedimentation:
          fluid: {kind: morris, time_mapping_S: 5.0}
          run: {duration_tau: 1.25}
          output: {trajectory_every: 160, restart_every: 800}

  # The study of the paper (Darras et al.; joint paper Dasanna et al.): L = 50 um, phi 0.15-0.40 (~200-500 cells),
  # SDPD plasma as in the paper, three seeds, for a cluster (workflow/profiles/slurm). At 1e4 x gravity the mapped
  # Reynolds-number guard allows no time mapping (S = 1).
  paper:
    simulate: true
    sweep:
      kinds: [equilibrium, sedimentation]
      phi: [0.15, 0.20, 0.25, 0.30, 0.35, 0.40]
      epsilon_kBT: [2.5]
      seeds: [1, 2, 3]
    mpi: {ranks_per_run: 32, launcher: mpirun}   # the SLURM profile switches the launcher to srun
    resources: {scene_run_runtime_min: 2880, scene_run_mem_mb_per_rank: 2000}
    scene:
      box: {L_um: 50.0}
      cells: {vertices_per_cell: 500}
      fluid: {kind: sdpd, spacing_um: 1.0, coupling: bounceback}
      attraction: {potential: morse, r0_um: 0.3, width_um: 0.5, cutoff_um: 1.2}
      gravity: {amplification: 1.0e+4}
      run: {duration_tau: 2.0, pack_steps: 20000}   # equilibrium: 2 tau_cell_motion
      output: {thermo_every: 1000, trajectory_every: 2000, series_every: 20, restart_every: 10000}
      by_kind:
        sedimentation:
          run: {duration_tau: 3.0}   # 3 tau_membrane

  # The tiny study of the test suite: 2 hematocrits, a few cells, a few hundred steps, 1 MPI rank.
  tiny:
    simulate: true
    sweep:
      kinds: [equilibrium, sedimentation]
      phi: [0.15, 0.25]
      epsilon_kBT: [2.5]
      seeds: [1]
    mpi: {ranks_per_run: 1, launcher: mpirun}
    resources: {scene_run_runtime_min: 10, scene_run_mem_mb_per_rank: 500}
    scene:
      box: {L_um: 12.0}
      cells: {vertices_per_cell: 100}
      fluid: {kind: none, spacing_um: 1.0, coupling: bounceback}
      attraction: {potential: morse, r0_um: 0.3, width_um: 0.5, cutoff_um: 1.2}
      gravity: {amplification: 1.0e+4}
      run: {n_steps: 300, pack_steps: 200}
      output: {thermo_every: 100, trajectory_every: 50, series_every: 10, restart_every: 100}
      by_kind:
        sedimentation:
          fluid: {kind: morris}
    collapse:
      curves: {phi0: [0.40, 0.45], t0_s: [600, 900], n_times: 61}
      master_curve: {n_points: 50}
    esr_prediction: {phi0: [0.40, 0.45]}
