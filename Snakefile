# rbcsed: erythrocyte sedimentation, from a config to tables and figures (see docs/workflow.md).
#
#   snakemake --cores all                                   the demo preset (`make run`)
#   snakemake --cores 2 --config preset=paper -n            show the paper-scale study
#   snakemake --workflow-profile workflow/profiles/slurm    submit it to a SLURM cluster
#   snakemake --report results/report/report.html           the HTML report of a finished run
#
# Snakemake owns the arrows, `rbcsed` owns the boxes: every rule calls one `rbcsed` command, files in, files out.
# config -> scene spec -> rendered scene -> LAMMPS run -> health check -> analyses -> tables -> fits -> figures
#        -> report; beside it, the collapse model: h(t) curves, master curve, fits of ESR recordings.


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/scene.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/analyze.smk"
include: "workflow/rules/fit.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        f"{R}/report/README.md",
