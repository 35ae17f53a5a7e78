"""``rbcsed scene spec|render|run|check``: RBC suspension scenes.

    rbcsed scene spec CONFIG.yaml --kind equilibrium|sedimentation --phi P --epsilon-kBT E --seed S --out spec.yaml
    rbcsed scene render SPEC.yaml --out DIR      (data file, input script, MDAnalysis topology, resolved spec JSON)
    rbcsed scene run DIR [--np N] [--resume] [--launcher mpirun|srun]   (exit 3 failed, 4 incomplete, 128+N signal N)
    rbcsed scene check DIR                       (exit 0 only if health.json says healthy)

``spec`` reads the workflow config (its ``scene`` section; a file that is itself a scene section, i.e. has no
``scene`` key, also works). ``--json`` prints exactly one JSON document on stdout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rbcsed.core.errors import ParameterError

EXIT_FAILED = 3
EXIT_INCOMPLETE = 4


def register(subparsers) -> None:
    p = subparsers.add_parser("scene", help="RBC suspension scenes: spec, render, run, check")
    sub = p.add_subparsers(dest="scene_command", metavar="SCENE_COMMAND")

    s = sub.add_parser("spec", help="write the scene spec of one sweep point from the workflow config")
    s.add_argument("config", help="workflow config YAML (its 'scene' section is used)")
    s.add_argument("--kind", required=True, choices=["equilibrium", "sedimentation"])
    s.add_argument("--phi", required=True, type=float, help="hematocrit (0.05-0.55)")
    s.add_argument("--epsilon-kBT", dest="epsilon_kBT", required=True, type=float,
                   help="Morse depth per vertex pair in kBT (0 = no attraction)")
    s.add_argument("--seed", required=True, type=int)
    s.add_argument("--out", required=True, help="spec YAML to write")
    s.add_argument("--json", action="store_true", help="print the spec as JSON")
    s.set_defaults(func=cmd_spec)

    r = sub.add_parser("render", help="pack the cells and write the LAMMPS scene into DIR")
    r.add_argument("spec", help="scene spec YAML")
    r.add_argument("--out", required=True, help="scene directory to write")
    r.add_argument("--start-from", dest="start_from", default=None, metavar="SCENE_DIR",
                   help="start from the last frame of this finished scene instead of a new packing (the paper's "
                        "protocol: sedimentation from the end of the equilibrium scene with the same phi, epsilon, "
                        "seed)")
    r.add_argument("--json", action="store_true", help="print the resolved spec as JSON")
    r.set_defaults(func=cmd_render)

    u = sub.add_parser("run", help="run (or resume) a rendered scene; writes DIR/health.json")
    u.add_argument("dir")
    u.add_argument("--np", type=int, default=1, help="MPI ranks (1 up to the cores available)")
    u.add_argument("--oversubscribe", action="store_true",
                   help="allow more MPI ranks than cores available (slow: ranks share cores)")
    u.add_argument("--resume", action="store_true", help="continue from the last restart file")
    u.add_argument("--launcher", default="mpirun", choices=["mpirun", "srun"])
    u.add_argument("--timeout-s", type=float, default=None,
                   help="stop LAMMPS after this wall time (s, > 0); the run is then incomplete and resumable")
    u.add_argument("--json", action="store_true", help="print the health record as JSON")
    u.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress report on stderr (default: a bar on a terminal, a line every 30 s in a log)")
    u.set_defaults(func=cmd_run)

    c = sub.add_parser("check", help="exit 0 only if DIR/health.json says the run is healthy")
    c.add_argument("dir")
    c.add_argument("--json", action="store_true", help="print the health record as JSON")
    c.set_defaults(func=cmd_check)


def _scene_section(config_path: str) -> dict:
    from rbcsed.core.inputs import InputError, read_yaml

    data = read_yaml(config_path, "config file")
    if "presets" in data or "preset" in data:
        from rbcsed.pipeline.config import apply_preset

        data = apply_preset(data)
    section = data.get("scene", data)
    if not isinstance(section, dict):
        raise InputError(config_path, "key scene", f"must be a mapping, not {type(section).__name__}", section,
                         show_value=True)
    return section


def cmd_spec(args) -> int:
    """``rbcsed scene spec``: the scene spec of one sweep point, written as YAML (and printed as JSON with
    ``--json``).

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
    from rbcsed.pipeline.scene.spec import dump_spec, from_workflow_config

    spec = from_workflow_config(_scene_section(args.config), kind=args.kind, phi=args.phi,
                                epsilon_kBT=args.epsilon_kBT, seed=args.seed)
    dump_spec(spec, args.out)
    if args.json:
        print(json.dumps(spec.to_json()))
    else:
        print(f"wrote {args.out} ({spec.label()})")
    return 0


