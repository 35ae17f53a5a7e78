"""Equilibration and the effect of the attraction, measured on the demo's equilibrium scene.

Three equilibrium scenes of the demo preset (config/config.yaml, 20 um box, 162-vertex cells, implicit solvent,
weak Langevin friction) at one phi (default 0.25), each run for the preset's duration (2 tau_cell_motion) or
``--tau T``:

* ``dispersed_eps2.5``: today's start, single cells packed at random, epsilon = 2.5 kBT;
* ``rouleaux_eps2.5``: the cells pre-stacked in rouleaux of 3 (``run.initial_structure: rouleaux``), 2.5 kBT;
* ``dispersed_eps0``: the dispersed start without attraction;
* ``rouleaux_eps0``: the rouleaux start without attraction (does the sampler itself forget its start?);
* ``dispersed_eps0.25`` ... ``rouleaux_eps1.5`` (opt-in): weaker attractions (0.25, 0.5, 1 and 1.5 kBT).

Each is analysed over the second half of its frames (``rbcsed analyze percolation --start``: the sampling window
after the equilibration). Printed, one JSON line: the observables of each run, and two comparisons
(``rbcsed.pipeline.analysis.structure.structure_difference``, difference in combined standard errors):

* ``equilibration``: dispersed vs rouleaux start at 2.5 kBT; the mean contact number and the
  largest-cluster fraction must agree within 2 standard errors (``pass``);
* ``equilibration_eps0``: the same for the two starts without attraction (a reversible system: what the
  dynamics can forget in the run, apart from the attraction's aging);
* ``attraction``: 0 vs 2.5 kBT from the same start; the mean contact number, the face-to-face fraction
  and the weight-average cluster size must differ by more than 5 standard errors (``pass``);
* ``attraction_rouleaux_start``: the same bar from the rouleaux start (do the stacks last without attraction?).

The attraction is the demo preset's (Morse, r0 0.3 um, width 0.5 um, cutoff 1.2 um) or, with ``--potential gauss``,
the smooth one (:mod:`rbcsed.components.adhesion`; ``--potential morse`` forces Morse). Contacts are counted within
the potential's contact distance (``rbcsed.components.adhesion.contact_distance_um``: 1.64 um for gauss, the 1.2 um
cutoff for morse), the same for epsilon 0 and 2.5.

``--anneal-tau T`` (with ``rouleaux_eps0`` and ``dispersed_eps0`` in ``--only``) then switches the attraction on:
each epsilon-0 run (its continuation, if any) goes on from its last frame at 2.5 kBT for T tau_cell_motion, and a
last JSON line compares the two annealed gels (``equilibration_annealed``, the 2-sigma bar): whether the starts
still differ once a melt without attraction has come before the aggregation.

``--continue-tau T`` then continues each run from its last frame (``rbcsed scene render --start-from``: positions
kept, a fresh thermalisation, the seed + ``CONTINUATION_SEED_OFFSET`` so that the noise is new) for T more
tau_cell_motion, analyses the second half of each
continuation and prints a second JSON line with the same comparisons (``--only`` limits both to some runs).

``--box-um L`` runs the same scenes in a periodic box of edge L (um) instead of the demo's 20 um, at the same phi
(so with (L / 20)^3 times the cells): docs/scenes.md section 8 measured the face-to-face fraction at phi 0.25 in a
30 um box, where the smooth attraction makes stacks that it does not make in the demo box.

Runs are reused when their folder holds a healthy run of the same spec (delete the folder to rerun).

    .venv/bin/python benchmarks/equilibration.py [--phi 0.25] [--np 2] [--potential preset|morse|gauss] [--tau T]
                                                 [--box-um L] [--out results/benchmarks/equilibration]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

from rbcsed.core.constants import PAPER_ATTRACTION_KBT
from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.analysis.structure import COMPARED, structure_difference
from rbcsed.pipeline.config import load_config
from rbcsed.pipeline.scene.compose import SceneRecord, compose
from rbcsed.pipeline.scene.health import HealthRecord
from rbcsed.pipeline.scene.run import run_scene
from rbcsed.pipeline.scene.spec import SceneSpec, from_workflow_config

STARTS = {"dispersed": {"run": {"initial_structure": "dispersed"}},
          "rouleaux": {"run": {"initial_structure": "rouleaux", "rouleau_length": 3}}}
"""The two starting states (spec overrides)."""
WEAK_EPSILONS_KBT = (0.25, 0.5, 1.0, 1.5)
"""Opt-in attractions weaker than the paper's (``dispersed_eps0.25`` ... ``rouleaux_eps1.5``): is there a reversible
window in which the attraction selects face-to-face stacks, and where does aging set in? (docs/scenes.md section 8;
at 2.5 kBT every contact is for good.)"""
VARIANTS = {f"{start}_eps{eps:g}": (overrides, float(eps))
            for eps in (2.5, 0, *WEAK_EPSILONS_KBT) for start, overrides in STARTS.items()}
"""Run name -> (spec overrides, epsilon in kBT): every start at 2.5 kBT, 0 and the weak epsilons."""
DEFAULT_VARIANTS = ("dispersed_eps2.5", "rouleaux_eps2.5", "dispersed_eps0")
"""The runs made without ``--only`` (``rouleaux_eps0`` is opt-in)."""
EQUILIBRATION_KEYS = ("mean_contacts", "largest_cluster_fraction_mean")
ATTRACTION_KEYS = ("mean_contacts", "face_to_face_fraction", "weight_average_cluster_size")


MORSE = {"attraction": {"potential": "morse", "r0_um": 0.3, "width_um": 0.5, "cutoff_um": 1.2}}
"""The Morse attraction (``--potential morse``; the presets' choice)."""
GAUSS = {"attraction": {"potential": "gauss", "repulsion_width_um": 0.5, "attraction_width_um": 0.8, "gap_um": 1.2,
                        "cutoff_um": 2.4}}
"""The smooth attraction (``--potential gauss``, rbcsed.components.adhesion; docs/scenes.md section 8)."""


CONTINUATION_SEED_OFFSET = 1000
"""A continuation's seed is the first run's plus this (its thermostat, and the thermalisation's seed + 1, then draw
new random numbers; the packing is not redone: the continuation starts from the first run's last frame)."""
ANNEAL_EPSILON_KBT = PAPER_ATTRACTION_KBT
"""The attraction switched on by ``--anneal-tau`` (the paper's and the presets' 2.5 kBT)."""


BOX_RANGE_UM = (12.0, 50.0)
"""Allowed ``--box-um``: from the smallest box the tests use to the paper's 50 um."""


def variant_spec(phi: float, overrides: dict, epsilon_kBT: float, potential: str = "preset",
                 box_um: float | None = None) -> SceneSpec:
    cfg = load_config(overrides={"preset": "demo"})
    spec = from_workflow_config(cfg["scene"], kind="equilibrium", phi=phi, epsilon_kBT=epsilon_kBT, seed=1)
    if potential == "morse":
        spec = spec.with_overrides(MORSE)
    elif potential == "gauss":
        spec = spec.with_overrides(GAUSS)
    if box_um is not None:  # another box edge, same phi (docs/scenes.md section 8, the 30 um box)
        spec = spec.with_overrides({"box": {"L_um": float(box_um)}})
    return spec.with_overrides(overrides)


def ensure_run(spec: SceneSpec, scene_dir: Path, np: int, start_from: Path | None = None, packing=None) -> float:
    """Render and run the scene unless ``scene_dir`` already holds a healthy run of this spec; the wall time."""
    resolved = scene_dir / "scene.json"
    health = scene_dir / "health.json"
    if resolved.exists() and health.exists():
        try:
            done, h = SceneRecord.read(resolved), HealthRecord.read(health)
        except ParameterError:  # a record of another version: run again
            done = h = None
        same = done is not None and json.loads(json.dumps(done.spec.to_json())) == json.loads(
            json.dumps(spec.to_json()))
        if same and h.healthy:
            return float(h.wall_s if h.wall_s is not None else float("nan"))
    if start_from is not None:
        from rbcsed.components.cellshape import cell_template
        from rbcsed.pipeline.scene.packing import packing_from_scene

        # a continuation draws new noise (seed + CONTINUATION_SEED_OFFSET): the seed may differ from the first run's
        packing = packing_from_scene(start_from, spec, cell_template(spec.cells.vertices_per_cell), new_noise=True)
    compose(spec, packing=packing).write(scene_dir)
    t0 = time.perf_counter()
    record = run_scene(scene_dir, np=np)
    if not record.healthy:
        raise SystemExit(f"{scene_dir}: {record.cause}: {record.message}")
    return time.perf_counter() - t0


def vertices_inside_other_cells(scene_dir: Path, every: int = 4) -> dict:
    """Excluded volume: in every ``every``-th trajectory frame, the vertices of one cell that lie inside another
    (winding number, :func:`rbcsed.core.geometry.inside_closed_surface`; cells unwrapped by the minimum image about
    their first vertex). A vertex through another cell's triangle ends up inside it, so 0 means no crossing was seen."""
    import numpy as np

    from rbcsed.components.cellshape import cell_template
    from rbcsed.core.geometry import image_shift, inside_closed_surface
    from rbcsed.pipeline.analysis.universe import open_scene

    resolved = SceneRecord.read(scene_dir / "scene.json")
    u = open_scene(scene_dir / "topology.data", scene_dir / "traj.dcd")
    nv = resolved.spec.cells.vertices_per_cell
    triangles = cell_template(nv).triangles
    worst, frames = 0, 0
    for ts in u.trajectory[::every]:
        box = ts.dimensions[:3]
        x = u.atoms.positions.astype(float).reshape(-1, nv, 3)
        x = x - box * image_shift(x - x[:, :1], box)  # each cell whole (minimum image to its first vertex)
        flat = x.reshape(-1, 3)
        owner = np.repeat(np.arange(len(x)), nv)
        inside = 0
        for i in range(len(x)):
            others = owner != i
            inside += int(inside_closed_surface(flat[others], x[i], triangles, box_um=box).sum())
        worst, frames = max(worst, inside), frames + 1
    return {"vertices_inside_other_cells_max": worst, "frames_checked": frames}


def analyse(scene_dir: Path) -> dict:
    """``rbcsed analyze percolation`` over the second half of the frames, plus the whole-run RMS displacement."""
    scene = SceneRecord.read(scene_dir / "scene.json")
    n_frames = scene.derived["n_steps"] // scene.spec.output.trajectory_every + 1
    rbcsed = str(Path(sys.executable).with_name("rbcsed"))
    common = [rbcsed, "analyze", "percolation", str(scene_dir / "topology.data"), str(scene_dir / "traj.dcd"),
              "--spec", str(scene_dir / "scene.json"), "--json"]
    half = json.loads(subprocess.run(common + ["--start", str(n_frames // 2)], check=True, capture_output=True,
                                     text=True).stdout)
    whole = json.loads(subprocess.run(common, check=True, capture_output=True, text=True).stdout)
    half["rms_displacement_whole_run_um"] = whole["rms_displacement_um"]
    half["frames_total"] = n_frames
    half.update(vertices_inside_other_cells(scene_dir))
    return half


def _compared_fields(run: dict) -> SimpleNamespace:
    """The fields structure_difference compares, of a measured run (null: not determined, NaN)."""
    return SimpleNamespace(**{k: (math.nan if run.get(k) is None else run[k]) for pair in COMPARED for k in pair})


def compare(a: dict, b: dict, keys, bar: float, above: bool) -> dict:
    diff = {k: v for k, v in structure_difference(_compared_fields(a), _compared_fields(b)).items() if k in keys}
    ok = all((d["sigma"] > bar) if above else (d["sigma"] <= bar) for d in diff.values())
    return {"bar_sigma": bar, "must_differ": above, "pass": ok and len(diff) == len(keys), "observables": diff}


KEEP = ("mean_contacts", "mean_contacts_err", "face_to_face_fraction", "face_to_face_fraction_err",
        "largest_cluster_fraction_mean", "largest_cluster_fraction_err", "weight_average_cluster_size",
        "weight_average_cluster_size_err", "p_percolating", "rms_displacement_um", "rms_displacement_whole_run_um",
        "frames", "frames_total", "n_cells", "wall_s", "simulated_time_us", "simulated_time_over_tau_cell_motion",
        "cluster_size_distribution", "cutoff_um", "stationarity", "vertices_inside_other_cells_max",
        "frames_checked")


def measure(name: str, spec: SceneSpec, scene_dir: Path, np: int, start_from: Path | None = None,
            packing=None) -> dict:
    wall = ensure_run(spec, scene_dir, np, start_from, packing)
    res = analyse(scene_dir)
    ts = SceneRecord.read(scene_dir / "scene.json").time_scales
    res.update(wall_s=wall, simulated_time_us=ts.simulated_time_us,
               simulated_time_over_tau_cell_motion=ts.simulated_time_over_run_unit)
    return {k: res.get(k) for k in KEEP}


EQUILIBRATION_BAR = (EQUILIBRATION_KEYS, 2.0, False)
ATTRACTION_BAR = (ATTRACTION_KEYS, 5.0, True)
COMPARISONS = {
    "equilibration": ("dispersed_eps2.5", "rouleaux_eps2.5", EQUILIBRATION_BAR),
    "equilibration_eps0": ("dispersed_eps0", "rouleaux_eps0", EQUILIBRATION_BAR),
    "attraction": ("dispersed_eps0", "dispersed_eps2.5", ATTRACTION_BAR),
    "attraction_rouleaux_start": ("rouleaux_eps0", "rouleaux_eps2.5", ATTRACTION_BAR),  # do stacks, once there, last?
    **{name: pair for eps in WEAK_EPSILONS_KBT for name, pair in (
        (f"equilibration_eps{eps:g}", (f"dispersed_eps{eps:g}", f"rouleaux_eps{eps:g}", EQUILIBRATION_BAR)),
        (f"attraction_eps{eps:g}", ("dispersed_eps0", f"dispersed_eps{eps:g}", ATTRACTION_BAR)))},
}
"""Comparison name -> (run a, run b, (keys, bar in standard errors, must differ)); made when both runs exist."""


def comparisons(runs: dict, suffix: str = "") -> dict:
    return {name: compare(runs[a + suffix], runs[b + suffix], *bar) for name, (a, b, bar) in COMPARISONS.items()
            if a + suffix in runs and b + suffix in runs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phi", type=float, default=0.25)
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--potential", choices=("preset", "morse", "gauss"), default="preset")
    ap.add_argument("--tau", type=float, default=None, help="run length in tau_cell_motion (default: the demo "
                                                            "preset's)")
    ap.add_argument("--continue-tau", type=float, default=None, help="continue each run for this many more "
                                                                     "tau_cell_motion")
    ap.add_argument("--anneal-tau", type=float, default=None, help="then continue each epsilon-0 run (or its "
                                                                   "continuation) at 2.5 kBT for this many "
                                                                   "tau_cell_motion")
    ap.add_argument("--only", nargs="+", choices=tuple(VARIANTS), default=DEFAULT_VARIANTS)
    ap.add_argument("--box-um", type=float, default=None,
                    help="periodic box edge in um, same phi (default: the demo preset's 20 um)")
    ap.add_argument("--out", default="results/benchmarks/equilibration")
    args = ap.parse_args()
    if args.box_um is not None and not BOX_RANGE_UM[0] <= args.box_um <= BOX_RANGE_UM[1]:
        raise SystemExit(f"--box-um: {args.box_um} must be in [{BOX_RANGE_UM[0]:g}, {BOX_RANGE_UM[1]:g}] um")
    if args.continue_tau is not None and not 0.0 < args.continue_tau <= 20.0:
        raise SystemExit(f"--continue-tau: {args.continue_tau} must be in (0, 20] tau_cell_motion")
    if args.anneal_tau is not None and not 0.0 < args.anneal_tau <= 20.0:
        raise SystemExit(f"--anneal-tau: {args.anneal_tau} must be in (0, 20] tau_cell_motion")
    if args.tau is not None and not 0.0 < args.tau <= 20.0:
        raise SystemExit(f"--tau: {args.tau} must be in (0, 20] tau_cell_motion")
    length = {} if args.tau is None else {"run": {"duration_tau": args.tau}}
    out = Path(args.out)
    runs = {}
    for name in args.only:
        overrides, eps = VARIANTS[name]
        spec = variant_spec(args.phi, overrides, eps, args.potential, args.box_um).with_overrides(length)
        runs[name] = measure(name, spec, out / name, args.np)
    print(json.dumps({"benchmark": "equilibration", "phi": args.phi, "potential": args.potential,
                      "box_um": args.box_um, "runs": runs,
                      **comparisons(runs)}), flush=True)
    if args.continue_tau is not None:
        continue_runs(args, length, out)
    if args.anneal_tau is not None:
        anneal_runs(args, length, out)


def anneal_runs(args, length: dict, out: Path) -> None:
    """The epsilon-0 runs (their continuations with ``--continue-tau``) go on at 2.5 kBT (module docstring)."""
    from rbcsed.components.cellshape import cell_template
    from rbcsed.pipeline.scene.packing import packing_from_scene

    annealed = {}
    for name in (n for n in args.only if n.endswith("_eps0")):
        overrides, eps = VARIANTS[name]
        first = variant_spec(args.phi, overrides, eps, args.potential, args.box_um).with_overrides(length)
        melt, melt_dir = first, out / name
        if args.continue_tau is not None:
            melt = first.with_overrides({"run": {"duration_tau": args.continue_tau},
                                         "seed": first.seed + CONTINUATION_SEED_OFFSET})
            melt_dir = out / f"{name}+cont"
        # read with the melt's own spec (same attraction), then compose the same cells with the attraction on
        packing = packing_from_scene(melt_dir, melt, cell_template(melt.cells.vertices_per_cell))
        spec = variant_spec(args.phi, overrides, ANNEAL_EPSILON_KBT, args.potential, args.box_um).with_overrides(
            {"run": {"duration_tau": args.anneal_tau}, "seed": melt.seed})
        annealed[name] = measure(name, spec, out / f"{name}+anneal", args.np, packing=packing)
    line = {"benchmark": "equilibration_annealed", "phi": args.phi, "potential": args.potential,
            "box_um": args.box_um, "melt_tau": (args.tau, args.continue_tau), "anneal_tau": args.anneal_tau,
            "runs": annealed}
    if "dispersed_eps0" in annealed and "rouleaux_eps0" in annealed:
        line["equilibration_annealed"] = compare(annealed["dispersed_eps0"], annealed["rouleaux_eps0"],
                                                 EQUILIBRATION_KEYS, 2.0, False)
    print(json.dumps(line), flush=True)


def continue_runs(args, length: dict, out: Path) -> None:
    """Each run continued from its last frame with fresh noise (``--continue-tau``)."""
    cont = {}
    for name in args.only:
        overrides, eps = VARIANTS[name]
        first = variant_spec(args.phi, overrides, eps, args.potential, args.box_um)
        # a fresh Langevin stream: the same seed would replay the first run's noise (CONTINUATION_SEED_OFFSET)
        spec = first.with_overrides({"run": {"duration_tau": args.continue_tau},
                                     "seed": first.seed + CONTINUATION_SEED_OFFSET})
        cont[name + "+cont"] = measure(name, spec, out / f"{name}+cont", args.np, start_from=out / name)
    print(json.dumps({"benchmark": "equilibration_continued", "phi": args.phi, "potential": args.potential,
                      "box_um": args.box_um,
                      "continue_tau": args.continue_tau, "runs": cont, **comparisons(cont, "+cont")}))


if __name__ == "__main__":
    main()
