# Shared definitions of the workflow: the validated configuration, the parameter space of the simulations, file
# patterns, and the functions that list the inputs of the aggregating rules. No rules here (snakemake --lint).
#
# Files under the results folder R (config key results_dir, default "results"):
#   R/config/scene.yaml                     the scene section, the input of every `rbcsed scene spec`
#   R/runs/<key>/spec.yaml                  one scene spec per sweep point, <key> = kind~K/phi~P/epsilon_kBT~E/seed~S
#   R/runs/<key>/scene/                     the rendered scene and its LAMMPS outputs (rbcsed scene render/run;
#                                           file names: rbcsed.pipeline.scene.layout; run/ holds the undeclared restart files)
#   R/runs/<key>/health_ok.json             written only when `rbcsed scene check` passed; analyses depend on it
#   R/runs/<key>/{percolation,permeability}.json   per-run observables
#   R/fits/, R/collapse/                    fits (Carman-Kozeny, ESR recordings) and collapse-model curves
#   R/report/                               tables (CSV + Markdown), figures, provenance, README.md
#   R/report/snapshots/<key>.png            the picture of each run's last frame (rule analyze_snapshot)
#   R/logs/<rule>/..., R/benchmarks/<rule>/...   one log and one benchmark file per job

import json
import os
import shlex
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from snakemake.utils import Paramspace

from rbcsed.pipeline.config import resolve_config, sweep_points
from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.scene import layout

# `rbcsed` in shell commands is the one of the Python environment running Snakemake, also when that environment is
# not activated (e.g. `.venv/bin/snakemake ...`); cluster jobs re-read this file and do the same.
os.environ.update(PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))

# The configuration: preset applied, defaults filled in, validated (rbcsed.pipeline.config). An invalid value stops here,
# before any job, with one line naming the key, the value and the allowed range, and exit code 2 (a raised
# exception would come with Snakemake's traceback header and exit code 1).
try:
    CFG = resolve_config(
        config,
        schema_path=Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml",
        base_dir=Path.cwd(),
    )
except ParameterError as exc:
    print("rbcsed: config error: " + " ".join(str(exc).split()), file=sys.stderr)
    sys.exit(2)
R = CFG["results_dir"]
SIMULATE = CFG["simulate"]

# --- the simulations: kind x phi x epsilon x seed ------------------------------------------------------------
RUNS = Paramspace(pd.DataFrame(sweep_points(CFG), columns=["kind", "phi", "epsilon_kBT", "seed"]))
RUN = f"{R}/runs/{RUNS.wildcard_pattern}"
RUN_KEYS = list(RUNS.instance_patterns)  # e.g. kind~equilibrium/phi~0.15/epsilon_kBT~2.5/seed~1
RUN_KEY = RUNS.wildcard_pattern  # the key with wildcards, in log and benchmark paths
# The sedimentation runs only (the permeability analysis): the same pattern with the kind fixed.
SED_KEY = "kind~sedimentation/phi~{phi}/epsilon_kBT~{epsilon_kBT}/seed~{seed}"
SED_RUN = f"{R}/runs/{SED_KEY}"


# --- the scene folder R/runs/<key>/scene/ (rbcsed.pipeline.scene.layout) ----------------------------------------------
def scene_files(names, run=RUN):
    """{role: path} of the files `names` ({role: file name}) in the scene folder of `run` (a path pattern)."""
    return {role: f"{run}/scene/{name}" for role, name in names.items()}


SCENE_RENDERED = scene_files(layout.RENDERED)  # the outputs of rule scene_render
SCENE_HEALTH = f"{RUN}/scene/{layout.HEALTH}"
SCENE_RESULTS = scene_files(layout.RESULTS)  # the permeability pair exists for sedimentation runs only
SED_SCENE_RESULTS = scene_files(layout.RESULTS, run=SED_RUN)


def scene_run_outputs(kind):
    """The declared outputs of the LAMMPS job of a scene of `kind`: the health record and the result files
    (with the permeability series under gravity). Not the work files in scene/run/: Snakemake deletes a job's
    declared outputs before it reruns it, and `rbcsed scene run --resume` continues from those."""
    return {"health": SCENE_HEALTH, **{role: SCENE_RESULTS[role] for role in layout.results(kind)}}


wildcard_constraints:
    kind="equilibrium|sedimentation",
    phi=r"[0-9.]+",
    epsilon_kBT=r"[0-9.]+",
    seed=r"[0-9]+",
    phi0=r"[0-9.]+",
    name=r"[A-Za-z0-9_.-]+",


def key_fields(key):
    """{"kind": ..., "phi": ..., ...} of a Paramspace key such as kind~equilibrium/phi~0.15/..."""
    return dict(part.split("~", 1) for part in Path(key).parts)


def run_keys(kind=None, epsilon_kBT=None):
    """Instance keys of the sweep, optionally only one kind and/or one attraction depth."""
    keys = []
    for key in RUN_KEYS:
        fields = key_fields(key)
        if kind is not None and fields["kind"] != kind:
            continue
        if epsilon_kBT is not None and float(fields["epsilon_kBT"]) != float(epsilon_kBT):
            continue
        keys.append(key)
    return keys


