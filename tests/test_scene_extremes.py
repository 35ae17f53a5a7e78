"""Stiff and extreme scenes: phi = 0.55, epsilon = 10 kBT, kb x 10, gravity x 10, the coarsest and the
finest mesh. Each either runs stable at the guarded timestep (healthy record) or fails fast with a diagnosed cause;
a short run of each (200 steps) is the test."""

import pytest

from rbcsed.lammps.run import _CAUSES
from rbcsed.pipeline.scene.compose import compose
from rbcsed.pipeline.scene.health import HALT_CAUSES
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import SceneSpec

BASE = {"kind": "equilibrium", "seed": 21, "box": {"L_um": 13.0, "phi": 0.25}, "cells": {"vertices_per_cell": 162},
        "run": {"n_steps": 200, "pack_steps": 1500},
        "output": {"thermo_every": 50, "trajectory_every": 50, "series_every": 10, "restart_every": 100}}

SEDIMENTATION = {"kind": "sedimentation", "fluid": {"kind": "morris"}, "box": {"phi": 0.2},
                 "gravity": {"enabled": True, "amplification": 1e4}}

EXTREMES = {
    # hematocrit at the top of the range: rigid compression, then deformable compression (rbcsed.pipeline.scene.packing)
    # (the softer economides2021 membrane needs the slower compression: 1500 steps left 4-5 vertices inside others)
    "phi_0.55": {"box": {"L_um": 12.0, "phi": 0.55}, "run": {"pack_steps": 3000}},
    "epsilon_10kBT": {"attraction": {"epsilon_kBT": 10.0}},
    "kb_x10": {"cells": {"bending_rigidity_scale": 10.0}},
    # 10 x the demo/tiny presets' amplification of 1e3 x drho g (config/config.yaml): 740 pN per cell
    "gravity_x10": SEDIMENTATION,
    "coarsest_mesh_100": {"cells": {"vertices_per_cell": 100}, "box": {"L_um": 12.0, "phi": 0.2}},
    "finest_mesh_3000": {"cells": {"vertices_per_cell": 3000}, "box": {"L_um": 12.0, "phi": 0.05}},
}

KNOWN_CAUSES = {c for _, c, _ in _CAUSES} | {c for c, _ in HALT_CAUSES.values()} | {
    "area_drift", "volume_drift", "leakage", "nan"}


@pytest.mark.parametrize("name", list(EXTREMES))
def test_extreme_scene_is_stable_at_the_guard_or_fails_fast_with_a_cause(name, tmp_path):
    spec = SceneSpec.from_json(BASE).with_overrides(EXTREMES[name])
    scene = compose(spec)
    if name == "phi_0.55":
        r = scene.packing.record
        assert r["compressed_deformable"] and r["overlapping_vertices"] == 0
        assert r["phi_achieved"] == pytest.approx(0.55, abs=0.005)
    scene.write(tmp_path)
    rec = run_scene(tmp_path)
    print(name, rec.status, rec.cause, rec.dt_us, rec.dt_limited_by, rec.area_drift_max,
          rec.volume_drift_max, rec.max_bond_over_lmax)
    if rec.healthy:
        assert rec.status == "ok" and rec.n_steps == 200
        assert rec.area_drift_max < 0.05 and rec.volume_drift_max < 0.05
        assert (tmp_path / "traj.dcd").exists()
    else:
        assert rec.status == "failed" and rec.cause in KNOWN_CAUSES, rec
        assert rec.message and not (tmp_path / "traj.dcd").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name", list(EXTREMES))
def test_extreme_scene_long_run(name, tmp_path):
    """The same scenes over 5000 steps (slow: `make test-slow`)."""
    spec = SceneSpec.from_json(BASE).with_overrides(EXTREMES[name]).with_overrides(
        {"run": {"n_steps": 5000}, "output": {"trajectory_every": 500, "restart_every": 1000}})
    compose(spec).write(tmp_path)
    rec = run_scene(tmp_path)
    print(name, rec.status, rec.cause, rec.message, rec.dt_us, rec.area_drift_max,
          rec.volume_drift_max, rec.max_bond_over_lmax, rec.wall_s)
    if not rec.healthy:
        assert rec.status == "failed" and rec.cause in KNOWN_CAUSES, rec
