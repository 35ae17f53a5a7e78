"""Stretching curve (Mills 2004 protocol) at ~500 and ~2000 vertices with the wall time of each: error vs cost.

Prints one JSON line: per resolution the diameters at 0-200 pN, the largest relative deviation from Mills et
al. 2004 (axial, transverse), the wall time and the CPU time of the LAMMPS runs (``lammps_cpu_s``, less
sensitive than the wall time to a shared machine's load). ``--nv`` picks resolutions, ``--shear-modulus`` the
calibration; ``--local-area-modulus``, ``--patch-fraction``, ``--rigid-patches``, ``--moduli-set``
(rbcsed.validation.stretch.PUBLISHED_MODULI), ``--contact-diameter`` (bead contact discs, Dao et al. 2003),
``--stress-free-reduced-volume`` (oblate stress-free springs, Lim et al. 2008) and ``--uniform-bending-angle``
(F-BJ's single theta0) reproduce the sensitivity runs of docs/membrane.md (defaults: the model's defaults,
Fedosov's eps = 0.02, force per vertex). Each point also carries the top-view width (extent along y), the
thickness (extent along z), the minimiser's last stopping criterion, its iterations and the residual force
two-norm (pN); a point left above rbcsed.validation.stretch.MIN_FORCE_TOL_PN stops the run (SimulationFailed). The
bead protocol that meets the 10 % bar at Nv = 500 and 2000: ``--moduli-set economides2021 --contact-diameter 2
--rigid-patches``.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys


def main(argv=None) -> int:
    from rbcsed.components.membrane import MembraneModuli
    from rbcsed.plugin import ensure_plugin
    from rbcsed.validation.stretch import (
        MIN_FORCE_TOL_PN,
        PUBLISHED_MODULI,
        published_moduli,
        relative_errors,
        stretch_curve,
    )

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nv", type=int, nargs="+", default=[500, 2000])
    ap.add_argument("--forces", type=float, nargs="+", default=[0, 50, 100, 150, 200])
    ap.add_argument("--shear-modulus", type=float, default=None, help="mu0 (N/m)")
    ap.add_argument("--local-area-modulus", type=float, default=None, help="kd (N/m)")
    ap.add_argument("--patch-fraction", type=float, default=None, help="eps of Fedosov 2010 (default 0.02)")
    ap.add_argument("--rigid-patches", action="store_true", help="each force patch moves as one body (a bead)")
    ap.add_argument("--contact-diameter", type=float, default=None, help="bead contact diameter d_c (um)")
    ap.add_argument("--stress-free-reduced-volume", type=float, default=None,
                    help="reduced volume of an oblate stress-free spring reference (default: the biconcave mesh)")
    ap.add_argument("--uniform-bending-angle", action="store_true", help="F-BJ's single theta0 (sphere value)")
    ap.add_argument("--moduli-set", default="fedosov2010",
                    help="rbcsed.validation.stretch.PUBLISHED_MODULI entry; the other modulus flags then change "
                         "that set")
    args = ap.parse_args(argv)
    ensure_plugin()
    published_moduli(args.moduli_set)  # checks the name
    changes = dict(PUBLISHED_MODULI[args.moduli_set])
    if args.shear_modulus is not None:
        changes["shear_modulus_N_per_m"] = args.shear_modulus
    if args.local_area_modulus is not None:
        changes["local_area_modulus_N_per_m"] = args.local_area_modulus
    if args.uniform_bending_angle:
        changes["bending_stress_free"] = False
    moduli = MembraneModuli(**changes)
    protocol = {"rigid_patches": args.rigid_patches}
    if args.patch_fraction is not None:
        protocol["patch_fraction"] = args.patch_fraction
    if args.contact_diameter is not None:
        protocol["contact_diameter_um"] = args.contact_diameter
    if args.stress_free_reduced_volume is not None:
        protocol["stress_free_reduced_volume"] = args.stress_free_reduced_volume
    out = {"benchmark": "stretch_resolution", "moduli_set": args.moduli_set,
           "shear_modulus_N_per_m": moduli.shear_modulus_N_per_m, "x0": moduli.x0,
           "bending_rigidity_J": moduli.bending_rigidity_J,
           "local_area_modulus_N_per_m": moduli.local_area_modulus_N_per_m,
           "bending_stress_free": moduli.bending_stress_free, **protocol, "runs": []}
    for nv in args.nv:
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        res = stretch_curve(args.forces, nv=nv, moduli=moduli, force_tol_pN=MIN_FORCE_TOL_PN, **protocol)
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        errs = relative_errors(res["points"])
        out["runs"].append({
            "nv": nv,
            "wall_s": round(res["wall_s"], 2),
            "lammps_cpu_s": round(cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime, 2),
            "max_abs_err_axial": max(abs(e["err_axial"]) for e in errs),
            "max_abs_err_transverse": max(abs(e["err_transverse"]) for e in errs),
            "points": [dict(p.to_json(), area_rel_dev=p.area_rel_dev, volume_rel_dev=p.volume_rel_dev,
                            d_transverse_projected_um=p.d_transverse_projected_um, thickness_um=p.thickness_um,
                            min_stop=p.min_stop, min_iterations=p.min_iterations, force_norm_pN=p.force_norm_pN)
                       for p in res["points"]],
        })
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
