"""Frozen RBC configurations: k of ``rbcsed permeability frozen-cells`` (SPH + bounce-back,
rbcsed.validation.frozen_cells) against the exact Stokes k of the same geometry (lattice Boltzmann,
rbcsed.validation.lbm_reference) at two or three voxel spacings (bar: |k_sph / k_lbm - 1| <= 10 %, k_lbm at the
finest spacing).

Configurations: Evans-Fung cells (162 vertices, the demo's) at random positions and orientations (random sequential
addition, rbcsed.validation.frozen_cells.random_configuration) in a 16 um box at phi 0.15-0.24 (random sequential
addition jams there), packed by the scenes' packer at phi 0.30-0.45
(rbcsed.validation.frozen_cells.packed_configuration: random positions and orientations, rigid then deformable
compression), and the last frames of the demo scenes (``make run``; equilibrium scenes start from random dispersed
packings, compressed) at phi 0.35 and 0.45, read with rbcsed.validation.frozen_cells.scene_last_frame.

    .venv/bin/python benchmarks/frozen_cells_vs_lbm.py [--only random|packed|demo|disc] [--phi 0.35 ...]
        [--spacings 0.4 0.32] [--runs DIR] [--axes x y z]

One JSON line per configuration: phi_mesh, phi_hydrodynamic, k_sph (+- err, stationary, leaks), k_lbm at each
spacing, lbm_convergence_rel (the change of k_lbm between its two finest spacings), ratio k_sph / k_lbm(finest), wall
times. Measured on a shared 2-core machine: wall times are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

RANDOM = [  # (phi, seed): random sequential addition (jams at ~0.24 in a 16 um box)
    (0.15, 1), (0.20, 2), (0.25, 3),
]
PACKED = [(0.30, 11), (0.35, 12), (0.45, 13)]  # (phi, seed): the scenes' packer (rigid, then deformable compression)
DEMO = [("sedimentation", 0.45), ("sedimentation", 0.35), ("equilibrium", 0.45)]
DISC_BOXES_UM = (10.0, 14.0)
"""``--only disc``: one undeformed Evans-Fung cell (162 vertices, its axis along z) centred in a periodic cube of each
side, a simple cubic array of aligned discs (phi 0.089 at 10 um, rims 2.2 um apart; 0.033 at 14 um, 6.2 um apart).
With ``--axes x z`` it separates the flow past a disc face-on (z) from edge-on (x), which the random configurations
mix. ``--phi`` does not apply; the 14 um box's lbmpy runs take ~10 min."""
DEFAULT_RUNS = Path("results/runs")  # make run's scenes, relative to the repository root


def remeshed(cells, nv: int):
    """The same rigid cells with ``nv``-vertex meshes: each cell's rotation and centre are recovered from its
    162-vertex template (Kabsch; random configurations are rigid copies of it) and applied to the finer template.
    The finer mesh follows the Evans-Fung surface more closely, so phi grows a little (0.240 -> 0.249 at 642)."""
    import numpy as np

    from rbcsed.components.mesh import biconcave_mesh
    from rbcsed.core.constants import EVANS_FUNG_R0_UM
    from rbcsed.validation import frozen_cells as fc

    coarse = biconcave_mesh(162, radius_um=EVANS_FUNG_R0_UM)
    v0 = coarse.vertices_um - coarse.vertices_um.mean(axis=0)
    fine = biconcave_mesh(nv, radius_um=EVANS_FUNG_R0_UM)
    w0 = fine.vertices_um - fine.vertices_um.mean(axis=0)
    out = []
    for v, _ in cells.cells:
        centre = v.mean(axis=0)
        u, _, vt = np.linalg.svd(v0.T @ (v - centre))
        rot = vt.T @ np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
        if np.abs(v0 @ rot.T + centre - v).max() > 1e-6:
            raise SystemExit("--nv: a cell is not a rigid copy of the 162-vertex template")
        out.append((w0 @ rot.T + centre, fine.triangles.copy()))
    return fc.check_cells(out, cells.box_um)


