"""``rbcsed collapse ...``: the gel-collapse model h(t) and fits of ESR recordings (docs/collapse.md).

    rbcsed collapse curve --phi0 0.45 --phim 0.86 --gamma 0.42 --t0 600 --t 0 600 3600 [--json]
    rbcsed collapse fit FILE.csv --phi0 0.45 [--h0 0.04] [--bootstrap 200] [--out-dir DIR] [--json]
    rbcsed collapse synth OUT.csv --phi0 0.45 [--phim 0.86 --gamma 0.42 --t0 1200 --noise-mm 0.2 ...]

The physics options (``--drho``, ``--viscosity-Pa-s``, ``--g``, ``--r-rbc``, ``--h0``) default to the paper's values
(``rbcsed.core.constants.PAPER_*``); ``--eta`` is an alias of ``--viscosity-Pa-s``.

Numbers are parsed here (not by argparse) so that a bad one is reported like any other bad input: one line naming
the parameter, its value and the allowed range, exit code 2.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from rbcsed.cli.common import checked, json_arg
from rbcsed.core import constants, units
from rbcsed.core.errors import ParameterError, as_float, check_range

DEFAULT_OUT_DIR = Path("results") / "collapse_fit"
MAX_BOOTSTRAP = 100_000


def _add_physics(p) -> None:
    p.add_argument("--drho", default=str(constants.PAPER_DRHO_KG_PER_M3), help="RBC - plasma density difference "
                   "(kg/m^3, default 80)")
    p.add_argument("--viscosity-Pa-s", "--eta", dest="viscosity_Pa_s", default=str(constants.PAPER_VISCOSITY_PA_S),
                   help="plasma viscosity (Pa s, default 1.2e-3; --eta is an alias)")
    p.add_argument("--g", default=str(constants.PAPER_G_M_PER_S2), help="gravity (m/s^2, default 9.81)")
    p.add_argument("--r-rbc", default=str(constants.PAPER_R_RBC_M), help="RBC disk radius (m, default 4e-6)")


def _physics(args) -> dict:
    return dict(drho_kg_per_m3=as_float("drho", args.drho), viscosity_Pa_s=as_float("viscosity", args.viscosity_Pa_s),
                g_m_per_s2=as_float("g", args.g), r_rbc_m=as_float("r_rbc", args.r_rbc))


def register(subparsers) -> None:
    p = subparsers.add_parser("collapse", help="gel-collapse model h(t) and fits of ESR recordings")
    sub = p.add_subparsers(dest="collapse_command", metavar="SUBCOMMAND")

    c = sub.add_parser("curve", help="h(t) and the plasma layer dh(t) of the collapse model (SI units)")
    c.add_argument("--phi0", required=True, help="initial hematocrit, 0 < phi0 < phim")
    c.add_argument("--phim", required=True, help="maximal packing fraction, phi0 < phim <= 1")
    c.add_argument("--gamma", required=True, help="gamma = kappa0/R^2 > 0")
    c.add_argument("--t0", required=True, help="delay before the collapse (s, >= 0)")
    c.add_argument("--h0", default=str(constants.PAPER_H0_M), help="initial height (m, default 0.04)")
    _add_physics(c)
    c.add_argument("--t", required=True, nargs="+", help="times (s)")
    c.add_argument("--json", action="store_true", help="print the collapse curve record (parameters, t_s, h_m, dh_m; "
                   "rbcsed.models.collapse.CollapseCurve)")
    c.set_defaults(func=run_curve)

    f = sub.add_parser("fit", help="fit gamma, phim and t0 to ESR recordings (CSV)")
    f.add_argument("file", help="CSV: t_s|t_min|t_h and h_m|h_mm|dh_m|dh_mm columns, optional sample, phi0, h0_m")
    f.add_argument("--phi0", default=None, help="initial hematocrit of every sample (or a phi0 column)")
    f.add_argument("--h0", default=None, help="initial height (m) of every sample (or a h0_m column; default 0.04)")
    _add_physics(f)
    f.add_argument("--loss", default="soft_l1", choices=["soft_l1", "huber", "cauchy", "linear"],
                   help="robust loss of the first fit stage (default soft_l1; linear: no outlier rejection)")
    f.add_argument("--bootstrap", default="0", help="number of residual-bootstrap refits (default 0: none)")
    f.add_argument("--seed", default="0", help="bootstrap seed")
    f.add_argument("--out-dir", default=str(DEFAULT_OUT_DIR), help="where plots and the table go "
                   "(default results/collapse_fit)")
    f.add_argument("--no-plot", action="store_true", help="write no plots")
    f.add_argument("--json", action="store_true", help="print the fitted parameters as JSON")
    f.set_defaults(func=run_fit)

    s = sub.add_parser("synth", help="write a synthetic recording made from the model with noise")
    s.add_argument("out", help="output CSV (columns t_s, h_m)")
    s.add_argument("--phi0", default=str(constants.SYNTHETIC_PHI0))
    s.add_argument("--phim", default=str(constants.PAPER_PHIM))
    s.add_argument("--gamma", default=str(constants.PAPER_GAMMA))
    s.add_argument("--t0", default=f"{constants.SYNTHETIC_T0_S:g}", help="delay (s)")
    s.add_argument("--h0", default=str(constants.PAPER_H0_M), help="initial height (m)")
    _add_physics(s)
    s.add_argument("--noise-mm", default=f"{constants.SYNTHETIC_NOISE_M * units.M_TO_MM:g}",
                   help="Gaussian noise of the heights (mm)")
    s.add_argument("--t-start", default=f"{constants.SYNTHETIC_T_START_S:g}", help="first time (s)")
    s.add_argument("--t-end", default=f"{constants.SYNTHETIC_T_END_S:g}", help="last time (s)")
    s.add_argument("--dt", default=f"{constants.SYNTHETIC_DT_S:g}", help="sampling interval (s)")
    s.add_argument("--outliers", default="0", help="number of outliers of +-3 mm")
    s.add_argument("--seed", default="0")
    s.set_defaults(func=run_synth)
    m = sub.add_parser("master-curve", help="interface velocity against phi (Darras Eq. 5, Fig. 3a) as CSV")
    m.add_argument("--collapse", required=True, help="collapse-model parameters as JSON (phim, gamma, ...)")
    m.add_argument("--phi-min", type=float, required=True)
    m.add_argument("--phi-max", type=float, required=True)
    m.add_argument("--n", type=int, default=200)
    m.add_argument("--out", required=True)
    m.set_defaults(func=checked(run_master_curve, "collapse master-curve"))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_master_curve(args) -> int:
    from rbcsed.core.errors import check_range
    from rbcsed.pipeline.provenance import write_text_atomic
    from rbcsed.pipeline.report import master_curve_frame

    check_range("--phi-min", args.phi_min, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    check_range("--phi-max", args.phi_max, args.phi_min, 1.0, low_inclusive=False, high_inclusive=False)
    n = int(check_range("--n", args.n, 2, 10**6))
    df = master_curve_frame(json_arg("--collapse", args.collapse), args.phi_min, args.phi_max, n)
    write_text_atomic(args.out, df.to_csv(index=False))
    return 0


def run_curve(args) -> int:
    from rbcsed.models import collapse
    params = collapse.validate_parameters(
        phi0=args.phi0, phim=args.phim, gamma=args.gamma, t0_s=args.t0, h0_m=args.h0, **_physics(args))
    t = np.array([check_range("t", x, 0.0, None, unit="s (time since the tube was filled)") for x in args.t])
    curve = collapse.collapse_curve(t, params)
    if args.json:
        print(curve.dumps())
        return 0
    print(f"collapse model: phi0={params.phi0:g} phim={params.phim:g} gamma={params.gamma:g} "
          f"t0={params.t0_s:g} s h0={params.h0_m:g} m  (h_inf = {params.final_height_m:.6g} m)")
    print(f"{'t (s)':>14} {'h (m)':>18} {'dh (m)':>14}")
    for ti, hi, di in zip(curve.t_s, curve.h_m, curve.dh_m):
        print(f"{ti:14.6g} {hi:18.12g} {di:14.6e}")
    return 0


def _positive_int(name, text) -> int:
    x = as_float(name, text)
    if x < 0 or x != int(x):
        raise ParameterError(name, text, "must be a non-negative integer")
    return int(x)


def _pm(value, err, fmt) -> str:
    if not math.isfinite(value):
        return "not determined"
    return f"{value:{fmt}} ± {err:{fmt}}"


def run_fit(args) -> int:
    """``rbcsed collapse fit``: fits of ESR recordings; with ``--json`` the collapse fit record
    (:class:`rbcsed.models.esr_fit.CollapseFitRecord`) of a one-sample file, or ``{sample: record}``.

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
    from rbcsed.models import esr_fit
    phi0 = None if args.phi0 is None else as_float("phi0", args.phi0)
    h0 = None if args.h0 is None else as_float("h0", args.h0)
    physics = _physics(args)
    n_boot = _positive_int("bootstrap", args.bootstrap)
    if n_boot > MAX_BOOTSTRAP:
        raise ParameterError("bootstrap", args.bootstrap, f"must be <= {MAX_BOOTSTRAP} refits")
    seed = _positive_int("seed", args.seed)
    recordings = esr_fit.read_recordings(args.file, phi0=phi0, h0_m=h0)
    for r in recordings:  # every check before the first fit
        esr_fit.check_recording(r.t_s, r.h_m, phi0=r.phi0, h0_m=r.h0_m)
    fits = esr_fit.fit_recordings(recordings, loss=args.loss, bootstrap=n_boot, seed=seed, **physics)

    stem = Path(args.file).stem
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table_path = out_dir / f"{stem}_fits.csv"
    esr_fit.fit_table(fits).to_csv(table_path, index=False)
    plots = []
    if not args.no_plot:
        for f in fits:
            name = stem if len(fits) == 1 else f"{stem}_{f.sample}"
            plots.append(esr_fit.plot_fit(f, out_dir / f"{name}_fit.png"))
        plots.append(esr_fit.plot_master_curve(fits, out_dir / f"{stem}_master_curve.png"))
    for f in fits:
        for m in f.messages:
            print(f"rbcsed: note: sample {f.sample}: {m}", file=sys.stderr)

    if args.json:  # one recording: its collapse fit record; several: {sample: record}
        print(fits[0].record().dumps() if len(fits) == 1 else json.dumps({f.sample: f.to_json() for f in fits}))
        return 0
    print(f"{'sample':<16} {'phi0':>6} {'gamma':>22} {'phim':>22} {'t0 (s)':>22} {'rms (mm)':>9}")
    for f in fits:
        print(f"{f.sample:<16} {f.phi0:6.3g} {_pm(f.gamma, f.gamma_err, '.4g'):>22} "
              f"{_pm(f.phim, f.phim_err, '.4g'):>22} {_pm(f.t0_s, f.t0_err_s, '.4g'):>22} "
              f"{f.rms_residual_m * units.M_TO_MM:9.3g}")
        if f.bootstrap_interval:
            b = f.bootstrap_interval
            print(f"{'':<16} bootstrap 95 %: gamma [{b['gamma'][0]:.4g}, {b['gamma'][1]:.4g}]  "
                  f"phim [{b['phim'][0]:.4g}, {b['phim'][1]:.4g}]  t0 [{b['t0'][0]:.4g}, {b['t0'][1]:.4g}] s")
    print(f"table: {table_path}")
    for p in plots:
        print(f"plot: {p}")
    return 0


