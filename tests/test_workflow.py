"""The Snakemake workflow: dry runs of the presets, lint and format, the declared scene files, config validation,
the report's aggregation and its rerun triggers, and a tiny end-to-end run.

Every Snakemake call runs in a temporary working directory (``--directory``) with the repository's Snakefile and
config, so nothing is written into the repository's own ``results/``.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from artifact_docs import carman_kozeny_doc, percolation_doc, permeability_doc
from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.config import load_config, load_yaml, resolve_config

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")
RBCSED = Path(sys.executable).with_name("rbcsed")


def snakemake(workdir: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    cmd = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
           "--configfile", str(REPO / "config" / "config.yaml"),
           "--workflow-profile", str(REPO / "workflow" / "profiles" / "default"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def job_counts(text: str) -> dict[str, int]:
    """The 'Job stats' table of a Snakemake run or dry run, as {rule: count}."""
    block = text.split("Job stats:")[1]
    counts = {}
    for line in block.splitlines()[3:]:
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            break
        counts[parts[0]] = int(parts[1])
    return counts


# --- dry runs and lint -----------------------------------------------------------------------------------------
def test_dry_run_demo_collapse_only(tmp_path):
    out = snakemake(tmp_path, "-n", "--cores", "2", "--config", "simulate=false")
    assert out.returncode == 0, out.stderr + out.stdout
    counts = job_counts(out.stdout)
    assert counts["collapse_curve"] == 4  # phi0 = 0.35, 0.40, 0.45, 0.50 (Fig. 2-like)
    assert sum(n for rule, n in counts.items() if rule.startswith("table_")) == 9 and counts["report_index"] == 1
    assert "scene_run" not in counts  # simulate: false leaves the simulation branch out
    assert not (tmp_path / "results").exists()


def test_dry_run_demo_with_simulations_by_default(tmp_path):
    out = snakemake(tmp_path, "-n", "--cores", "2")
    assert out.returncode == 0, out.stderr + out.stdout
    counts = job_counts(out.stdout)
    # 4 hematocrits x 2 kinds x 1 epsilon x 1 seed; permeability for the 4 sedimentation runs; one CK fit
    assert counts["scene_run"] == counts["scene_run_sedimentation"] == 4  # the LAMMPS rule of each kind
    assert counts["scene_check"] == counts["analyze_percolation"] == 8
    assert counts["analyze_permeability"] == 4
    assert counts["fit_carman_kozeny"] == 1


def test_dry_run_paper_preset(tmp_path):
    out = snakemake(tmp_path, "-n", "--cores", "2", "--config", "preset=paper")
    assert out.returncode == 0, out.stderr + out.stdout
    counts = job_counts(out.stdout)
    # 6 hematocrits (0.15-0.40) x 2 kinds x 3 seeds
    assert counts["scene_run"] == counts["scene_run_sedimentation"] == 18
    assert counts["analyze_permeability"] == 18
    assert re.search(r"rbcsed scene run \S+/scene --np 32 --launcher mpirun --resume", out.stdout)
    assert "tasks=32" in out.stdout and "cpus_per_task=1" in out.stdout


def test_dry_run_study_preset(tmp_path):
    out = snakemake(tmp_path, "-n", "--cores", "2", "--config", "preset=study")
    assert out.returncode == 0, out.stderr + out.stdout
    counts = job_counts(out.stdout)
    # 6 hematocrits x 2.5 kBT x 2 seeds + 2 no-attraction controls x 1 seed, x 2 kinds; one CK fit (the controls have
    # 2 phi)
    assert counts["scene_run"] + counts["scene_run_sedimentation"] == 28 and counts["analyze_permeability"] == 14
    assert counts["fit_carman_kozeny"] == 1 and counts["figure_structure"] == 1
    assert "epsilon_kBT~0.0/seed~1" in out.stdout and "epsilon_kBT~0.0/seed~2" not in out.stdout
    assert re.search(r"rbcsed scene run \S+/scene --np 1 --launcher mpirun --resume", out.stdout)


@pytest.mark.parametrize("preset", ["demo", "paper"])
def test_lint_is_clean(tmp_path, preset):
    """`snakemake --lint` finds nothing (it exits 1 on any finding). Lint covers every rule whatever the preset
    (all rules are defined in every configuration)."""
    out = snakemake(tmp_path, "--lint", "--config", f"preset={preset}")
    text = out.stdout + out.stderr
    assert out.returncode == 0 and "Lints for" not in text, text
    assert "Congratulations, your workflow is in a good condition!" in text


def test_snakefmt_check_is_clean():
    """The Snakefile and workflow/ are formatted as `snakefmt` (pyproject.toml [tool.snakefmt]) formats them: run
    `.venv/bin/snakefmt Snakefile workflow/` after editing a rule."""
    snakefmt = Path(sys.executable).with_name("snakefmt")
    out = subprocess.run([str(snakefmt), "--check", "--diff", "Snakefile", "workflow/"], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


def test_summary_declares_the_scene_files(tmp_path):
    """The files `rbcsed scene render` and `rbcsed scene run` write are declared outputs
    (rbcsed.pipeline.scene.layout), so the DAG and `snakemake --summary` see them; the restart files in scene/run/ are
    not (a rerun resumes from them)."""
    out = snakemake(tmp_path, "--summary", "--config", "preset=tiny", "simulate=true")
    assert out.returncode == 0, out.stderr + out.stdout
    rules = {}
    for line in out.stdout.splitlines():
        fields = line.split("\t")
        if len(fields) >= 3:
            rules[fields[0]] = fields[2]
    sed = "results/runs/kind~sedimentation/phi~0.25/epsilon_kBT~2.5/seed~1/scene"
    eq = sed.replace("kind~sedimentation", "kind~equilibrium")
    for name in ("traj.dcd", "diagnostics.dat", "permeability.dat", "permeability_meta.json", "health.json"):
        assert rules[f"{sed}/{name}"] == "scene_run_sedimentation", name
    for name in ("traj.dcd", "diagnostics.dat", "health.json"):
        assert rules[f"{eq}/{name}"] == "scene_run", name
    assert f"{eq}/permeability.dat" not in rules  # an equilibrium scene has no gravity, hence no permeability series
    for name in ("scene.data", "in.scene", "topology.data", "scene.json", "packing.json", "local_area.txt"):
        assert rules[f"{eq}/{name}"] == "scene_render", name
    assert not any("/scene/run/" in path for path in rules)


def test_scene_layout_matches_the_scene_stage():
    """rbcsed.pipeline.scene.layout names the files the scene stage writes (until the stage reads its names from
    there)."""
    from rbcsed.pipeline.scene import compose, layout, run

    assert layout.RENDERED == compose.FILES
    assert tuple(layout.RESULTS.values()) == run.RESULT_FILES
    assert (layout.WORK_DIR, layout.RESTART_FILES, layout.LOCK_FILE) == (run.RUN_DIR, run.RESTART_FILES,
                                                                          run.LOCK_FILE)
    assert "permeability_series" not in layout.results("equilibrium")
    assert layout.results("sedimentation") == layout.RESULTS


def test_a_config_change_reruns_only_the_tables_that_use_it(tmp_path):
    """Each table rule has as params only the options of the config it uses: after a run of four tables, a new ESR
    reading time reruns the ESR-prediction table alone, a new gamma the collapse-model tables alone."""
    targets = [f"results/report/tables/{t}.csv" for t in ("esr_prediction", "collapse_curves", "esr_fits",
                                                         "percolation")]
    base = ["--cores", "2", "--config", "simulate=false"]
    out = snakemake(tmp_path, *base, "--", *targets)
    assert out.returncode == 0, out.stderr[-3000:]
    t_s = snakemake(tmp_path, "-n", *base, "esr_prediction={t_s: 7200}", "--", *targets)
    assert t_s.returncode == 0, t_s.stderr[-3000:]
    assert job_counts(t_s.stdout) == {"table_esr_prediction": 1, "total": 1}
    gamma = snakemake(tmp_path, "-n", *base, "collapse={gamma: 0.5}", "--", *targets)
    assert gamma.returncode == 0, gamma.stderr[-3000:]
    counts = job_counts(gamma.stdout)
    assert "table_percolation" not in counts
    assert counts == {"collapse_curve": 4, "table_collapse_curves": 1, "table_esr_fits": 1,
                      "table_esr_prediction": 1, "total": 7}


def test_slurm_profile_dry_run(tmp_path):
    """The SLURM profile parses; partition/account come from the environment; the LAMMPS rule asks for srun."""
    env = dict(os.environ, RBCSED_SLURM_PARTITION="debug", RBCSED_SLURM_ACCOUNT="lab")
    cmd = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--directory", str(tmp_path),
           "--configfile", str(REPO / "config" / "config.yaml"),
           "--workflow-profile", str(REPO / "workflow" / "profiles" / "slurm"), "-n", "--config", "preset=tiny",
           "simulate=true"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr + out.stdout
    assert "slurm_partition=debug" in out.stdout and "slurm_account=lab" in out.stdout
    assert "--launcher srun" in out.stdout


# --- config validation -----------------------------------------------------------------------------------------
def test_invalid_config_stops_before_any_job(tmp_path):
    out = snakemake(tmp_path, "--cores", "1", "--config", "sweep={phi: [0.15, 0.8]}")
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert "config key sweep.phi[1] = 0.8 is not allowed: must be >= 0.05 and <= 0.55" in text
    assert not (tmp_path / "results").exists()  # no job ran


def _raw(**over):
    return {**load_yaml(REPO / "config" / "config.yaml"), **over}


@pytest.mark.parametrize("over, name, allowed", [
    ({"preset": "huge"}, "config key preset", "must be one of demo, paper, study, tiny"),
    ({"simulat": True}, "config key simulat", "unknown keys"),
    ({"sweep": {"seeds": [0]}}, "config key sweep.seeds[0]", "must be >= 1"),
    ({"sweep": {"kinds": ["flowing"]}}, "config key sweep.kinds[0]", "equilibrium, sedimentation"),
    ({"mpi": {"ranks_per_run": 0}}, "config key mpi.ranks_per_run", "must be >= 1"),
    ({"collapse": {"phim": 1.2}}, "config key collapse.phim", "must be > 0 and <= 1"),
    ({"collapse": {"curves": {"phi0": [0.4, 0.45], "t0_s": [0]}}}, "config key collapse.curves.t0_s",
     "one delay time per phi0"),
    ({"collapse": {"curves": {"phi0": [0.9], "t0_s": [0]}}}, "config key collapse.curves.phi0[0]",
     "must be < collapse.phim = 0.86"),
    ({"esr_recordings": [{"name": "a", "path": "no/such.csv", "phi0": 0.45}]}, "config key esr_recordings[0].path",
     "must be an existing CSV file"),
])
def test_config_errors_name_key_value_and_range(over, name, allowed):
    with pytest.raises(ParameterError) as exc:
        resolve_config(_raw(**over))
    assert exc.value.name == name
    assert allowed in exc.value.allowed


def test_scene_settings_are_checked_at_load_when_simulating():
    with pytest.raises(ParameterError) as exc:
        resolve_config(_raw(simulate=True, scene={"box": {"L_um": 3.0}}))
    assert exc.value.name.startswith("config key scene.box.L_um")
    assert exc.value.value == 3.0


def test_presets_and_command_line_strings():
    demo = load_config(REPO / "config" / "config.yaml")
    assert demo["preset"] == "demo" and demo["sweep"]["phi"] == [0.15, 0.25, 0.35, 0.45]
    assert demo["collapse"]["phim"] == 0.86 and demo["collapse"]["gamma"] == 0.42  # paper defaults (schema)
    paper = load_config(REPO / "config" / "config.yaml", {"preset": "paper"})
    assert paper["scene"]["box"]["L_um"] == 50.0 and paper["sweep"]["phi"] == [0.15, 0.2, 0.25, 0.3, 0.35, 0.4]
    # snakemake --config passes strings: simulate=true, nested YAML with string scalars
    cli = load_config(REPO / "config" / "config.yaml",
                      {"preset": "tiny", "simulate": "true", "sweep": {"phi": ["0.2", "0.3"]}})
    assert cli["simulate"] is True and cli["sweep"]["phi"] == [0.2, 0.3]


def test_config_check_cli_exit_code_2_without_traceback():
    out = subprocess.run([str(RBCSED), "config", "check", str(REPO / "config" / "config.yaml"), "--preset", "huge"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "Traceback" not in out.stderr
    assert "config key preset = 'huge' is not allowed" in out.stderr


# --- the report's aggregation on constructed inputs ------------------------------------------------------------
def _write(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def test_percolation_table_pools_seeds_with_wilson_interval(tmp_path):
    from rbcsed.core.stats import binomial_interval
    from rbcsed.pipeline.report import percolation_table

    base = tmp_path / "results" / "runs" / "kind~equilibrium" / "phi~0.35" / "epsilon_kBT~2.5"
    a = _write(base / "seed~1" / "percolation.json", percolation_doc(
        frames=40, n_independent=10.0, p_percolating=0.5, ci_low=0.2, ci_high=0.8, largest_cluster_fraction_mean=0.9))
    b = _write(base / "seed~2" / "percolation.json", percolation_doc(
        frames=60, n_independent=30.0, p_percolating=1.0, ci_low=0.9, ci_high=1.0, largest_cluster_fraction_mean=1.0))
    single = _write(tmp_path / "results" / "runs" / "kind~sedimentation" / "phi~0.15" / "epsilon_kBT~2.5"
                    / "seed~1" / "percolation.json", percolation_doc(
                        frames=20, n_independent=10.0, p_percolating=0.1, ci_low=0.03, ci_high=0.3,
                        largest_cluster_fraction_mean=0.4))
    df = percolation_table([a, b, single])
    eq = df[df.kind == "equilibrium"].iloc[0]
    p = (0.5 * 40 + 1.0 * 60) / 100  # frame-weighted
    assert eq.p_percolating == pytest.approx(p) and eq.seeds == 2 and eq.frames == 100
    lo, hi = binomial_interval(p * 40, 40)  # pooled independent frames 10 + 30
    assert (eq.ci_low, eq.ci_high) == pytest.approx((lo, hi))
    sed = df[df.kind == "sedimentation"].iloc[0]
    assert (sed.ci_low, sed.ci_high) == (0.03, 0.3)  # one run keeps its own interval


def test_error_vs_runtime_matches_benchmarks_to_observables(tmp_path):
    from rbcsed.pipeline.report import error_vs_runtime_table

    r = tmp_path / "results"
    key = "kind~sedimentation/phi~0.35/epsilon_kBT~2.5/seed~1"
    perm = _write(r / "runs" / key / "permeability.json", permeability_doc(k_um2=0.02, k_err_um2=0.002, wall_s=90.0))
    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    _write(r / "benchmarks" / "scene_run" / f"{key}.tsv", header + "100.5\t0:01:40\t300\t1\t1\t1\t0\t0\t190\t190.0\n")
    _write(r / "benchmarks" / "analyze_permeability" / f"{key}.tsv",
           header + "2.5\t0:00:02\t100\t1\t1\t1\t0\t0\t90\t2.0\n")
    ck = _write(r / "fits" / "carman_kozeny" / "epsilon_kBT~2.5.json",
                carman_kozeny_doc(a2_over_kappa0_um2=1.5, a2_over_kappa0_err_um2=0.3, phim=0.8, phim_err=0.04))
    _write(r / "benchmarks" / "fit_carman_kozeny" / "epsilon_kBT~2.5.tsv",
           header + "1.0\t0\t50\t1\t1\t1\t0\t0\t9\t0.5\n")
    benches = list((r / "benchmarks").rglob("*.tsv"))
    df = error_vs_runtime_table([perm, ck], benches).set_index("observable")
    k = df.loc["k_um2"]
    assert k.wall_s == pytest.approx(103.0) and k.cpu_s == pytest.approx(192.0)
    assert k.rel_stderr == pytest.approx(0.1)
    a2 = df.loc["a2_over_kappa0_um2 (Carman-Kozeny)"]
    assert a2.wall_s == pytest.approx(104.0)  # its run + analysis + the fit
    assert a2.rel_stderr == pytest.approx(0.2)


def test_esr_prediction_maps_carman_kozeny_onto_gamma(tmp_path):
    """a^2/kappa0 = r_rbc^2 / gamma (Darras Suppl.): a fit with a^2/kappa0 = (4 um)^2 / 0.42 and phim = 0.86 must
    predict exactly the ESR of the collapse model at the paper's gamma = 0.42, phim = 0.86."""
    from rbcsed.models.collapse import plasma_layer_m
    from rbcsed.pipeline.report import esr_prediction_table

    collapse = load_config(REPO / "config" / "config.yaml")["collapse"]
    ck = _write(tmp_path / "carman_kozeny" / "epsilon_kBT~2.5.json",
                carman_kozeny_doc(a2_over_kappa0_um2=16.0 / 0.42, phim=0.86))
    df = esr_prediction_table([ck], [], {}, collapse, [0.45], 3600.0)
    assert len(df) == 2
    physics = {k: collapse[k] for k in ("h0_m", "drho_kg_per_m3", "viscosity_Pa_s", "g_m_per_s2", "r_rbc_m")}
    paper = plasma_layer_m(np.array([3600.0]), phi0=0.45, phim=0.86, gamma=0.42, t0_s=0.0, **physics)[0] * 1e3
    assert df.esr_mm.iloc[0] == pytest.approx(paper, rel=1e-12)
    assert df.esr_mm.iloc[1] == pytest.approx(paper, rel=1e-9)
    assert df.gamma.iloc[1] == pytest.approx(0.42, rel=1e-12)


