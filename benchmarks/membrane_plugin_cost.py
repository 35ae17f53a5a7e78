"""Cost of the membrane plugin in a suspension scene: 40 cells x ~500 vertices in a Morris-SPH fluid.

The plugin's own timers (bond_style rbc/wlcpow and fix rbc/areavolume, read from the fix's global vector
elements 8 and 9) are divided by LAMMPS's loop time; LAMMPS's timing breakdown (Bond, Modify, Pair % of the
step) is reported alongside. Bar: plugin forces <= 5 % of the step.

The fluid is this benchmark's own stand-in (a simple-cubic lattice, spacing a = 0.6 um, finer than the 0.56 um membrane
edges against leakage (LAMMPS_NOTES), sph/taitwater/morris with h = 2.5 a, c0 = 10 um/us, eta = 1.2 mPa s;
LAMMPS_NOTES), membrane-fluid WCA repulsion (lj/cut, sigma 0.5 um), until the fluid component block exists. Prints one
JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np


def build_scene(workdir: Path, nv: int, n_cells: int, spacing_um: float = 1.0):
    from scipy.spatial import cKDTree

    from rbcsed.components.membrane import MembraneModuli, cell_topology, membrane_block, membrane_coefficients
    from rbcsed.components.mesh import biconcave_mesh
    from rbcsed.core.constants import EVANS_FUNG_R0_UM
    from rbcsed.lammps.datafile import LammpsData

    mesh = biconcave_mesh(nv, radius_um=EVANS_FUNG_R0_UM)
    coeffs = membrane_coefficients(mesh, MembraneModuli())
    grid = (4, 2, 5)  # 40 cells: discs stacked in z, 9 x 9 x 3.6 um cells of the lattice
    pitch = np.array([9.0, 9.0, 3.6])
    box = np.array(grid) * pitch
    centres = np.array([(i + 0.5, j + 0.5, k + 0.5) for i in range(grid[0]) for j in range(grid[1])
                        for k in range(grid[2])])[:n_cells] * pitch
    membrane = np.concatenate([mesh.vertices_um + c for c in centres])
    g = [np.arange(0.5 * spacing_um, b, spacing_um) for b in box]
    fluid = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)
    near = cKDTree(membrane, boxsize=box).query(fluid, k=1)[0] < 0.6
    fluid = fluid[~near]
    bonds, angles, dihedrals = cell_topology(mesh, coeffs, n_cells, atom_offset=len(fluid))
    n_f, n_m = len(fluid), len(membrane)
    LammpsData(
        box=np.column_stack([np.zeros(3), box]),
        positions=np.concatenate([fluid, membrane]),
        types=np.concatenate([np.ones(n_f, int), np.full(n_m, 2)]),
        masses=[1.0 * spacing_um**3, 0.2],  # fluid: rho = 1 pg/um^3
        atom_style="hybrid sph molecular",
        molecule_ids=np.concatenate([np.zeros(n_f, int), np.repeat(np.arange(1, n_cells + 1), nv)]),
        sph_rho=1.0, sph_esph=0.0, sph_cv=1.0,
        bonds=bonds, angles=angles, dihedrals=dihedrals,
    ).write(workdir / "scene.data")
    coeffs.write_local_area_file(workdir / "local_areas.txt")
    block = membrane_block(coeffs, maxdrift=0.2, local_area_file="local_areas.txt")
    return n_f, n_m, coeffs, block


FLUID_PAIR = {
    "morris": "pair_style hybrid/overlay sph/taitwater/morris lj/cut 0.5612310241546865\n"
              "pair_coeff 1 1 sph/taitwater/morris 1.0 10.0 1.2 {h}",
    "sdpd": "pair_style hybrid/overlay sdpd/taitwater/isothermal 310.0 1.2 4242 lj/cut 0.5612310241546865\n"
            "pair_coeff 1 1 sdpd/taitwater/isothermal 1.0 10.0 {h}",
}

INPUT = """units micro
atom_style hybrid sph molecular
boundary p p p
newton on
read_data scene.data
group fluid type 1
group membrane type 2
{block}
{fluid_pair}
pair_coeff 1 2 lj/cut 1.0e-4 0.5
pair_coeff 2 2 none
pair_coeff 1 1 lj/cut 0.0 0.5 0.0
comm_modify cutoff {comm_cut}
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes
fix fl fluid sph
fix mem membrane nve
timestep 0.01
thermo_style custom step pe f_rbc_av[8] f_rbc_av[9]
thermo_modify format float %.10g
thermo {steps}
run 50
run {steps}
"""


def main(argv=None) -> int:
    from rbcsed.lammps.run import run_lammps
    from rbcsed.plugin import ensure_plugin

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nv", type=int, default=500)
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--fluid", choices=["morris", "sdpd"], default="morris",
                    help="sph/taitwater/morris (deterministic) or sdpd/taitwater/isothermal (the paper's SDPD)")
    ap.add_argument("--fluid-spacing", type=float, default=0.6, help="um; 0.6 resolves the 0.56 um membrane edges")
    args = ap.parse_args(argv)
    ensure_plugin()
    wd = Path(tempfile.mkdtemp(prefix="rbcsed-plugin-cost-"))
    n_f, n_m, coeffs, block = build_scene(wd, args.nv, args.cells, args.fluid_spacing)
    h = 2.5 * args.fluid_spacing
    (wd / "in.scene").write_text(INPUT.format(block=block, comm_cut=max(h, coeffs.min_comm_cutoff_um) + 0.3,
                                               steps=args.steps, fluid_pair=FLUID_PAIR[args.fluid].format(h=h)))
    res = run_lammps(wd / "in.scene", wd, np=args.np, timeout_s=3600)
    text = res.log_text()
    # thermo lines of the second run: step, pe, fix seconds, wlcpow seconds (cumulative over both runs)
    rows = [ln.split() for ln in text.splitlines() if ln.strip() and ln.split()[0].isdigit() and len(ln.split()) == 4]
    t_fix0, t_bond0 = float(rows[-2][2]), float(rows[-2][3])
    t_fix, t_bond = float(rows[-1][2]) - t_fix0, float(rows[-1][3]) - t_bond0
    loop = res.timing["loop_s"]
    out = {
        "benchmark": "membrane_plugin_cost", "fluid": args.fluid, "np": args.np, "cells": args.cells, "nv": args.nv,
        "fluid_atoms": n_f, "membrane_atoms": n_m, "steps": res.timing.get("steps"),
        "ms_per_step": 1e3 * loop / args.steps,
        "plugin_fraction": (t_fix + t_bond) / loop,
        "fix_areavolume_fraction": t_fix / loop, "bond_wlcpow_fraction": t_bond / loop,
        "breakdown_percent": {k: v for k, v in res.timing.items() if k[0].isupper()},
        "bar_fraction": 0.05,
    }
    out["meets_bar"] = out["plugin_fraction"] <= out["bar_fraction"]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
