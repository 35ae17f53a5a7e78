"""Fluid-membrane coupling validated on SC arrays of frozen membrane spheres against Zick & Homsy (1982).

Each case: one triangulated membrane shell (rbcsed.validation.coupling_shells.shell_array: golden-spiral sphere of
mean edge 1.1 um (162-vertex cells) or 0.6 um (500-vertex cells), frozen vertices, cytoplasm inside, the scenes'
fluid exclusion) in a periodic cube of ``resolution`` spacings, coupled to a Morris fluid by the scenes' coupling
block with the given friction cutoff and friction rule, at the scenes' timestep
(rbcsed.core.constants.SCENE_DT_US); drive on the plasma, net force zero. Reports per case k/a^2
(volume-rule radius), its error against Zick & Homsy at the realised phi, the implied hydrodynamic radius and its
offset beyond the vertex sphere, leakage (plasma in, cytoplasm out; normalised per viscous time) and the CPU cost
per step (LAMMPS loop time x % CPU, robust to other jobs on a shared machine).

Prints one JSON line: {"benchmark": "coupling_sphere_array", "cases": [...], "worst_abs_rel_err": ..., "bar": ...}.

    nice -n 19 .venv/bin/python benchmarks/coupling_sphere_array.py                 # default coupling, full set
    nice -n 19 .venv/bin/python benchmarks/coupling_sphere_array.py --variants      # + cutoff / friction variants
    nice -n 19 .venv/bin/python benchmarks/coupling_sphere_array.py --quick --scene-cost   # + scene cost per cutoff
    nice -n 19 .venv/bin/python benchmarks/coupling_sphere_array.py --bounceback   # bounce-back coupling, a = R_v

With ``--bounceback`` the cases are BOUNCEBACK_CASES with the bounce-back coupling (plugin fix rbc/bounceback, WCA
core 0.2 um, slip-length friction with cutoff 2 um, no SPH across the membrane; rbcsed.validation.coupling_shells
.measure_bounceback_shell), graded against Zick & Homsy with a = the vertex radius at the 5 % bar.
"""

from __future__ import annotations

import argparse
import json
import os

from rbcsed.core.constants import FLUID_SPACING_UM, SCENE_DT_US, SPHERE_ARRAY_REYNOLDS
from rbcsed.validation.coupling_shells import SCENE_EXCLUSION_PER_EDGE, measure_shell, shell_array

BAR_REL_ERR = 0.10
"""k/a^2 within 10 % of Zick & Homsy (brief: 5-10 %) at resolution >= 16 spacings per box."""

DEFAULT_CASES = [  # (phi, resolution, edge_um)
    (0.125, 16, 1.1), (0.064, 24, 1.1), (0.125, 24, 1.1), (0.216, 24, 1.1), (0.125, 24, 0.6),
]
VARIANTS = [  # (name, dpd_cutoff_um or None for h, gamma_rule, gamma_factor)
    ("default", None, "slip_length", 1.0),
    ("pre-validation rule (rc = h, gamma matched at dx)", None, "pair_at_dx", 1.0),
    ("rc 2.5 um, slip-length rule", 2.5, "slip_length", 1.0),
    ("rc 2 um, slip-length rule", 2.0, "slip_length", 1.0),
    ("rc 1.5 um, volume-integral rule", 1.5, "volume_integral", 1.0),
]


def run_case(phi, resolution, edge, variant=("default", None, "slip_length", 1.0)):
    name, rc, rule, factor = variant
    arr = shell_array(phi, resolution, edge, spacing_um=FLUID_SPACING_UM, exclusion_per_edge=SCENE_EXCLUSION_PER_EDGE)
    try:
        r = measure_shell(arr, variant=name, dpd_cutoff_um=rc, gamma_rule=rule, gamma_factor=factor,
                          membrane_dt_guard_us=SCENE_DT_US, reynolds=SPHERE_ARRAY_REYNOLDS, relax_times=12.0)
    except Exception as exc:  # an unstable variant is a result too
        return {"variant": name, "phi_target": phi, "resolution": resolution, "edge_um": edge,
                "failed": f"{type(exc).__name__}: {exc}"[:300]}
    return r.to_json()


