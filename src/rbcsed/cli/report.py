"""``rbcsed report ...``: the workflow's aggregation commands (tables, figures, provenance, the stored-table check).

The Snakemake rules of ``workflow/rules/`` call these; each reads files and writes files atomically.

    rbcsed report provenance [--config-json JSON] [--attach F] --out FILE
    rbcsed report table NAME INPUT... --csv CSV --md MD [options]
    rbcsed report figure NAME INPUT... --out PNG [options]
    rbcsed report index --tables MD... --figures PNG... [--snapshots PNG...] --provenance JSON --out README.md
    rbcsed report compare-tables TABLES_DIR [--stored DIR] [--rtol R] [--strict]   the demo's stored tables reproduced?
"""

from __future__ import annotations

from pathlib import Path

from rbcsed.cli.common import checked, json_arg
from rbcsed.core import constants
from rbcsed.core.errors import ParameterError

STORED_DEMO_TABLES = Path(__file__).resolve().parents[3] / "tests" / "data" / "demo_tables"
"""The demo's report tables stored in the checkout (tests/data/demo_tables/README.md says where they come from)."""

TABLES = ("collapse_curves", "esr_fits", "percolation", "permeability", "carman_kozeny", "esr_prediction",
          "error_vs_runtime", "time_scales", "paper_comparison")
FIGURES = ("percolation", "permeability", "collapse_curves", "master_curve", "error_vs_runtime", "structure")

TITLES = {
    "collapse_curves": "Collapse-model curves h(t) (Darras Fig. 2)",
    "esr_fits": "Collapse-model fits of the ESR recordings",
    "percolation": "Percolation probability p(phi) (Darras Fig. 1e)",
    "permeability": "Permeability k(phi) of the sedimentation runs (Darras Fig. 3b)",
    "carman_kozeny": "Carman-Kozeny fit of k(phi) (Darras Eq. 4)",
    "esr_prediction": "ESR predicted from the Carman-Kozeny fit, beside the fitted recordings",
    "error_vs_runtime": "Error against run time",
    "time_scales": "Time scales of every run (physical time)",
    "paper_comparison": "The simulations beside the paper's statements (Darras et al. 2022)",
}

NOTES = {
    "paper_comparison": "Each statement of Darras et al. 2022 about their simulations (L = 50 um), evaluated on this "
                        "study with criteria fixed in advance (rbcsed.pipeline.paper_comparison): always percolating = "
                        "p >= 0.9; the onset = the lowest phi from which every higher phi always percolates; sharp = p "
                        "rises by >= 0.5 between neighbouring phi; a close Carman-Kozeny fit = chi2_red <= 2 with "
                        "phim inside its bounds; rouleaux = face-to-face fraction above the epsilon = 0 control by "
                        "> 5 standard errors; the last row, from the joint paper (Dasanna et al., arXiv:2108.13848): "
                        "the sedimentation k at the attraction above the epsilon = 0 control of the same phi and "
                        "seed by > 5 standard errors. Nothing is tuned to the paper.",
    "time_scales": "Each run's simulated physical time in its own time scales (docs/scenes.md section 7): "
                   "tau_membrane = eta D0 / mu0; tau_settling = D0 / v_Stokes; tau_momentum = M / (6 pi eta a) "
                   "(Langevin damping time in implicit solvent); tau_cell_motion = time a free cell needs to move "
                   "1 um in the Langevin dynamics (the run unit of equilibrium scenes); S = the Stokes time mapping "
                   "(viscosity / S, t_phys = S t_sim); mapped_inertial_time = S^2 max(tau_momentum, a^2/nu); "
                   "reynolds = S^2 Re of one settling cell; gravity_over_adhesion = a cell's weight over the largest "
                   "face-to-face attraction force. start: 'scene' = from the end of the equilibrium scene.",
    "collapse_curves": "Plasma layer dh = h0 - h of the collapse model (Darras Eq. 5, Suppl. S2) at the config's "
                       "phim and gamma; dh_final = h0 (1 - phi0/phim) is where it ends.",
    "esr_fits": "Least-squares fit of gamma, phim and t0 per recording (rbcsed collapse fit), standard errors from "
                "the covariance; esr_1h_mm is the plasma layer of the fitted curve after 1 h.",
    "percolation": "p = fraction of frames whose largest cluster wraps in both x and y; 95 % Wilson interval "
                   "over the independent frames (rbcsed analyze percolation). Contacts per cell: distinct cells "
                   "within the contact distance; face to face: fraction of contacting pairs with aligned axes "
                   "(|n_i . n_j| > 0.9) stacked along them (rouleau order parameter); rms displacement: each "
                   "cell's centroid, first against last frame, relative to the box centre of mass; P(s): fraction "
                   "of cells in clusters of s cells. Drift: mean of the second half of the frames minus the first, "
                   "with its standard error; **DRIFT** marks |drift| > 2 standard errors (not stationary). "
                   "docs/analysis.md defines each.",
    "permeability": "k = U eta / G (Darcy, rbcsed analyze permeability): U the plasma's volume flux relative to "
                    "the cells per box cross-section (the superficial velocity, (1 - phi) v in the paper's Fig. 3b), "
                    "G the driving pressure gradient. Its error is the "
                    "block-averaged standard error combined with the drift: 0.5 sqrt(D^2 - (2 sigma_D)^2) for a "
                    "drift D (second half of the production window minus the first) larger than 2 of its standard "
                    "errors sigma_D, which is then marked **DRIFT**; wall_s is the run's own wall time.",
    "carman_kozeny": "k = (a^2/kappa0) (phim - phi)^3 / phi^2, weighted least squares (rbcsed fit carman-kozeny); "
                     "needs sedimentation runs at >= 3 hematocrits.",
    "esr_prediction": "gamma = r_rbc^2 / (a^2/kappa0) (Darras Suppl.), no delay t0; esr_mm is the plasma layer "
                      "after the configured time (default 1 h). Recordings use their own fitted t0.",
    "error_vs_runtime": "Standard error of each observable beside the wall and CPU time of the jobs that produced "
                        "it (Snakemake benchmark files). p: sigma = CI width / (2 x 1.96). Collapse curves are a "
                        "closed form (relative error <= 1e-10), listed for their cost.",
}


