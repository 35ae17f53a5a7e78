"""Step cost and timestep of one sedimentation scene with the bounce-back and the skin coupling.

The scene of ``--spec`` (a scene spec YAML, e.g. a workflow run's ``spec.yaml``) is rendered twice, with
``fluid.coupling`` bounceback and skin, for ``--steps`` steps, from the last frame of ``--start-from`` (a finished
scene folder, e.g. the demo's equilibrium scene, as the workflow does) or from a fresh packing. The two are run on 1
rank, alternately for ``--rounds`` rounds (to cancel the shared machine's drifting load), through ``rbcsed scene
run`` (health record, leakage check). Per run: wall and CPU ms per step (CPU = LAMMPS loop time x its "% CPU use" of
the run, which other jobs inflate less), the timing breakdown, the timestep and its limits, the fluid counts, the
leakage. Prints one JSON line per run and a last line with the medians and the ratio bounceback / skin of the CPU
time per step (per round and median; bar: <= 1.25 with a timestep no smaller than the skin's).

    .venv/bin/python benchmarks/coupling_cost.py --spec R/runs/kind~sedimentation/phi~0.45/.../spec.yaml \\
        --start-from R/runs/kind~equilibrium/phi~0.45/.../scene --steps 400 --rounds 4
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

COUPLINGS = ("skin", "bounceback")


def _render(spec_path: Path, start_from: Path | None, coupling: str, steps: int, out: Path) -> None:
    spec = yaml.safe_load(spec_path.read_text())
    spec.setdefault("fluid", {})["coupling"] = coupling
    spec.setdefault("run", {}).update(n_steps=steps, duration_tau=None)
    spec.setdefault("output", {}).update(thermo_every=100, trajectory_every=100, restart_every=100 * steps)
    path = out / f"{coupling}.yaml"
    path.write_text(yaml.safe_dump(spec))
    cmd = [sys.executable, "-m", "rbcsed.cli", "scene", "render", str(path), "--out", str(out / coupling)]
    if start_from is not None:
        cmd += ["--start-from", str(start_from)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)


def _run(scene: Path) -> dict:
    subprocess.run([sys.executable, "-m", "rbcsed.cli", "scene", "run", str(scene), "--json"], capture_output=True,
                   text=True)
    from rbcsed.pipeline.scene.compose import SceneRecord
    from rbcsed.pipeline.scene.health import HealthRecord

    h = HealthRecord.read(scene / "health.json")
    d = SceneRecord.read(scene / "scene.json").derived
    tm = dict(h.timing or {})
    cpu = re.findall(r"([0-9.]+)% CPU use", (scene / "run" / "log.0.lammps").read_text())
    wall = 1e3 * tm["loop_s"] / tm["steps"] if tm else float("nan")
    cpu_fraction = float(cpu[-1]) / 100.0 if cpu else float("nan")  # the last: the run, not the minimisation
    return {"status": h.status, "cause": h.cause, "leakage": h.leakage,
            "wall_ms_per_step": wall, "cpu_ms_per_step": wall * cpu_fraction, "cpu_fraction": cpu_fraction,
            "timing_pct": {k: tm.get(k) for k in ("Pair", "Bond", "Neigh", "Comm", "Modify", "Output", "Other")},
            "n_fluid": d["n_fluid_atoms"], "n_plasma": d["n_plasma"], "phi_mesh": d["phi_mesh"],
            "phi_hydrodynamic": d["phi_hydrodynamic"], "dt_us": d["dt_us"], "dt_limited_by": d["dt_limited_by"],
            "dt_limits_us": d["dt_limits_us"], "loadavg_1min": os.getloadavg()[0]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, required=True)
    ap.add_argument("--start-from", type=Path, default=None)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None, help="work folder (default: a temporary one)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rbcsed-coupling-cost-") as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        for c in COUPLINGS:
            _render(args.spec, args.start_from, c, args.steps, out)
        runs = {c: [] for c in COUPLINGS}
        for r in range(args.rounds):
            for c in COUPLINGS:
                row = _run(out / c)
                runs[c].append(row)
                print(json.dumps({"benchmark": "coupling_cost", "round": r, "coupling": c, **row}), flush=True)
        ratios = [b["cpu_ms_per_step"] / s["cpu_ms_per_step"] for s, b in zip(runs["skin"], runs["bounceback"])]
        summary = {
            "benchmark": "coupling_cost", "summary": True, "steps": args.steps, "rounds": args.rounds,
            "cpu_ms_per_step_median": {c: statistics.median(x["cpu_ms_per_step"] for x in runs[c]) for c in COUPLINGS},
            "cpu_ratio_per_round": ratios, "cpu_ratio_median": statistics.median(ratios),
            "dt_us": {c: runs[c][0]["dt_us"] for c in COUPLINGS},
            "all_healthy_no_leak": all(x["status"] == "ok" and x["leakage"]["outside_to_inside"] == 0
                                       and x["leakage"]["inside_to_outside"] == 0 for c in COUPLINGS for x in runs[c]),
        }
        summary["bar_met"] = bool(summary["cpu_ratio_median"] <= 1.25
                                  and summary["dt_us"]["bounceback"] >= summary["dt_us"]["skin"])
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
