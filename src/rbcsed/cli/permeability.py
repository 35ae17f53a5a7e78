"""``rbcsed permeability``: k of any frozen configuration of cells (the sphere-array validation is
``rbcsed validate sphere-array``).

    rbcsed permeability frozen-cells MESH --box LX LY LZ [--axis x|y|z] [--spacing-um DX] [--reynolds RE] --json
    -> {"k_um2", "k_err_um2", "phi_mesh", "phi_hydrodynamic", "n_cells", "spacing_um", "wall_s", ...}
    rbcsed permeability export-frame SCENE_DIR --out cells.ply      (a scene's last frame as a MESH)

"""

from __future__ import annotations

import json

from rbcsed.core.constants import FLUID_SPACING_UM, SCENE_DT_US
from rbcsed.core.errors import check_mpi_ranks, check_range


def register(subparsers) -> None:
    p = subparsers.add_parser("permeability", help="k of frozen cell configurations (meshes, a scene's last frame)")
    sub = p.add_subparsers(dest="permeability_command", metavar="GEOMETRY")
    f = sub.add_parser("frozen-cells", help="k of frozen cell surfaces (OBJ/PLY, um) with the scenes' bounce-back "
                                            "coupling")
    f.add_argument("mesh", metavar="MESH", help="OBJ or PLY file of closed cell surfaces, one connected component "
                                                "per cell, in um")
    f.add_argument("--box", nargs=3, required=True, metavar=("LX", "LY", "LZ"), help="periodic box lengths (um)")
    f.add_argument("--axis", default="z", help="flow direction x, y or z (default z)")
    f.add_argument("--spacing-um", default=FLUID_SPACING_UM,
                   help=f"fluid particle spacing (um, default {FLUID_SPACING_UM}: the scenes')")
    f.add_argument("--reynolds", default=None, help="target Reynolds number U 2 a_cell / nu of the driven plasma "
                                                    "(default 5e-4: no leak at phi 0.45; range (0, 1])")
    f.add_argument("--np", default=1, help="MPI ranks (1 up to the cores available)")
    f.add_argument("--oversubscribe", action="store_true", help="allow more MPI ranks than cores")
    f.add_argument("--series", action="store_true", help="also print the k(t) series (with --json)")
    f.add_argument("--json", action="store_true", help="print one JSON document")
    f.set_defaults(func=run_frozen_cells)

    e = sub.add_parser("export-frame", help="write a scene's last frame as a MESH for frozen-cells")
    e.add_argument("scene_dir", metavar="SCENE_DIR", help="a scene directory (scene.json, topology.data, traj.dcd)")
    e.add_argument("--out", required=True, help="output mesh (.ply or .obj)")
    e.add_argument("--json", action="store_true", help="print one JSON document")
    e.set_defaults(func=run_export_frame)


def run_frozen_cells(args) -> int:
    from rbcsed.validation import frozen_cells as fc
    box = fc.check_box(args.box)
    axis = fc.check_axis(args.axis)
    spacing = check_range("spacing-um", args.spacing_um, *fc.SPACING_RANGE_UM, unit="um")
    fc.lattice_counts(box, spacing)
    reynolds = fc.DEFAULT_REYNOLDS if args.reynolds is None else check_range("reynolds", args.reynolds, 0.0, 1.0,
                                                                                low_inclusive=False)
    np_ranks = check_mpi_ranks("--np", args.np, oversubscribe=args.oversubscribe)
    cells = fc.read_cells(args.mesh, box)
    result = fc.measure(cells, spacing_um=spacing, axis=axis, reynolds=reynolds, dt_cap_us=SCENE_DT_US,
                        np_ranks=np_ranks)
    keys = ("k_um2", "k_err_um2", "phi_mesh", "phi_hydrodynamic", "n_cells", "spacing_um", "wall_s")
    d = result.to_json(series=args.series)
    out = {k: d[k] for k in keys} | {k: v for k, v in d.items() if k not in keys}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{cells.n_cells} cells, phi_mesh {result.phi_mesh:.4f} (hydrodynamic {result.phi_hydrodynamic:.4f}), "
              f"flow along {axis}, spacing {result.spacing_um:.3g} um: k = {result.k_um2:.4g} +- "
              f"{result.k_err_um2:.2g} um^2 ({'stationary' if result.stationary else 'NOT stationary'}: drift "
              f"{100 * result.k_drift_rel:+.2f} %), {result.wall_s:.1f} s")
    return 0


def run_export_frame(args) -> int:
    from rbcsed.validation import frozen_cells as fc
    cells = fc.scene_last_frame(args.scene_dir)
    path = fc.write_cells(args.out, cells)
    out = {"out": str(path), "n_cells": cells.n_cells, "phi_mesh": cells.phi_mesh, "box_um": cells.box_um.tolist()}
    print(json.dumps(out) if args.json else f"{path}: {cells.n_cells} cells, phi_mesh {cells.phi_mesh:.4f}, box "
          f"{' '.join(f'{b:.10g}' for b in cells.box_um)} um")
    return 0
