"""``rbcsed analyze ...``: observables of simulated scenes.

    rbcsed analyze percolation TOPOLOGY TRAJECTORY [--cutoff UM] [--spec SPEC] [--per-frame CSV] --json
    rbcsed analyze snapshot TOPOLOGY TRAJECTORY --out PNG [--frame -1] [--cutoff UM] [--spec SPEC] [--json]
    rbcsed analyze compare-structure PERCOLATION_A.json PERCOLATION_B.json [--json]
    rbcsed analyze permeability SERIES METADATA.json [--out RESULT.json] --json
    rbcsed analyze permeability-table RESULT.json ... --out TABLE.csv [--combine-seeds] [--json]
    rbcsed analyze convergence [--k SERIES METADATA.json] [--p PER_FRAME.csv --frame-dt-us DT --wall-s S]
                               [--out CSV] [--plot PNG] [--json]
"""

from __future__ import annotations

import json
import math

from rbcsed.core.constants import CONTACT_CUTOFF_UM
from rbcsed.core.errors import ParameterError, check_range

DEFAULT_CONTACT_CUTOFF_UM = CONTACT_CUTOFF_UM
"""Contact distance when neither --cutoff nor a scene spec gives one: the default Morse cutoff of the scene spec
(``attraction.cutoff_um``), i.e. the range over which the cells attract each other."""


def _clean(obj):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dump_json(doc) -> str:
    return json.dumps(_clean(doc))


def contact_cutoff_from_spec(path) -> float:
    """The contact distance of a scene: the range of its attraction
    (:func:`rbcsed.components.adhesion.contact_distance_um`: ``attraction.cutoff_um`` for the Morse potential, the
    half-depth gap for ``gauss``).

    Parameters
    ----------
    path : str or Path
        A scene spec YAML (only its ``attraction`` section is read) or, for a ``.json`` file, the scene record
        ``scene.json`` of ``rbcsed scene render`` (:class:`rbcsed.pipeline.scene.compose.SceneRecord`).

    Returns
    -------
    float
        The contact distance in um.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the file is unusable or lacks ``attraction.cutoff_um``.
    """
    from pathlib import Path

    from rbcsed.components.adhesion import contact_distance_um
    from rbcsed.core.errors import as_float
    from rbcsed.core.inputs import InputError, read_yaml
    from rbcsed.pipeline.scene.spec import AttractionSpec

    if Path(path).suffix == ".json":
        from rbcsed.pipeline.scene.compose import SceneRecord

        return contact_distance_um(SceneRecord.read(path).spec.attraction)
    spec = read_yaml(path, "--spec")
    try:
        section = dict(spec["attraction"])
        value = section["cutoff_um"]
    except (KeyError, TypeError, ValueError):
        raise InputError(path, "key attraction.cutoff_um", "is missing (needed for the contact cutoff)") from None
    if isinstance(value, (str, bool)):
        raise InputError(path, "key attraction.cutoff_um", "must be a number", value, show_value=True)
    section["cutoff_um"] = as_float(f"{path}: attraction.cutoff_um", value)
    if section.get("potential", "morse") == "morse":
        return section["cutoff_um"]
    known = {k: v for k, v in section.items() if k in AttractionSpec.__dataclass_fields__}
    attraction = AttractionSpec(**known)
    attraction.validate()
    return contact_distance_um(attraction)


def check_axes(text: str) -> tuple[str, ...]:
    """``--axes``: a non-empty set of x, y, z, each at most once."""
    axes = tuple(str(text).strip().lower())
    if not axes or any(a not in "xyz" for a in axes) or len(set(axes)) != len(axes):
        raise ParameterError("--axes", text, "must be one or more of x, y, z, each once (e.g. xy)")
    return axes


def check_frames(start, stop, step) -> None:
    """``--start/--stop/--step`` of a trajectory analysis: frame indices >= 0, start < stop, step >= 1."""
    for name, value in (("--start", start), ("--stop", stop)):
        if value is not None and value < 0:
            raise ParameterError(name, value, "must be >= 0 (a frame index)")
    if step is not None and step < 1:
        raise ParameterError("--step", step, "must be >= 1")
    if start is not None and stop is not None and stop <= start:
        raise ParameterError("--stop", stop, f"must be > --start = {start}")


