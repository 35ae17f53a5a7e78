"""2-rank strong-scaling speed-up of a scene's LAMMPS run, what limits it, and its cost per scene.

    .venv/bin/python benchmarks/mpi_scaling.py [--preset demo] [--kind sedimentation] [--phi 0.45]
        [--L-um L] [--pack-steps N] [--steps 1500] [--repeats 3] [--scene-dir DIR] [--fluid-box]

System: by default the demo scene of ``config/config.yaml`` (preset demo: 20 um box, 162-vertex cells, Morris
plasma for sedimentation, implicit solvent for equilibrium), rendered by ``rbcsed scene render`` exactly as the
workflow renders it; ``--preset paper --L-um 25 --pack-steps 5000`` renders a paper-resolution scene (500-vertex
cells, SDPD plasma) in a box small enough for this machine; ``--scene-dir`` times an already rendered scene;
``--fluid-box`` the Morris fluid box of tests/slurm/fluid_box.lmp. The timed runs resume the scene's own ``in.scene``
from a restart written after its start (energy minimisation + 10 steps: a one-off cost, not a step cost) and run
``--steps`` steps; cost per step = LAMMPS loop time
/ steps, best of ``--repeats`` runs, 1-rank and 2-rank runs interleaved.

What the host allows: a 2-rank run cannot be faster than two independent 1-rank runs side by side. The benchmark
also runs two 1-rank copies at once and reports their throughput relative to one copy alone (the "ceiling": 2.0 on
two independent cores; on this KVM guest two busy vCPUs slow each other). ``efficiency_vs_ceiling`` = speed-up /
ceiling is the part MPI itself loses (communication, load imbalance, reductions).

Cost at paper scale: core-seconds per atom-step (1 rank) x the atoms of a paper scene (this scene's atoms scaled by
(L_paper / L)^3 at the same phi and resolution) x its run length (the rendered scene's ``derived.n_steps``, i.e. the
preset's) -> core-hours per scene, and per sweep (the preset's sweep size). An extrapolation from a measured step,
stated as such.

Prints ONE JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rbcsed.lammps.env import lammps_environment, lmp_binary
from rbcsed.lammps.run import parse_timing, run_lammps
from rbcsed.pipeline.config import load_config, sweep_points
from rbcsed.pipeline.scene.compose import SceneRecord, compose
from rbcsed.pipeline.scene.spec import from_workflow_config

REPO = Path(__file__).resolve().parents[1]
FLUID_BOX = REPO / "tests" / "slurm" / "fluid_box.lmp"
SPEEDUP_BAR = 1.7


def ghost_ratio(log_text: str) -> float | None:
    """Nghost / Nlocal per rank (averages), from the per-rank statistics LAMMPS prints after a run."""
    nlocal = re.findall(r"Nlocal:\s+([0-9.eE+-]+) ave", log_text)
    nghost = re.findall(r"Nghost:\s+([0-9.eE+-]+) ave", log_text)
    if not nlocal or not nghost:
        return None
    return float(nghost[-1]) / float(nlocal[-1])


def render_scene(preset: str, kind: str, phi: float, L_um: float | None, pack_steps: int | None, out: Path) -> dict:
    """Render the preset's scene for (kind, phi) the way the workflow does (scene section + sweep point)."""
    cfg = load_config(REPO / "config" / "config.yaml", overrides={"preset": preset})
    scene = cfg["scene"]
    if L_um is not None:
        scene["box"]["L_um"] = L_um
    if pack_steps is not None:
        scene["run"]["pack_steps"] = pack_steps
    spec = from_workflow_config(scene, kind=kind, phi=phi, epsilon_kBT=cfg["sweep"]["epsilon_kBT"][0],
                                seed=cfg["sweep"]["seeds"][0])
    t0 = time.perf_counter()
    compose(spec).write(out)
    return {"render_s": round(time.perf_counter() - t0, 1), **scene_info(out, preset)}


