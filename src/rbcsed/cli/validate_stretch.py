"""``rbcsed validate stretch [--nv 500] --forces 0 50 100 150 200 [--moduli-set economides2021|fedosov2010]
[--protocol mills2004|fedosov2010] [--json]``: optical-tweezers stretching (docs/membrane.md: which protocol meets Mills
where).

Defaults: the scenes' membrane (``economides2021`` moduli, rbcsed.components.membrane.SCENE_MODULI_SET) pulled as in the
experiment (``mills2004``: the force on the 2 um contact disc of each silica bead, each disc moving as one rigid body,
Dao et al. 2003 / Mills et al. 2004). ``--protocol fedosov2010``: the force spread over the 2 % of vertices at each
end, not rigid (Fedosov et al. 2010). ``--contact-diameter`` / ``--rigid-patches`` override the protocol's contact.

Prints ``[{"force_pN":, "d_axial_um":, "d_transverse_um":}, ...]`` with ``--json``; otherwise a table with the
Mills et al. (2004) means and relative errors, and a plot ``stretch.png`` in ``--out`` (default: current folder).
"""

from __future__ import annotations

import json
from pathlib import Path

from rbcsed.components.membrane import PUBLISHED_MODULI, SCENE_MODULI_SET

PROTOCOLS = {"mills2004": {"contact_diameter_um": 2.0, "rigid_patches": True},
             "fedosov2010": {"contact_diameter_um": None, "rigid_patches": False}}
"""Force application of the stretching test (docs/membrane.md, "Published protocol variants")."""

def register(subparsers) -> None:
    p = subparsers.add_parser("stretch", help="RBC optical-tweezers stretching vs Mills et al. 2004")
    p.add_argument("--nv", type=int, default=500, help="mesh vertices (default 500)")
    p.add_argument("--forces", type=float, nargs="+", default=[0, 50, 100, 150, 200], help="total forces, pN")
    p.add_argument("--shear-modulus", type=float, default=None, help="mu0 in N/m (default: rbcsed.components.membrane)")
    p.add_argument("--moduli-set", default=SCENE_MODULI_SET, choices=sorted(PUBLISHED_MODULI),
                   help=f"published membrane parameters (rbcsed.components.membrane.PUBLISHED_MODULI; "
                        f"default {SCENE_MODULI_SET}, the scenes' set)")
    p.add_argument("--protocol", default="mills2004", choices=sorted(PROTOCOLS),
                   help="where the force acts: mills2004 (default) = rigid 2 um bead contact discs; fedosov2010 = "
                        "2%% end patches, not rigid")
    p.add_argument("--contact-diameter", type=float, default=None,
                   help="override: force on bead contact discs of this diameter, um")
    p.add_argument("--rigid-patches", action="store_true", default=None,
                   help="override: each patch moves as one body (a bead)")
    p.add_argument("--np", type=int, default=1, help="MPI ranks (1 up to the cores available)")
    p.add_argument("--oversubscribe", action="store_true", help="allow more MPI ranks than cores")
    p.add_argument("--out", default=".", help="folder for the plot (table mode)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from rbcsed.components.mesh import biconcave_mesh
    from rbcsed.core.constants import EVANS_FUNG_R0_UM
    from rbcsed.core.errors import check_mpi_ranks, check_range
    from rbcsed.plugin import ensure_plugin
    from rbcsed.validation.stretch import (
        FORCE_MAX_PN,
        MIN_FORCE_TOL_PN,
        published_moduli,
        relative_errors,
        stretch_curve,
    )

    check_mpi_ranks("--np", args.np, oversubscribe=args.oversubscribe)
    for f in args.forces:
        check_range("force_pN", f, 0.0, FORCE_MAX_PN, unit="pN")
    moduli = published_moduli(args.moduli_set)
    if args.shear_modulus is not None:
        moduli = replace(moduli, shear_modulus_N_per_m=check_range("shear_modulus", args.shear_modulus, 0.0, None,
                                                                   low_inclusive=False, unit="N/m"))
    contact = dict(PROTOCOLS[args.protocol])
    if args.contact_diameter is not None:
        contact["contact_diameter_um"] = check_range("contact_diameter", args.contact_diameter, 0.0, 4.0,
                                                     low_inclusive=False, unit="um")
    if args.rigid_patches is not None:
        contact["rigid_patches"] = True
    mesh = biconcave_mesh(args.nv, radius_um=EVANS_FUNG_R0_UM)  # validates nv before any run
    ensure_plugin()
    result = stretch_curve(args.forces, mesh=mesh, moduli=moduli, np_ranks=args.np, force_tol_pN=MIN_FORCE_TOL_PN,
                           **contact)
    points = result["points"]
    if args.json:
        print(json.dumps([p.to_json() for p in points]))
        return 0
    print(f"RBC stretching, Nv = {mesh.nv}, {args.moduli_set} moduli, {args.protocol} protocol, "
          f"mu0 = {moduli.shear_modulus_N_per_m:g} N/m, "
          f"wall {result['wall_s']:.1f} s")
    print(f"{'F [pN]':>8} {'D_A [um]':>9} {'err':>7} {'D_T [um]':>9} {'err':>7}")
    for p, e in zip(points, relative_errors(points)):
        print(f"{p.force_pN:8.1f} {p.d_axial_um:9.3f} {e['err_axial']:+7.1%} {p.d_transverse_um:9.3f} "
              f"{e['err_transverse']:+7.1%}")
    png = plot_curve(points, Path(args.out) / "stretch.png")
    print(f"plot: {png}")
    return 0


def plot_curve(points, path: Path) -> Path:
    """Diameters vs force with the Mills 2004 means."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rbcsed.validation.stretch import mills_2004

    m = mills_2004()
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(m["force_pN"], m["d_axial_um"], "ks", mfc="none", label="Mills 2004 axial")
    ax.plot(m["force_pN"], m["d_transverse_um"], "ko", mfc="none", label="Mills 2004 transverse")
    f = [p.force_pN for p in points]
    ax.plot(f, [p.d_axial_um for p in points], "b-o", ms=4, label="model axial")
    ax.plot(f, [p.d_transverse_um for p in points], "r-o", ms=4, label="model transverse")
    ax.set_xlabel("force [pN]")
    ax.set_ylabel("diameter [um]")
    ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