def register(subparsers) -> None:
    p = subparsers.add_parser("analyze", help="analyses of scene outputs (percolation, permeability, errors)")
    sub = p.add_subparsers(dest="analysis", metavar="ANALYSIS")

    pc = sub.add_parser("percolation", help="percolation probability of the largest cell cluster (Fig. 1e)")
    pc.add_argument("topology", help="membrane-only LAMMPS DATA file (molecule ID = cell)")
    pc.add_argument("trajectory", help="DCD of the same atoms")
    pc.add_argument("--cutoff", type=float, default=None,
                    help="contact distance in um (default: attraction.cutoff_um of --spec, else "
                         f"{DEFAULT_CONTACT_CUTOFF_UM})")
    pc.add_argument("--spec", default=None, help="the scene's resolved spec (YAML/JSON) for the default cutoff")
    pc.add_argument("--atom-style", default="id resid type x y z", help="columns of the DATA file's Atoms section")
    pc.add_argument("--axes", default="xy", help="axes along which the largest cluster must wrap (default xy)")
    pc.add_argument("--start", type=int, default=None)
    pc.add_argument("--stop", type=int, default=None)
    pc.add_argument("--step", type=int, default=None)
    pc.add_argument("--per-frame", default=None, help="write the per-frame results to this CSV")
    pc.add_argument("--json", action="store_true", help="print one JSON document")
    pc.set_defaults(func=run_percolation)

    sn = sub.add_parser("snapshot", help="picture of one frame: shaded cells coloured by cluster, box outline")
    sn.add_argument("topology", help="membrane-only LAMMPS DATA file with the mesh bonds (molecule ID = cell)")
    sn.add_argument("trajectory", help="DCD of the same atoms")
    sn.add_argument("--out", required=True, help="PNG to write")
    sn.add_argument("--frame", type=int, default=-1, help="frame index (default -1: the last)")
    sn.add_argument("--cutoff", type=float, default=None,
                    help="contact distance of the clusters in um (default as for percolation)")
    sn.add_argument("--spec", default=None, help="the scene's resolved spec (YAML/JSON) for the default cutoff")
    sn.add_argument("--atom-style", default="id resid type x y z", help="columns of the DATA file's Atoms section")
    sn.add_argument("--title", default="", help="first line of the picture's title")
    sn.add_argument("--json", action="store_true", help="print one JSON document")
    sn.set_defaults(func=run_snapshot)

    cs = sub.add_parser("compare-structure",
                        help="difference of two runs' structure (contacts, face to face, cluster sizes) in sigmas")
    cs.add_argument("a", help="percolation JSON of run A ('rbcsed analyze percolation --json')")
    cs.add_argument("b", help="percolation JSON of run B")
    cs.add_argument("--json", action="store_true")
    cs.set_defaults(func=run_compare_structure)

    pm = sub.add_parser("permeability", help="k of one sedimentation run (Fig. 3b) with its error and cost")
    pm.add_argument("series", help="fix ave/time file with columns TimeStep v_vrel_z [v_fbody_z]")
    pm.add_argument("metadata", help="run metadata JSON (phi, viscosity_pg_per_um_us, dt_us, wall_s, ...)")
    pm.add_argument("--n-blocks", type=int, default=None, help="fixed number of blocks (default: automatic)")
    pm.add_argument("--out", default=None, help="also write the result JSON here")
    pm.add_argument("--json", action="store_true")
    pm.set_defaults(func=run_permeability)

    pt = sub.add_parser("permeability-table", help="table k(phi) from per-run results")
    pt.add_argument("results", nargs="+", help="result JSONs of 'rbcsed analyze permeability --out'")
    pt.add_argument("--out", required=True, help="CSV to write (columns phi,k_um2,k_err_um2,...)")
    pt.add_argument("--combine-seeds", action="store_true", help="one row per phi (inverse-variance mean)")
    pt.add_argument("--json", action="store_true")
    pt.set_defaults(func=run_permeability_table)

    cv = sub.add_parser("convergence", help="standard error of k and p against simulated and wall time")
    cv.add_argument("--k", nargs=2, metavar=("SERIES", "METADATA"), default=None)
    cv.add_argument("--p", default=None, metavar="PER_FRAME_CSV",
                    help="per-frame CSV of 'analyze percolation --per-frame'")
    cv.add_argument("--frame-dt-us", type=float, default=None, help="simulated time between analysed frames")
    cv.add_argument("--wall-s", type=float, default=None, help="wall time of the run the frames come from")
    cv.add_argument("--out", default=None, help="CSV of the table")
    cv.add_argument("--plot", default=None, help="PNG of error against wall time")
    cv.add_argument("--json", action="store_true")
    cv.set_defaults(func=run_convergence)


