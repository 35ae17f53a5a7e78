"""The user workflow (Snakefile, preset tiny) on the test cluster through workflow/profiles/slurm.

The same profile users get, with the test cluster's partition and account through the environment variables the
profile reads (RBCSED_SLURM_PARTITION / RBCSED_SLURM_ACCOUNT) and a 1 s first status check. Each test skips, naming
the missing piece, until the scene, analysis and fit stages exist (then the tiny preset simulates).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from slurm_helpers import (
    ACCOUNT,
    PARTITION,
    kill_group,
    read_table,
    run,
    sacct_state,
    slurm_env,
    slurm_job_ids,
)

pytestmark = pytest.mark.slurm

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")
RBCSED = Path(sys.executable).with_name("rbcsed")
PROFILE = Path(os.environ.get("RBCSED_TEST_SLURM_PROFILE", REPO / "workflow" / "profiles" / "slurm"))
"""The profile under test: the users' one unless RBCSED_TEST_SLURM_PROFILE names another (e.g. a site's copy)."""
TIMEOUT_S = 900
CANCEL_NOTICE_S = 240
"""A cancelled job must be noticed within a few status checks (1 s, then +10 s per check: 1, 12, 33, 64, ...)."""
TIMING_COLUMN = re.compile(r"wall|runtime|elapsed|core_?h|cost|cpu_s|seconds_per", re.I)
"""Columns that measure the machine, not the physics: never compared."""
MPI = "mpi={ranks_per_run: 2, launcher: %s}"


def _missing_piece() -> str | None:
    if not (REPO / "Snakefile").exists():
        return "needs the Snakefile"
    if not (PROFILE / "config.yaml").exists():
        return "needs workflow/profiles/slurm/config.yaml"
    out = subprocess.run([str(RBCSED), "--help"], capture_output=True, text=True, timeout=60).stdout
    for cmd in ("scene", "analyze", "fit"):
        if not re.search(rf"\b{cmd}\b", out):
            return f"needs the `rbcsed {cmd}` commands"
    return None


@pytest.fixture(scope="module")
def workflow_ready(cluster):
    missing = _missing_piece()
    if missing:
        pytest.skip(missing)


def snakemake(workdir: Path, *args, slurm: bool, background=False):
    workdir.mkdir(parents=True, exist_ok=True)
    cmd = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
           "--configfile", str(REPO / "config" / "config.yaml")]
    if slurm:
        cmd += ["--workflow-profile", str(PROFILE), "--slurm-init-seconds-before-status-checks", "1",
                "--slurm-keep-successful-logs"]
    else:
        cmd += ["--workflow-profile", str(REPO / "workflow" / "profiles" / "default"), "--cores", "2"]
    cmd += list(args)
    env = {**slurm_env(), "RBCSED_SLURM_PARTITION": PARTITION, "RBCSED_SLURM_ACCOUNT": ACCOUNT}
    if background:
        log = open(workdir.parent / f"{workdir.name}.snakemake.log", "w")
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
    return run(cmd, timeout_s=TIMEOUT_S, check=False, env=env)


def tables(workdir: Path) -> dict[str, list[dict]]:
    return {p.stem: read_table(p) for p in sorted((workdir / "results" / "report" / "tables").glob("*.csv"))}


def assert_tables_match(got: dict, want: dict, rtol: float):
    """Same tables, rows and columns; numeric cells within ``rtol`` (timing columns skipped)."""
    assert sorted(got) == sorted(want)
    for name in want:
        assert len(got[name]) == len(want[name]), name
        for row_got, row_want in zip(got[name], want[name]):
            assert row_got.keys() == row_want.keys(), name
            for col, expected in row_want.items():
                if TIMING_COLUMN.search(col):
                    continue
                try:
                    a, b = float(row_got[col]), float(expected)
                except ValueError:
                    assert row_got[col] == expected, (name, col)
                    continue
                if math.isnan(b):
                    assert math.isnan(a), (name, col)
                else:
                    assert a == pytest.approx(b, rel=rtol, abs=1e-12), (name, col, a, b)


TINY = ["--config", "preset=tiny", "simulate=true"]


@pytest.fixture(scope="module")
def local_tiny(workflow_ready, tmp_path_factory):
    """The tiny workflow run locally on 2 MPI ranks (mpirun): the reference of the SLURM run."""
    work = tmp_path_factory.mktemp("local_tiny")
    out = snakemake(work, *TINY, MPI % "mpirun", slurm=False)
    assert out.returncode == 0, out.stdout[-4000:]
    return work


def test_tiny_workflow_on_slurm_equals_local(local_tiny, tmp_path):
    work = tmp_path / "slurm_tiny"
    out = snakemake(work, *TINY, MPI % "srun", slurm=True)
    assert out.returncode == 0, out.stdout[-4000:]
    # the LAMMPS jobs: one rule per scene kind
    run_ids = slurm_job_ids(work, "scene_run") + slurm_job_ids(work, "scene_run_sedimentation")
    assert run_ids, "no scene_run job went through SLURM"
    for job_id in run_ids:
        assert sacct_state(job_id) == ("COMPLETED", "0:0")
        ncpus = run(["sacct", "-n", "-X", "-P", "-j", str(job_id), "-o", "NCPUS"]).stdout.split()
        assert ncpus == ["2"]
    # Same binary, same 2-rank decomposition, same seeds: the runs are identical, so the tables are equal up to
    # the digits they print (rtol 1e-9 leaves room only for formatting; 1 vs 2 ranks would differ by MPI
    # summation order and, with thermostats, by per-rank random streams).
    assert_tables_match(tables(work), tables(local_tiny), rtol=1e-9)


ONE_SCENE = ["sweep={kinds: [equilibrium], phi: [0.15], epsilon_kBT: [2.5], seeds: [1]}"]
ONE_KEY = "results/runs/kind~equilibrium/phi~0.15/epsilon_kBT~2.5/seed~1"
LONGER = "scene={run: {n_steps: 3000, dt_us: 0.05}, output: {restart_every: 100}}"
"""Long enough a LAMMPS job to cancel it after its first restart file (tiny runs 300 steps). The step is fixed at
0.05 us (150 us in all, the tiny cells' membrane guard before the scenes' 2.5 kPa volume penalty): the comparison
after the resume counts on the 3 bound cells staying one cluster, which holds over 150 us but not over the 490 us
of 3000 steps at today's guard (the uninterrupted run's cluster broke in 18 % of its frames there)."""


def test_scancel_of_a_lammps_job_then_resume(workflow_ready, tmp_path):
    work = tmp_path / "wf"
    args = [*TINY, MPI % "srun", *ONE_SCENE, LONGER]
    target = f"{ONE_KEY}/percolation.json"
    proc = snakemake(work, target, *args, slurm=True, background=True)
    try:
        deadline = time.monotonic() + 600
        job_id = None
        while time.monotonic() < deadline and proc.poll() is None:
            ids = slurm_job_ids(work, "scene_run")
            restarts = [p for p in (work / ONE_KEY).rglob("run/restart.[ab]") if p.stat().st_size > 0]
            if ids and restarts:
                job_id = ids[0]
                break
            time.sleep(0.5)
        assert job_id is not None, "no running scene_run job with a restart file"
        run(["scancel", str(job_id)])
        try:
            proc.wait(timeout=CANCEL_NOTICE_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"Snakemake did not notice the cancelled job {job_id} within {CANCEL_NOTICE_S} s: "
                        "workflow/profiles/slurm needs `slurm-status-command: squeue` (plugin 2.8.0 does not "
                        "recognise sacct's 'CANCELLED by <uid>')")
    finally:
        kill_group(proc)
    assert proc.returncode != 0
    assert sacct_state(job_id)[0] == "CANCELLED"
    assert not (work / target).exists()

    again = snakemake(work, target, *args, slurm=True)
    assert again.returncode == 0, again.stdout[-4000:]
    segments = json.loads(next((work / ONE_KEY).rglob("segments.json")).read_text())
    segments = segments["segments"] if isinstance(segments, dict) else segments
    assert len(segments) >= 2 and segments[-1]["start_step"] > 0, segments
    print(f"scene_run job {job_id} cancelled, resumed at step {segments[-1]['start_step']}")

    reference = tmp_path / "uninterrupted"
    ref = snakemake(reference, target, *TINY, MPI % "mpirun", *ONE_SCENE, LONGER, slurm=False)
    assert ref.returncode == 0, ref.stdout[-4000:]
    got, want = json.loads((work / target).read_text()), json.loads((reference / target).read_text())
    print("resumed:", got, "\nuninterrupted:", want)
    # Up to the resume step the two runs are the same computation (same seeds, same 2-rank decomposition): their
    # trajectory frames must agree to float32 rounding. This is what a resume guarantees.
    start_step = segments[-1]["start_step"]
    resumed_xyz, every = _frames(work / ONE_KEY)
    uninterrupted_xyz, _ = _frames(reference / ONE_KEY)
    assert resumed_xyz.shape == uninterrupted_xyz.shape
    shared = start_step // every + 1
    assert shared >= 2, (start_step, every)
    assert np.allclose(resumed_xyz[:shared], uninterrupted_xyz[:shared], atol=1e-3), "frames before the resume differ"
    # After it, a thermostat's random stream restarts (LAMMPS does not store it in a restart file), so the
    # observables are two samples of the same statistics. The cells' RMS displacement is one sample of the noise
    # realisation: for Gaussian displacements of N cells in 3 axes its relative sampling spread is 1/sqrt(6 N), so
    # two runs must agree within 4 standard deviations of their difference. Everything else (cluster structure,
    # contacts, percolation of 3 bound cells) is set by the geometry and must agree to 5 %.
    n_cells = int(want["n_cells"])
    a, b = got.pop("rms_displacement_um"), want.pop("rms_displacement_um")
    assert a > 0 and b > 0
    assert abs(a - b) <= 4 * math.sqrt(2) * b / math.sqrt(6 * n_cells), (a, b, n_cells)
    assert_tables_match({"percolation": [_flat(got)]}, {"percolation": [_flat(want)]}, rtol=0.05)


def _frames(run_key_dir: Path) -> tuple[np.ndarray, int]:
    """All membrane frames of a run's ``traj.dcd`` (n_frames, n_atoms, 3), and the steps between frames."""
    import MDAnalysis as mda

    scene = run_key_dir / "scene"
    every = int(json.loads((scene / "scene.json").read_text())["spec"]["output"]["trajectory_every"])
    reader = mda.coordinates.DCD.DCDReader(str(scene / "traj.dcd"))
    return np.array([ts.positions.copy() for ts in reader]), every