def _cmd_provenance(args) -> int:
    from rbcsed.pipeline.provenance import collect

    config = json_arg("--config-json", args.config_json) if args.config_json else None
    collect(config=config, attach=args.attach or []).write(args.out)
    return 0


def _options(args) -> dict:
    return {
        "collapse": json_arg("--collapse", args.collapse) if args.collapse else {},
        "recordings": json_arg("--recordings", args.recordings) if args.recordings else {},
    }


def _fits(inputs) -> dict:
    """A rule's fit files sorted by what they are (their artifact kind, not their file or folder name): ``{"ck":
    [Carman-Kozeny fits], "esr": [collapse-model fits of recordings]}``."""
    from rbcsed.core.artifact import split_by_kind
    from rbcsed.models.carman_kozeny import CarmanKozenyFit
    from rbcsed.models.esr_fit import CollapseFitRecord

    kinds = split_by_kind(inputs, (CarmanKozenyFit, CollapseFitRecord))
    return {"ck": kinds[CarmanKozenyFit], "esr": kinds[CollapseFitRecord]}


def _cmd_table(args) -> int:
    from rbcsed.pipeline import report
    opt = _options(args)
    name = args.name
    inputs = args.inputs
    if name == "collapse_curves":
        t0 = json_arg("--t0-by-phi0", args.t0_by_phi0 or "{}")
        df = report.collapse_curves_table(inputs, t0, opt["collapse"])
    elif name == "esr_fits":
        df = report.esr_fits_table(inputs, opt["recordings"], opt["collapse"])
    elif name == "percolation":
        df = report.percolation_table(inputs)
    elif name == "permeability":
        df = report.permeability_table(inputs)
    elif name == "carman_kozeny":
        df = report.carman_kozeny_table(inputs)
    elif name == "esr_prediction":
        fits = _fits(inputs)
        df = report.esr_prediction_table(fits["ck"], fits["esr"], opt["recordings"],
                                         opt["collapse"], args.phi0 or [], args.t_s)
    elif name == "time_scales":
        df = report.time_scales_table(inputs)
    elif name == "paper_comparison":
        from rbcsed.core.artifact import split_by_kind
        from rbcsed.models.carman_kozeny import CarmanKozenyFit
        from rbcsed.pipeline.analysis.percolation import PercolationRecord
        from rbcsed.pipeline.analysis.permeability import PermeabilityResult

        kinds = split_by_kind(inputs, (PercolationRecord, CarmanKozenyFit, PermeabilityResult))
        df = report.paper_comparison_table(kinds[PercolationRecord], kinds[CarmanKozenyFit],
                                           attraction_kBT=constants.PAPER_ATTRACTION_KBT,
                                           permeability_files=kinds[PermeabilityResult])
    else:  # error_vs_runtime
        # the Snakemake benchmark files are TSV, the observables JSON artifacts
        obs = [p for p in inputs if Path(p).suffix != ".tsv"]
        df = report.error_vs_runtime_table(obs, [Path(p) for p in inputs if Path(p).suffix == ".tsv"])
    note = NOTES[name]
    if df.empty and name in ("percolation", "permeability", "carman_kozeny") and not args.simulate:
        note += "\n\n" + report.NO_SIMULATIONS
    elif df.empty and name == "carman_kozeny":
        note += "\n\nNot fitted: fewer than 3 hematocrits of sedimentation runs in this configuration."
    elif df.empty and name == "esr_fits":
        note += "\n\nNo ESR recordings in the configuration (config key esr_recordings)."
    md_df = None
    if name == "percolation" and not df.empty:
        md_df = report.percolation_markdown_frame(df)
    elif name == "permeability" and not df.empty:
        md_df = report.permeability_markdown_frame(df)
    report.write_table(df, args.csv, args.md, title=TITLES[name], note=note, md_df=md_df)
    return 0