def _cutoff(args) -> float:
    if args.cutoff is not None:
        cutoff = args.cutoff
    elif args.spec is not None:
        cutoff = contact_cutoff_from_spec(args.spec)
    else:
        cutoff = DEFAULT_CONTACT_CUTOFF_UM
    return check_range("--cutoff", cutoff, 0.0, None, low_inclusive=False, unit="um")


def run_snapshot(args) -> int:
    from rbcsed.pipeline.analysis.snapshot import render_snapshot

    doc = render_snapshot(args.topology, args.trajectory, args.out, frame=args.frame, cutoff_um=_cutoff(args),
                          atom_style=args.atom_style, title=args.title)
    if args.json:
        print(dump_json(doc))
    else:
        print(f"{doc['out']}: frame {doc['frame']}, {doc['n_cells']} cells, {doc['n_clusters']} clusters, "
              f"{doc['n_triangles']} triangles, {doc['render_s']:.2f} s")
    return 0


def run_compare_structure(args) -> int:
    """``rbcsed analyze compare-structure``: the structure of two runs' percolation records compared, in
    standard errors (:func:`rbcsed.pipeline.analysis.structure.structure_difference`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        A bad option or input file (the CLI prints it as one line, exit code 2).
    """
    from rbcsed.pipeline.analysis.percolation import PercolationRecord
    from rbcsed.pipeline.analysis.structure import structure_difference

    diff = structure_difference(PercolationRecord.read(args.a), PercolationRecord.read(args.b))
    if args.json:
        print(dump_json(diff))
    else:
        for name, d in diff.items():
            print(f"{name}: {d['a']:.4g} +- {d['a_err']:.2g} -> {d['b']:.4g} +- {d['b_err']:.2g}: "
                  f"{d['difference']:+.3g} +- {d['difference_err']:.2g} ({d['sigma']:.1f} sigma)")
    return 0


def run_percolation(args) -> int:
    """``rbcsed analyze percolation``: the percolation record of a trajectory
    (:class:`rbcsed.pipeline.analysis.percolation.PercolationRecord`), printed with ``--json``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        A bad option or input file (the CLI prints it as one line, exit code 2).
    """
    from rbcsed.core.inputs import open_trajectory
    from rbcsed.pipeline.analysis.percolation import Percolation, PercolationRecord

    cutoff = _cutoff(args)
    axes = check_axes(args.axes)
    check_frames(args.start, args.stop, args.step)
    u = open_trajectory(args.topology, args.trajectory, atom_style=args.atom_style)
    if args.start is not None and args.start >= len(u.trajectory):
        raise ParameterError("--start", args.start, f"must be < the {len(u.trajectory)} frames of {args.trajectory}")
    perc = Percolation(u, cutoff_um=cutoff, percolation_axes=axes).run(args.start, args.stop, args.step)
    res = perc.results
    record = PercolationRecord.from_analysis(perc)
    if args.per_frame:
        import pandas as pd

        df = pd.DataFrame({
            "frame": perc.frames,
            "percolating": res.percolating.astype(int), "wraps_x": res.wraps[:, 0].astype(int),
            "wraps_y": res.wraps[:, 1].astype(int), "wraps_z": res.wraps[:, 2].astype(int),
            "percolating_extent": res.percolating_extent.astype(int),
            "criteria_disagree": res.criteria_disagree.astype(int),
            "largest_cluster_cells": res.largest_cluster_cells.astype(int),
            "largest_cluster_fraction": res.largest_cluster_fraction, "n_clusters": res.n_clusters.astype(int),
            "mean_contacts": res.mean_contacts, "face_to_face_fraction": res.face_to_face_fraction,
            "aligned_fraction": res.aligned_fraction, "rms_displacement_um": res.rms_displacement_um_t,
            "cluster_sizes": [_sizes_text(f) for f in res.cluster_size_fractions]})
        df.to_csv(args.per_frame, index=False)
    if args.json:
        print(record.dumps())
    else:
        print(f"p_percolating = {record.p_percolating:.3f} [{record.ci_low:.3f}, {record.ci_high:.3f}] over "
              f"{record.frames} frames ({record.n_independent:.1f} independent), cutoff {cutoff:g} um")
    return 0


