"""``rbcsed fit ...``: fits on top of the analyses.

    rbcsed fit ck-input PERMEABILITY.csv --epsilon-kBT E --out CSV      the rows of one epsilon of the k(phi) table
    rbcsed fit carman-kozeny TABLE.csv [--plot PNG] [--out FIT.json] --json
    rbcsed fit predict-esr FIT.json [--phi0 0.35 0.40 0.45 0.50] [--t0 S] [--gravity-amplification X] [--out CSV] --json

predict-esr uses the paper's fill height, density difference, plasma viscosity, gravity and RBC radius
(``rbcsed.core.constants.PAPER_*``).
"""

from __future__ import annotations

import math
from dataclasses import replace

from rbcsed.cli.analyze import dump_json
from rbcsed.cli.common import checked
from rbcsed.core import constants, units

REFERENCE_SCHEMA = {
    "type": "array",
    "items": {"type": "object", "required": ["phi0", "gamma", "phim"],
              "properties": {"phi0": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1},
                             "gamma": {"type": ["number", "null"]}, "phim": {"type": ["number", "null"]},
                             "t0_s": {"type": ["number", "null"]}}},
}


def register(subparsers) -> None:
    p = subparsers.add_parser("fit", help="Carman-Kozeny fit of k(phi) and the ESR it predicts")
    sub = p.add_subparsers(dest="fit", metavar="FIT")

    ck = sub.add_parser("carman-kozeny", help="weighted least-squares fit k = a^2 (phim - phi)^3 / (kappa0 phi^2)")
    ck.add_argument("table", help="CSV with columns phi,k_um2,k_err_um2")
    ck.add_argument("--plot", default=None, help="PNG: data with the fit, and the normalised residuals")
    ck.add_argument("--out", default=None, help="also write the fit as JSON (input of 'rbcsed fit predict-esr')")
    ck.add_argument("--json", action="store_true")
    ck.set_defaults(func=run_carman_kozeny)

    es = sub.add_parser("predict-esr", help="1-hour ESR predicted by the collapse model from a Carman-Kozeny fit")
    es.add_argument("fit", help="JSON of 'rbcsed fit carman-kozeny --out'")
    es.add_argument("--phi0", type=float, nargs="+", default=[0.35, 0.40, 0.45, 0.50])
    es.add_argument("--t0", type=float, default=0.0, help="collapse delay in s (not given by k(phi); default 0)")
    es.add_argument("--hours", type=float, default=1.0, help="reading time in hours (default 1)")
    es.add_argument("--gravity-amplification", type=float, default=None,
                    help="forcing factor of the simulations (default: from the fit JSON, else 1)")
    es.add_argument("--reference", default=None,
                    help="JSON list of recording fits [{phi0, gamma, phim[, t0_s]}] to put beside the prediction "
                         "(default: the paper's gamma = 0.42, phim = 0.86)")
    es.add_argument("--out", default=None, help="CSV of the table")
    es.add_argument("--json", action="store_true")
    es.set_defaults(func=run_esr)

    ci = sub.add_parser("ck-input", help="the rows of one epsilon of the k(phi) table, input of fit carman-kozeny")
    ci.add_argument("table")
    ci.add_argument("--epsilon-kBT", dest="epsilon_kBT", type=float, required=True)
    ci.add_argument("--out", required=True)
    ci.set_defaults(func=checked(run_ck_input, "fit ck-input"))


def run_ck_input(args) -> int:

    from rbcsed.core.inputs import read_csv
    from rbcsed.pipeline.provenance import write_text_atomic
    from rbcsed.pipeline.report import ck_input

    table = read_csv(args.table, "k(phi) table", numeric=("phi", "k_um2", "k_err_um2", "epsilon_kBT"), min_rows=0)
    write_text_atomic(args.out, ck_input(table, args.epsilon_kBT).to_csv(index=False))
    return 0


