"""Step cost of an RBC suspension scene against a fluid-only box, and its MPI speed-up.

Bars: (1) a scene's step costs <= 1.3x the step of a fluid-only box with the same number of particles and the same
fluid kind; (2) ``mpirun -np 2`` runs the scene >= 1.7x faster than 1 rank.

Scene: sedimentation, box ~20 um, phi 0.3, 162-vertex cells, Morris fluid (``--fluid sdpd`` for the thermal one),
spacing 1 um, attraction 2.5 kBT, at its guarded timestep, with all of its outputs. Fluid-only box: the same fluid
block (``lammps_inputs/blocks/fluid.lmp.j2``) on a simple cubic lattice holding as many particles as the scene
holds atoms (fluid + membrane vertices), same timestep, thermo every 100 steps. Cost per step = LAMMPS loop time /
steps (set-up excluded); ``--repeats`` rounds of (scene on 1 rank, fluid-only box, scene on 2 ranks) run back to back,
and the ratios are the medians of the per-round ratios (the shared virtual machine's speed drifts between rounds).
``--coupling skin|bounceback`` picks the scene's fluid-membrane coupling (``fluid.coupling``; default skin).

Each round also runs the fluid-only box on 2 ranks and two 1-rank copies of the scene at once: the speed-up of
pure SPH on this host, and the host's "ceiling" (2 x the copy-alone over the copies-together time; 2.0 on two
free cores; two busy vCPUs of this virtual machine slow each other).

Prints one JSON line: ms per step of each run (wall, and CPU for the 1-rank runs: wall x LAMMPS's "% CPU use",
which other jobs on a shared machine do not inflate), the ratios per particle, the speed-up, the scene's timing
breakdown (%), the load average, and whether each bar is met (the ratio bar on the CPU ratio, the speed-up bar on
wall times: it is only meaningful on an otherwise idle machine).

``--coupling compare`` instead runs the demo preset's sedimentation scene (config/config.yaml,
``--phi``, default 0.45) with the skin coupling (today's) and with bounce-back, one packing for both, 1 rank,
interleaved skin / bounce-back / skin / ... for ``--repeats`` rounds (the load of a shared machine drifts: each
round's ratio compares runs made side by side). Bar: the bounce-back step <= 1.25 x the skin step, with a time step
no smaller. Prints one JSON line: per run the ms per step and its LAMMPS breakdown in ms per step (Pair, Bond, Neigh,
Comm, Modify: the bounce-back fix is in Modify), the time step of each coupling, the per-round ratios (wall, and
CPU: wall x LAMMPS's "% CPU use") and their median, the ratio of the best (least disturbed) run of each, the load
average after each run, and whether the bar is met (on the median wall ratio). ``--fix-off`` adds to each
round a run of the bounce-back scene with its fix removed (it then leaks; only its Modify time matters): the fix's
own cost is the difference of the Modify times.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from rbcsed.lammps.render import render
from rbcsed.lammps.run import run_lammps
from rbcsed.pipeline.scene.compose import compose
from rbcsed.pipeline.scene.spec import SceneSpec

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpi_scaling import concurrent_pair  # noqa: E402

BAR_RATIO = 1.3
BAR_SPEEDUP = 1.7
BAR_COUPLING_RATIO = 1.25
"""Bar: the bounce-back step over the skin step on the demo scene at phi 0.45."""


def scene_spec(fluid: str, L_um: float, phi: float, nv: int, coupling: str = "skin") -> SceneSpec:
    return SceneSpec.from_json({
        "kind": "sedimentation", "seed": 1,
        "box": {"L_um": L_um, "phi": phi}, "cells": {"vertices_per_cell": nv},
        "fluid": {"kind": fluid, "spacing_um": 1.0, "coupling": coupling},
        "gravity": {"enabled": True, "amplification": 1000.0},
        "run": {"n_steps": 100000, "pack_steps": 3000},
        "output": {"thermo_every": 100, "trajectory_every": 500, "series_every": 10, "restart_every": 100000},
    })


FLUID_ONLY = """# fluid-only reference box for benchmarks/scene_speed.py
units           micro
atom_style      sph
boundary        p p p
lattice         sc {spacing}
region          box block 0 {n} 0 {n} 0 {m}
create_box      1 box
create_atoms    1 box
{fluid_block}
neighbor        0.3 bin
neigh_modify    every 1 delay 0 check yes
timestep        {dt}
thermo          100
run             {steps}
"""


def ms_per_step(timing: dict) -> float:
    return 1e3 * timing["loop_s"] / timing["steps"]


def cpu_ms_per_step(timing: dict) -> float:
    """CPU time per step of a 1-rank run (wall x LAMMPS's "% CPU use"): robust to other jobs on a shared machine."""
    return ms_per_step(timing) * timing["cpu_fraction"]


def timing_of(result) -> dict:
    """LAMMPS timing of a run plus the CPU fraction of its loop (the last "% CPU use" line of the log)."""
    import re

    t = dict(result.timing)
    cpu = re.findall(r"([0-9.]+)% CPU use with", result.log_text())
    t["cpu_fraction"] = float(cpu[-1]) / 100.0 if cpu else float("nan")
    return t


SECTIONS = ("Pair", "Bond", "Neigh", "Comm", "Modify", "Output", "Other")


def demo_sedimentation_spec(phi: float, coupling: str, seed: int = 1) -> SceneSpec:
    """The demo preset's sedimentation scene (config/config.yaml) at ``phi`` with the given coupling."""
    from rbcsed.pipeline.config import load_config
    from rbcsed.pipeline.scene.spec import from_workflow_config

    cfg = load_config(check_scenes=False)
    spec = from_workflow_config(cfg["scene"], kind="sedimentation", phi=phi, epsilon_kBT=2.5, seed=seed)
    return spec.with_overrides({"fluid": {"coupling": coupling}})


def run_record(result) -> dict:
    """ms per step, its LAMMPS breakdown in ms per step, the CPU fraction and the load average after the run."""
    t = timing_of(result)
    ms = ms_per_step(t)
    rec = {"ms_per_step": ms, "cpu_fraction": t["cpu_fraction"], "load_average_1min": os.getloadavg()[0]}
    rec.update({f"{k.lower()}_ms": ms * t.get(k, 0.0) / 100.0 for k in SECTIONS})
    return rec


def compare_couplings(args) -> dict:
    """Skin against bounce-back on the demo scene, interleaved, 1 rank."""
    with tempfile.TemporaryDirectory(prefix="rbcsed-coupling-speed-") as tmp:
        tmp = Path(tmp)
        skin = compose(demo_sedimentation_spec(args.phi, "skin"))
        bb = compose(demo_sedimentation_spec(args.phi, "bounceback"), packing=skin.packing)
        dirs = {}
        for name, scene in (("skin", skin), ("bounceback", bb)):
            scene.write(tmp / name)
            (tmp / name / "run").mkdir()
            dirs[name] = tmp / name
        if args.fix_off:
            bb.write(tmp / "fix_off")
            (tmp / "fix_off" / "run").mkdir()
            text = (tmp / "fix_off" / "in.scene").read_text()
            line = next(ln for ln in text.splitlines() if "rbc/bounceback" in ln and ln.startswith("fix"))
            (tmp / "fix_off" / "in.scene").write_text(text.replace(line, "# (benchmark: fix removed) " + line))
            dirs["fix_off"] = tmp / "fix_off"

        def run(name):
            return run_record(run_lammps(dirs[name] / "in.scene", dirs[name], np=1, timeout_s=1800,
                                         variables={"seg": 0, "n_steps": args.steps}))

        rounds = []
        for _ in range(args.repeats):
            r = {"skin": run("skin"), "bounceback": run("bounceback")}
            if args.fix_off:
                r["fix_off"] = run("fix_off")
            rounds.append(r)
    ratios = [r["bounceback"]["ms_per_step"] / r["skin"]["ms_per_step"] for r in rounds]
    ratio = float(np.median(ratios))
    cpu = [(r["bounceback"]["ms_per_step"] * r["bounceback"]["cpu_fraction"])
           / (r["skin"]["ms_per_step"] * r["skin"]["cpu_fraction"]) for r in rounds]
    best = {k: min(r[k]["ms_per_step"] for r in rounds) for k in rounds[0]}
    dt_skin, dt_bb = skin.derived["dt_us"], bb.derived["dt_us"]
    out = {
        "benchmark": "scene_speed_coupling",
        "scene": f"demo preset sedimentation, phi {args.phi}",
        "n_cells": skin.derived["n_cells"],
        "atoms": {"skin": skin.data.n_atoms, "bounceback": bb.data.n_atoms},
        "fluid_atoms": {"skin": skin.derived["n_fluid_atoms"], "bounceback": bb.derived["n_fluid_atoms"]},
        "dt_us": {"skin": dt_skin, "bounceback": dt_bb},
        "dt_limited_by": {"skin": skin.derived.get("dt_limited_by"), "bounceback": bb.derived.get("dt_limited_by")},
        "steps": args.steps,
        "ranks": 1,
        "rounds": rounds,
        "per_round_ratio": [round(x, 3) for x in ratios],
        "median_ratio": ratio,
        "per_round_ratio_cpu": [round(x, 3) for x in cpu],
        "best_of_ms_per_step": best,
        "best_of_ratio": best["bounceback"] / best["skin"],
        "bar_ratio": BAR_COUPLING_RATIO,
        "ratio_ok": ratio <= BAR_COUPLING_RATIO,
        "timestep_ok": dt_bb >= dt_skin,
    }
    if args.fix_off:
        fix_ms = [r["bounceback"]["modify_ms"] - r["fix_off"]["modify_ms"] for r in rounds]
        out["bounceback_fix_ms_per_step"] = [round(x, 3) for x in fix_ms]
        out["bounceback_fix_ms_per_step_best_of"] = (min(r["bounceback"]["modify_ms"] for r in rounds)
                                                     - min(r["fix_off"]["modify_ms"] for r in rounds))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fluid", default="morris", choices=["morris", "sdpd"])
    ap.add_argument("--coupling", default="skin", choices=["skin", "bounceback", "compare"])
    ap.add_argument("--L-um", type=float, default=20.0)
    ap.add_argument("--phi", type=float, default=None, help="default 0.3 (0.45 with --coupling compare)")
    ap.add_argument("--nv", type=int, default=162)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fix-off", action="store_true", help="with --coupling compare: also the scene without the fix")
    args = ap.parse_args(argv)
    if args.coupling == "compare":
        args.phi = 0.45 if args.phi is None else args.phi
        print(json.dumps(compare_couplings(args)))
        return 0
    args.phi = 0.3 if args.phi is None else args.phi

    with tempfile.TemporaryDirectory(prefix="rbcsed-scene-speed-") as tmp:
        tmp = Path(tmp)
        scene = compose(scene_spec(args.fluid, args.L_um, args.phi, args.nv, args.coupling))
        scene.write(tmp / "scene")
        (tmp / "scene" / "run").mkdir()
        n_atoms = scene.data.n_atoms
        dt = scene.derived["dt_us"]

        def run_scene(np_):
            return timing_of(run_lammps(tmp / "scene" / "in.scene", tmp / "scene", np=np_, timeout_s=1800,
                                        variables={"seg": 0, "n_steps": args.steps}))

        n_side = int(n_atoms ** (1.0 / 3.0))
        m_side = max(1, round(n_atoms / n_side**2))  # n x n x m sites: as many particles as the scene holds
        fluid_params = dict(scene.params["fluid"])
        fluid_block = render("blocks/fluid.lmp.j2", fluid=fluid_params, fluid_group="all", fluid_types="1",
                             pair_hybrid=False)
        (tmp / "fluid").mkdir()
        inp = tmp / "fluid" / "in.fluid"
        inp.write_text(FLUID_ONLY.format(spacing=1.0, n=n_side, m=m_side, fluid_block=fluid_block, dt=dt,
                                         steps=args.steps))
        # interleaved repeats (scene 1 rank, fluid-only 1 rank, scene 2 ranks): the speed of this shared virtual
        # machine drifts by +-10-30 % over minutes, so each repeat's ratios compare runs made side by side in time
        rounds, fluid_2, pairs = [], [], []
        for _ in range(args.repeats):
            s1 = run_scene(1)
            f1 = timing_of(run_lammps(inp, tmp / "fluid", np=1, timeout_s=1800))
            s2 = run_scene(2)
            rounds.append((s1, f1, s2))
            # references for the speed-up: the fluid-only box on 2 ranks, and two 1-rank copies of the scene at once
            # (what the two vCPUs deliver without any MPI: the host's "ceiling", benchmarks/mpi_scaling.py)
            f2 = timing_of(run_lammps(inp, tmp / "fluid", np=2, timeout_s=1800))
            fluid_2.append(ms_per_step(f1) / ms_per_step(f2))
            pairs.append(2.0 * ms_per_step(s1) / concurrent_pair(tmp / "scene" / "in.scene",
                                                                  {"seg": 0, "n_steps": args.steps}))

    n_fluid_only = n_side**2 * m_side
    # cost per particle-step, so that the small difference in particle counts does not bias the ratio
    ratios = [(ms_per_step(s1) / n_atoms) / (ms_per_step(f1) / n_fluid_only) for s1, f1, _ in rounds]
    ratios_cpu = [(cpu_ms_per_step(s1) / n_atoms) / (cpu_ms_per_step(f1) / n_fluid_only) for s1, f1, _ in rounds]
    speedups = [ms_per_step(s1) / ms_per_step(s2) for s1, _, s2 in rounds]
    ratio, ratio_cpu, speedup = (float(np.median(x)) for x in (ratios, ratios_cpu, speedups))
    scene_1 = min((r[0] for r in rounds), key=ms_per_step)
    fluid_1 = min((r[1] for r in rounds), key=ms_per_step)
    scene_2 = min((r[2] for r in rounds), key=ms_per_step)
    out = {
        "benchmark": "scene_speed",
        "fluid": args.fluid,
        "coupling": args.coupling,
        "n_cells": scene.derived["n_cells"],
        "vertices_per_cell": args.nv,
        "scene_atoms": n_atoms,
        "fluid_only_atoms": n_side**2 * m_side,
        "scene_fluid_atoms": scene.derived["n_fluid_atoms"],
        "dt_us": dt,
        "steps": args.steps,
        "scene_ms_per_step_np1": ms_per_step(scene_1),
        "scene_ms_per_step_np2": ms_per_step(scene_2),
        "fluid_only_ms_per_step_np1": ms_per_step(fluid_1),
        "scene_over_fluid_only_per_particle": ratio,
        "scene_over_fluid_only_per_particle_cpu": ratio_cpu,
        "per_repeat_ratio_cpu": [round(x, 3) for x in ratios_cpu],
        "per_repeat_speedup": [round(x, 3) for x in speedups],
        "fluid_only_speedup_np2": float(np.median(fluid_2)),
        "per_repeat_fluid_only_speedup": [round(x, 3) for x in fluid_2],
        "ceiling_speedup_two_copies": float(np.median(pairs)),
        "per_repeat_ceiling": [round(x, 3) for x in pairs],
        "best_of_ratio_cpu": (cpu_ms_per_step(scene_1) / n_atoms) / (cpu_ms_per_step(fluid_1) / n_fluid_only),
        "best_of_speedup": ms_per_step(scene_1) / ms_per_step(scene_2),
        "scene_cpu_ms_per_step_np1": cpu_ms_per_step(scene_1),
        "fluid_only_cpu_ms_per_step_np1": cpu_ms_per_step(fluid_1),
        "load_average_1min": os.getloadavg()[0],
        "mpi_speedup_np2": speedup,
        "scene_timing_percent_np1": {k: v for k, v in scene_1.items()
                                     if k not in ("loop_s", "procs", "steps", "cpu_fraction")},
        "bar_ratio": BAR_RATIO,
        "bar_speedup": BAR_SPEEDUP,
        "ratio_ok": ratio_cpu <= BAR_RATIO,
        "speedup_ok": speedup >= BAR_SPEEDUP,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
