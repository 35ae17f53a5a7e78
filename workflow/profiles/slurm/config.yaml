# SLURM profile for snakemake-executor-plugin-slurm 2.8.0:
#   export RBCSED_SLURM_PARTITION=<partition> RBCSED_SLURM_ACCOUNT=<account>
#   snakemake --workflow-profile workflow/profiles/slurm --config preset=paper
# Snakemake itself runs on the login node; every job is one sbatch submission running that job's `rbcsed` command.
executor: slurm
jobs: 100
latency-wait: 60
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
# Start polling job states after 20 s instead of the plugin's 40 s (short jobs finish in seconds).
slurm-init-seconds-before-status-checks: 20
# Job states: `squeue`, not the plugin's default `sacct`. On a cluster without job accounting sacct exits 1
# ("accounting storage is disabled") and Snakemake then waits forever; with accounting, plugin 2.8.0 compares sacct's
# raw state text, and a cancelled job reads "CANCELLED by <uid>", which it never recognises (measured with
# `make test-slurm`: still waiting 5 min after scancel; squeue noticed within one status check). squeue needs
# slurm.conf to keep finished jobs long enough: MinJobAge >= 3x the status-check interval (SLURM's default 300 s is).
slurm-status-command: squeue

# Every job: partition and account from the environment (placeholders; a job with an unset one is refused by sbatch),
# and the memory (MB) and runtime (min) of every rule that declares none (as in workflow/profiles/default). Rules
# declare resources only where they need more (workflow/rules/*.smk); set-resources raises them for the paper scale.
default-resources:
  slurm_partition: "$RBCSED_SLURM_PARTITION"
  slurm_account: "$RBCSED_SLURM_ACCOUNT"
  mem_mb: 1000
  runtime: 15
  cpus_per_task: 1

set-resources:
  # The LAMMPS rules (scene_run for equilibrium, scene_run_sedimentation): resources.tasks = config mpi.ranks_per_run
  # MPI ranks of 1 CPU each (--ntasks, --cpus-per-task 1), started with `rbcsed scene run ... --np {resources.tasks}
  # --launcher {resources.mpi}` inside the allocation. Runtime and memory per rank come from the config
  # (resources.scene_run_runtime_min, ..._mem_mb_per_rank).
  scene_run: &lammps
    mpi: srun
  scene_run_sedimentation: *lammps
  scene_render:
    mem_mb: 4000
    runtime: 30
  analyze_percolation:
    mem_mb: 4000
    runtime: 60
  analyze_permeability:
    mem_mb: 2000
    runtime: 20