def scene_info(scene_dir: Path, preset: str) -> dict:
    """What the cost extrapolation needs: the rendered scene's size, and the preset's run length and sweep."""
    derived = SceneRecord.read(scene_dir / "scene.json").derived
    cfg = load_config(REPO / "config" / "config.yaml", overrides={"preset": preset})
    return {"n_cells": derived["n_cells"], "n_fluid": derived["n_fluid_atoms"], "dt_us": derived["dt_us"],
            "dt_limited_by": derived["dt_limited_by"], "L_um": derived["box_edge_um"],
            "n_steps_preset": derived["n_steps"],
            "sweep_runs": len(sweep_points(cfg))}


def prepared_restart(scene_dir: Path, np_: int = 2) -> Path:
    """Run the scene's own start (read_data, energy minimisation, 10 steps) once and write a restart file; the
    timed runs resume from it, so that the one-off minimisation is not counted as step cost."""
    text = (scene_dir / "in.scene").read_text() + "\nwrite_restart bench.restart\n"
    prep = scene_dir / "in.prep"
    prep.write_text(text)
    (scene_dir / "run").mkdir(exist_ok=True)
    run_lammps(prep, scene_dir, np=np_, variables={"seg": "prep", "n_steps": 10}, timeout_s=7200,
               log_name="log.prep")
    return scene_dir / "bench.restart"


def scratch_copy(input_file: Path, prefix: str) -> Path:
    """A fresh working directory that sees the input's files (data, local areas) under their relative names."""
    work = Path(tempfile.mkdtemp(prefix=prefix))
    for f in input_file.parent.iterdir():
        if f.is_file():
            (work / f.name).symlink_to(f)
    (work / "run").mkdir()
    return work


def one_run(input_file: Path, np_: int, variables: dict) -> dict:
    work = scratch_copy(input_file, f"mpi_scaling_np{np_}_")
    try:
        result = run_lammps(input_file, work, np=np_, variables=variables, timeout_s=3600)
        text = result.log_text()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    t = result.timing
    atoms = re.findall(r"for \d+ steps with (\d+) atoms", text)
    return {"ms_per_step": 1e3 * t["loop_s"] / t["steps"],
            "timing_percent": {k: t[k] for k in ("Pair", "Bond", "Neigh", "Comm", "Modify", "Output", "Other")
                               if k in t},
            "ghost_per_owned": ghost_ratio(text), "atoms": int(atoms[-1]) if atoms else None}


