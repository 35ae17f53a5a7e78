"""The Morris fluid's pair style in a scene: LAMMPS's sph/taitwater/morris against the plugin's rbc/morris, timed
in ONE LAMMPS process.

    .venv/bin/python benchmarks/fluid_pair_speed.py [--coupling bounceback|skin] [--phi 0.45] [--steps 150]
        [--rounds 6] [--np 1]

Scene: the demo preset's sedimentation scene (config/config.yaml) at ``--phi`` with the given coupling, as
``benchmarks/scene_speed.py --coupling compare`` renders it. Its ``in.scene`` runs without its start-up minimisation
(the timed steps do not need it) and, for ``--rounds`` rounds, re-issues the scene's pair block with each fluid pair
style in turn and runs ``--steps`` steps with it. Both styles compute the same forces (tests/test_plugin_morris.py),
so the run stays one trajectory; on a machine shared with other jobs, the load then changes between the two styles'
runs only over seconds, not over a whole benchmark. Cost per step = LAMMPS loop time / steps, and its Pair part.

Prints ONE JSON line: per style the median ms per step (total and Pair), the CPU fraction LAMMPS reports, the
per-round ratios plugin / mainline (total, Pair) and their medians, the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import sys
import tempfile
from pathlib import Path

from rbcsed.lammps.run import run_lammps
from rbcsed.pipeline.scene.compose import compose

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scene_speed import demo_sedimentation_spec  # noqa: E402

STYLES = {"mainline": "sph/taitwater/morris", "plugin": "rbc/morris"}
PAIR_LINE = re.compile(r"^(pair_style|pair_coeff|pair_modify)\b")


def alternating_input(scene_text: str, steps: int, rounds: int) -> tuple[str, dict]:
    """The scene's input with its pair block moved into one include file per style, run alternately."""
    block, out = [], []
    for ln in scene_text.splitlines():
        if ln.startswith('if "${resume} == 0" then "fix freeze_fluid'):
            out.append("# (benchmark: start-up minimisation removed)")
        elif PAIR_LINE.match(ln):
            if not block:
                out.append(f"include pair_{next(iter(STYLES))}.in")
            block.append(ln)
        elif ln.startswith("run ") and "n_steps" in ln:
            out += [f"variable round loop {rounds}", "label rounds"]
            for name in STYLES:
                out += [f"include pair_{name}.in", f"print 'BENCH {name}'", f"run {steps}"]
            out += ["next round", "jump SELF rounds"]
        elif not ln.startswith("write_dump"):
            out.append(ln)
    text = "\n".join(block) + "\n"
    files = {}
    for name, style in STYLES.items():
        current = next(s for s in STYLES.values() if s in text)
        files[f"pair_{name}.in"] = text.replace(current, style)
    return "\n".join(out) + "\n", files


def parse_runs(log: str, steps: int) -> dict:
    runs = {name: [] for name in STYLES}
    for part in re.split(r"^BENCH ", log, flags=re.M)[1:]:
        name = part.split()[0]
        loop = float(re.search(r"Loop time of (\S+) on", part).group(1))
        pair = float(re.search(r"^Pair\s*\|\s*(\S+)", part, re.M).group(1))
        cpu = float(re.search(r"([0-9.]+)% CPU use", part).group(1)) / 100.0
        runs[name].append({"ms_per_step": 1e3 * loop / steps, "pair_ms_per_step": 1e3 * pair / steps,
                           "cpu_fraction": cpu})
    return runs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coupling", default="bounceback", choices=["bounceback", "skin"])
    ap.add_argument("--phi", type=float, default=0.45)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--np", type=int, default=1)
    args = ap.parse_args(argv)
    scene = compose(demo_sedimentation_spec(args.phi, args.coupling))
    with tempfile.TemporaryDirectory(prefix="rbcsed-fluid-pair-speed-") as tmp:
        tmp = Path(tmp)
        scene.write(tmp)
        (tmp / "run").mkdir(exist_ok=True)
        text, files = alternating_input((tmp / "in.scene").read_text(), args.steps, args.rounds)
        (tmp / "in.bench").write_text(text)
        for name, body in files.items():
            (tmp / name).write_text(body)
        res = run_lammps(tmp / "in.bench", tmp, np=args.np, timeout_s=3600, variables={"seg": 0})
        runs = parse_runs(res.log_text(), args.steps)
    main_runs, plug_runs = runs["mainline"], runs["plugin"]
    ratio = [p["ms_per_step"] / m["ms_per_step"] for m, p in zip(main_runs, plug_runs)]
    ratio_pair = [p["pair_ms_per_step"] / m["pair_ms_per_step"] for m, p in zip(main_runs, plug_runs)]
    med = {name: {k: statistics.median(r[k] for r in rows) for k in rows[0]} for name, rows in runs.items()}
    print(json.dumps({
        "benchmark": "fluid_pair_speed",
        "scene": f"demo preset sedimentation, phi {args.phi}, coupling {args.coupling}",
        "atoms": scene.data.n_atoms, "fluid_atoms": scene.derived["n_fluid_atoms"], "ranks": args.np,
        "steps_per_run": args.steps, "rounds": args.rounds, "styles": STYLES, "median": med,
        "per_round_ratio": [round(x, 3) for x in ratio], "median_ratio": statistics.median(ratio),
        "per_round_ratio_pair": [round(x, 3) for x in ratio_pair], "median_ratio_pair": statistics.median(ratio_pair),
        "load_average_1min": os.getloadavg()[0],
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