def cmd_render(args) -> int:
    """``rbcsed scene render``: the scene folder and its record ``scene.json``
    (:class:`rbcsed.pipeline.scene.compose.SceneRecord`).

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
    from rbcsed.components.cellshape import cell_template
    from rbcsed.core.inputs import read_yaml
    from rbcsed.pipeline.scene.compose import compose
    from rbcsed.pipeline.scene.packing import packing_from_scene
    from rbcsed.pipeline.scene.spec import SceneSpec

    spec = SceneSpec.from_json(read_yaml(args.spec, "scene spec"))
    packing = (packing_from_scene(args.start_from, spec, cell_template(spec.cells.vertices_per_cell))
               if args.start_from else None)
    record = compose(spec, packing=packing).write(args.out)
    if args.json:
        print(record.dumps())
    else:
        d = record.derived
        print(f"rendered {args.out}: {d['n_cells']} cells, {d['n_fluid_atoms']} fluid particles, box "
              f"{d['box_edge_um']:.3f} um, phi {d['phi_mesh']:.4f}, dt {d['dt_us']:.4g} us "
              f"({d['dt_limited_by']}); components: {', '.join(record.components)}")
    return 0


def _report(record, as_json: bool) -> None:
    """Print a health record (:class:`rbcsed.pipeline.scene.health.HealthRecord`): its JSON, or one line."""
    if as_json:
        print(record.dumps())
        return
    if record.status == "ok":
        print(f"healthy: {record.n_steps} steps, dt {record.dt_us:.4g} us ({record.dt_limited_by}), area drift "
              f"{record.area_drift_max or 0.0:.3g}, volume drift {record.volume_drift_max or 0.0:.3g}")
    else:
        print(f"{record.status}: [{record.cause}] {record.message}", file=sys.stderr)


def _exit_code(record) -> int:
    if record.healthy:
        return 0
    return EXIT_INCOMPLETE if record.status == "incomplete" else EXIT_FAILED


def cmd_run(args) -> int:
    """``rbcsed scene run``: run (or resume) a scene; prints its health record.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 healthy, 3 failed, 4 incomplete, 128 + N stopped by signal N.

    Raises
    ------
    rbcsed.core.errors.ParameterError
        A bad option or input file (the CLI prints it as one line, exit code 2).
    """
    from rbcsed.core.errors import check_mpi_ranks, check_range
    from rbcsed.pipeline.scene.run import run_scene

    check_mpi_ranks("--np", args.np, oversubscribe=args.oversubscribe)
    if args.timeout_s is not None:
        check_range("--timeout-s", args.timeout_s, 0.0, None, low_inclusive=False, unit="s")
    scene = Path(args.dir)
    if not scene.is_dir():
        raise ParameterError("scene directory", args.dir, "must be an existing folder (run `rbcsed scene render`)")
    record = run_scene(args.dir, np=args.np, launcher=args.launcher, resume=args.resume, timeout_s=args.timeout_s,
                       progress_stream=sys.stderr if args.progress else None)
    _report(record, args.json)
    if record.signal:
        return 128 + int(record.signal)
    return _exit_code(record)


def cmd_check(args) -> int:
    """``rbcsed scene check``: exit 0 only if the scene's ``health.json`` says it is healthy.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 healthy, 3 failed or no record, 4 incomplete.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If ``health.json`` is unusable (names the file and the key).
    """
    from rbcsed.pipeline.scene.health import load_health

    if not Path(args.dir).is_dir():
        raise ParameterError("scene directory", args.dir, "must be an existing folder")
    record = load_health(args.dir, strict=True)
    if record is None:
        missing = {"status": "missing", "healthy": False, "cause": "no_health_record",
                   "message": f"{args.dir}/health.json does not exist (the scene has not run)"}
        if args.json:
            print(json.dumps(missing))
        else:
            print(f"missing: [{missing['cause']}] {missing['message']}", file=sys.stderr)
        return EXIT_FAILED
    _report(record, args.json)
    return _exit_code(record)
