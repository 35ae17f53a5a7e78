"""Speed as physics per cost: core-seconds per cell per tau_membrane of simulated physical time.

A step's cost alone says little: the time mapping (``fluid.time_mapping_S``) makes each step cover S times more
physical time, and a bigger box holds more cells. The figure that decides what a study costs is

    core-s per cell per tau_membrane = (loop wall s / steps) x ranks x (tau_membrane / dt_physical) / cells

with dt_physical = S dt and tau_membrane = eta D0 / mu0 (``derived.time_scales`` of the scene; docs/scenes.md
section 7). Cases: the demo preset's sedimentation scene at phi 0.45 (20 um box) and a study-sized one (the study
preset's box, 34 um; phi 0.30, the demo's fluid and time mapping; ``study30_phi0.30``: the same in the 30 um box
the study had before), each on 1 and 2 MPI ranks with the preset's coupling
(``--coupling`` overrides it). Each case is rendered once (packing and minimisation excluded from the cost) and
run for ``--steps`` steps; the cost is LAMMPS's loop time. Printed, one JSON line per case: the figure above, ms
per step, dt, S, cells, particles, the LAMMPS timing breakdown in % (Pair, Bond, Neigh, Comm, Modify incl. the
plugin fixes and bounce-back, Output, Other), the 2-rank speed-up (on the 2-rank line), and the load average (the
machine may be shared: the figures are then upper bounds). With ``--repeats N`` each case runs N rounds of (1 rank,
2 ranks) back to back; the figures are medians over the rounds, the speed-up the median of the per-round ratios,
and the rounds are printed too.

    .venv/bin/python benchmarks/physics_per_cost.py [--steps 300] [--repeats 1] [--cases demo_phi0.45,study_phi0.30]
                                                [--cases study30_phi0.30]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
from pathlib import Path

from rbcsed.pipeline.config import load_config
from rbcsed.pipeline.scene.compose import SceneRecord, compose
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import from_workflow_config

CASES = {
    "demo_phi0.45": {"phi": 0.45, "box": None},
    "study_phi0.30": {"phi": 0.30, "box": "study"},
    "study30_phi0.30": {"phi": 0.30, "box": 30.0},
}
"""Case name -> hematocrit and box edge (um; None: the demo preset's box; "study": the study preset's box, 34 um;
``study30_phi0.30`` is the 30 um box the study preset had before, kept for comparison)."""


def study_box_um() -> float:
    """The study preset's box edge (config/config.yaml, presets.study.scene.box.L_um)."""
    return float(load_config(overrides={"preset": "study"})["scene"]["box"]["L_um"])


def case_spec(phi: float, box_um: float | str | None, steps: int, coupling: str | None):
    cfg = load_config(overrides={"preset": "demo"})
    spec = from_workflow_config(cfg["scene"], kind="sedimentation", phi=phi, epsilon_kBT=2.5, seed=1)
    over: dict = {"run": {"n_steps": steps, "duration_tau": None},
                  "output": {"restart_every": 10 * steps, "trajectory_every": steps, "series_every": 10,
                             "thermo_every": 100}}
    if box_um == "study":
        box_um = study_box_um()
    if box_um is not None:
        over["box"] = {"L_um": box_um, "phi": phi}
    if coupling is not None:
        over["fluid"] = {"coupling": coupling}
    return spec.with_overrides(over)


def measure(name: str, phi: float, box_um: float | str | None, steps: int, coupling: str | None, root: Path,
            repeats: int = 1) -> list:
    spec = case_spec(phi, box_um, steps, coupling)
    scene_dir = root / name
    scene = compose(spec)
    scene.write(scene_dir)
    resolved = SceneRecord.read(scene_dir / "scene.json")
    ts = resolved.derived["time_scales"]
    n_cells = int(resolved.derived["n_cells"])
    # rounds of (1 rank, 2 ranks) back to back: this VM's speed drifts by 10-30 % within minutes (docs/scenes.md
    # section 6), so the figures are medians over rounds and the speed-up is the median of the per-round ratios
    rounds = {1: [], 2: []}
    timings = {}
    for _ in range(repeats):
        for np_ in (1, 2):
            record = run_scene(scene_dir, np=np_)
            if not record.healthy:
                raise SystemExit(f"{name} on {np_} ranks: {record.cause}: {record.message}")
            timing = record.timing
            rounds[np_].append(1e3 * timing["loop_s"] / timing["steps"])
            timings[np_] = timing
    ratios = [a / b for a, b in zip(rounds[1], rounds[2])]
    lines = []
    for np_ in (1, 2):
        ms = statistics.median(rounds[np_])
        timing = timings[np_]
        steps_per_tau = ts["tau_membrane_us"] / ts["dt_physical_us"]
        line = {
            "case": name, "ranks": np_, "coupling": spec.fluid.coupling, "phi": phi, "box_um": spec.box.L_um,
            "cells": n_cells, "ms_per_step": ms, "ms_per_step_rounds": [round(x, 2) for x in rounds[np_]],
            "dt_us": ts["dt_simulated_us"], "time_mapping_S": ts["time_mapping_S"],
            "tau_membrane_us": ts["tau_membrane_us"], "steps_per_tau_membrane": steps_per_tau,
            "particles": resolved.derived["n_membrane_atoms"] + resolved.derived["n_fluid_atoms"],
            "core_s_per_cell_per_tau_membrane": ms * 1e-3 * np_ * steps_per_tau / n_cells,
            "wall_s_per_tau_membrane": ms * 1e-3 * steps_per_tau,
            "timing_percent": {k: v for k, v in timing.items() if k[:1].isupper()},
            "steps": timing["steps"], "load_average_1min": os.getloadavg()[0],
        }
        if np_ == 2:
            line["speedup_2_ranks"] = statistics.median(ratios)
            line["speedup_2_ranks_rounds"] = [round(r, 3) for r in ratios]
        lines.append(line)
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=1, help="rounds of (1 rank, 2 ranks); the figures are medians")
    ap.add_argument("--cases", default="demo_phi0.45,study_phi0.30")
    ap.add_argument("--coupling", choices=["skin", "bounceback"], default=None)
    ap.add_argument("--out", default=None, help="keep the scenes here (default: a temporary folder)")
    args = ap.parse_args()
    names = args.cases.split(",")
    for n in names:
        if n not in CASES:
            raise SystemExit(f"--cases: unknown case {n!r}; allowed: {', '.join(CASES)}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.out or tmp)
        for n in names:
            for line in measure(n, CASES[n]["phi"], CASES[n]["box"], args.steps, args.coupling, root,
                                repeats=args.repeats):
                print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
