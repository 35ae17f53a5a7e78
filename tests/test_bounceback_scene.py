"""Sedimentation scenes with the bounce-back coupling (fluid.coupling: bounceback, the default): the
rendered input carries fix rbc/bounceback and no SPH between plasma and cytoplasm, the timestep is no smaller than
with the skin coupling, and a short run is healthy with no fluid particle crossing a membrane (the scene's own
winding-number leakage check, rbcsed.pipeline.scene.health)."""

import re

import pytest

from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.pipeline.scene.compose import compose
from rbcsed.pipeline.scene.packing import pack
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import SceneSpec

BASE = {"box": {"L_um": 14.0, "phi": 0.2}, "cells": {"vertices_per_cell": 162}, "seed": 3,
        "run": {"n_steps": 200, "pack_steps": 1000}, "kind": "sedimentation",
        "gravity": {"enabled": True, "amplification": 1000.0}, "fluid": {"kind": "morris"},
        "output": {"thermo_every": 50, "trajectory_every": 50, "series_every": 10, "restart_every": 1000}}


@pytest.fixture(scope="module")
def packing():
    mesh = cell_template(162)
    return pack(mesh, 0.2, 14.0, 3, sigma_um=0.75 * mean_edge_um(mesh), temperature_K=310.0,
                compress_steps=1000)


def _scene(packing, coupling, kind="morris", n_steps=200):
    spec = SceneSpec.from_json(BASE).with_overrides({"fluid": {"kind": kind, "coupling": coupling},
                                                     "run": {"n_steps": n_steps}})
    return compose(spec, packing=packing)


def test_bounceback_scene_input_and_timestep(packing):
    skin, bb = _scene(packing, "skin"), _scene(packing, "bounceback")
    text = bb.input_text()
    assert re.search(r"^fix\s+rbc_bounceback fluid rbc/bounceback vertices moving$", text, re.M)
    assert re.search(r"^pair_coeff\s+1 2 none$", text, re.M)
    assert text.index("pair_coeff      1 2 none") > text.index("rbc/morris 1.0205")
    assert "rbc_bounceback" not in skin.input_text() and "1 2 none" not in skin.input_text()
    # the default coupling is bounce-back (the skin stays selectable)
    assert SceneSpec.from_json(BASE).fluid.coupling == "bounceback"
    assert text == compose(SceneSpec.from_json(BASE).with_overrides({"run": {"n_steps": 200}}),
                           packing=packing).input_text()
    # the friction's stability limit is what limits both; the bounce-back coupling's is higher (measured 0.0288
    # vs 0.0247 us at the box's lattice constant 0.992 um): the step is no smaller than the skin's
    assert bb.params["dt_us"] >= skin.params["dt_us"]
    # the fluid fills the space up to 0.35 dx from the triangles, not 1.05 sigma = 0.87 um from the vertices
    assert bb.derived["n_fluid_atoms"] > 1.2 * skin.derived["n_fluid_atoms"]  # measured 2258 vs 1665
    with pytest.raises(Exception, match="fluid.coupling"):
        SceneSpec.from_json(BASE).with_overrides({"fluid": {"kind": "morris", "coupling": "glue"}}).validate()


@pytest.mark.parametrize("kind, np_ranks", [("morris", 1), pytest.param("morris", 2, marks=pytest.mark.slow),
                                            pytest.param("sdpd", 1, marks=pytest.mark.slow)])
def test_bounceback_scene_runs_healthy_without_leakage(packing, tmp_path, kind, np_ranks):
    scene = _scene(packing, "bounceback", kind=kind)
    scene.write(tmp_path / "scene")
    h = run_scene(tmp_path / "scene", np=np_ranks)
    assert h.status == "ok", (h.cause, h.message)
    leak = h.leakage
    assert leak["outside_to_inside"] == 0 and leak["inside_to_outside"] == 0, leak


# --- the scene-level leakage check --------------------------------------------------------------------------------
# rbcsed.validation.bounceback_systems.scene_leakage: winding number on dumped frames.
# Static cells (vertices frozen, not integrated), the fluid-membrane pair forces off and a fluid kicked to 0.5 um/us:
# only the fix keeps the fluid out, and it is hit ~100 times in 200 steps (with the friction on, the fluid near a
# membrane moves with it and a short scene run hardly hits a triangle; kicked fluid blows up free membranes).
KICK = {"fluid_kick_um_per_us": 0.5, "fix_only": True, "frozen_cells": True, "check_every": 50}


def test_scene_leakage_check_catches_broken_reflection(packing):
    """`position no` (velocities reflected, crossed particles left where they are) must show as crossings in the
    frame check and in the scene's own end-of-run check, and fail the scene's health; the intact fix, same run,
    none. Measured: 10948 collisions, 88 particles crossed (58 at the end by the scene's check); intact: 112
    collisions, 0 crossed."""
    from rbcsed.validation.bounceback_systems import scene_leakage

    spec = SceneSpec.from_json(BASE).with_overrides({"fluid": {"coupling": "bounceback"}})
    broken = scene_leakage(spec, packing=packing, correct_position=False, **KICK)
    assert broken.collisions >= 1000, broken
    assert broken.crossings >= 10, broken
    sc = broken.scene_check
    assert sc["outside_to_inside"] + sc["inside_to_outside"] >= 5, broken
    assert broken.status == "failed", broken
    intact = scene_leakage(spec, packing=packing, **KICK)
    assert intact.collisions >= 30, intact
    assert intact.crossings == 0 and intact.status == "ok", intact
    assert intact.scene_check["outside_to_inside"] + intact.scene_check["inside_to_outside"] == 0, intact


@pytest.mark.slow
@pytest.mark.parametrize("np_ranks", [1, 2])
def test_no_leakage_over_1e5_steps_at_phi_045(np_ranks):
    """Leakage over a long run: the demo's sedimentation scene at phi 0.45 with gravity, bounce-back on, in a 13 um box
    (11 cells): no fluid particle changes cell over 1e5 steps (winding number every 5000 steps). ~15 min per rank
    count on a loaded 2-core machine (benchmarks/leakage_long.py prints the same figures)."""
    from rbcsed.validation.bounceback_systems import demo_leakage_spec, scene_leakage

    r = scene_leakage(demo_leakage_spec(13.0, 0.45, 100000, 5000), np_ranks=np_ranks, check_every=5000,
                      fluid_kick_um_per_us=0.0)
    assert r.status == "ok" and r.steps_done == 100000 and r.frames_checked == 21, r
    assert r.collisions > 0, r  # the fix was exercised
    assert r.crossings == 0, r
