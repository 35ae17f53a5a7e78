# Simulation stage: run LAMMPS on a rendered scene (MPI ranks from the config), then gate its outputs on the
# health check. Commands: rbcsed scene run / rbcsed scene check (rbcsed.pipeline.scene, issue 5).
#
# Faults: a killed run leaves its restart files, trajectory and series in the scene folder (only health.json is a
# declared output, so Snakemake deletes nothing else before the rerun); the next invocation reruns the job with
# --resume, which continues from the last restart (workflow/profiles/default sets rerun-incomplete).
# A run that fails (blow-up, lost atoms, leakage...) exits non-zero: Snakemake marks the job failed, its health
# record is appended to the job's log, and nothing downstream runs. A run whose check fails never produces
# health_ok.json, which every analysis depends on: a failed scene's outputs are never consumed.


rule scene_run:
    """LAMMPS on one scene: `{resources.tasks}` MPI ranks started with `{resources.mpi}` (mpirun locally, srun
    inside a SLURM allocation: set by workflow/profiles/slurm)."""
    input:
        f"{RUN}/rendered.flag",
    output:
        health=f"{RUN}/scene/health.json",
    params:
        scene_dir=scene_dir_of_input,
    log:
        f"{R}/logs/scene_run/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/scene_run/{BENCH_RUN}.tsv"
    threads: CFG["mpi"]["ranks_per_run"]
    resources:
        tasks=CFG["mpi"]["ranks_per_run"],
        mpi=CFG["mpi"]["launcher"],
        cpus_per_task=1,
        mem_mb=CFG["mpi"]["ranks_per_run"] * CFG["resources"]["scene_run_mem_mb_per_rank"],
        runtime=CFG["resources"]["scene_run_runtime_min"],
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed scene run {params.scene_dir} --np {resources.tasks} --launcher {resources.mpi} --resume"
        " > {log} 2>&1"
        " || {{ echo '--- health record ---' >> {log}; cat {output.health} >> {log} 2>/dev/null; exit 1; }}"


rule scene_check:
    """The gate: copies the health record to health_ok.json only if `rbcsed scene check` passes."""
    input:
        health=f"{RUN}/scene/health.json",
    output:
        f"{RUN}/health_ok.json",
    params:
        scene_dir=folder_of_health,
    log:
        f"{R}/logs/scene_check/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/scene_check/{BENCH_RUN}.tsv"
    threads: 1
    resources:
        mem_mb=200,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed scene check {params.scene_dir} > {log} 2>&1"
        " && cp {input.health} {output}.tmp && mv {output}.tmp {output}"


rule run_provenance:
    """Software versions (package, LAMMPS) and the scene spec beside each run's outputs."""
    input:
        spec=f"{RUN}/spec.yaml",
        health=f"{RUN}/health_ok.json",
    output:
        f"{RUN}/provenance.json",
    log:
        f"{R}/logs/run_provenance/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/run_provenance/{BENCH_RUN}.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report provenance --attach {input.spec} --attach {input.health} --out {output} > {log} 2>&1"