def run_carman_kozeny(args) -> int:
    """``rbcsed fit carman-kozeny``: the Carman-Kozeny fit of a k(phi) table
    (:class:`rbcsed.models.carman_kozeny.CarmanKozenyFit`), written with ``--out``, printed with ``--json``.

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
    from rbcsed.core.inputs import read_csv
    from rbcsed.models.carman_kozeny import fit_carman_kozeny, plot_fit, read_table

    phi, k, e = read_table(args.table)
    fit = fit_carman_kozeny(phi, k, e)
    table = read_csv(args.table, "k(phi) table", optional_numeric=("gravity_amplification",))
    if "gravity_amplification" in table:
        fit = replace(fit, gravity_amplification=float(table["gravity_amplification"].max()))
    if args.plot:
        plot_fit(fit, phi, k, e, args.plot)
    if args.out:
        fit.write(args.out, indent=None)
    if args.json:
        print(fit.dumps())
    else:
        print(f"a^2/kappa0 = {fit.a2_over_kappa0_um2:.4g} +- {fit.a2_over_kappa0_err_um2:.2g} um^2, "
              f"phim = {fit.phim:.4f} +- {fit.phim_err:.4f} (correlation {fit.correlation:.2f}), "
              f"chi2/dof = {fit.chi2_red:.2f}")
    return 0


def run_esr(args) -> int:
    """``rbcsed fit predict-esr``: the ESR a Carman-Kozeny fit (read as
    :class:`rbcsed.models.carman_kozeny.CarmanKozenyFit`) predicts through the collapse model.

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
    from rbcsed.core.errors import check_range
    from rbcsed.core.inputs import read_json
    from rbcsed.models.carman_kozeny import CarmanKozenyFit
    from rbcsed.models.esr_prediction import predict_esr_table

    for x in args.phi0:
        check_range("--phi0", x, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    check_range("--t0", args.t0, 0.0, None, unit="s")
    check_range("--hours", args.hours, 0.0, None, low_inclusive=False, unit="h")
    if args.gravity_amplification is not None:
        check_range("--gravity-amplification", args.gravity_amplification, 1.0, None)
    fit = CarmanKozenyFit.read(args.fit)
    cov = None
    if math.isfinite(fit.a2_over_kappa0_err_um2) and math.isfinite(fit.phim_err):
        sa, sp = fit.a2_over_kappa0_err_um2, fit.phim_err
        r = fit.correlation if math.isfinite(fit.correlation) else 0.0
        cov = [[sa * sa, r * sa * sp], [r * sa * sp, sp * sp]]
    if args.gravity_amplification is not None:
        amp = args.gravity_amplification
    else:
        amp = fit.gravity_amplification if fit.gravity_amplification is not None else 1.0
    reference = None
    if args.reference is not None:
        reference = read_json(args.reference, "--reference recording fits", mapping=False,
                              schema=REFERENCE_SCHEMA)
    rows, note = predict_esr_table(fit.a2_over_kappa0_um2, fit.phim, covariance=cov, phi0_values=args.phi0,
                                   t0_s=args.t0, t_s=args.hours * units.S_PER_HOUR, gravity_amplification=amp,
                                   reference=reference, r_rbc_m=constants.PAPER_R_RBC_M, h0_m=constants.PAPER_H0_M,
                                   drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
                                   viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S, g_m_per_s2=constants.PAPER_G_M_PER_S2)
    if args.out:
        import pandas as pd

        pd.DataFrame(rows).to_csv(args.out, index=False)
    if args.json:
        print(dump_json({"rows": rows, "note": note}))
    else:
        for r in rows:
            print(f"phi0 = {r['phi0']:.2f}: ESR = {r['esr_sim_mm']:.3g} +- {r['esr_sim_err_mm']:.2g} mm "
                  f"(recordings' fit: {r.get('esr_ref_mm', float('nan')):.3g} mm) {r['problem']}")
        print(note)
    return 0