def configurations(only, runs: Path, box_um: float, phis=None, nv: int | None = None):
    from rbcsed.core.constants import RANDOM_CELLS_MIN_GAP_UM
    from rbcsed.validation import frozen_cells as fc
    def wanted(phi):
        return phis is None or any(abs(phi - p) < 1e-9 for p in phis)

    if only in (None, "random"):
        for phi, seed in filter(lambda c: wanted(c[0]), RANDOM):
            cells = fc.random_configuration(phi, box_um, seed=seed, min_gap_um=RANDOM_CELLS_MIN_GAP_UM)
            meta = {"source": "random", "phi_target": phi, "seed": seed, "box_um": box_um}
            if nv is not None:
                cells = remeshed(cells, nv)
                meta.update(nv=nv, mean_edge_um=cells.mean_edge_um)
            yield meta, cells
    if only in (None, "packed"):
        for phi, seed in filter(lambda c: wanted(c[0]), PACKED):
            yield {"source": "packed", "phi_target": phi, "seed": seed}, \
                fc.packed_configuration(phi, box_um, seed=seed)
    if only == "disc":  # opt-in: not part of the default set (the 5.2 table)
        import numpy as np

        from rbcsed.components.mesh import biconcave_mesh
        from rbcsed.core.constants import EVANS_FUNG_R0_UM
        for side in DISC_BOXES_UM:
            m = biconcave_mesh(162, radius_um=EVANS_FUNG_R0_UM)
            v = m.vertices_um - m.vertices_um.mean(axis=0) + side / 2.0
            yield {"source": "disc", "box_um": side}, fc.check_cells([(v, m.triangles.copy())], np.full(3, side))
    if only in (None, "demo"):
        for kind, phi in filter(lambda c: wanted(c[1]), DEMO):
            d = runs / f"kind~{kind}" / f"phi~{phi}" / "epsilon_kBT~2.5" / "seed~1" / "scene"
            if (d / "traj.dcd").is_file():
                yield {"source": f"demo {kind}", "phi_target": phi, "scene": str(d)}, fc.scene_last_frame(d)
            else:
                print(json.dumps({"source": f"demo {kind}", "phi_target": phi, "skipped": f"no {d}/traj.dcd"}))