def concurrent_pair(input_file: Path, variables: dict) -> float:
    """ms per step of two 1-rank copies started together (mean of the two)."""
    procs, dirs = [], []
    for _ in range(2):
        d = scratch_copy(input_file, "mpi_scaling_pair_")
        cmd = [str(lmp_binary()), "-in", str(input_file), "-log", "log.lammps", "-nocite", "-screen", "none"]
        for k, v in variables.items():
            cmd += ["-var", str(k), str(v)]
        procs.append(subprocess.Popen(cmd, cwd=d, env=lammps_environment(), stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        dirs.append(d)
    for p in procs:
        p.wait()
    ms = []
    for d in dirs:
        t = parse_timing((d / "log.lammps").read_text())
        ms.append(1e3 * t["loop_s"] / t["steps"])
        shutil.rmtree(d, ignore_errors=True)
    return sum(ms) / 2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="demo")
    parser.add_argument("--kind", default="sedimentation", choices=["equilibrium", "sedimentation"])
    parser.add_argument("--phi", type=float, default=0.45)
    parser.add_argument("--L-um", type=float, default=None, help="box edge (default: the preset's)")
    parser.add_argument("--pack-steps", type=int, default=None)
    parser.add_argument("--scene-dir", type=Path, default=None,
                        help="an already rendered scene (rendered from --preset: its run length and sweep are used)")
    parser.add_argument("--fluid-box", action="store_true", help="time tests/slurm/fluid_box.lmp instead")
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-ceiling", action="store_true", help="skip the two-copies throughput run")
    args = parser.parse_args(argv)

    info: dict = {}
    with tempfile.TemporaryDirectory(prefix="rbcsed-mpi-scaling-") as tmp:
        tmp = Path(tmp)
        if args.fluid_box:
            input_file, variables = FLUID_BOX, {"L": args.L_um or 20.0, "steps": args.steps,
                                                "restart_every": 10**9}
            system = "morris_fluid_box"
        else:
            scene_dir = args.scene_dir
            if scene_dir is None:
                scene_dir = tmp / "scene"
                info = render_scene(args.preset, args.kind, args.phi, args.L_um, args.pack_steps, scene_dir)
            else:
                info = scene_info(scene_dir, args.preset)
            restart = prepared_restart(scene_dir)
            input_file = scene_dir / "in.scene"
            variables = {"seg": 0, "n_steps": args.steps, "resume": 1, "restart_file": str(restart)}
            system = f"{args.preset}:{args.kind}:phi{args.phi}" if args.scene_dir is None else str(scene_dir)
        rows: dict[int, dict] = {}
        pairs = []
        for _ in range(args.repeats):
            for np_ in (1, 2):
                row = one_run(input_file, np_, variables)
                if np_ not in rows or row["ms_per_step"] < rows[np_]["ms_per_step"]:
                    rows[np_] = row
            if not args.no_ceiling:
                pairs.append(concurrent_pair(input_file, variables))
    one, two = rows[1], rows[2]
    speedup = one["ms_per_step"] / two["ms_per_step"]
    out = {"benchmark": "mpi_scaling", "system": system, **info, "atoms": one["atoms"], "steps": args.steps,
           "repeats": args.repeats,
           "ms_per_step_np1": round(one["ms_per_step"], 3), "ms_per_step_np2": round(two["ms_per_step"], 3),
           "speedup_np2": round(speedup, 3), "bar": SPEEDUP_BAR, "meets_bar": speedup >= SPEEDUP_BAR}
    if pairs:
        ceiling = 2.0 * one["ms_per_step"] / min(pairs)
        out.update({"two_copies_ms_per_step": round(min(pairs), 3), "ceiling_speedup": round(ceiling, 3),
                    "efficiency_vs_ceiling": round(speedup / ceiling, 3)})
    core_s_per_atom_step = one["ms_per_step"] * 1e-3 / one["atoms"]
    out["core_us_per_atom_step_np1"] = round(core_s_per_atom_step * 1e6, 4)
    out["core_us_per_atom_step_np2"] = round(2 * two["ms_per_step"] * 1e-3 / one["atoms"] * 1e6, 4)
    if info and args.preset == "paper":
        paper_L = load_config(REPO / "config" / "config.yaml", overrides={"preset": "paper"})["scene"]["box"]["L_um"]
        atoms_paper = one["atoms"] * (paper_L / info["L_um"]) ** 3
        ch = core_s_per_atom_step * atoms_paper * info["n_steps_preset"] / 3600.0
        out.update({"paper_L_um": paper_L, "paper_atoms_estimate": round(atoms_paper),
                    "paper_core_hours_per_scene_np1_efficiency": round(ch, 1),
                    "paper_core_hours_per_scene_at_2rank_efficiency": round(ch * 2 / speedup, 1),
                    "paper_sweep_runs": info["sweep_runs"],
                    "paper_sweep_core_hours_np1_efficiency": round(ch * info["sweep_runs"]),
                    "note": "extrapolated from the measured step of a smaller box at the same phi and resolution"})
    out.update({"timing_percent_np1": one["timing_percent"], "timing_percent_np2": two["timing_percent"],
                "ghost_per_owned_np1": round(one["ghost_per_owned"], 3) if one["ghost_per_owned"] else None,
                "ghost_per_owned_np2": round(two["ghost_per_owned"], 3) if two["ghost_per_owned"] else None,
                "load_avg_1min": round(os.getloadavg()[0], 2), "cores": os.cpu_count()})
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
