"""Benchmark: fluid viscosity from reverse Poiseuille flow, both fluids (bar 3 %).

Prints ONE JSON line: measured and input viscosity, relative error, its block error, wall time, per fluid.

    .venv/bin/python benchmarks/poiseuille.py [nz]     (default 48)
"""

import argparse
import json
import sys
import time

from rbcsed.core.constants import FLUID_SPACING_UM, POISEUILLE_PEAK_VELOCITY_UM_PER_US
from rbcsed.validation import poiseuille

BAR = 0.03


def main(nz):
    t0 = time.perf_counter()
    runs = {}
    for kind in ("morris", "sdpd"):
        r = poiseuille.run(kind, spacing_um=FLUID_SPACING_UM, nz=nz, nxy=8,
                           peak_velocity_um_per_us=POISEUILLE_PEAK_VELOCITY_UM_PER_US)
        runs[kind] = r.to_json()
        print(json.dumps(runs[kind]), file=sys.stderr, flush=True)
    worst = max(abs(r["rel_err"]) for r in runs.values())
    print(json.dumps({"benchmark": "poiseuille", "nz": nz, "runs": runs, "max_abs_rel_err": worst, "bar": BAR,
                      "bar_met": worst <= BAR, "total_wall_s": round(time.perf_counter() - t0, 1)}))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("nz", type=int, nargs="?", default=48, help="lattice sites across the channel (default 48)")
    main(ap.parse_args().nz)
