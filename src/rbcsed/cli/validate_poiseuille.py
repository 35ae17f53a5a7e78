"""``rbcsed validate poiseuille``: the fluid's viscosity from reverse Poiseuille flow .

    rbcsed validate poiseuille [--fluid sdpd|morris] --json -> {"eta_measured":, "eta_input":, "rel_err":, ...}
"""

from __future__ import annotations

import json

from rbcsed.core.constants import FLUID_SPACING_UM, POISEUILLE_PEAK_VELOCITY_UM_PER_US
from rbcsed.core.errors import check_mpi_ranks, check_range


def register(subparsers) -> None:
    p = subparsers.add_parser("poiseuille", help="viscosity of the plasma fluid from reverse Poiseuille flow")
    p.add_argument("--fluid", default="morris", help="sdpd or morris (default morris)")
    p.add_argument("--nz", default=24, help="box height in particle spacings (default 24)")
    p.add_argument("--spacing", default=FLUID_SPACING_UM, help=f"particle spacing in um (default {FLUID_SPACING_UM})")
    p.add_argument("--peak-velocity", default=POISEUILLE_PEAK_VELOCITY_UM_PER_US,
                   help=f"peak flow velocity in um/us (default {POISEUILLE_PEAK_VELOCITY_UM_PER_US})")
    p.add_argument("--sample-times", default=4.0, help="sampling window in slowest-mode decay times (default 4)")
    p.add_argument("--np", default=1, help="MPI ranks (1 up to the cores available)")
    p.add_argument("--oversubscribe", action="store_true", help="allow more MPI ranks than cores")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args) -> int:
    from rbcsed.components.fluid import check_fluid_kind
    from rbcsed.validation import poiseuille

    kind = check_fluid_kind(args.fluid)
    result = poiseuille.run(
        kind,
        spacing_um=check_range("spacing", args.spacing, 0.0, None, low_inclusive=False, unit="um"),
        nz=int(check_range("nz", args.nz, 8, 400)),
        peak_velocity_um_per_us=check_range("peak-velocity", args.peak_velocity, 0.0, 1.0, low_inclusive=False),
        sample_times=check_range("sample-times", args.sample_times, 0.5, 100.0),
        np_ranks=check_mpi_ranks("--np", args.np, oversubscribe=args.oversubscribe),
    )
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        print(f"{kind}: eta = {result.eta_measured:.5g} +- {result.eta_measured_err:.2g} pg/(um us), input "
              f"{result.eta_input:.5g}, error {100 * result.rel_err:+.2f} % ({result.wall_s:.1f} s)")
    return 0