def epsilon_labels():
    """The attraction depths as they appear in the run keys that get a Carman-Kozeny fit (2 parameters): those with
    sedimentation runs at >= 3 hematocrits (a control epsilon at two phi gets none)."""
    phis = {}
    for key in run_keys("sedimentation"):
        fields = key_fields(key)
        phis.setdefault(fields["epsilon_kBT"], set()).add(fields["phi"])
    return sorted((eps for eps, values in phis.items() if len(values) >= 3), key=float)


def ck_fittable():
    """Whether any Carman-Kozeny fit is made (see epsilon_labels)."""
    return SIMULATE and bool(epsilon_labels())


# The paper's protocol (config protocol.sedimentation_from_equilibrium): a sedimentation scene starts from the end
# of the equilibrium scene of the same phi, epsilon and seed.
SED_FROM_EQ = SIMULATE and CFG["protocol"]["sedimentation_from_equilibrium"] and "equilibrium" in CFG["sweep"]["kinds"]
EQ_KEY = "kind~equilibrium/phi~{phi}/epsilon_kBT~{epsilon_kBT}/seed~{seed}"


def start_scene_inputs(wildcards):
    """The healthy equilibrium run a sedimentation scene starts from (none for equilibrium scenes, or when the
    protocol is off)."""
    if wildcards.kind != "sedimentation" or not SED_FROM_EQ:
        return []
    return [f"{R}/runs/{EQ_KEY}/health_ok.json".format(**wildcards)]


def start_scene_arg(wildcards, input):
    """``--start-from EQUILIBRIUM_SCENE_DIR`` for a sedimentation scene under the paper's protocol, else nothing."""
    if not input.start:
        return ""
    return f"--start-from {Path(input.start[0]).parent / 'scene'}"


def scene_folder(wildcards, input, output):
    """The scene folder of the job's run, for params (never hard-coded): the folder of its `spec` output (rule
    scene_render) or of its `health` output or input (the LAMMPS rules, scene_check)."""
    return str(Path(output.get("spec") or output.get("health") or input.health).parent)


# --- the collapse-model part ---------------------------------------------------------------------------------
COLLAPSE = CFG["collapse"]
CURVE_T0_S = {str(float(p)): float(t0) for p, t0 in zip(COLLAPSE["curves"]["phi0"], COLLAPSE["curves"]["t0_s"])}
CURVE_TIMES_S = " ".join(
    f"{t:.6g}" for t in np.linspace(0.0, COLLAPSE["curves"]["t_end_s"], COLLAPSE["curves"]["n_times"])
)
RECORDINGS = {rec["name"]: rec for rec in CFG["esr_recordings"]}
PHYSICS_ARGS_NO_H0 = (
    f"--drho {COLLAPSE['drho_kg_per_m3']} --viscosity-Pa-s {COLLAPSE['viscosity_Pa_s']} "
    f"--g {COLLAPSE['g_m_per_s2']} --r-rbc {COLLAPSE['r_rbc_m']}"
)
PHYSICS_ARGS = f"--h0 {COLLAPSE['h0_m']} {PHYSICS_ARGS_NO_H0}"
COLLAPSE_JSON = json.dumps({k: v for k, v in COLLAPSE.items() if not isinstance(v, dict)}, sort_keys=True)


# --- inputs of the aggregating rules -------------------------------------------------------------------------
def percolation_jsons(wildcards=None):
    return [f"{R}/runs/{k}/percolation.json" for k in run_keys()] if SIMULATE else []


def snapshot_pngs(wildcards=None):
    """The picture of each run's last frame (rule analyze_snapshot), shown in the report's index."""
    return [f"{R}/report/snapshots/{k}.png" for k in run_keys()] if SIMULATE else []


def snapshot_title(wildcards):
    return (
        f"{wildcards.kind}, phi = {wildcards.phi}, epsilon = {wildcards.epsilon_kBT} kBT, seed {wildcards.seed}:"
        " last frame"
    )


def permeability_jsons(wildcards=None):
    return [f"{R}/runs/{k}/permeability.json" for k in run_keys("sedimentation")] if SIMULATE else []


def convergence_tables(wildcards=None):
    return [f"{R}/runs/{k}/convergence.csv" for k in run_keys("sedimentation")] if SIMULATE else []


def ck_fit_jsons(wildcards=None):
    return [f"{R}/fits/carman_kozeny/epsilon_kBT~{e}.json" for e in epsilon_labels()] if ck_fittable() else []


def esr_fit_jsons(wildcards=None):
    return [f"{R}/fits/esr/{name}.json" for name in RECORDINGS]


def curve_jsons(wildcards=None):
    return [f"{R}/collapse/curves/phi0~{p}.json" for p in CURVE_T0_S]


