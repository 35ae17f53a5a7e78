# Report stage: tables (CSV + Markdown), figures, provenance and results/report/README.md (rbcsed report ...).
# The figures and tables are also report items of `snakemake --report results/report/report.html`.
#
# One rule per table (table_<name>) and per figure (figure_<name>), made from TABLES and FIGURES in common.smk:
# each gets only its own inputs and the options of the config it uses, so that changing one setting reruns only
# the tables and figures that depend on it.

for table_name, table in TABLES.items():

    rule:
        """One report table from the per-run / per-fit files (see rbcsed.pipeline.report for each table)."""
        name:
            f"table_{table_name}"
        input:
            files=table["inputs"],
            reads=table.get("reads", []),
        output:
            csv=report(
                f"{R}/report/tables/{{table}}.csv",
                caption="../report/table.rst",
                category="Tables",
                labels={"table": "{table}"},
            ),
            md=f"{R}/report/tables/{{table}}.md",
        log:
            f"{R}/logs/table/{{table}}.log",
        benchmark:
            f"{R}/benchmarks/table/{{table}}.tsv"
        wildcard_constraints:
            table=table_name,
        conda:
            "../envs/rbcsed.yaml"
        params:
            options=table.get("options", ""),
        shell:
            "rbcsed report table {wildcards.table} {input.files} --csv {output.csv} --md {output.md}"
            " {params.options} > {log} 2>&1"


for figure_name, figure in FIGURES.items():

    rule:
        """One report figure from its tables or fits (see rbcsed.pipeline.report for each figure)."""
        name:
            f"figure_{figure_name}"
        input:
            **figure["inputs"],
        output:
            report(
                f"{R}/report/figures/{{figure}}.png",
                caption=f"../report/figure_{figure_name}.rst",
                category="Figures",
            ),
        log:
            f"{R}/logs/figure/{{figure}}.log",
        benchmark:
            f"{R}/benchmarks/figure/{{figure}}.tsv"
        wildcard_constraints:
            figure=figure_name,
        conda:
            "../envs/rbcsed.yaml"
        params:
            options=figure.get("options", ""),
        shell:
            "rbcsed report figure {wildcards.figure} {input} --out {output} {params.options} > {log} 2>&1"


rule provenance:
    """The resolved configuration, package versions and LAMMPS version of this results folder."""
    output:
        f"{R}/report/provenance.json",
    log:
        f"{R}/logs/provenance.log",
    benchmark:
        f"{R}/benchmarks/provenance.tsv"
    conda:
        "../envs/rbcsed.yaml"
    params:
        config=CFG_JSON,
    shell:
        "rbcsed report provenance --config-json {params.config:q} --out {output} > {log} 2>&1"


rule report_index:
    """results/report/README.md: every table inline, every figure linked, what produced them."""
    input:
        tables=[f"{R}/report/tables/{t}.md" for t in TABLES],
        figures=[f"{R}/report/figures/{f}.png" for f in FIGURES],
        snapshots=snapshot_pngs,
        provenance=f"{R}/report/provenance.json",
    output:
        f"{R}/report/README.md",
    log:
        f"{R}/logs/report_index.log",
    benchmark:
        f"{R}/benchmarks/report_index.tsv"
    conda:
        "../envs/rbcsed.yaml"
    shell:
        "rbcsed report index --tables {input.tables} --figures {input.figures} --snapshots {input.snapshots}"
        " --provenance {input.provenance} --out {output} > {log} 2>&1"
