"""Time scales of a scene, run length in physical time, the Stokes time mapping and the paper's start protocol.

References: tau_membrane = eta D0 / mu0 (Fedosov et al. 2010, Biophys. J. 98:2215); the Ornstein-Uhlenbeck mean-square
displacement (Uhlenbeck & Ornstein 1930, Phys. Rev. 36:823); Stokes drag 6 pi eta a.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rbcsed.core import units
from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.scene import timescales as T
from rbcsed.pipeline.scene.spec import SceneSpec


def test_membrane_relaxation_time_of_the_scene_membrane():
    # eta 1.2 mPa s, D0 = 7.82 um (Evans-Fung 2 R0), mu0 = 4.058 uN/m (economides2021): 2.31 ms
    assert T.membrane_relaxation_time_us(1.2, 7.82, 4.058e-6) == pytest.approx(1.2e-3 * 7.82e-6 / 4.058e-6 * 1e6)
    assert T.membrane_relaxation_time_us(1.2, 7.82, 4.058e-6) == pytest.approx(2312.5, rel=1e-3)


def test_ornstein_uhlenbeck_msd_limits():
    mass, tau, temp = 98.3, 2000.0, 310.0
    kt = units.kbt_micro(temp)
    t = 1e-3 * tau  # ballistic: MSD = 3 kT/M t^2
    assert T.ornstein_uhlenbeck_msd_um2(t, mass, tau, temp) == pytest.approx(3.0 * kt / mass * t**2, rel=2e-3)
    t = 1e4 * tau  # diffusive: MSD = 6 D t, D = kT tau / M
    assert T.ornstein_uhlenbeck_msd_um2(t, mass, tau, temp) == pytest.approx(6.0 * kt * tau / mass * t, rel=2e-4)


def test_cell_motion_time_is_the_root_and_shortest_at_weak_friction():
    mass, temp = 98.3, 310.0
    t = T.cell_motion_time_us(mass, 2000.0, temp, distance_um=1.0)
    assert T.ornstein_uhlenbeck_msd_um2(t, mass, 2000.0, temp) == pytest.approx(1.0, rel=1e-9)
    # the ballistic bound sqrt(M / 3kT) x 1 um is the fastest a free cell can go; a strong friction is far slower
    ballistic = math.sqrt(mass / (3.0 * units.kbt_micro(temp)))
    assert ballistic < t < 1.5 * ballistic
    assert T.cell_motion_time_us(mass, 1.0, temp, distance_um=1.0) > 500.0 * t   # the old 1 us damping: ~1000x slower


def test_time_mapping_guard_refuses_beyond_the_stokes_limit():
    kw = dict(tau_membrane_us=2312.0, tau_momentum_us=1.54, tau_viscous_us=6.76, reynolds=2.6e-3)
    T.check_time_mapping(5.0, **kw)
    with pytest.raises(ParameterError, match="fluid.time_mapping_S.*5.85"):
        T.check_time_mapping(6.0, **kw)
    with pytest.raises(ParameterError, match="Reynolds"):
        T.check_time_mapping(3.0, **dict(kw, reynolds=0.05))


def test_steps_for_duration_rounds_up_to_the_output_interval():
    assert T.steps_for_duration(1.0, 100.0, 0.3) == 334
    assert T.steps_for_duration(1.0, 100.0, 0.3, multiple_of=50) == 350
    assert T.steps_for_duration(1.0, 100.0, 0.5, multiple_of=50) == 200


def test_face_to_face_attraction_is_linear_in_epsilon_and_vanishes_beyond_the_cutoff():
    from rbcsed.components.cellshape import cell_template

    x = cell_template(162).vertices_um
    kw = dict(r0_um=0.3, width_um=0.5, cutoff_um=1.2, contact_cutoff_um=0.83)
    f1 = T.face_to_face_attraction_force_micro(x, epsilon_micro=1e-5, **kw)
    f2 = T.face_to_face_attraction_force_micro(x, epsilon_micro=2e-5, **kw)
    assert f1 > 0 and f2 == pytest.approx(2.0 * f1, rel=1e-12)
    # one vertex pair at most gives 2 eps / w x 1/4 (the Morse force maximum); a disc contact is many pairs
    assert f1 > 10 * 2e-5 / 0.5 * 0.25
    assert T.face_to_face_attraction_force_micro(x, epsilon_micro=1e-5, **dict(kw, contact_cutoff_um=10.0)) == 0.0


def _spec(**over) -> SceneSpec:
    base = {"kind": "sedimentation", "box": {"L_um": 12.0, "phi": 0.15}, "cells": {"vertices_per_cell": 100},
            "fluid": {"kind": "morris"}, "gravity": {"enabled": True, "amplification": 500.0},
            "run": {"pack_steps": 200}, "output": {"series_every": 10, "trajectory_every": 50, "restart_every": 100}}
    return SceneSpec.from_json(base).with_overrides(over)


def test_run_spec_takes_a_duration_or_a_step_count_not_both():
    with pytest.raises(ParameterError, match="run.n_steps"):
        _spec(run={"n_steps": 100, "duration_tau": 1.0})
    assert _spec().run.fixed_steps == 1000
    with pytest.raises(ParameterError, match="fluid.time_mapping_S"):
        SceneSpec.from_json({"fluid": {"kind": "none", "time_mapping_S": 2.0}})


@pytest.fixture(scope="module")
def tiny_scenes():
    from rbcsed.pipeline.scene.compose import compose

    return {S: compose(_spec(fluid={"time_mapping_S": S}, run={"duration_tau": 0.05})) for S in (1.0, 4.0)}


def test_time_scales_in_the_scene_and_the_step_count_from_the_duration(tiny_scenes):
    d1, d4 = tiny_scenes[1.0].derived, tiny_scenes[4.0].derived
    t1, t4 = d1["time_scales"], d4["time_scales"]
    for t in (t1, t4):
        assert t["dynamics"] == "stokes" and t["run_time_unit"] == "tau_membrane"
        # the requested 0.05 tau_membrane, rounded up to a whole output interval of 50 steps
        over = t["simulated_time_over_tau_membrane"]
        assert 0.05 <= over <= 0.05 + 50 * t["dt_physical_us"] / t["tau_membrane_us"]
        assert t["n_steps"] % 50 == 0   # a whole number of trajectory frames and samples
        assert t["tau_settling_us"] > t["tau_membrane_us"] > t["tau_viscous_us"] > t["tau_momentum_us"] > 0
    assert t4["time_mapping_S"] == 4.0 and t4["dt_physical_us"] == pytest.approx(4.0 * d4["dt_us"])
    # physical quantities do not depend on S; the mapped inertial ones grow as S^2; the simulation runs S x fewer
    # steps when dt is unchanged
    for key in ("tau_membrane_us", "tau_settling_us", "tau_momentum_us", "capillary_number"):
        assert t4[key] == pytest.approx(t1[key], rel=1e-12)
    assert t4["reynolds"] == pytest.approx(16.0 * t1["reynolds"], rel=1e-12)
    assert t4["mapped_inertial_time_us"] == pytest.approx(16.0 * t1["mapped_inertial_time_us"], rel=1e-12)
    assert d4["viscosity_simulated_pg_per_um_us"] == pytest.approx(1.2 / 4.0)
    assert d4["n_steps"] < d1["n_steps"] / 2
    assert t1["gravity_over_adhesion"] > 0
    assert tiny_scenes[1.0].params["n_steps"] == d1["n_steps"]


def test_equilibrium_time_scales_count_in_cell_motion_times():
    from rbcsed.pipeline.scene.compose import compose

    spec = SceneSpec.from_json({"kind": "equilibrium", "box": {"L_um": 12.0, "phi": 0.15},
                                "cells": {"vertices_per_cell": 100}, "run": {"pack_steps": 200, "duration_tau": 0.01},
                                "output": {"series_every": 10, "trajectory_every": 50, "restart_every": 100}})
    scene = compose(spec)
    t = scene.derived["time_scales"]
    assert t["dynamics"] == "langevin" and t["run_time_unit"] == "tau_cell_motion"
    assert t["tau_momentum_us"] == spec.fluid.langevin_damp_us
    assert t["tau_cell_motion_us"] == pytest.approx(
        T.cell_motion_time_us(scene.derived["vertex_mass_pg"] * 100, spec.fluid.langevin_damp_us, 310.0,
                              distance_um=T.CELL_MOTION_DISTANCE_UM))
    # the step count is rounded up to the output interval (50 steps): at most one interval more than asked for
    interval = 50 * t["dt_physical_us"] / t["run_time_unit_us"]
    assert 0.01 <= t["simulated_time_over_run_unit"] <= 0.01 + interval + 1e-12
    assert "velocity membrane create 310.0" in scene.input_text()


def test_the_scene_refuses_a_time_mapping_beyond_its_guard():
    from rbcsed.pipeline.scene.compose import compose

    with pytest.raises(ParameterError, match="fluid.time_mapping_S"):
        compose(_spec(fluid={"time_mapping_S": 8.0}))


@pytest.mark.usefixtures("plugin")
def test_time_mapping_leaves_k_and_the_trajectory_unchanged(tmp_path):
    """The same tiny sedimentation scene at S = 2 and S = 4 over the same physical time (~4 mapped inertial times of
    S = 4): k over the second half and the cells' final centres agree (the Stokes invariance)."""
    from rbcsed.pipeline.analysis.permeability import permeability_from_run
    from rbcsed.pipeline.scene.compose import compose
    from rbcsed.pipeline.scene.packing import _read_final_dump
    from rbcsed.pipeline.scene.run import run_scene

    results = {}
    for S in (2.0, 4.0):
        out = tmp_path / f"S{S:g}"
        compose(_spec(box={"phi": 0.25}, fluid={"time_mapping_S": S}, run={"duration_tau": 0.2})).write(out)
        record = run_scene(out, np=1)
        assert record.healthy, record
        meta = json.loads((out / "permeability_meta.json").read_text())
        meta["equilibration_us"] = 0.5 * json.loads((out / "scene.json").read_text())["derived"]["time_scales"][
            "simulated_time_us"]
        (out / "permeability_meta.json").write_text(json.dumps(meta))
        k = permeability_from_run(out / "permeability.dat", out / "permeability_meta.json")
        ids, mol, x = _read_final_dump(sorted((out / "run").glob("final.*.dump"))[-1])
        x = x[np.argsort(ids)][mol[np.argsort(ids)] > 0]
        results[S] = (k, x.reshape(-1, 100, 3).mean(axis=1))
    (k2, c2), (k4, c4) = results[2.0], results[4.0]
    err = math.hypot(k2.k_err_um2, k4.k_err_um2)
    assert abs(k2.k_um2 - k4.k_um2) <= max(2.0 * err, 0.01 * k2.k_um2), (k2.k_um2, k4.k_um2, err)
    # the centres agree to far less than the distance the cells moved relative to each other
    start = compose(_spec(box={"phi": 0.25})).packing.centres_um()
    moved = np.sqrt(np.mean(np.sum((c2 - c2.mean(0) - (start - start.mean(0)))**2, axis=1)))
    diff = np.sqrt(np.mean(np.sum((c2 - c2.mean(0) - (c4 - c4.mean(0)))**2, axis=1)))
    assert diff < 0.1 * moved, (diff, moved)

    # a finished scene continued: the same seed is required, unless the continuation asks for new noise
    from rbcsed.components.cellshape import cell_template
    from rbcsed.pipeline.scene.packing import packing_from_scene

    done = tmp_path / "S4"
    follow = _spec(box={"phi": 0.25}, fluid={"time_mapping_S": 4.0}, run={"duration_tau": 0.2})
    follow = follow.with_overrides({"seed": follow.seed + 1000})
    with pytest.raises(ParameterError, match="--start-from seed"):
        packing_from_scene(done, follow, cell_template(100))
    again = packing_from_scene(done, follow, cell_template(100), new_noise=True)
    assert again.n_cells == len(c4)