def cost_benchmarks(wildcards=None):
    """Benchmark files of every job whose cost the error-against-run-time table reports."""
    files = [f"{R}/benchmarks/collapse_curve/phi0~{p}.tsv" for p in CURVE_T0_S]
    files += [f"{R}/benchmarks/fit_esr/{name}.tsv" for name in RECORDINGS]
    if SIMULATE:
        files += [f"{R}/benchmarks/scene_run/{k}.tsv" for k in run_keys()]
        files += [f"{R}/benchmarks/analyze_percolation/{k}.tsv" for k in run_keys()]
        files += [f"{R}/benchmarks/analyze_permeability/{k}.tsv" for k in run_keys("sedimentation")]
    if ck_fittable():
        files += [f"{R}/benchmarks/fit_carman_kozeny/epsilon_kBT~{e}.tsv" for e in epsilon_labels()]
    return files


def cost_observables(wildcards=None):
    return (
        curve_jsons()
        + esr_fit_jsons()
        + percolation_jsons()
        + permeability_jsons()
        + ck_fit_jsons()
        + convergence_tables()
    )


def cutoff_option():
    cutoff = CFG["analysis"]["contact_cutoff_um"]
    return "" if cutoff is None else f"--cutoff {cutoff}"


def health_gates(wildcards=None):
    """Every run's health gate (R/runs/<key>/health_ok.json)."""
    return [f"{R}/runs/{k}/health_ok.json" for k in run_keys()] if SIMULATE else []


def scene_records(wildcards=None):
    """Every run's resolved scene record (scene/scene.json), which the time-scales table reads beside its gate."""
    return [f"{R}/runs/{k}/scene/{layout.RENDERED['spec']}" for k in run_keys()] if SIMULATE else []


# --- the report's tables and figures: inputs and the options of each, only the config it uses ---------------
def options(**values):
    """Command-line options from keyword arguments (`t0_by_phi0` -> `--t0-by-phi0`): a string is shell-quoted, a
    list is space-separated, True is a bare flag, False and None are left out."""
    parts = []
    for key, value in values.items():
        if value is None or value is False:
            continue
        flag = f"--{key.replace('_', '-')}"
        if value is True:
            parts.append(flag)
        elif isinstance(value, (list, tuple)):
            parts.append(" ".join([flag, *(str(v) for v in value)]))
        else:
            parts.append(f"{flag} {shlex.quote(str(value))}")
    return " ".join(parts)


RECORDINGS_JSON = json.dumps(RECORDINGS, sort_keys=True)
T0_JSON = json.dumps(CURVE_T0_S, sort_keys=True)
CFG_JSON = json.dumps(CFG, sort_keys=True)

# The report's tables, each made by its own rule table_<name> in report.smk. Per table the files `rbcsed report
# table` aggregates ("inputs"), the files it reads beside them ("reads") and its command-line options ("options"),
# built from only the config that table uses. The options are the only params of the table's rule, and Snakemake
# reruns a job when its params change, so a config change reruns only the tables that use it.
TABLES = {
    "paper_comparison": {"inputs": lambda wildcards: percolation_jsons() + ck_fit_jsons() + permeability_jsons()},
    "collapse_curves": {"inputs": curve_jsons, "options": options(collapse=COLLAPSE_JSON, t0_by_phi0=T0_JSON)},
    "esr_fits": {"inputs": esr_fit_jsons, "options": options(collapse=COLLAPSE_JSON, recordings=RECORDINGS_JSON)},
    "percolation": {"inputs": percolation_jsons, "options": options(simulate=SIMULATE)},
    "permeability": {"inputs": permeability_jsons, "options": options(simulate=SIMULATE)},
    "carman_kozeny": {"inputs": ck_fit_jsons, "options": options(simulate=SIMULATE)},
    "esr_prediction": {
        "inputs": lambda wildcards: ck_fit_jsons() + esr_fit_jsons(),
        "options": options(
            collapse=COLLAPSE_JSON,
            recordings=RECORDINGS_JSON,
            phi0=CFG["esr_prediction"]["phi0"],
            t_s=CFG["esr_prediction"]["t_s"],
        ),
    },
    "error_vs_runtime": {"inputs": lambda wildcards: cost_observables() + cost_benchmarks()},
    "time_scales": {"inputs": health_gates, "reads": scene_records},
}

# The report's figures, each made by its own rule figure_<name> in report.smk. Per figure its inputs, in the
# order `rbcsed report figure` takes them, and its options.
FIGURES = {
    "percolation": {"inputs": {"table": f"{R}/report/tables/percolation.csv"}},
    "structure": {"inputs": {"table": f"{R}/report/tables/percolation.csv"}},
    "permeability": {"inputs": {"table": f"{R}/report/tables/permeability.csv", "fits": ck_fit_jsons}},
    "collapse_curves": {
        "inputs": {"curves": curve_jsons, "fits": esr_fit_jsons},
        "options": options(collapse=COLLAPSE_JSON, recordings=RECORDINGS_JSON),
    },
    "master_curve": {
        "inputs": {"curve": f"{R}/collapse/master_curve.csv", "fits": esr_fit_jsons},
        "options": options(recordings=RECORDINGS_JSON),
    },
    "error_vs_runtime": {"inputs": {"table": f"{R}/report/tables/error_vs_runtime.csv"}},
}
