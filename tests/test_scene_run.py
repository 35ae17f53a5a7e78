"""Scene runs: a tiny scene runs healthy end to end; a stopped or killed run resumes from its last restart
with every step recorded exactly once; an unstable run stops early, names its cause and leaves no result files."""

import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

from rbcsed.lammps.run import _CAUSES
from rbcsed.pipeline.scene.compose import TOPOLOGY_ATOM_STYLE, compose
from rbcsed.pipeline.scene.health import HALT_CAUSES
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import SceneSpec, dump_spec

TINY = {"kind": "equilibrium", "seed": 11, "box": {"L_um": 13.0, "phi": 0.15}, "cells": {"vertices_per_cell": 162},
        "run": {"n_steps": 300, "pack_steps": 1000},
        "output": {"thermo_every": 50, "trajectory_every": 25, "series_every": 10, "restart_every": 100}}


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "rbcsed.cli", "scene", *map(str, args)], capture_output=True,
                          text=True, **kw)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("scene")
    spec_path = root / "spec.yaml"
    dump_spec(SceneSpec.from_json(TINY), spec_path)
    res = _cli("render", spec_path, "--out", root / "tiny")
    assert res.returncode == 0, res.stderr
    return root / "tiny"


def _assert_complete(scene_dir, n_steps=300, series_every=10, traj_every=25):
    import MDAnalysis as mda

    diag = np.loadtxt(scene_dir / "diagnostics.dat")
    np.testing.assert_array_equal(diag[:, 0], np.arange(0, n_steps + 1, series_every))  # each step exactly once
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = mda.Universe(str(scene_dir / "topology.data"), str(scene_dir / "traj.dcd"), topology_format="DATA",
                         format="DCD", atom_style=TOPOLOGY_ATOM_STYLE)
    assert len(u.trajectory) == n_steps // traj_every + 1
    return diag, u


def test_tiny_scene_runs_healthy_and_check_passes(rendered):
    res = _cli("run", rendered, "--json")
    assert res.returncode == 0, res.stderr
    rec = json.loads(res.stdout)
    assert rec["healthy"] and rec["status"] == "ok"
    assert rec["dt_limited_by"] == "membrane_guard" and rec["dt_us"] > 0
    # bars of the health record (rbcsed.pipeline.scene.health): area/volume within 5 % of rest, no NaN; bonds below lmax
    assert rec["area_drift_max"] < 0.05 and rec["volume_drift_max"] < 0.05
    assert max(map(abs, rec["volume_drift_per_cell"])) < 0.05
    assert not rec["nan_or_lost_atoms"] and rec["max_bond_over_lmax"] < 0.97
    _assert_complete(rendered)
    assert _cli("check", rendered).returncode == 0
    # progress: not a terminal here, so log lines; the last one at the end of the run
    progress = [ln for ln in res.stderr.splitlines() if ln.startswith("rbcsed scene run: step ")]
    assert progress and progress[-1].startswith("rbcsed scene run: step 300/300 (100 %)  t = "), res.stderr
    assert "tau_cell_motion" in progress[-1]


def test_stopped_run_resumes_without_losing_or_repeating_steps(rendered):
    first = run_scene(rendered, stop_after_step=250)
    assert first.status == "incomplete" and not (rendered / "traj.dcd").exists()
    assert _cli("check", rendered).returncode != 0  # an incomplete run is never passed on
    second = run_scene(rendered, resume=True, np=2)  # resumed on 2 MPI ranks: restart files are rank-independent
    assert second.healthy, second
    assert second.timing["procs"] == 2
    assert [s["start_step"] for s in second.segments] == [0, 200]  # restarts every 100: the last one at 200
    _assert_complete(rendered)


def test_killed_run_resumes_from_its_last_restart(rendered, tmp_path):
    # a longer run of the same scene, killed with SIGKILL once it has written a restart file
    scene = rendered.parent / "long"
    # (1500 steps were once enough; the tiny implicit-solvent scene now runs ~4000 steps/s, so 1500 could end within
    # the 0.3 s below)
    n_steps = 6000
    spec = SceneSpec.from_json(TINY).with_overrides({"run": {"n_steps": n_steps}})
    compose(spec).write(scene)
    proc = subprocess.Popen([sys.executable, "-m", "rbcsed.cli", "scene", "run", str(scene)],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    restart = scene / "run" / "restart.a"  # the first restart file: written at step 100
    t0 = time.time()
    while not (restart.exists() and restart.stat().st_size > 0) and time.time() - t0 < 120:
        time.sleep(0.05)
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    last = int(np.loadtxt(scene / "run" / "diagnostics.0.dat")[-1, 0])
    assert last < n_steps, "the run finished before it was killed; the test needs a longer run"
    res = _cli("run", scene, "--resume")
    assert res.returncode == 0, res.stderr
    _assert_complete(scene, n_steps=n_steps)


def test_unstable_run_fails_fast_and_leaves_no_results(rendered, tmp_path):
    bad = tmp_path / "bad"
    spec = SceneSpec.from_json(TINY).with_overrides({"run": {"n_steps": 2000}})
    compose(spec).write(bad)
    inp = bad / "in.scene"
    text = inp.read_text()
    dt = float(re.search(r"^timestep\s+(\S+)", text, re.M).group(1))
    inp.write_text(re.sub(r"^timestep\s+\S+", f"timestep        {40 * dt!r}", text, flags=re.M))  # 40 x the guard
    t0 = time.perf_counter()
    res = _cli("run", bad, "--json")
    assert res.returncode == 3
    rec = json.loads(res.stdout)
    assert rec["status"] == "failed" and not rec["healthy"]
    known = {c for _, c, _ in _CAUSES} | {c for c, _ in HALT_CAUSES.values()}
    assert rec["cause"] in known - {"lammps_error"}, rec  # a diagnosed physical cause, not a bare LAMMPS error
    assert rec["message"]
    assert time.perf_counter() - t0 < 60
    for name in ("traj.dcd", "diagnostics.dat"):
        assert not (bad / name).exists()
    assert (bad / "run" / "FAILED").exists()
    assert _cli("check", bad).returncode != 0