def test_carman_kozeny_curve_and_collapse_table(tmp_path):
    from rbcsed.models.collapse import CollapseCurve
    from rbcsed.pipeline.report import carman_kozeny_k_um2, collapse_curves_table

    # k = (a^2/kappa0) (phim - phi)^3 / phi^2 (Darras Eq. 4): 2 x 0.5^3 / 0.25^2 = 4
    assert carman_kozeny_k_um2([0.25, 0.9], 2.0, 0.75).tolist() == [4.0, 0.0]
    collapse = load_config(REPO / "config" / "config.yaml")["collapse"]
    curve = _write(tmp_path / "curves" / "phi0~0.45.json", CollapseCurve(
        phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, h0_m=0.04, drho_kg_per_m3=80.0, viscosity_Pa_s=1.2e-3,
        g_m_per_s2=9.81, r_rbc_m=4e-6, t_s=[0.0, 3600.0, 7200.0], h_m=[0.04, 0.03, 0.02],
        dh_m=[0.0, 0.01, 0.02]).to_json())
    row = collapse_curves_table([curve], {"0.45": 600.0}, collapse).iloc[0]
    assert row.dh_1h_mm == pytest.approx(10.0) and row.dh_2h_mm == pytest.approx(20.0) and row.t0_s == 600.0
    assert row.dh_final_mm == pytest.approx(40.0 * (1 - 0.45 / 0.86))  # h_inf = phi0 h0 / phim