def scene_cost(cutoffs_um=(None, 1.5, 2.0, 3.0), steps: int = 300, repeats: int = 2) -> dict:
    """CPU ms per step of one sedimentation scene (L 14 um, phi 0.2, 162-vertex cells, Morris, gravity x 1000) with
    its friction cutoff replaced by each of ``cutoffs_um`` (None: WCA only, no friction: the floor), and of a
    fluid-only box with as many particles (benchmarks/scene_speed.py's reference). The friction value does not change
    the cost; the cutoff does (number of fluid-vertex pairs)."""
    import re
    import shutil
    import tempfile
    from pathlib import Path

    from rbcsed.lammps.render import render
    from rbcsed.lammps.run import run_lammps
    from rbcsed.pipeline.scene.compose import compose
    from rbcsed.pipeline.scene.spec import SceneSpec
    from rbcsed.validation.coupling_shells import _cpu_ms_per_step

    sys_path = Path(__file__).resolve().parent
    import sys

    sys.path.insert(0, str(sys_path))
    from scene_speed import FLUID_ONLY

    spec = SceneSpec.from_json({
        "kind": "sedimentation", "seed": 5, "box": {"L_um": 14.0, "phi": 0.2}, "cells": {"vertices_per_cell": 162},
        "fluid": {"kind": "morris", "spacing_um": 1.0}, "gravity": {"enabled": True, "amplification": 1000.0},
        "run": {"n_steps": steps, "pack_steps": 1500},
        "output": {"thermo_every": 100, "trajectory_every": 500, "series_every": 10, "restart_every": 100000}})
    out = {}
    with tempfile.TemporaryDirectory(prefix="rbcsed-coupling-cost-") as tmp:
        tmp = Path(tmp)
        scene = compose(spec)
        scene.write(tmp / "base")
        text = (tmp / "base" / "in.scene").read_text()
        for rc in cutoffs_um:
            name = "none" if rc is None else f"rc_{rc:g}um"
            d = tmp / name
            shutil.copytree(tmp / "base", d)
            (d / "run").mkdir(exist_ok=True)
            # the Morris scene's coupling line: pair_coeff F M rbc/noslip eps sigma gamma rc (pair_style
            # "rbc/noslip cut" with cut = max(WCA range, rc)); "none" keeps only the WCA part (rc = sigma)
            coeff = re.search(r"pair_coeff\s+\S+ \S+ rbc/noslip (\S+) (\S+) (\S+) (\S+)", text)
            sigma = float(coeff.group(2))
            new_rc = sigma if rc is None else rc
            t = text.replace(coeff.group(0), coeff.group(0)[: coeff.start(4) - coeff.start(0)] + repr(new_rc))
            t = re.sub(r"rbc/noslip \S+ (lj/cut)", rf"rbc/noslip {max(new_rc, 2 ** (1 / 6) * sigma)!r} \1", t,
                       count=1)
            (d / "in.scene").write_text(t)
            runs = [run_lammps(d / "in.scene", d, np=1, timeout_s=3600, variables={"seg": 0, "n_steps": steps})
                    for _ in range(repeats)]
            res = min(runs, key=_cpu_ms_per_step)  # best of repeats: least disturbed by other jobs
            out[name] = {"cpu_ms_per_step": _cpu_ms_per_step(res), "pair_percent": res.timing.get("Pair"),
                         "neigh_percent": res.timing.get("Neigh")}
        n_atoms = scene.data.n_atoms
        n_side = int(n_atoms ** (1.0 / 3.0))
        m_side = max(1, round(n_atoms / n_side**2))
        fluid_block = render("blocks/fluid.lmp.j2", fluid=dict(scene.params["fluid"]), fluid_group="all",
                             fluid_types="1", pair_hybrid=False)
        (tmp / "fluid").mkdir()
        inp = tmp / "fluid" / "in.fluid"
        inp.write_text(FLUID_ONLY.format(spacing=1.0, n=n_side, m=m_side, fluid_block=fluid_block,
                                         dt=scene.derived["dt_us"], steps=steps))
        fluid_ms = min(_cpu_ms_per_step(run_lammps(inp, tmp / "fluid", np=1, timeout_s=3600))
                       for _ in range(repeats))
        n_fluid_only = n_side**2 * m_side
    for v in out.values():
        v["over_fluid_only_per_particle"] = (v["cpu_ms_per_step"] / n_atoms) / (fluid_ms / n_fluid_only)
    return {"scene_atoms": n_atoms, "fluid_only_atoms": n_fluid_only, "fluid_only_cpu_ms_per_step": fluid_ms,
            "variants": out}


BOUNCEBACK_CASES = [(0.064, 16), (0.125, 12), (0.216, 12), (0.34, 12)]
BOUNCEBACK_BAR_REL_ERR = 0.05


def run_bounceback_case(phi, resolution, edge=1.1):
    from rbcsed.validation.coupling_shells import (
        BOUNCEBACK_GAP_PER_SPACING,
        bounceback_shell_array,
        measure_bounceback_shell,
    )

    arr = bounceback_shell_array(phi, resolution, edge, spacing_um=FLUID_SPACING_UM,
                                 gap_per_spacing=BOUNCEBACK_GAP_PER_SPACING)
    r = measure_bounceback_shell(arr, relax_times=10.0, skin_sigma_um=0.2, skin_gamma_factor=1.0,
                                 friction_cutoff_um=2.0, cross_membrane_sph=False, membrane_dt_guard_us=SCENE_DT_US,
                                 reynolds=SPHERE_ARRAY_REYNOLDS)
    return r.to_json()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", action="store_true", help="also run the cutoff / friction variants at phi 0.125, "
                                                            "resolution 16")
    ap.add_argument("--quick", action="store_true", help="only phi 0.125 at resolution 16")
    ap.add_argument("--scene-cost", action="store_true", help="also the scene's cost per step per friction cutoff")
    ap.add_argument("--bounceback", action="store_true", help="the bounce-back coupling's cases (a = R_v)")
    args = ap.parse_args(argv)
    if args.bounceback:
        out = [run_bounceback_case(*c) for c in BOUNCEBACK_CASES]
        worst = max(abs(c["rel_err"]) for c in out)
        print(json.dumps({"benchmark": "coupling_sphere_array --bounceback", "cases": out, "worst_abs_rel_err": worst,
                          "bar": BOUNCEBACK_BAR_REL_ERR, "ok": worst <= BOUNCEBACK_BAR_REL_ERR,
                          "load_average_1min": os.getloadavg()[0]}))
        return 0
    cases = [DEFAULT_CASES[0]] if args.quick else DEFAULT_CASES
    out = [run_case(*c) for c in cases]
    if args.variants:
        out += [run_case(0.125, 16, 1.1, v) for v in VARIANTS[1:]]
    graded = [c for c in out if c.get("variant") == "default" and "rel_err" in c and c["resolution"] >= 16]
    worst = max((abs(c["rel_err"]) for c in graded), default=float("nan"))
    cost = scene_cost() if args.scene_cost else None
    print(json.dumps({"benchmark": "coupling_sphere_array", "cases": out, "worst_abs_rel_err": worst,
                      "bar": BAR_REL_ERR, "ok": worst <= BAR_REL_ERR, "scene_cost": cost,
                      "load_average_1min": os.getloadavg()[0]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
