"""Slip length of the bounce-back coupling on a flat membrane against the slit width H (in fluid spacings).

Plasma between two frozen triangulated planes H apart, driven along x (plane Poiseuille flow),
rbcsed.validation.coupling_shells.measure_flat_slip with the scenes' coupling: WCA core 0.2 dx, friction to 2 dx by
the slip-length rule, the membrane edge 1.1 dx (the 162-vertex cells'), the scenes' lattice gap
(rbcsed.components.fluid.BOUNCEBACK_LATTICE_GAP_PER_SPACING), the scenes' timestep cap. The bar of issue 13 item 2 is
|b| <= 0.1 dx on a flat membrane (tests/test_coupling_validation.py checks it at H = 6 um). Here the same measurement
runs at narrower slits, down to the pores between the cells of a packing (1.5-2 um at phi 0.25-0.45): once
H < 2 rc the friction layers of the two membranes overlap.

Printed, one JSON line per H: H and H_eff (um), b (um and in dx), the slit's volume flux against the exact no-slip
flux of the same slit, Q / Q_exact = 1.5 (H_eff / H)^2 - 0.5 (the flux of plane Poiseuille flow between no-slip
planes H_eff apart, restricted to the slab of width H), the leaks, steps and timestep, and the wall time.

    .venv/bin/python benchmarks/flat_slip.py [--gaps 2 3 4 6 10] [--spacing-um 1.0]
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gaps", nargs="+", type=float, default=[2.0, 3.0, 4.0, 6.0, 10.0],
                   help="slit widths H in fluid spacings (default 2 3 4 6 10)")
    p.add_argument("--spacing-um", type=float, default=None, help="fluid spacing dx (default: the scenes', 1 um)")
    args = p.parse_args(argv)
    for n in args.gaps:  # before any run: a slit needs at least one particle layer between its lattice-gap layers
        if not (2.0 <= n <= 40.0 and float(n).is_integer()):
            p.error(f"--gaps: {n:g} must be a whole number of fluid spacings in [2, 40]")
    if args.spacing_um is not None and not 0.25 <= args.spacing_um <= 2.0:
        p.error(f"--spacing-um: {args.spacing_um:g} um must be in [0.25, 2.0] um")
    from rbcsed.components.fluid import (
        BOUNCEBACK_FRICTION_CUTOFF_PER_SPACING,
        BOUNCEBACK_LATTICE_GAP_PER_SPACING,
        BOUNCEBACK_WCA_SIGMA_PER_SPACING,
    )
    from rbcsed.core.constants import FLUID_SPACING_UM, SCENE_DT_US
    from rbcsed.validation.coupling_shells import measure_flat_slip

    dx = FLUID_SPACING_UM if args.spacing_um is None else args.spacing_um
    for n in args.gaps:
        t0 = time.perf_counter()
        r = measure_flat_slip(n * dx, spacing_um=dx, edge_um=1.1 * dx,
                              skin_sigma_um=BOUNCEBACK_WCA_SIGMA_PER_SPACING * dx,
                              friction_cutoff_um=BOUNCEBACK_FRICTION_CUTOFF_PER_SPACING * dx,
                              lattice_gap_per_spacing=BOUNCEBACK_LATTICE_GAP_PER_SPACING,
                              acceleration_um_per_us2=2e-3 * dx, membrane_dt_guard_us=SCENE_DT_US)
        q_ratio = 1.5 * (r.effective_gap_um / r.gap_um) ** 2 - 0.5
        print(json.dumps({"benchmark": "flat_slip", "spacing_um": dx, "gap_um": r.gap_um,
                          "gap_per_spacing": r.gap_um / dx, "effective_gap_um": r.effective_gap_um,
                          "slip_length_um": r.slip_length_um, "slip_per_spacing": r.slip_per_spacing,
                          "within_bar": abs(r.slip_per_spacing) <= 0.1, "flux_over_exact": q_ratio, "leak": r.leak,
                          "steps": r.steps, "dt_us": r.dt_us, "wall_s": time.perf_counter() - t0}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