def test_permeability_figure_and_carman_kozeny_table_from_a_fit(tmp_path):
    """The demo/paper path the tiny run cannot reach (a Carman-Kozeny fit needs >= 3 hematocrits): k(phi) data made
    from the law itself (Darras Eq. 4, a^2/kappa0 = 2 um^2, phim = 0.8) and the fit JSON of `rbcsed fit
    carman-kozeny`."""
    from rbcsed.pipeline.report import carman_kozeny_table, figure_permeability

    phi = np.array([0.15, 0.25, 0.35, 0.45])
    k = 2.0 * (0.8 - phi) ** 3 / phi**2
    table = tmp_path / "permeability.csv"
    pd.DataFrame({"phi": phi, "epsilon_kBT": 2.5, "seed": 1, "k_um2": k, "k_err_um2": 0.05 * k,
                  "reynolds": np.nan, "wall_s": 60.0}).to_csv(table, index=False)
    fit = _write(tmp_path / "carman_kozeny" / "epsilon_kBT~2.5.json",
                 carman_kozeny_doc(a2_over_kappa0_um2=2.0, a2_over_kappa0_err_um2=0.1, phim=0.8, phim_err=0.01,
                                   chi2_red=0.9))
    figure_permeability(table, [fit], tmp_path / "k.png")
    assert (tmp_path / "k.png").stat().st_size > 5000
    row = carman_kozeny_table([fit]).iloc[0]
    assert (row.epsilon_kBT, row.a2_over_kappa0_um2, row.phim) == (2.5, 2.0, 0.8)


