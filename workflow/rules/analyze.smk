# Analysis stage: per-run observables from a run that passed its health check (rbcsed analyze, issue 6).
# Each reads the scene folder only through health_ok.json, the gate written by rule scene_check.


rule analyze_percolation:
    """Percolation of the largest cluster in x and y (Fig. 1e): p with its Wilson interval over independent frames;
    the contact distance defaults to the scene's attraction cutoff (its resolved spec)."""
    input:
        ok=f"{RUN}/health_ok.json",
        provenance=f"{RUN}/provenance.json",
    output:
        json=f"{RUN}/percolation.json",
        frames=f"{RUN}/percolation_frames.csv",
    params:
        topology=scene_file(SCENE_TOPOLOGY),
        trajectory=scene_file(SCENE_TRAJECTORY),
        spec=scene_file(SCENE_SPEC),
        cutoff=cutoff_option(),
    log:
        f"{R}/logs/analyze_percolation/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/analyze_percolation/{BENCH_RUN}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output.json}.tmp' EXIT; "
        "rbcsed analyze percolation {params.topology} {params.trajectory} --spec {params.spec} {params.cutoff}"
        " --per-frame {output.frames} --json > {output.json}.tmp 2> {log} && mv {output.json}.tmp {output.json}"


rule analyze_snapshot:
    """A picture of the run's last frame (the analogue of Darras Fig. 1b/1c/1f): the cells as shaded triangulated
    surfaces coloured by cluster, with the box outline (rbcsed analyze snapshot)."""
    input:
        ok=f"{RUN}/health_ok.json",
        provenance=f"{RUN}/provenance.json",
    output:
        report(f"{R}/report/snapshots/{RUNS.wildcard_pattern}.png", caption="../report/snapshot.rst",
               category="Snapshots", labels={"kind": "{kind}", "phi": "{phi}", "epsilon_kBT": "{epsilon_kBT}",
                                             "seed": "{seed}"}),
    params:
        topology=scene_file(SCENE_TOPOLOGY),
        trajectory=scene_file(SCENE_TRAJECTORY),
        spec=scene_file(SCENE_SPEC),
        cutoff=cutoff_option(),
        title=snapshot_title,
    log:
        f"{R}/logs/analyze_snapshot/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/analyze_snapshot/{BENCH_RUN}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed analyze snapshot {params.topology} {params.trajectory} --spec {params.spec} {params.cutoff}"
        " --title {params.title:q} --out {output} --json > {log} 2>&1"


rule analyze_permeability:
    """Permeability k = (1 - phi) v eta / (dP/dz) of one sedimentation run (Fig. 3b), block-averaged error, from
    the run's permeability series and its metadata."""
    input:
        ok=f"{SED_RUN}/health_ok.json",
        provenance=f"{SED_RUN}/provenance.json",
    output:
        f"{SED_RUN}/permeability.json",
    params:
        series=scene_file(SCENE_PERMEABILITY_SERIES),
        metadata=scene_file(SCENE_PERMEABILITY_META),
    log:
        f"{R}/logs/analyze_permeability/{SED_KEY}.log",
    benchmark:
        f"{R}/benchmarks/analyze_permeability/{SED_KEY}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed analyze permeability {params.series} {params.metadata} --json > {output}.tmp 2> {log}"
        " && mv {output}.tmp {output}"


rule analyze_convergence:
    """Error of k against run time from prefixes (1/8, 1/4, 1/2, all) of one run's production series."""
    input:
        ok=f"{SED_RUN}/health_ok.json",
        permeability=f"{SED_RUN}/permeability.json",
    output:
        f"{SED_RUN}/convergence.csv",
    params:
        series=scene_file(SCENE_PERMEABILITY_SERIES),
        metadata=scene_file(SCENE_PERMEABILITY_META),
    log:
        f"{R}/logs/analyze_convergence/{SED_KEY}.log",
    benchmark:
        f"{R}/benchmarks/analyze_convergence/{SED_KEY}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed analyze convergence --k {params.series} {params.metadata} --out {output}.tmp > {log} 2>&1"
        " && mv {output}.tmp {output}"