def _sizes_text(fractions) -> str:
    """One frame's cluster sizes, largest first ("5 3 1 1"), from P(s) = s N_s / C (s = 0..C)."""
    import numpy as np

    f = np.asarray(fractions, dtype=float)
    c = f.size - 1
    s = np.arange(1, c + 1)
    counts = np.rint(f[1:] * c / s).astype(int)
    return " ".join(str(int(v)) for v in np.repeat(s, counts)[::-1])


def run_permeability(args) -> int:
    """``rbcsed analyze permeability``: the permeability record of one run
    (:class:`rbcsed.pipeline.analysis.permeability.PermeabilityResult`), written with ``--out``, printed with
    ``--json``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        A bad option or input file (the CLI prints it as one line, exit code 2).
    """
    from rbcsed.pipeline.analysis.permeability import permeability_from_run

    if args.n_blocks is not None and args.n_blocks < 2:
        raise ParameterError("--n-blocks", args.n_blocks, "must be >= 2 (an error needs two blocks)")
    r = permeability_from_run(args.series, args.metadata, n_blocks=args.n_blocks)
    if args.out:
        r.write(args.out, indent=None)
    if args.json:
        print(r.dumps())
    else:
        print(f"k = {r.k_um2:.4g} +- {r.k_err_um2:.2g} um^2 at phi = {r.phi:.3f} "
              f"({r.sim_time_us:.3g} us production, {r.wall_s:.0f} s wall, steady: {r.steady})")
    return 0


def run_permeability_table(args) -> int:
    """``rbcsed analyze permeability-table``: k(phi) from per-run permeability records, as CSV.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        A bad option or input file (the CLI prints it as one line, exit code 2).
    """
    from rbcsed.pipeline.analysis.permeability import PermeabilityResult, combine_seeds, permeability_table

    table = permeability_table([PermeabilityResult.read(path) for path in args.results])
    if args.combine_seeds:
        table = combine_seeds(table)
    table.to_csv(args.out, index=False)
    if args.json:
        print(dump_json({"rows": table.to_dict(orient="records"), "out": str(args.out)}))
    return 0


def run_convergence(args) -> int:
    import numpy as np

    from rbcsed.pipeline.analysis import convergence
    from rbcsed.pipeline.analysis.permeability import production_series

    rows = []
    if args.k is None and args.p is None:
        raise ParameterError("inputs", None, "give --k SERIES METADATA and/or --p PER_FRAME_CSV")
    if args.k is not None:
        t_us, k_t, meta = production_series(*args.k)
        dt = float(np.median(np.diff(t_us))) if t_us.size > 1 else meta.dt_us
        total_us = float(t_us[-1])  # production ends at the end of the run
        eq_us = total_us - (t_us[-1] - t_us[0])
        wall = meta.wall_s
        eq_wall = wall * eq_us / total_us if total_us > 0 else 0.0
        rows += convergence.error_vs_time_from_series("k_um2", k_t, sample_dt_us=dt, wall_s=wall,
                                                      equilibration_wall_s=eq_wall, kind="mean")
    if args.p is not None:
        from rbcsed.core.inputs import read_csv

        if args.frame_dt_us is None or args.wall_s is None:
            raise ParameterError("--frame-dt-us/--wall-s", None, "are needed with --p")
        check_range("--frame-dt-us", args.frame_dt_us, 0.0, None, low_inclusive=False, unit="us")
        check_range("--wall-s", args.wall_s, 0.0, None, unit="s")
        frames = read_csv(args.p, "--p per-frame CSV", numeric=["percolating"], min_rows=2)
        bad = ~frames["percolating"].isin([0, 1])
        if bad.any():
            raise ParameterError(f"{args.p}: column 'percolating' line {int(bad.to_numpy().argmax()) + 2}",
                                 frames["percolating"][bad].iloc[0], "must be 0 or 1")
        rows += convergence.error_vs_time_from_series("p_percolating", frames["percolating"].to_numpy(float),
                                                      sample_dt_us=args.frame_dt_us, wall_s=args.wall_s,
                                                      kind="fraction")
    if args.out:
        convergence.as_table(rows).to_csv(args.out, index=False)
    if args.plot:
        convergence.plot_error_vs_time(rows, args.plot)
    exponents = {name: convergence.scaling_exponent([r for r in rows if r["observable"] == name])
                 for name in sorted({r["observable"] for r in rows})}
    if args.json:
        print(dump_json({"rows": rows, "exponents": exponents}))
    else:
        print(convergence.as_table(rows).to_string(index=False))
    return 0