def test_start_from_an_equilibrium_scene_checks_the_spec(tmp_path):
    from rbcsed.components.cellshape import cell_template
    from rbcsed.pipeline.scene.packing import packing_from_scene

    with pytest.raises(ParameterError, match="--start-from"):
        packing_from_scene(tmp_path, _spec(), cell_template(100))


def test_the_scene_volume_penalty_lengthens_the_step_and_leaves_k_and_the_trajectory_unchanged(tmp_path):
    """cells.volume_modulus_Pa (rbcsed.components.membrane.SCENE_VOLUME_MODULUS_PA, 2.5 kPa) against F-BJ's 50 kPa:
    the same tiny sedimentation scene from the same packing over the same physical time. The softer penalty's
    breathing mode no longer sets the membrane guard (the step is >= 2x longer), and k over the second half, the
    cells' final centres and their volumes agree: kv holds the volume, and nothing else changes."""
    from rbcsed.pipeline.analysis.permeability import permeability_from_run
    from rbcsed.pipeline.scene.compose import compose
    from rbcsed.pipeline.scene.packing import _read_final_dump
    from rbcsed.pipeline.scene.run import run_scene

    packing = compose(_spec(box={"phi": 0.25})).packing
    results = {}
    for kv in (5.0e4, 2.5e3):
        out = tmp_path / f"kv{kv:g}"
        # S = 4 lifts the coupling-friction limit above both membrane guards, so the membrane sets the step
        scene = compose(_spec(box={"phi": 0.25}, cells={"volume_modulus_Pa": kv}, fluid={"time_mapping_S": 4.0},
                              run={"duration_tau": 0.6}), packing=packing)
        scene.write(out)
        record = run_scene(out, np=1)
        assert record.healthy, record
        derived = json.loads((out / "scene.json").read_text())["derived"]
        meta = json.loads((out / "permeability_meta.json").read_text())
        meta["equilibration_us"] = 0.5 * derived["time_scales"]["simulated_time_us"]
        (out / "permeability_meta.json").write_text(json.dumps(meta))
        k = permeability_from_run(out / "permeability.dat", out / "permeability_meta.json")
        ids, mol, x = _read_final_dump(sorted((out / "run").glob("final.*.dump"))[-1])
        x = x[np.argsort(ids)][mol[np.argsort(ids)] > 0]
        results[kv] = (k, x.reshape(-1, 100, 3).mean(axis=1), derived["dt_us"], record.volume_drift_max)
    (k_stiff, c_stiff, dt_stiff, dv_stiff), (k_soft, c_soft, dt_soft, dv_soft) = results[5.0e4], results[2.5e3]
    assert dt_soft >= 2.0 * dt_stiff, (dt_soft, dt_stiff)
    assert dv_stiff < 1e-3 and dv_soft < 1e-3, (dv_stiff, dv_soft)
    err = math.hypot(k_stiff.k_err_um2, k_soft.k_err_um2)
    assert abs(k_stiff.k_um2 - k_soft.k_um2) <= max(2.0 * err, 0.01 * k_stiff.k_um2), (k_stiff.k_um2, k_soft.k_um2)
    start = packing.centres_um()
    moved = np.sqrt(np.mean(np.sum((c_stiff - c_stiff.mean(0) - (start - start.mean(0)))**2, axis=1)))
    diff = np.sqrt(np.mean(np.sum((c_stiff - c_stiff.mean(0) - (c_soft - c_soft.mean(0)))**2, axis=1)))
    assert diff < 0.1 * moved, (diff, moved)
