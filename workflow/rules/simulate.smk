# Simulation stage: run LAMMPS on a rendered scene (MPI ranks from the config), then gate its outputs on the
# health check. Commands: rbcsed scene run / rbcsed scene check (rbcsed.pipeline.scene).
#
# Outputs: the health record and the result files (traj.dcd, diagnostics.dat, and for sedimentation the
# permeability series; rbcsed.pipeline.scene.layout) are declared, so the DAG, --summary and the report see them; two rules,
# one per kind, because only sedimentation scenes write the permeability series. The work files in scene/run/
# (segments, the two restart files) are not declared: Snakemake deletes only a job's declared outputs before it
# reruns it, and `rbcsed scene run` writes its results only at the end of a run (removing them on failure).
#
# Faults: a killed run leaves its restart files in scene/run/; the next invocation reruns the job with --resume,
# which continues from the last restart (both profiles set rerun-incomplete). A run that fails (blow-up, lost atoms,
# leakage...) exits non-zero: Snakemake marks the job failed, its health record is appended to the job's log, and
# nothing downstream runs. A run whose check fails never produces health_ok.json, which every analysis depends on:
# a failed scene's outputs are never consumed.


rule scene_run:
    """LAMMPS on one scene: `{resources.tasks}` MPI ranks started with `{resources.mpi}` (mpirun locally, srun
    inside a SLURM allocation: set by workflow/profiles/slurm). This rule runs the equilibrium scenes,
    scene_run_sedimentation (the same rule with the permeability series as further outputs) the sedimentation ones."""
    input:
        **SCENE_RENDERED,
    output:
        **scene_run_outputs("equilibrium"),
    log:
        f"{R}/logs/scene_run/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/scene_run/{RUN_KEY}.tsv"
    wildcard_constraints:
        kind="equilibrium",
    conda:
        "../envs/rbcsed.yaml"
    threads: CFG["mpi"]["ranks_per_run"]
    resources:
        tasks=CFG["mpi"]["ranks_per_run"],
        mpi=CFG["mpi"]["launcher"],
        cpus_per_task=1,
        mem_mb=CFG["mpi"]["ranks_per_run"] * CFG["resources"]["scene_run_mem_mb_per_rank"],
        runtime=CFG["resources"]["scene_run_runtime_min"],
    params:
        scene_dir=scene_folder,
    shell:
        "rbcsed scene run {params.scene_dir} --np {resources.tasks} --launcher {resources.mpi} --resume"
        " > {log} 2>&1"
        " || {{ echo '--- health record ---' >> {log}; cat {output.health} >> {log} 2>/dev/null; exit 1; }}"


use rule scene_run as scene_run_sedimentation with:
    output:
        **scene_run_outputs("sedimentation"),
    wildcard_constraints:
        kind="sedimentation",


rule scene_check:
    """The gate: copies the health record to health_ok.json only if `rbcsed scene check` passes."""
    input:
        health=SCENE_HEALTH,
    output:
        f"{RUN}/health_ok.json",
    log:
        f"{R}/logs/scene_check/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/scene_check/{RUN_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        scene_dir=scene_folder,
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
        f"{R}/logs/run_provenance/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/run_provenance/{RUN_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report provenance --attach {input.spec} --attach {input.health} --out {output} > {log} 2>&1"