def _cmd_figure(args) -> int:
    from rbcsed.pipeline import report
    opt = _options(args)
    name, inputs = args.name, args.inputs
    if name == "percolation":
        report.figure_percolation(inputs[0], args.out)
    elif name == "permeability":
        report.figure_permeability(inputs[0], _fits(inputs[1:])["ck"], args.out)
    elif name == "collapse_curves":
        from rbcsed.core.artifact import split_by_kind
        from rbcsed.models.collapse import CollapseCurve
        from rbcsed.models.esr_fit import CollapseFitRecord

        kinds = split_by_kind(inputs, (CollapseCurve, CollapseFitRecord))
        report.figure_collapse_curves(kinds[CollapseCurve], args.out, collapse=opt["collapse"],
                                      recordings=opt["recordings"], fit_files=kinds[CollapseFitRecord])
    elif name == "master_curve":
        report.figure_master_curve(inputs[0], args.out, recordings=opt["recordings"],
                                   fit_files=_fits(inputs[1:])["esr"])
    elif name == "structure":
        report.figure_structure(inputs[0], args.out)
    else:
        report.figure_error_vs_runtime(inputs[0], args.out)
    return 0


def _cmd_index(args) -> int:
    from rbcsed.pipeline.report import write_index

    write_index(args.out, tables_md=args.tables, figures=args.figures, provenance=args.provenance,
                snapshots=args.snapshots or [])
    return 0


def _cmd_compare_tables(args) -> int:
    from rbcsed.pipeline.table_check import DEFAULT_RTOL, compare_folders

    stored = Path(args.stored) if args.stored else STORED_DEMO_TABLES
    rtol = DEFAULT_RTOL if args.rtol is None else float(args.rtol)
    if not stored.is_dir():
        raise ParameterError("--stored", str(stored), "must be a folder of stored tables (*.csv)")
    diffs = compare_folders(Path(args.tables), stored, rtol)
    if not diffs:
        print(f"the tables in {args.tables} reproduce the stored ones in {stored} (rtol {rtol:g}, wall and CPU "
              "time not compared)")
        return 0
    print(f"{len(diffs)} difference(s) from the stored tables in {stored} (rtol {rtol:g}):")
    for d in diffs[:40]:
        print(f"  {d}")
    return 1 if args.strict else 0


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="workflow aggregation: tables, figures, provenance, stored-table check")
    sub = p.add_subparsers(dest="report_command", metavar="REPORT_COMMAND")

    c = sub.add_parser("provenance", help="record config, package versions and the LAMMPS version")
    c.add_argument("--config-json", help="the resolved configuration as JSON")
    c.add_argument("--attach", action="append", help="a JSON/YAML file to embed (repeatable)")
    c.add_argument("--out", required=True)
    c.set_defaults(func=_cmd_provenance)

    c = sub.add_parser("table", help="aggregate per-run/per-fit JSONs into a CSV + Markdown table")
    c.add_argument("name", choices=TABLES)
    c.add_argument("inputs", nargs="*")
    c.add_argument("--csv", required=True)
    c.add_argument("--md", required=True)
    c.add_argument("--collapse", help="collapse-model parameters as JSON")
    c.add_argument("--recordings", help="the config's ESR recordings as JSON {name: {path, phi0, h0_m}}")
    c.add_argument("--t0-by-phi0", help="JSON {phi0: t0_s} of the collapse curves")
    c.add_argument("--phi0", type=float, nargs="*", help="initial hematocrits of the ESR prediction")
    c.add_argument("--t-s", dest="t_s", type=float, default=constants.ESR_READING_TIME_S,
                   help="ESR reading time (s)")
    c.add_argument("--simulate", action="store_true", help="the simulation branch is on (for the empty-table note)")
    c.set_defaults(func=checked(_cmd_table))

    c = sub.add_parser("figure", help="draw one report figure as PNG")
    c.add_argument("name", choices=FIGURES)
    c.add_argument("inputs", nargs="+")
    c.add_argument("--out", required=True)
    c.add_argument("--collapse")
    c.add_argument("--recordings")
    c.set_defaults(func=checked(_cmd_figure))

    c = sub.add_parser("index", help="write results/report/README.md from the tables, figures and provenance")
    c.add_argument("--tables", nargs="+", required=True)
    c.add_argument("--figures", nargs="+", required=True)
    c.add_argument("--snapshots", nargs="*", default=[], help="pictures of the scenes' last frames")
    c.add_argument("--provenance", required=True)
    c.add_argument("--out", required=True)
    c.set_defaults(func=checked(_cmd_index))

    c = sub.add_parser("compare-tables", help="do a results folder's tables reproduce the stored demo tables?")
    c.add_argument("tables", help="a results folder's report/tables")
    c.add_argument("--stored", default=None, help="folder of stored tables (default: tests/data/demo_tables)")
    c.add_argument("--rtol", default=None, help="relative tolerance of a number (default 1e-6)")
    c.add_argument("--strict", action="store_true", help="exit 1 if a table differs (default: report only)")
    c.set_defaults(func=_cmd_compare_tables)