# --- the tiny end-to-end run -----------------------------------------------------------------------------------
def test_tiny_end_to_end(tmp_path):
    """preset tiny (2 hematocrits, a few cells, a few hundred steps when the scene stage exists) + one synthetic
    ESR recording; checks the report's tables against the model, a no-op rerun and identical tables on a rerun."""
    from rbcsed.core import constants
    from rbcsed.models.esr_fit import synthetic_recording

    t, h = synthetic_recording(phi0=0.45, phim=0.86, gamma=0.42, t0_s=1200.0, noise_m=2e-4, seed=3,
                               h0_m=constants.PAPER_H0_M, drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
                               viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S, g_m_per_s2=constants.PAPER_G_M_PER_S2,
                               r_rbc_m=constants.PAPER_R_RBC_M, t_start_s=constants.SYNTHETIC_T_START_S,
                               t_end_s=constants.SYNTHETIC_T_END_S, dt_s=constants.SYNTHETIC_DT_S,
                               outlier_m=constants.SYNTHETIC_OUTLIER_M)
    pd.DataFrame({"t_s": t, "h_m": h}).to_csv(tmp_path / "synthetic.csv", index=False)
    config = ["--config", "preset=tiny", "simulate=true",
              "esr_recordings=[{name: synthetic, path: synthetic.csv, phi0: 0.45, h0_m: 0.04}]"]
    out = snakemake(tmp_path, "--cores", "2", *config, timeout=600)  # ~100 s on an idle 2-core machine
    assert out.returncode == 0, out.stderr[-4000:]
    rep = tmp_path / "results" / "report"
    assert (rep / "README.md").is_file()
    snapshots = sorted((rep / "snapshots").rglob("*.png"))  # one picture of the last frame per run
    assert len(snapshots) == 4 and all(p.stat().st_size > 20000 for p in snapshots)
    assert "## Snapshots" in (rep / "README.md").read_text()
    for name in ("percolation", "permeability", "collapse_curves", "master_curve", "error_vs_runtime"):
        assert (rep / "figures" / f"{name}.png").stat().st_size > 5000

    curves = pd.read_csv(rep / "tables" / "collapse_curves.csv")
    assert curves.phi0.tolist() == [0.40, 0.45]
    assert curves.dh_final_mm.tolist() == pytest.approx([40 * (1 - 0.40 / 0.86), 40 * (1 - 0.45 / 0.86)])
    fits = pd.read_csv(rep / "tables" / "esr_fits.csv").iloc[0]
    for name, err, truth in (("gamma", "gamma_err", 0.42), ("phim", "phim_err", 0.86), ("t0_s", "t0_err_s", 1200)):
        assert abs(fits[name] - truth) < 4 * fits[err], (name, fits[name], fits[err])  # within 4 standard errors
    pred = pd.read_csv(rep / "tables" / "esr_prediction.csv")
    assert "recording synthetic" in pred.source.tolist()
    cost = pd.read_csv(rep / "tables" / "error_vs_runtime.csv")
    assert set(cost.observable) >= {"gamma (ESR fit)", "dh_end_m (collapse curve)"}
    assert (cost.wall_s > 0).all()
    prov = json.loads((rep / "provenance.json").read_text())
    assert prov["config"]["preset"] == "tiny" and prov["lammps"]["version"] == 20250722
    assert prov["packages"]["snakemake"] == "9.27.1"
    perc = pd.read_csv(rep / "tables" / "percolation.csv")  # the simulation branch: 2 phi x 2 kinds
    assert len(perc) == 4 and perc.p_percolating.between(0, 1).all()
    assert (perc.mean_contacts >= 0).all() and (perc.rms_displacement_um >= 0).all()  # structure
    assert {"face_to_face_fraction", "mean_contacts_drift", "not_stationary"} <= set(perc.columns)
    assert len(pd.read_csv(rep / "tables" / "permeability.csv")) == 2
    scales = pd.read_csv(rep / "tables" / "time_scales.csv")  # every run's physical time
    assert len(scales) == 4 and (scales.tau_membrane_us > 2000).all()
    assert set(scales.start) == {"packing", "scene"}   # sedimentation starts from the end of equilibrium
    assert len(list((tmp_path / "results" / "runs").rglob("provenance.json"))) == 4

    # nothing to redo on a second invocation
    again = snakemake(tmp_path, "-n", "--cores", "2", *config)
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr

    # same config, same tables: regenerate two deterministic tables and compare byte for byte
    before = {n: (rep / "tables" / f"{n}.csv").read_bytes() for n in ("collapse_curves", "esr_fits")}
    for n in before:
        (rep / "tables" / f"{n}.csv").unlink()
    targets = [f"results/report/tables/{n}.csv" for n in before]
    redo = snakemake(tmp_path, "--cores", "2", *config, "--forcerun", "collapse_curve", "fit_esr", "--", *targets,
                     timeout=300)
    assert redo.returncode == 0, redo.stderr[-3000:]
    for n, data in before.items():
        assert (rep / "tables" / f"{n}.csv").read_bytes() == data, n
    assert math.isfinite(float(fits["esr_1h_mm"]))


