"""What a preset's sweep costs on this machine, from measured steps.

For each kind (equilibrium, sedimentation) and each of a few hematocrits of the preset, the scene is composed as the
workflow would compose it (its step count follows from the time-scale rules, ``derived.n_steps``), then run for
only ``--steps`` steps on the preset's MPI ranks. Measured: the loop's ms per step (LAMMPS timing) and the fixed
cost of one run (composition + start-up + packing steps + minimisation: the run's wall time minus its loop time).
The cost of every sweep point is then

    wall_s(point) = compose_s + fixed_s + n_steps(point) x ms_per_step(kind, phi) / 1000

with ms_per_step (and n_steps, which the time-scale rules make independent of phi) interpolated linearly in phi
between the measured hematocrits (the cell count grows with phi), and
the sweep's wall time on ``--cores`` cores is the sum over points divided by the runs that fit side by side
(cores / ranks_per_run). Sedimentation scenes that start from an equilibrium scene (the paper's protocol) are
costed without the packing (compose_s), which they skip. Analyses and the report are not included (minutes in the
demo). The steps are measured one run at a time; runs side by side share the memory bandwidth, and in the study
(docs/scenes.md section 9) each 1-rank sedimentation step was 15-25 % slower next to another run. The summary
gives both ``predicted_wall_h`` (one run at a time, the raw sum over lanes) and ``predicted_wall_h_side_by_side``
(the same times ``--side-by-side-slowdown``, 1.2 by default, when more than one run fits on the cores).
``--from-jsonl FILE`` re-does the summary from measured lines printed before.

One JSON line per measured scene and one summary line: predicted wall h, core-h per scene (mean), the slowest
scene. The machine may be shared (the load average is printed): the figures are then upper bounds.

    .venv/bin/python benchmarks/study_budget.py [--preset study] [--phis 0.15 0.40] [--steps 300] [--cores 2]
    .venv/bin/python benchmarks/study_budget.py --preset paper --phis 0.30 --steps 50 --ranks 2 --box-um 25
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from rbcsed.pipeline.config import load_config, sweep_points
from rbcsed.pipeline.scene.compose import SceneRecord, compose
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import from_workflow_config

SIDE_BY_SIDE_SLOWDOWN = 1.2
"""Wall time of a 1-rank run beside another on this 2-core machine over its time alone: 1.15-1.25 for the study's
sedimentation steps (41-50 against 37-39 ms; docs/scenes.md section 9)."""

_PACKINGS: dict = {}
"""(phi, box) -> (packing, seconds it took): measured once, its time counted for every kind."""


def measure(cfg: dict, kind: str, phi: float, steps: int, ranks: int, root: Path,
            box_um: float | None = None, pack_steps: int | None = None) -> dict:
    spec = from_workflow_config(cfg["scene"], kind=kind, phi=phi, epsilon_kBT=max(cfg["sweep"]["epsilon_kBT"]),
                                seed=1)
    preset_box_um = spec.box.L_um
    if box_um is not None:
        spec = spec.with_overrides({"box": {"L_um": box_um, "phi": phi}})
    if pack_steps is not None:  # a shorter packing: its cost (compose_s) is then not the preset's
        spec = spec.with_overrides({"run": {"pack_steps": pack_steps}})
    t0 = time.perf_counter()
    cached = _PACKINGS.get((phi, spec.box.L_um))  # both kinds of one phi share the packing (same phi, box, seed)
    full = compose(spec, packing=cached[0] if cached else None)
    compose_s = time.perf_counter() - t0 + (cached[1] if cached else 0.0)
    _PACKINGS[(phi, spec.box.L_um)] = (full.packing, compose_s)
    n_steps_full = int(full.derived["n_steps"])
    short = spec.with_overrides({"run": {"n_steps": steps, "duration_tau": None},
                                 "output": {"restart_every": 10 * steps, "trajectory_every": steps,
                                            "series_every": 10, "thermo_every": max(1, steps // 5)}})
    scene_dir = root / f"{kind}_{phi:g}"
    compose(short, packing=full.packing).write(scene_dir)
    resolved = SceneRecord.read(scene_dir / "scene.json")
    t1 = time.perf_counter()
    record = run_scene(scene_dir, np=ranks)
    wall_s = time.perf_counter() - t1
    if not record.healthy:
        raise SystemExit(f"{kind} phi {phi} on {ranks} ranks: {record.cause}: {record.message}")
    timing = record.timing
    ms = 1e3 * timing["loop_s"] / timing["steps"]
    volume_factor = (preset_box_um / spec.box.L_um) ** 3  # particles and cells scale with the box volume
    return {"kind": kind, "phi": phi, "ranks": ranks, "box_um": spec.box.L_um, "preset_box_um": preset_box_um,
            "core_h_per_scene_extrapolated": ms * 1e-3 * ranks * volume_factor * n_steps_full / 3600.0,
            "cells": int(resolved.derived["n_cells"]),
            "particles": int(resolved.derived["n_membrane_atoms"] + resolved.derived["n_fluid_atoms"]),
            "n_steps_preset": n_steps_full, "dt_us": resolved.derived["dt_us"], "ms_per_step": ms,
            "compose_s": compose_s, "fixed_s": max(wall_s - timing["loop_s"], 0.0),
            "timing_percent": {k: v for k, v in timing.items() if k[:1].isupper()},
            "load_average_1min": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="study")
    ap.add_argument("--phis", type=float, nargs="+", default=[0.15, 0.40])
    ap.add_argument("--kinds", nargs="+", default=["equilibrium", "sedimentation"])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--ranks", type=int, default=None,
                    help="MPI ranks of the measured runs (default: the preset's mpi.ranks_per_run); the paper "
                         "preset's 32 are then extrapolated as perfect scaling of core-seconds")
    ap.add_argument("--out", default=None, help="keep the scenes here (default: a temporary folder)")
    ap.add_argument("--box-um", type=float, default=None,
                    help="measure in this box instead of the preset's, and extrapolate the core-hours per scene to "
                         "the preset's box by its volume (cost proportional to the particles, perfect MPI scaling)")
    ap.add_argument("--pack-steps", type=int, default=None,
                    help="override the packing's compression steps (the per-step cost does not depend on them)")
    ap.add_argument("--from-jsonl", default=None, help="summarise these measured lines instead of measuring")
    ap.add_argument("--side-by-side-slowdown", type=float, default=SIDE_BY_SIDE_SLOWDOWN,
                    help="factor on every run's wall time when runs share the machine (measured 1.15-1.25)")
    args = ap.parse_args()
    cfg = load_config(overrides={"preset": args.preset})
    ranks = int(args.ranks or cfg["mpi"]["ranks_per_run"])
    lanes = max(1, args.cores // ranks)
    measured: dict[str, list[dict]] = {}
    if args.from_jsonl:
        for line in Path(args.from_jsonl).read_text().splitlines():
            row = json.loads(line)
            if not row.get("summary"):
                measured.setdefault(row["kind"], []).append(row)
        args.kinds = list(measured)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.out or tmp)
        for kind in [] if args.from_jsonl else args.kinds:
            for phi in args.phis:
                line = measure(cfg, kind, phi, args.steps, ranks, root, box_um=args.box_um,
                               pack_steps=args.pack_steps)
                print(json.dumps(line), flush=True)
                measured.setdefault(kind, []).append(line)
    if set(args.kinds) != set(cfg["sweep"]["kinds"]):
        return
    if args.box_um is not None:  # measured in a smaller box: the sweep's core-hours, extrapolated by volume
        core_h = 0.0
        for point in sweep_points(cfg):
            rows = sorted(measured[point["kind"]], key=lambda r: r["phi"])
            core_h += float(np.interp(point["phi"], [r["phi"] for r in rows],
                                      [r["core_h_per_scene_extrapolated"] for r in rows]))
        print(json.dumps({"summary": True, "preset": args.preset, "scenes": len(sweep_points(cfg)),
                          "measured_box_um": args.box_um, "sweep_core_h_extrapolated": core_h,
                          "core_h_per_scene_mean": core_h / len(sweep_points(cfg)),
                          "load_average_1min": os.getloadavg()[0]}), flush=True)
        return
    from_eq = bool(cfg["protocol"]["sedimentation_from_equilibrium"]) and "equilibrium" in cfg["sweep"]["kinds"]
    total_s, per_scene = 0.0, []
    for point in sweep_points(cfg):
        rows = sorted(measured[point["kind"]], key=lambda r: r["phi"])
        phis = [r["phi"] for r in rows]
        ms = float(np.interp(point["phi"], phis, [r["ms_per_step"] for r in rows]))
        packs = not (point["kind"] == "sedimentation" and from_eq)  # else it starts from the equilibrium frame
        fixed = float(np.interp(point["phi"], phis, [r["fixed_s"] + packs * r["compose_s"] for r in rows]))
        n_steps = float(np.interp(point["phi"], phis, [r["n_steps_preset"] for r in rows]))
        wall = fixed + n_steps * ms * 1e-3
        per_scene.append(wall)
        total_s += wall
    print(json.dumps({"summary": True, "preset": args.preset, "scenes": len(per_scene), "ranks_per_run": ranks,
                      "cores": args.cores, "predicted_wall_h": total_s / lanes / 3600.0,
                      "predicted_wall_h_side_by_side": total_s / lanes / 3600.0
                      * (args.side_by_side_slowdown if lanes > 1 else 1.0),
                      "core_h_per_scene_mean": float(np.mean(per_scene)) * ranks / 3600.0,
                      "slowest_scene_h": max(per_scene) / 3600.0,
                      "load_average_1min": os.getloadavg()[0]}), flush=True)


if __name__ == "__main__":
    main()