def compare(meta: dict, cells, spacings, axis: str = "z", dt_cap_us: float | None = None,
            sph_spacing_um: float = 1.0, reynolds: float | None = None, run_sph: bool = True,
            masks: dict | None = None) -> dict:
    """One JSON record: the SPH k of ``cells`` along ``axis`` and the lbmpy k at each voxel spacing. ``masks``
    (spacing -> ``lbm_reference.voxels`` result) keeps the voxel masks between calls on the same cells, so that
    ``--axes`` voxelises each configuration once per spacing, not once per axis."""
    from rbcsed.core.constants import SCENE_DT_US
    from rbcsed.validation import frozen_cells as fc
    from rbcsed.validation import lbm_reference as lb
    out = dict(meta)
    out.update(n_cells=cells.n_cells, phi_mesh=cells.phi_mesh, box_um=cells.box_um.tolist(), axis=axis)
    out.update(k_sph_um2=None)  # --no-sph: the reference only
    if run_sph:
        try:
            sph = fc.measure(cells, axis=axis, spacing_um=sph_spacing_um,
                             reynolds=fc.DEFAULT_REYNOLDS if reynolds is None else reynolds,
                             dt_cap_us=SCENE_DT_US if dt_cap_us is None else dt_cap_us)
        except Exception as exc:  # noqa: BLE001 (reported, the reference still runs)
            out.update(sph_error=str(exc)[:300])
        else:
            out.update(sph_spacing_um=sph.spacing_um, k_sph_um2=sph.k_um2, k_sph_err_um2=sph.k_err_um2,
                       phi_hydrodynamic=sph.phi_hydrodynamic, sph_stationary=sph.stationary,
                       sph_drift_rel=sph.k_drift_rel, sph_wall_s=sph.wall_s, sph_steps=sph.steps, sph_dt_us=sph.dt_us,
                       sph_leak=sph.leak_plasma_in + sph.leak_cytoplasm_out,
                       sph_collisions_per_step=sph.collisions_per_step, sph_reynolds=sph.reynolds,
                       sph_acceleration_um_per_us2=sph.acceleration_um_per_us2)
    k_lbm = {}
    masks = {} if masks is None else masks
    for dx in spacings:
        if dx not in masks:
            masks[dx] = lb.voxels(cells, dx)
        solid, voxel_um, t_vox = masks[dx]
        res = lb.solve(solid, spacing_um=voxel_um, axis=axis, rel_tol=1e-6)
        k_lbm[f"{res.spacing_um:.4g}"] = {"k_um2": res.k_um2, "phi_voxels": res.phi_voxels, "steps": res.steps,
                                          "converged": res.converged, "wall_s": res.wall_s, "voxelise_s": t_vox}
    out["k_lbm"] = k_lbm
    by_dx = sorted(k_lbm, key=float)
    out["k_lbm_finest_um2"] = k_lbm[by_dx[0]]["k_um2"]
    if len(by_dx) > 1:  # the reference's own convergence: the change between its two finest spacings
        out["lbm_convergence_rel"] = k_lbm[by_dx[1]]["k_um2"] / k_lbm[by_dx[0]]["k_um2"] - 1.0
    if out.get("k_sph_um2"):
        out["ratio"] = out["k_sph_um2"] / out["k_lbm_finest_um2"]
        out["within_10pct"] = abs(out["ratio"] - 1.0) <= 0.10
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", choices=["random", "packed", "demo", "disc"], default=None,
                   help="one family of configurations (default: random, packed and demo; disc only when asked)")
    p.add_argument("--phi", nargs="+", type=float, default=None, help="only the configurations of these phi targets")
    p.add_argument("--sph-spacing-um", type=float, default=1.0, help="SPH particle spacing (default 1 um: the scenes')")
    p.add_argument("--dt-cap-us", type=float, default=None, help="cap of the SPH timestep (default: the scenes')")
    p.add_argument("--spacings", nargs="+", type=float, default=[0.4, 0.32])
    p.add_argument("--reynolds", type=float, default=None,
                   help="Reynolds number that sets the SPH drive "
                        "(default: rbcsed.validation.frozen_cells.DEFAULT_REYNOLDS)")
    p.add_argument("--no-sph", action="store_true", help="the lbmpy reference only (its convergence in voxel size)")
    p.add_argument("--box-um", type=float, default=16.0)
    p.add_argument("--nv", type=int, default=None,
                   help="random configurations only: the same cells with this many vertices each (default 162)")
    p.add_argument("--runs", type=Path, default=DEFAULT_RUNS)
    p.add_argument("--axes", nargs="+", choices=["x", "y", "z"], default=["z"],
                   help="flow directions, one JSON line each (default z; x y z shows the anisotropy of k)")
    args = p.parse_args(argv)
    if args.nv is not None and args.only != "random":
        raise SystemExit(f"--nv {args.nv}: needs --only random (packed and demo cells are deformed)")
    for meta, cells in configurations(args.only, args.runs, args.box_um, args.phi, args.nv):
        masks = {}  # one voxelisation per spacing, shared by the axes
        for axis in args.axes:
            print(json.dumps(compare(meta, cells, args.spacings, axis=axis, dt_cap_us=args.dt_cap_us,
                                       sph_spacing_um=args.sph_spacing_um, reynolds=args.reynolds,
                                       run_sph=not args.no_sph, masks=masks)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
