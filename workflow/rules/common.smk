# Shared definitions of the workflow: the validated configuration, the parameter space of the simulations, file
# patterns, and the functions that list the inputs of the aggregating rules. No rules here (snakemake --lint).
#
# Files under the results folder R (config key results_dir, default "results"):
#   R/config/scene.yaml                     the scene section, the input of every `rbcsed scene spec`
#   R/runs/<key>/spec.yaml                  one scene spec per sweep point, <key> = kind~K/phi~P/epsilon_kBT~E/seed~S
#   R/runs/<key>/scene/                     the rendered scene and its LAMMPS outputs (rbcsed scene render/run)
#   R/runs/<key>/health_ok.json             written only when `rbcsed scene check` passed; analyses depend on it
#   R/runs/<key>/{percolation,permeability}.json   per-run observables
#   R/fits/, R/collapse/                    fits (Carman-Kozeny, ESR recordings) and collapse-model curves
#   R/report/                               tables (CSV + Markdown), figures, provenance, README.md
#   R/report/snapshots/<key>.png            the picture of each run's last frame (rule analyze_snapshot)
#   R/logs/<rule>/..., R/benchmarks/<rule>/...   one log and one benchmark file per job

import json
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from snakemake.utils import Paramspace

from rbcsed.pipeline.config import resolve_config, sweep_points
from rbcsed.core.errors import ParameterError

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
BENCH_RUN = RUNS.wildcard_pattern
# The sedimentation runs only (the permeability analysis): the same pattern with the kind fixed.
SED_KEY = "kind~sedimentation/phi~{phi}/epsilon_kBT~{epsilon_kBT}/seed~{seed}"
SED_RUN = f"{R}/runs/{SED_KEY}"

# What `rbcsed scene run` leaves in a scene folder (rbcsed.pipeline.scene, issue 5) that the analyses read.
SCENE_TOPOLOGY = "topology.data"
SCENE_TRAJECTORY = "traj.dcd"
SCENE_SPEC = "scene.json"
SCENE_PERMEABILITY_SERIES = "permeability.dat"
SCENE_PERMEABILITY_META = "permeability_meta.json"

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
SED_FROM_EQ = (SIMULATE and CFG["protocol"]["sedimentation_from_equilibrium"]
               and "equilibrium" in CFG["sweep"]["kinds"])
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


def scene_dir(wildcards, output):
    """The scene folder of a run: beside the job's first output file (for params, never hard-coded)."""
    return str(Path(output[0]).parent / "scene")


def scene_dir_of_input(wildcards, input):
    """The scene folder of a run whose first input is R/runs/<key>/<file>."""
    return str(Path(input[0]).parent / "scene")


def folder_of_health(wildcards, input):
    """The scene folder holding the job's input health.json."""
    return str(Path(input.health).parent)


# --- the collapse-model part ---------------------------------------------------------------------------------
COLLAPSE = CFG["collapse"]
CURVE_T0_S = {str(float(p)): float(t0) for p, t0 in zip(COLLAPSE["curves"]["phi0"], COLLAPSE["curves"]["t0_s"])}
CURVE_TIMES_S = " ".join(f"{t:.6g}" for t in np.linspace(0.0, COLLAPSE["curves"]["t_end_s"],
                                                       COLLAPSE["curves"]["n_times"]))
RECORDINGS = {rec["name"]: rec for rec in CFG["esr_recordings"]}
PHYSICS_ARGS_NO_H0 = (f"--drho {COLLAPSE['drho_kg_per_m3']} --eta {COLLAPSE['eta_Pa_s']} "
                      f"--g {COLLAPSE['g_m_per_s2']} --r-rbc {COLLAPSE['r_rbc_m']}")
PHYSICS_ARGS = f"--h0 {COLLAPSE['h0_m']} {PHYSICS_ARGS_NO_H0}"
COLLAPSE_JSON = json.dumps({k: v for k, v in COLLAPSE.items() if not isinstance(v, dict)}, sort_keys=True)


# --- inputs of the aggregating rules -------------------------------------------------------------------------
def percolation_jsons(wildcards=None):
    return [f"{R}/runs/{k}/percolation.json" for k in run_keys()] if SIMULATE else []


def snapshot_pngs(wildcards=None):
    """The picture of each run's last frame (rule analyze_snapshot), shown in the report's index."""
    return [f"{R}/report/snapshots/{k}.png" for k in run_keys()] if SIMULATE else []


def snapshot_title(wildcards):
    return (f"{wildcards.kind}, phi = {wildcards.phi}, epsilon = {wildcards.epsilon_kBT} kBT, seed {wildcards.seed}:"
            " last frame")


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
    return (curve_jsons() + esr_fit_jsons() + percolation_jsons() + permeability_jsons() + ck_fit_jsons()
            + convergence_tables())


REPORT_TABLES = ["paper_comparison", "collapse_curves", "esr_fits", "percolation", "permeability", "carman_kozeny",
                 "esr_prediction", "error_vs_runtime", "time_scales"]
REPORT_FIGURES = ["percolation", "structure", "permeability", "collapse_curves", "master_curve", "error_vs_runtime"]


def report_items(wildcards=None):
    tables = [f"{R}/report/tables/{t}.{ext}" for t in REPORT_TABLES for ext in ("csv", "md")]
    figures = [f"{R}/report/figures/{f}.png" for f in REPORT_FIGURES]
    return tables + figures


def scene_file(name):
    """A params function: the path of file `name` in the scene folder of the job's run (inputs are in R/runs/<key>/)."""
    return lambda wildcards, input: str(Path(input.ok).parent / "scene" / name)


def cutoff_option():
    cutoff = CFG["analysis"]["contact_cutoff_um"]
    return "" if cutoff is None else f"--cutoff {cutoff}"


RECORDINGS_JSON = json.dumps(RECORDINGS, sort_keys=True)
T0_JSON = json.dumps(CURVE_T0_S, sort_keys=True)
SIMULATE_FLAG = "--simulate" if SIMULATE else ""
ESR_PHI0 = " ".join(str(p) for p in CFG["esr_prediction"]["phi0"])
CFG_JSON = json.dumps(CFG, sort_keys=True)


def table_inputs(name):
    """The inputs of table `name` (a function of the configuration; see workflow/rules/report.smk)."""
    return {
        "collapse_curves": curve_jsons,
        "esr_fits": esr_fit_jsons,
        "percolation": percolation_jsons,
        "permeability": permeability_jsons,
        "carman_kozeny": ck_fit_jsons,
        "esr_prediction": lambda wildcards: ck_fit_jsons() + esr_fit_jsons(),
        "error_vs_runtime": lambda wildcards: cost_observables() + cost_benchmarks(),
        "time_scales": health_gates,
        "paper_comparison": lambda wildcards: percolation_jsons() + ck_fit_jsons() + permeability_jsons(),
    }[name]


def health_gates(wildcards=None):
    """Every run's health gate (R/runs/<key>/health_ok.json); its scene.json lies beside it in scene/."""
    return [f"{R}/runs/{k}/health_ok.json" for k in run_keys()] if SIMULATE else []
