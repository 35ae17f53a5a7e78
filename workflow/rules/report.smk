# Report stage: tables (CSV + Markdown), figures, provenance and results/report/README.md (rbcsed report ...).
# The figures and tables are also report items of `snakemake --report results/report/report.html`.


rule table:
    """One report table from the per-run / per-fit JSONs (see rbcsed.pipeline.report for each table)."""
    input:
        lambda wildcards: table_inputs(wildcards.table)(wildcards),
    output:
        csv=report(f"{R}/report/tables/{{table}}.csv", caption="../report/table.rst", category="Tables",
                   labels={"table": "{table}"}),
        md=f"{R}/report/tables/{{table}}.md",
    params:
        collapse=COLLAPSE_JSON,
        recordings=RECORDINGS_JSON,
        t0=T0_JSON,
        phi0=ESR_PHI0,
        t_s=CFG["esr_prediction"]["t_s"],
        simulate=SIMULATE_FLAG,
    wildcard_constraints:
        table="|".join(REPORT_TABLES),
    log:
        f"{R}/logs/table/{{table}}.log",
    benchmark:
        f"{R}/benchmarks/table/{{table}}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report table {wildcards.table} {input} --csv {output.csv} --md {output.md}"
        " --collapse {params.collapse:q} --recordings {params.recordings:q} --t0-by-phi0 {params.t0:q}"
        " --phi0 {params.phi0} --t-s {params.t_s} {params.simulate} > {log} 2>&1"


rule figure_percolation:
    input:
        f"{R}/report/tables/percolation.csv",
    output:
        report(f"{R}/report/figures/percolation.png", caption="../report/figure_percolation.rst",
               category="Figures"),
    log:
        f"{R}/logs/figure/percolation.log",
    benchmark:
        f"{R}/benchmarks/figure/percolation.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report figure percolation {input} --out {output} > {log} 2>&1"


rule figure_structure:
    input:
        f"{R}/report/tables/percolation.csv",
    output:
        report(f"{R}/report/figures/structure.png", caption="../report/figure_structure.rst",
               category="Figures"),
    log:
        f"{R}/logs/figure/structure.log",
    benchmark:
        f"{R}/benchmarks/figure/structure.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report figure structure {input} --out {output} > {log} 2>&1"


rule figure_permeability:
    input:
        table=f"{R}/report/tables/permeability.csv",
        fits=ck_fit_jsons,
    output:
        report(f"{R}/report/figures/permeability.png", caption="../report/figure_permeability.rst",
               category="Figures"),
    log:
        f"{R}/logs/figure/permeability.log",
    benchmark:
        f"{R}/benchmarks/figure/permeability.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report figure permeability {input.table} {input.fits} --out {output} > {log} 2>&1"


rule figure_collapse_curves:
    input:
        curves=curve_jsons,
        fits=esr_fit_jsons,
    output:
        report(f"{R}/report/figures/collapse_curves.png", caption="../report/figure_collapse_curves.rst",
               category="Figures"),
    params:
        collapse=COLLAPSE_JSON,
        recordings=RECORDINGS_JSON,
    log:
        f"{R}/logs/figure/collapse_curves.log",
    benchmark:
        f"{R}/benchmarks/figure/collapse_curves.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report figure collapse_curves {input.curves} {input.fits} --out {output}"
        " --collapse {params.collapse:q} --recordings {params.recordings:q} > {log} 2>&1"


rule figure_master_curve:
    input:
        curve=f"{R}/collapse/master_curve.csv",
        fits=esr_fit_jsons,
    output:
        report(f"{R}/report/figures/master_curve.png", caption="../report/figure_master_curve.rst",
               category="Figures"),
    params:
        recordings=RECORDINGS_JSON,
    log:
        f"{R}/logs/figure/master_curve.log",
    benchmark:
        f"{R}/benchmarks/figure/master_curve.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report figure master_curve {input.curve} {input.fits} --out {output}"
        " --recordings {params.recordings:q} > {log} 2>&1"


rule figure_error_vs_runtime:
    input:
        f"{R}/report/tables/error_vs_runtime.csv",
    output:
        report(f"{R}/report/figures/error_vs_runtime.png", caption="../report/figure_error_vs_runtime.rst",
               category="Figures"),
    log:
        f"{R}/logs/figure/error_vs_runtime.log",
    benchmark:
        f"{R}/benchmarks/figure/error_vs_runtime.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report figure error_vs_runtime {input} --out {output} > {log} 2>&1"


rule provenance:
    """The resolved configuration, package versions and LAMMPS version of this results folder."""
    output:
        f"{R}/report/provenance.json",
    params:
        config=CFG_JSON,
    log:
        f"{R}/logs/provenance.log",
    benchmark:
        f"{R}/benchmarks/provenance.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report provenance --config-json {params.config:q} --out {output} > {log} 2>&1"


rule report_index:
    """results/report/README.md: every table inline, every figure linked, what produced them."""
    input:
        tables=[f"{R}/report/tables/{t}.md" for t in REPORT_TABLES],
        figures=[f"{R}/report/figures/{f}.png" for f in REPORT_FIGURES],
        snapshots=snapshot_pngs,
        provenance=f"{R}/report/provenance.json",
    output:
        f"{R}/report/README.md",
    log:
        f"{R}/logs/report_index.log",
    benchmark:
        f"{R}/benchmarks/report_index.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report index --tables {input.tables} --figures {input.figures} --snapshots {input.snapshots}"
        " --provenance {input.provenance} --out {output} > {log} 2>&1"
