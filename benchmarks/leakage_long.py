"""Leakage through the membranes over a long bounce-back run.

Bar: no fluid particle crosses any membrane over 1e5 steps at phi 0.45 with gravity, on 1 and on 2 MPI ranks.

Scene: the demo preset's sedimentation scene (config/config.yaml: 162-vertex cells, Morris plasma at 1 um spacing,
time mapping S = 5, gravity x 500, attraction 2.5 kBT) at phi 0.45 with ``fluid.coupling: bounceback``, in a box of
``--L-um`` (default 13 um: ~11 cells, small enough for 1e5 steps), one packing shared by all rank counts. Every
``--check-every`` steps all atoms are dumped and every fluid particle's cell is found by winding number
(rbcsed.validation.bounceback_systems.scene_leakage, demo_leakage_spec); a particle whose cell differs from its cell
at step 0 at any frame has crossed.
The scene's own end-of-run check (fluid type written at composition against the final side) is reported too.

Prints one JSON line per rank count: steps, crossings, particles, wall time (s; measured on a shared machine under
load: an upper bound), the fix's collision / rescue / unresolved tallies, the load average, and whether the bar is
met.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import asdict

from rbcsed.pipeline.scene.compose import compose
from rbcsed.validation.bounceback_systems import demo_leakage_spec, scene_leakage


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L-um", type=float, default=13.0)
    ap.add_argument("--phi", type=float, default=0.45)
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--check-every", type=int, default=5000)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)

    spec = demo_leakage_spec(args.L_um, args.phi, args.steps, args.check_every, args.seed)
    packing = compose(spec).packing  # one packing for every rank count
    for n in args.ranks:
        r = scene_leakage(spec, np_ranks=n, check_every=args.check_every, packing=packing, fluid_kick_um_per_us=0.0)
        out = {"benchmark": "leakage_long", **asdict(r), "load_average_1min": os.getloadavg()[0],
               "bar_ok": r.crossings == 0 and r.steps_done == r.steps and r.status == "ok"}
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
