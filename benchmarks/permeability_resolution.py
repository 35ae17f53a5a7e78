"""Benchmark: simple cubic sphere arrays against Zick & Homsy (1982) at several resolutions.

For phi = 0.064, 0.125, 0.216, 0.343 and box resolutions N (particle spacings per side; sphere radius ~ 0.25-0.43 N)
prints ONE JSON line: per run k/a^2, its block error, the Zick-Homsy value at the realised phi, the relative error,
Reynolds number and wall time (error against run time), when the run settled (``settle_time_us``, against the run
length ``run_us``), and the bar (|error| <= 5 % at the finest resolution).

    .venv/bin/python benchmarks/permeability_resolution.py [N1 N2 ...]     (default 12 16 24)
"""

import argparse
import json
import sys
import time

from rbcsed.core.constants import FLUID_SPACING_UM, SPHERE_ARRAY_REYNOLDS
from rbcsed.validation import sphere_arrays as pm

PHIS = (0.064, 0.125, 0.216, 0.343)
BAR = 0.05


def main(resolutions):
    t0 = time.perf_counter()
    runs = []
    for n in resolutions:
        for phi in PHIS:
            # run length: rbcsed.validation.sphere_arrays.run_length_us
            r = pm.measure(pm.sc_array(phi, n, spacing_um=FLUID_SPACING_UM), reynolds=SPHERE_ARRAY_REYNOLDS)
            runs.append({"phi_target": phi, "resolution": n, "phi": r.phi, "radius_spacings": r.radius_um,
                         "k_over_a2": r.k_over_a2, "k_over_a2_err": r.k_over_a2_err,
                         "zick_homsy": r.k_over_a2_reference, "rel_err": r.rel_err, "reynolds": r.reynolds,
                         "drift_rel": r.drift_rel, "mach": r.mach, "relaxation_time_us": r.relaxation_time_us,
                         "run_us": r.run_us, "settle_time_us": r.settle_time_us,
                         "n_particles": r.n_particles, "steps": r.steps,
                         "wall_s": round(r.wall_s, 2)})
            print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    finest = max(resolutions)
    worst = max(abs(x["rel_err"]) for x in runs if x["resolution"] == finest)
    print(json.dumps({"benchmark": "permeability_resolution", "wall_viscosity_factor": pm.WALL_VISCOSITY_FACTOR,
                      "finest_resolution": finest, "max_abs_rel_err_finest": worst, "bar": BAR,
                      "bar_met": worst <= BAR, "runs": runs, "total_wall_s": round(time.perf_counter() - t0, 1)}))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("resolutions", type=int, nargs="*", default=[12, 16, 24],
                    help="particle spacings per box side (default 12 16 24)")
    main(ap.parse_args().resolutions)
