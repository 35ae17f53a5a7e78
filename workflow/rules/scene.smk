# Scene stage: the config's scene section -> one scene spec per sweep point -> the rendered LAMMPS scene.
# Commands: rbcsed scene spec / rbcsed scene render (rbcsed.pipeline.scene, issue 5).


rule scene_config:
    """The `scene:` section of the resolved config, the input of every scene spec (reruns only when it changes)."""
    output:
        f"{R}/config/scene.yaml",
    params:
        section=json.dumps({"scene": CFG["scene"]}, sort_keys=True),
    log:
        f"{R}/logs/scene_config.log",
    benchmark:
        f"{R}/benchmarks/scene_config.tsv"
    threads: 1
    resources:
        mem_mb=200,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report write-yaml {params.section:q} --out {output} > {log} 2>&1"


rule scene_spec:
    """One validated scene spec: the scene section with this sweep point's kind, phi, epsilon and seed."""
    input:
        f"{R}/config/scene.yaml",
    output:
        f"{RUN}/spec.yaml",
    log:
        f"{R}/logs/scene_spec/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/scene_spec/{BENCH_RUN}.tsv"
    threads: 1
    resources:
        mem_mb=200,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed scene spec {input} --kind {wildcards.kind} --phi {wildcards.phi}"
        " --epsilon-kBT {wildcards.epsilon_kBT} --seed {wildcards.seed} --out {output} > {log} 2>&1"


rule scene_render:
    """Data file, input script, MDAnalysis topology and resolved spec of one scene, in a fresh scene folder
    (a re-rendered scene never resumes from the restart files of an older one). Under the paper's protocol a
    sedimentation scene starts from the last frame of its equilibrium scene (common.smk, start_scene_inputs)."""
    input:
        spec=f"{RUN}/spec.yaml",
        start=start_scene_inputs,
    output:
        touch(f"{RUN}/rendered.flag"),
    params:
        scene_dir=scene_dir,
        start=start_scene_arg,
    log:
        f"{R}/logs/scene_render/{BENCH_RUN}.log",
    benchmark:
        f"{R}/benchmarks/scene_render/{BENCH_RUN}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=15,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rm -rf {params.scene_dir} && rbcsed scene render {input.spec} {params.start} --out {params.scene_dir}"
        " > {log} 2>&1"
