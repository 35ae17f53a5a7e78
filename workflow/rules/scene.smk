# Scene stage: the config's scene section -> one scene spec per sweep point -> the rendered LAMMPS scene.
# Commands: rbcsed scene spec / rbcsed scene render (rbcsed.pipeline.scene). Memory and run time: the profiles'
# default-resources (every rule here), raised for rendering at paper scale in workflow/profiles/slurm.


rule scene_config:
    """The `scene:` section of the resolved config, the input of every scene spec (reruns only when it changes)."""
    output:
        f"{R}/config/scene.yaml",
    log:
        f"{R}/logs/scene_config.log",
    benchmark:
        f"{R}/benchmarks/scene_config.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        section=json.dumps({"scene": CFG["scene"]}, sort_keys=True),
    shell:
        "rbcsed config write-yaml {params.section:q} --out {output} > {log} 2>&1"


rule scene_spec:
    """One validated scene spec: the scene section with this sweep point's kind, phi, epsilon and seed."""
    input:
        f"{R}/config/scene.yaml",
    output:
        f"{RUN}/spec.yaml",
    log:
        f"{R}/logs/scene_spec/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/scene_spec/{RUN_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed scene spec {input} --kind {wildcards.kind} --phi {wildcards.phi}"
        " --epsilon-kBT {wildcards.epsilon_kBT} --seed {wildcards.seed} --out {output} > {log} 2>&1"


rule scene_render:
    """Data file, input script, MDAnalysis topology and resolved spec of one scene (rbcsed.pipeline.scene.layout.RENDERED),
    in a fresh scene folder (a re-rendered scene never resumes from the restart files of an older one), and
    rendered.flag beside it (a target that renders a scene without running it). Under the paper's protocol a
    sedimentation scene starts from the last frame of its equilibrium scene (common.smk, start_scene_inputs)."""
    input:
        spec=f"{RUN}/spec.yaml",
        start=start_scene_inputs,
    output:
        **SCENE_RENDERED,
        flag=touch(f"{RUN}/rendered.flag"),
    log:
        f"{R}/logs/scene_render/{RUN_KEY}.log",
    benchmark:
        f"{R}/benchmarks/scene_render/{RUN_KEY}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        scene_dir=scene_folder,
        start=start_scene_arg,
    shell:
        "rm -rf {params.scene_dir} && rbcsed scene render {input.spec} {params.start} --out {params.scene_dir}"
        " > {log} 2>&1"