def run_synth(args) -> int:
    import pandas as pd

    from rbcsed.models import collapse, esr_fit
    physics = _physics(args)
    params = collapse.validate_parameters(phi0=args.phi0, phim=args.phim, gamma=args.gamma, t0_s=args.t0,
                                          h0_m=args.h0, **physics)
    noise = as_float("noise_mm", args.noise_mm)
    if noise < 0:
        raise ParameterError("noise_mm", args.noise_mm, "must be >= 0")
    t_start, t_end, dt = (as_float(n, v) for n, v in (("t_start", args.t_start), ("t_end", args.t_end),
                                                      ("dt", args.dt)))
    if not (t_start >= 0 and t_end > t_start and dt > 0):
        raise ParameterError("t_start, t_end, dt", (t_start, t_end, dt), "need 0 <= t_start < t_end and dt > 0")
    t, h = esr_fit.synthetic_recording(
        phi0=params.phi0, phim=params.phim, gamma=params.gamma, t0_s=params.t0_s, h0_m=params.h0_m,
        noise_m=noise * units.MM_TO_M, t_start_s=t_start, t_end_s=t_end, dt_s=dt,
        outlier_m=constants.SYNTHETIC_OUTLIER_M, n_outliers=_positive_int("outliers", args.outliers),
        seed=_positive_int("seed", args.seed), **physics)
    out = Path(args.out)
    if out.exists():
        raise ParameterError("out", args.out, "already exists: choose a new file (nothing is overwritten)")
    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame({"t_s": t, "h_m": h}).to_csv(out, index=False)
    print(f"wrote {out} ({t.size} points)")
    return 0
