"""Benchmark: random arrays of fixed spheres against the van der Hoef et al. (2005) fit.

Random non-overlapping packings (rbcsed.validation.sphere_arrays.random_packing) at phi = 0.2, 0.3, 0.4, 0.5, the
same box and number of spheres for every phi, several packings (seeds) each, optionally each driven along several
axes (the mean over x, y, z is the trace of the permeability tensor). Per phi: the drag-averaged k/k_vdH over
packings (1 / <k_vdH / k>: the fit is of the configuration-averaged drag ~ 1/k), its standard error from the
packing-to-packing scatter, the arithmetic mean for comparison, and the bar (|error| <= 10 %). Each run is printed
to stderr as one JSON line (and appended to --out); the summary is ONE JSON line on stdout. Run length:
rbcsed.validation.sphere_arrays.run_length_us (Darcy and pressure-diffusion times; each run reports when it
settled, ``settle_time_us``, against ``relax_us``).

    .venv/bin/python benchmarks/permeability_random.py [--resolution 40] [--spheres 8] [--seeds 4] [--first-seed 1]
        [--phis 0.2,0.3,0.4,0.5] [--axes x] [--out runs.jsonl]
    .venv/bin/python benchmarks/permeability_random.py --summarise runs.jsonl   (summary of runs already made)
"""

import argparse
import json
import sys
import time
from collections import defaultdict

import numpy as np

from rbcsed.core.constants import FLUID_SPACING_UM, SPHERE_ARRAY_REYNOLDS
from rbcsed.validation import sphere_arrays as pm
from rbcsed.validation.stokes_flow import van_der_hoef_k_over_a2

PHIS = (0.2, 0.3, 0.4, 0.5)
BAR = 0.10


def summarise(runs: list[dict]) -> list[dict]:
    """Per phi, over packings (a packing's value is its mean over the axes it was driven along):

    - ``rel_err``: the drag-averaged k against the fit, k_drag = 1 / <1/k> (van der Hoef et al. fit the drag
      F ~ 1/k averaged over configurations, so the comparable mean of k is the harmonic one), with ``rel_err_sem``
      its standard error (delta method: sem(1/k) / <1/k>);
    - ``rel_err_arithmetic``: the plain mean of k/k_vdH - 1 and its standard error, for comparison; the two differ
      when a few packings have open straight channels along the drive (k far above the rest).
    """
    by_phi = defaultdict(lambda: defaultdict(list))
    for r in runs:
        by_phi[r["phi_target"]][r["seed"]].append(r["k_over_a2"] / r["van_der_hoef"])
    out = []
    for phi in sorted(by_phi):
        ratio = np.array([float(np.mean(v)) for v in by_phi[phi].values()])
        n = len(ratio)
        inv = 1.0 / ratio
        drag_mean = 1.0 / float(inv.mean())
        sem = lambda x, n=n: float(np.std(x, ddof=1) / np.sqrt(n)) if n > 1 else float("nan")  # noqa: E731
        sel = [r for r in runs if r["phi_target"] == phi]
        out.append({"phi": phi, "k_over_a2_drag_mean": drag_mean * van_der_hoef_k_over_a2(phi),
                    "van_der_hoef": van_der_hoef_k_over_a2(phi), "rel_err": drag_mean - 1.0,
                    "rel_err_sem": drag_mean * sem(inv) / float(inv.mean()),
                    "rel_err_arithmetic": float(ratio.mean()) - 1.0, "rel_err_arithmetic_sem": sem(ratio),
                    "packing_rel_errs": [round(float(x) - 1.0, 4) for x in ratio], "n_packings": n,
                    "n_runs": len(sel),
                    "radius_spacings": round(float(np.mean([r["radius_spacings"] for r in sel])), 2),
                    "wall_s_per_run": round(float(np.mean([r["wall_s"] for r in sel])), 1),
                    "bar_met": abs(drag_mean - 1.0) <= BAR})
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--resolution", type=int, default=40, help="particle spacings per box side")
    p.add_argument("--spheres", type=int, default=8, help="spheres per box")
    p.add_argument("--seeds", type=int, default=4, help="packings per phi")
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--phis", default=",".join(str(x) for x in PHIS))
    p.add_argument("--axes", default="x", help="drive axes per packing, e.g. x or x,y,z (trace)")
    p.add_argument("--out", default=None, help="append every run as a JSON line to this file")
    p.add_argument("--summarise", default=None, metavar="RUNS_JSONL", help="only summarise the runs in this file")
    args = p.parse_args(argv)
    if args.summarise:
        runs = [json.loads(ln) for ln in open(args.summarise) if ln.strip()]
        summary = summarise(runs)
        print(json.dumps({"benchmark": "permeability_random", "summary": summary, "bar": BAR,
                          "bar_met": all(s["bar_met"] for s in summary)}))
        return
    phis = [float(x) for x in args.phis.split(",")]
    axes = args.axes.split(",")
    t0 = time.perf_counter()
    runs = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):  # seeds outermost: every phi gets packings
        for phi in phis:
            arr = pm.random_array(phi, args.resolution, n_spheres=args.spheres, seed=seed,
                                  spacing_um=FLUID_SPACING_UM)
            for axis in axes:
                r = pm.measure(arr, reynolds=SPHERE_ARRAY_REYNOLDS, flow_axis=axis)
                run = {"phi_target": phi, "seed": seed, "axis": axis, "resolution": args.resolution,
                       "n_spheres": args.spheres, "phi": r.phi, "radius_spacings": r.radius_um,
                       "k_over_a2": r.k_over_a2, "k_over_a2_err": r.k_over_a2_err,
                       "van_der_hoef": r.k_over_a2_reference, "rel_err": r.rel_err, "reynolds": r.reynolds,
                       "mach": r.mach, "drift_rel": r.drift_rel, "relaxation_time_us": r.relaxation_time_us,
                       "run_us": r.run_us, "settle_time_us": r.settle_time_us, "steps": r.steps,
                       "n_particles": r.n_particles, "wall_s": round(r.wall_s, 2)}
                runs.append(run)
                print(json.dumps(run), file=sys.stderr, flush=True)
                if args.out:
                    with open(args.out, "a") as f:
                        f.write(json.dumps(run) + "\n")
    summary = summarise(runs)
    print(json.dumps({"benchmark": "permeability_random", "resolution": args.resolution, "n_spheres": args.spheres,
                      "seeds": args.seeds, "first_seed": args.first_seed, "axes": axes,
                      "wall_viscosity_factor": pm.WALL_VISCOSITY_FACTOR, "summary": summary,
                      "max_abs_rel_err": max(abs(s["rel_err"]) for s in summary), "bar": BAR,
                      "bar_met": all(s["bar_met"] for s in summary), "runs": runs,
                      "total_wall_s": round(time.perf_counter() - t0, 1)}))


if __name__ == "__main__":
    main()
