# Analysis stage: per-run observables from a run that passed its health check (rbcsed analyze). Each rule reads
# the scene files it names as inputs, and depends on health_ok.json, the gate written by rule scene_check.


rule analyze_percolation:
    """Percolation of the largest cluster in x and y (Fig. 1e): p with its Wilson interval over independent frames;
    the contact distance defaults to the scene's attraction cutoff (its resolved spec)."""
    input:
        ok=f"{RUN}/health_ok.json",
        provenance=f"{RUN}/provenance.json",
        topology=SCENE_RENDERED["topology"],
        spec=SCENE_RENDERED["spec"],
        trajectory=SCENE_RESULTS["trajectory"],
    output:
        json=f"{RUN}/percolation.json",
        frames=f"{RUN}/percolation_frames.csv",
    log:
        f"{R}/logs/analyze_percolation/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/analyze_percolation/{RUN_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        cutoff=cutoff_option(),
    shell:
        "trap 'rm -f {output.json}.tmp' EXIT; "
        "rbcsed analyze percolation {input.topology} {input.trajectory} --spec {input.spec} {params.cutoff}"
        " --per-frame {output.frames} --json > {output.json}.tmp 2> {log} && mv {output.json}.tmp {output.json}"


rule analyze_snapshot:
    """A picture of the run's last frame (the analogue of Darras Fig. 1b/1c/1f): the cells as shaded triangulated
    surfaces coloured by cluster, with the box outline (rbcsed analyze snapshot)."""
    input:
        ok=f"{RUN}/health_ok.json",
        provenance=f"{RUN}/provenance.json",
        topology=SCENE_RENDERED["topology"],
        spec=SCENE_RENDERED["spec"],
        trajectory=SCENE_RESULTS["trajectory"],
    output:
        report(
            f"{R}/report/snapshots/{RUN_KEY}.png",
            caption="../report/snapshot.rst",
            category="Snapshots",
            labels={"kind": "{kind}", "phi": "{phi}", "epsilon_kBT": "{epsilon_kBT}", "seed": "{seed}"},
        ),
    log:
        f"{R}/logs/analyze_snapshot/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/analyze_snapshot/{RUN_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    resources:
        mem_mb=2000,
    params:
        cutoff=cutoff_option(),
        title=snapshot_title,
    shell:
        "rbcsed analyze snapshot {input.topology} {input.trajectory} --spec {input.spec} {params.cutoff}"
        " --title {params.title:q} --out {output} --json > {log} 2>&1"


rule analyze_permeability:
    """Permeability k = (1 - phi) v eta / (dP/dz) of one sedimentation run (Fig. 3b), block-averaged error, from
    the run's permeability series and its metadata."""
    input:
        ok=f"{SED_RUN}/health_ok.json",
        provenance=f"{SED_RUN}/provenance.json",
        series=SED_SCENE_RESULTS["permeability_series"],
        metadata=SED_SCENE_RESULTS["permeability_meta"],
    output:
        f"{SED_RUN}/permeability.json",
    log:
        f"{R}/logs/analyze_permeability/{SED_KEY}.log",
    benchmark:
        f"{R}/benchmarks/analyze_permeability/{SED_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed analyze permeability {input.series} {input.metadata} --json > {output}.tmp 2> {log}"
        " && mv {output}.tmp {output}"


rule analyze_convergence:
    """Error of k against run time from prefixes (1/8, 1/4, 1/2, all) of one run's production series."""
    input:
        ok=f"{SED_RUN}/health_ok.json",
        permeability=f"{SED_RUN}/permeability.json",
        series=SED_SCENE_RESULTS["permeability_series"],
        metadata=SED_SCENE_RESULTS["permeability_meta"],
    output:
        f"{SED_RUN}/convergence.csv",
    log:
        f"{R}/logs/analyze_convergence/{SED_KEY}.log",
    benchmark:
        f"{R}/benchmarks/analyze_convergence/{SED_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed analyze convergence --k {input.series} {input.metadata} --out {output}.tmp > {log} 2>&1"
        " && mv {output}.tmp {output}"
