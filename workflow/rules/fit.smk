# Fits and the collapse model: h(t) curves (Fig. 2), the velocity master curve (Fig. 3a), fits of ESR recordings
# (rbcsed collapse), the k(phi) table and its Carman-Kozeny fit (rbcsed fit), and the ESR that
# the fit predicts (rbcsed.models.esr_prediction).


rule collapse_curve:
    """h(t) and the plasma layer dh(t) of the collapse model for one initial hematocrit (Darras Suppl. Eq. S4)."""
    output:
        f"{R}/collapse/curves/phi0~{{phi0}}.json",
    log:
        f"{R}/logs/collapse_curve/phi0~{{phi0}}.log",
    benchmark:
        f"{R}/benchmarks/collapse_curve/phi0~{{phi0}}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        t0_s=lambda wildcards: CURVE_T0_S[wildcards.phi0],
        times=CURVE_TIMES_S,
        phim=COLLAPSE["phim"],
        gamma=COLLAPSE["gamma"],
        physics=PHYSICS_ARGS,
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed collapse curve --phi0 {wildcards.phi0} --phim {params.phim} --gamma {params.gamma}"
        " --t0 {params.t0_s} {params.physics} --t {params.times} --json > {output}.tmp 2> {log}"
        " && mv {output}.tmp {output}"


rule master_curve:
    """Interface velocity against the local hematocrit, dh/dt(phi) of Darras Eq. 5 (Fig. 3a)."""
    output:
        f"{R}/collapse/master_curve.csv",
    log:
        f"{R}/logs/master_curve.log",
    benchmark:
        f"{R}/benchmarks/master_curve.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        collapse=COLLAPSE_JSON,
        phi_min=COLLAPSE["master_curve"]["phi_min"],
        phi_max=COLLAPSE["master_curve"]["phi_max"],
        n=COLLAPSE["master_curve"]["n_points"],
    shell:
        "rbcsed collapse master-curve --collapse {params.collapse:q} --phi-min {params.phi_min}"
        " --phi-max {params.phi_max} --n {params.n} --out {output} > {log} 2>&1"


rule fit_esr:
    """gamma, phim and t0 of one ESR recording with standard errors (least squares on the collapse model); the
    fit's own table and plot of data and fit go to the folder R/fits/esr/<name>_fit/."""
    input:
        lambda wildcards: RECORDINGS[wildcards.name]["path"],
    output:
        f"{R}/fits/esr/{{name}}.json",
    log:
        f"{R}/logs/fit_esr/{{name}}.log",
    benchmark:
        f"{R}/benchmarks/fit_esr/{{name}}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        phi0=lambda wildcards: RECORDINGS[wildcards.name]["phi0"],
        h0_m=lambda wildcards: RECORDINGS[wildcards.name]["h0_m"],
        physics=PHYSICS_ARGS_NO_H0,
        plots=lambda wildcards: f"{R}/fits/esr/{wildcards.name}_fit",
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed collapse fit {input} --phi0 {params.phi0} --h0 {params.h0_m} {params.physics}"
        " --out-dir {params.plots} --json > {output}.tmp 2> {log}"
        " && mv {output}.tmp {output}"


rule carman_kozeny_input:
    """The k(phi) rows of one attraction depth, in the columns `rbcsed fit carman-kozeny` reads."""
    input:
        f"{R}/report/tables/permeability.csv",
    output:
        f"{R}/fits/carman_kozeny_input/epsilon_kBT~{{epsilon_kBT}}.csv",
    log:
        f"{R}/logs/carman_kozeny_input/epsilon_kBT~{{epsilon_kBT}}.log",
    benchmark:
        f"{R}/benchmarks/carman_kozeny_input/epsilon_kBT~{{epsilon_kBT}}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed fit ck-input {input} --epsilon-kBT {wildcards.epsilon_kBT} --out {output} > {log} 2>&1"


rule fit_carman_kozeny:
    """k = a^2 (phim - phi)^3 / (kappa0 phi^2) (Darras Eq. 4) fitted to the k(phi) table by weighted least squares."""
    input:
        f"{R}/fits/carman_kozeny_input/epsilon_kBT~{{epsilon_kBT}}.csv",
    output:
        f"{R}/fits/carman_kozeny/epsilon_kBT~{{epsilon_kBT}}.json",
    log:
        f"{R}/logs/fit_carman_kozeny/epsilon_kBT~{{epsilon_kBT}}.log",
    benchmark:
        f"{R}/benchmarks/fit_carman_kozeny/epsilon_kBT~{{epsilon_kBT}}.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "trap 'rm -f {output}.tmp' EXIT; "
        "rbcsed fit carman-kozeny {input} --json > {output}.tmp 2> {log} && mv {output}.tmp {output}"
