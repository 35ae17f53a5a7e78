"""The Stokes time mapping, measured: one sedimentation scene at several S over the same physical time.

A small sedimentation scene (14 um box, 100-vertex cells, phi 0.25, Morris plasma, gravity x500) starts from the end of
a short equilibrium scene, then runs at S = 1, 2, 4 (plasma viscosity / S, t_phys = S t_sim;
rbcsed.pipeline.scene.timescales) for the same physical time. Printed, one JSON line: per S the step count, wall time,
the mapped Reynolds number and inertial time, k averaged over eight equal windows of physical time, k over the second
half with its standard error, and the RMS difference of the cells' final centres from S = 1 (relative to how far the
cells moved). Invariance means: the k(t) windows agree once the mapped inertial time has passed, and the centres agree
to a small fraction of the motion.

    .venv/bin/python benchmarks/time_mapping.py [--S 1 2 4] [--duration-tau 0.25] [--np 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rbcsed.components.cellshape import cell_template
from rbcsed.core.inputs import read_ave_time
from rbcsed.models.darcy import darcy_permeability_um2
from rbcsed.pipeline.analysis.permeability import permeability_from_series, superficial_velocity_um_per_us
from rbcsed.pipeline.scene.compose import SceneRecord, compose
from rbcsed.pipeline.scene.packing import _read_final_dump, packing_from_scene
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import SceneSpec

BASE = {"box": {"L_um": 14.0, "phi": 0.25}, "cells": {"vertices_per_cell": 100},
        "attraction": {"epsilon_kBT": 2.5}, "run": {"pack_steps": 1000},
        "output": {"thermo_every": 500, "trajectory_every": 100, "series_every": 10, "restart_every": 1000}}


def centres(scene_dir: Path, nv: int) -> np.ndarray:
    ids, mol, x = _read_final_dump(sorted((scene_dir / "run").glob("final.*.dump"))[-1])
    order = np.argsort(ids)
    x = x[order][mol[order] > 0]
    c = x.reshape(-1, nv, 3).mean(axis=1)
    return c - c.mean(axis=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--S", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    ap.add_argument("--duration-tau", type=float, default=0.25, help="run length in tau_membrane")
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--out", default="results/benchmarks/time_mapping")
    args = ap.parse_args()
    out = Path(args.out)
    eq_dir = out / "equilibrium"
    eq = SceneSpec.from_json({**BASE, "kind": "equilibrium", "run": {"pack_steps": 1000, "n_steps": 4000}})
    if not (eq_dir / "health.json").exists():
        compose(eq).write(eq_dir)
        assert run_scene(eq_dir, np=args.np).healthy
    start_centres = None
    rows = []
    for S in args.S:
        spec = SceneSpec.from_json({**BASE, "kind": "sedimentation", "fluid": {"kind": "morris", "time_mapping_S": S},
                                    "gravity": {"enabled": True, "amplification": 500.0},
                                    "run": {"pack_steps": 1000, "duration_tau": args.duration_tau}})
        d = out / f"S{S:g}"
        scene = compose(spec, packing=packing_from_scene(eq_dir, spec, cell_template(100)))
        if start_centres is None:
            p = scene.packing.centres_um()
            start_centres = p - p.mean(axis=0)
        scene.write(d)
        t0 = time.perf_counter()
        record = run_scene(d, np=args.np)
        wall = time.perf_counter() - t0
        if not record.healthy:
            raise SystemExit(f"S = {S}: {record.cause}: {record.message}")
        meta = json.loads((d / "permeability_meta.json").read_text())
        cols = read_ave_time(d / "permeability.dat")
        step = cols["TimeStep"]
        t = (step - step[0]) * meta["dt_us"]
        u_sup = superficial_velocity_um_per_us(cols["v_vrel_z"], meta["phi"], cols.get("v_usup_z"))
        k_t = darcy_permeability_um2(u_sup, meta["viscosity_pg_per_um_us"], cols["v_fbody_z"])
        edges = np.linspace(0.0, t[-1], 9)
        windows = [float(k_t[(t >= a) & (t < b)].mean()) for a, b in zip(edges[:-1], edges[1:])]
        half = permeability_from_series(step, cols["v_vrel_z"], cols["v_fbody_z"], phi=meta["phi"],
                                        viscosity_pg_per_um_us=meta["viscosity_pg_per_um_us"], dt_us=meta["dt_us"],
                                        wall_s=wall, gravity_amplification=meta["gravity_amplification"],
                                        equilibration_us=0.5 * t[-1], superficial_um_per_us=cols.get("v_usup_z"))
        ts = SceneRecord.read(d / "scene.json").derived["time_scales"]
        rows.append({"S": S, "n_steps": ts["n_steps"], "dt_simulated_us": ts["dt_simulated_us"],
                     "simulated_time_us": ts["simulated_time_us"], "wall_s": round(wall, 1),
                     "mapped_reynolds": ts["reynolds"], "mapped_inertial_time_us": ts["mapped_inertial_time_us"],
                     "k_windows_um2": [round(w, 4) for w in windows], "k_second_half_um2": half.k_um2,
                     "k_second_half_err_um2": half.k_err_um2, "centres": centres(d, 100)})
    ref = rows[0]["centres"]
    moved = float(np.sqrt(np.mean(np.sum((ref - start_centres) ** 2, axis=1))))
    for r in rows:
        c = r.pop("centres")
        r["centre_rms_diff_um"] = float(np.sqrt(np.mean(np.sum((c - ref) ** 2, axis=1))))
        r["centre_rms_diff_over_motion"] = r["centre_rms_diff_um"] / moved
    print(json.dumps({"benchmark": "time_mapping", "cells_moved_rms_um": moved, "runs": rows}))


if __name__ == "__main__":
    main()
