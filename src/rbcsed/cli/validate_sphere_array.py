"""``rbcsed validate sphere-array``: k/a^2 of fixed sphere arrays against Zick & Homsy (1982) / van der Hoef et al.
(2005), with the scenes' fluid.

    rbcsed validate sphere-array --lattice sc --phi 0.125 [--resolution N] [--check-linear] --json
    -> {"k_over_a2": ..., "k_over_a2_err": ..., "reynolds": ..., "wall_s": ..., ...}

``--resolution`` is the number of fluid-particle spacings per box side (default 24); ``--check-linear`` repeats the
run at half the force and reports whether k is unchanged (Stokes regime).
"""

from __future__ import annotations

import json

from rbcsed.core.constants import FLUID_SPACING_UM, SPHERE_ARRAY_REYNOLDS
from rbcsed.core.errors import ParameterError, check_mpi_ranks, check_range


def register(sub) -> None:
    s = sub.add_parser("sphere-array", help="fixed spheres (simple cubic or random) against Zick-Homsy / van der Hoef")
    s.add_argument("--lattice", default="sc", help="sc (Zick & Homsy 1982) or random (van der Hoef et al. 2005)")
    s.add_argument("--phi", default=0.125, help="solid volume fraction")
    s.add_argument("--resolution", default=24, help="particle spacings per box side (default 24)")
    s.add_argument("--spheres", default=8, help="number of spheres of a random array (default 8)")
    s.add_argument("--seed", default=1, help="seed of the random packing")
    s.add_argument("--reynolds", default=SPHERE_ARRAY_REYNOLDS,
                   help=f"target particle Reynolds number U 2a / nu (default {SPHERE_ARRAY_REYNOLDS})")
    s.add_argument("--np", default=1, help="MPI ranks (1 up to the cores available)")
    s.add_argument("--oversubscribe", action="store_true", help="allow more MPI ranks than cores")
    s.add_argument("--check-linear", action="store_true", help="repeat at half the force: linear-regime check")
    s.add_argument("--json", action="store_true", help="print one JSON document")
    s.set_defaults(func=run_sphere_array)


def run_sphere_array(args) -> int:
    from rbcsed.validation import sphere_arrays as pm
    lattice = pm.check_lattice(args.lattice)
    low, high = pm.PHI_RANGE[lattice]
    phi = check_range("phi", args.phi, low, high)
    resolution = int(check_range("resolution", args.resolution, 8, 128))
    reynolds = check_range("reynolds", args.reynolds, 0.0, 1.0, low_inclusive=False)
    np_ranks = check_mpi_ranks("--np", args.np, oversubscribe=args.oversubscribe)
    if lattice == "sc":
        array = pm.sc_array(phi, resolution, spacing_um=FLUID_SPACING_UM)
    else:
        n = int(check_range("spheres", args.spheres, 1, 500))
        seed = check_range("seed", args.seed, 0, 2**31 - 1)
        if seed != int(seed):
            raise ParameterError("seed", args.seed, "must be an integer")
        array = pm.random_array(phi, resolution, n_spheres=n, seed=int(seed), spacing_um=FLUID_SPACING_UM)
    result = pm.measure(array, reynolds=reynolds, np_ranks=np_ranks)
    out = {
        "k_over_a2": result.k_over_a2,
        "k_over_a2_err": result.k_over_a2_err,
        "reynolds": result.reynolds,
        "wall_s": result.wall_s,
        **{k: v for k, v in result.to_json().items() if k not in ("k_over_a2", "k_over_a2_err", "reynolds", "wall_s")},
    }
    if args.check_linear:
        half = pm.measure(array, reynolds=reynolds, acceleration_scale=0.5, np_ranks=np_ranks)
        out["k_over_a2_half_force"] = half.k_over_a2
        out["linear"] = pm.linear_regime(result, half)
        out["wall_s"] += half.wall_s
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{lattice} phi {result.phi:.4f} (target {phi}), resolution {resolution}: k/a^2 = {result.k_over_a2:.5g}"
              f" +- {result.k_over_a2_err:.2g} (reference {result.k_over_a2_reference:.5g},"
              f" {100 * result.rel_err:+.1f} %),"
              f" Re {result.reynolds:.3g}, {result.wall_s:.1f} s")
    return 0