def _flat(record: dict, prefix="") -> dict:
    """A nested JSON record as one flat row of strings (lists and dicts flattened with dotted keys)."""
    row = {}
    for key, value in record.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            row.update(_flat(value, f"{name}."))
        elif isinstance(value, list):
            row.update(_flat(dict(enumerate(value)), f"{name}."))
        else:
            row[name] = str(value)
    return row


def test_blow_up_fails_the_job_with_its_health_message(workflow_ready, tmp_path):
    """The scene stage refuses an unstable time step (spec guard), so the blow-up is made as in
    tests/test_scene_run.py: render the scene, then raise the rendered input's timestep 40-fold."""
    work = tmp_path / "wf"
    args = [*TINY, MPI % "srun", *ONE_SCENE]
    rendered = snakemake(work, f"{ONE_KEY}/rendered.flag", *args, slurm=False)
    assert rendered.returncode == 0, rendered.stdout[-3000:]
    scene_input = work / ONE_KEY / "scene" / "in.scene"
    text = scene_input.read_text()
    dt = float(re.search(r"^timestep\s+(\S+)", text, re.M).group(1))
    scene_input.write_text(re.sub(r"^timestep\s+\S+", f"timestep        {40 * dt!r}", text, flags=re.M))

    out = snakemake(work, f"{ONE_KEY}/health_ok.json", *args, slurm=True)
    assert out.returncode != 0
    ids = slurm_job_ids(work, "scene_run")
    assert len(ids) == 1
    assert sacct_state(ids[0])[0] == "FAILED"
    assert "SLURM status is: 'FAILED'" in out.stdout
    text = "\n".join(p.read_text() for p in (work / "results" / "logs" / "scene_run").rglob("*.log"))
    assert "--- health record ---" in text and '"failed"' in text, text[-2000:]
    print(text[-1500:])
    assert slurm_job_ids(work, "scene_check") == []
    assert not (work / ONE_KEY / "health_ok.json").exists()
