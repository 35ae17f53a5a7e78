# Local profile. `make run` = `snakemake --cores all --workflow-profile workflow/profiles/default` on the demo preset
# (with the Snakefile at the repository root Snakemake does not find this profile by itself: pass it).
cores: all
# A job killed mid-run (Ctrl-C, power loss, kill -9) leaves its outputs marked incomplete; rerun them on the next
# invocation instead of stopping with IncompleteFilesException. LAMMPS runs then resume from their restart files.
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
latency-wait: 5
# Memory (MB) and run time (min) of every rule that declares none (the same as workflow/profiles/slurm): the rules
# declare resources only where they need more (the LAMMPS rules from the config, the percolation and snapshot
# analyses). Locally they limit nothing unless `--resources mem_mb=...` is given. disk_mb: a constant instead of
# Snakemake's default (twice the input size), which `snakemake --report` cannot evaluate (a RuntimeWarning per job).
default-resources:
  mem_mb: 1000
  runtime: 15
  disk_mb: 1000
