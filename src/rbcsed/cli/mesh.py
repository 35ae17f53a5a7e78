"""``rbcsed mesh --nv 500 --out DIR``: triangulate the Evans-Fung RBC and report its quality, area, volume."""

from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser("mesh", help="triangulate the biconcave RBC (Evans-Fung) at a vertex count")
    p.add_argument("--nv", type=int, default=500, help="number of vertices (50-20000; default 500)")
    p.add_argument("--out", required=True, help="output folder: mesh.off, topology.npz, quality.json")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document")
    p.set_defaults(func=run)


OUTPUT_FILES = ("mesh.off", "topology.npz", "quality.json")


def run(args) -> int:
    from pathlib import Path

    from rbcsed.components.mesh import biconcave_mesh
    from rbcsed.core.constants import EVANS_FUNG_R0_UM
    from rbcsed.core.errors import ParameterError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError("--out", args.out, "is an existing file: must be a folder (nothing is overwritten)")
    existing = [name for name in OUTPUT_FILES if (out / name).exists()]
    if existing:
        raise ParameterError("--out", args.out, f"already holds {', '.join(existing)}: choose a new folder "
                                                "(nothing is overwritten)")
    summary = biconcave_mesh(args.nv, radius_um=EVANS_FUNG_R0_UM).write(args.out)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"mesh written to {args.out}")
        for k, v in summary.items():
            print(f"  {k:22s} {v:.4g}" if isinstance(v, float) else f"  {k:22s} {v}")
    return 0