def test_killed_lammps_run_resumes_without_redoing_finished_jobs(tmp_path):
    """kill -9 of the whole workflow while LAMMPS runs: after `--unlock`, the next invocation reruns only the
    LAMMPS job, which resumes from its last restart file (segment 1 starts past step 0), and reaches a healthy end."""
    import signal
    import time

    args = ["--cores", "2", "--config", "preset=tiny", "simulate=true", "sweep={kinds: [equilibrium], phi: [0.25]}",
            "scene={run: {n_steps: 12000}}", "--until", "scene_check"]  # long enough to be killed mid-run
    cmd = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--directory", str(tmp_path),
           "--configfile", str(REPO / "config" / "config.yaml"),
           "--workflow-profile", str(REPO / "workflow" / "profiles" / "default"), *args]
    run = tmp_path / "results" / "runs" / "kind~equilibrium" / "phi~0.25" / "epsilon_kBT~2.5" / "seed~1"
    log = tmp_path / "killed_run.log"
    with log.open("w") as sink:
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while not list((run / "scene" / "run").glob("restart.*")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the workflow ended before LAMMPS wrote a restart file:\n" + \
                log.read_text()[-3000:]
            time.sleep(0.2)
        time.sleep(0.5)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert not (run / "scene" / "health.json").exists()
    spec_mtime = (run / "spec.yaml").stat().st_mtime

    assert snakemake(tmp_path, *args, "--unlock").returncode == 0
    again = snakemake(tmp_path, *args, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (run / "spec.yaml").stat().st_mtime == spec_mtime  # finished jobs were not redone
    text = again.stdout + again.stderr
    assert "rule scene_render:" not in text and "rule scene_spec:" not in text and "rule scene_run:" in text
    segments = json.loads((run / "scene" / "run" / "segments.json").read_text())
    assert len(segments) >= 2 and segments[-1]["start_step"] > 0  # resumed, not restarted
    health = json.loads((run / "health_ok.json").read_text())
    assert health["status"] == "ok"
