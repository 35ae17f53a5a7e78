"""Error against run time: the closed-form collapse solver against scipy's solve_ivp on Eq. 5.

Cases (CASES below): the paper's parameters (Darras et al.: phi0 0.45, phim 0.86, gamma 0.42, h0 40 mm, drho 80 kg/m^3,
viscosity 1.2 mPa s, r_rbc 4 um, t0 = 600 s) -- the headline case of the bar -- and three corners of the extreme matrix
of tests/test_collapse.py (dilute and fast, phi0 = phim - 1e-6, phim = 1). Each on 10^4 time points t - t0 log-spaced
from 1 ms to 1e6 s. Methods: the closed form (rbcsed.models.collapse.solve), and solve_ivp RK45, Radau and LSODA (the
last two with the analytic Jacobian of Eq. 5) over rtol = 1e-3 ... 1e-13 (atol = 1e-2 rtol h_inf).
The closed form is timed in two variants on the same points: exact to rounding (``solve(t, params)``: root of
S2 by a certified Newton step from a Hermite guess) and to tolerance (``solve(t, params, rtol=1e-10)``: quintic
Hermite interpolant of exact node pairs, no per-point iteration, numba-compiled); the bar uses the faster one
that reaches 1e-10. The numba functions are compiled (or loaded from numba's on-disk cache) by the first call in
the process; that call is timed once up front and reported as "first_call_s" (with the cache hits and misses
that say which of the two it was), and is never part of the timings of the bar.

Error = max over the 10^4 points of |h - h_ref| / h_ref (and the same for the plasma layer dh = h0 - h).
h_ref: for the closed form itself, a 50-digit mpmath root of the raw Suppl. Eq. S2 on every 20th point (500),
and for the rtol variant also the exact variant on all 10^4 points (the larger error is reported); for the ODE
methods, the exact closed form (whose own error, measured on those points, is ~1e-15, far below theirs).
Wall time: every method gets the same 10^4 times and the same error metric. The machine is shared, so every
time is a minimum over repeats, interleaved: each ODE run under 0.5 s is repeated 10 times, and after every ODE
run all closed-form variants are re-timed (3 single calls each, 20 up front), their minima kept over the whole
case, so that all minima are taken over the same stretches of machine load. (On this loaded machine the spread is large:
the closed form's median call is 1.5-3x its best, an ODE run's 1.3-5x; ratios move by 2x between runs.)
Bar: the closed form reaches 1e-10 in >= 50x less time than the fastest ODE method needs for 1e-8 (in h; also
reported: 1e-8 in both h and dh).

Writes results/benchmarks/collapse_work_precision.{csv,md,png}; prints one JSON line (verdicts in "pass_*").
"""

from __future__ import annotations

import argparse
import json
import resource
import time
import warnings
from pathlib import Path

import mpmath as mp
import numpy as np
from scipy.integrate import solve_ivp

from rbcsed.core import constants
from rbcsed.models import collapse

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
RTOLS = [10.0 ** -k for k in range(3, 14)]
BAR_CLOSED_ERR, BAR_ODE_ERR, BAR_SPEEDUP = 1e-10, 1e-8, 50.0
CLOSED_FORMS = {"closed form": {}, "closed form rtol=1e-10": {"rtol": BAR_CLOSED_ERR}}
"""The closed-form variants: keyword arguments of rbcsed.models.collapse.solve."""
COMPILED = ("_reduced_times", "_count_below", "_interpolate", "_horner", "_heights")
"""The numba functions of rbcsed.models.collapse (their cache statistics go into the JSON)."""


def solve_closed(label, t, params):
    return collapse.solve(t, params, **CLOSED_FORMS[label])


def first_calls():
    """Wall time of the first call of each closed-form variant in this process (numba compiles or loads its cache
    then), on the paper case's 10^4 times, and numba's cache hits and misses of those calls."""
    params = collapse.validate_parameters(**CASES["paper"])
    t = params.t0_s + np.geomspace(1e-3, 1e6, 10_000)
    seconds = {}
    for label in CLOSED_FORMS:
        start = time.perf_counter()
        solve_closed(label, t, params)
        seconds[label] = time.perf_counter() - start
    stats = {name: getattr(collapse, name).stats for name in COMPILED}
    return seconds, {"cache_hits": sum(sum(s.cache_hits.values()) for s in stats.values()),
                     "cache_misses": sum(sum(s.cache_misses.values()) for s in stats.values())}


def best_time(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def mp_reference(t_s, p: collapse.CollapseParameters, dps=50):
    """(h, dh) from the raw Suppl. Eq. S2 at ``dps`` digits by a bracketing Illinois iteration in the logit of
    dh / (h0 - h_inf) (independent of the solver's algebra; same construction as tests/test_collapse.py)."""
    with mp.workdps(dps):
        pm, c, h0 = mp.mpf(p.phim), mp.mpf(p.phi0) * mp.mpf(p.h0_m), mp.mpf(p.h0_m)
        big_g = (mp.mpf(p.drho_kg_per_m3) * mp.mpf(p.g_m_per_s2) * mp.mpf(p.r_rbc_m) ** 2
                 / (mp.mpf(p.viscosity_Pa_s) * c))

        def f(x):
            return mp.log(pm * x - c) + c * (c * (3 - pm) - 2 * (2 - pm) * pm * x) / (2 * (c - pm * x) ** 2)

        f_h0, h_inf = f(h0), c / pm
        dh_max = h0 - h_inf
        hs, dhs = [], []
        for t in t_s:
            target = f_h0 - big_g * pm ** 3 * (mp.mpf(t) - mp.mpf(p.t0_s)) / mp.mpf(p.gamma)

            def res(z, target=target):
                return f(h_inf + dh_max / (1 + mp.exp(z))) - target

            a, b = mp.mpf(-100), mp.mpf(100)
            while b - a > 1:
                m = (a + b) / 2
                a, b = (m, b) if res(m) > 0 else (a, m)
            fa, fb, side = res(a), res(b), 0
            while b - a > mp.mpf("1e-16"):
                z = (a * fb - b * fa) / (fb - fa)
                fz = res(z)
                if fz > 0:
                    a, fa, fb, side = z, fz, fb / 2 if side == 1 else fb, 1
                else:
                    b, fb, fa, side = z, fz, fa / 2 if side == -1 else fa, -1
            z = (a + b) / 2
            hs.append(float(h_inf + dh_max / (1 + mp.exp(z))))
            dhs.append(float(dh_max / (1 + mp.exp(-z))))
    return np.array(hs), np.array(dhs)


def eq5_rhs(p: collapse.CollapseParameters):
    """dh/dt of Eq. 5 in h (phi = c/h): -K (phim h - c)^3 / (c h (h - c)), and its derivative in h."""
    k, c, pm = p.velocity_scale_m_per_s, p.cell_column_m, p.phim

    def rhs(_t, y):
        h = y[0]
        return [-k * (pm * h - c) ** 3 / (c * h * (h - c))]

    def jac(_t, y):
        h = y[0]
        u = pm * h - c
        num, den = u ** 3, c * h * (h - c)
        dnum, dden = 3 * pm * u ** 2, c * (2 * h - c)
        return [[-k * (dnum * den - num * dden) / den ** 2]]

    return rhs, jac


def run_ode(method, rtol, p, t, rhs, jac):
    kwargs = dict(method=method, t_eval=t, rtol=rtol, atol=rtol * 1e-2 * p.final_height_m)
    if method in ("Radau", "LSODA"):
        kwargs["jac"] = jac
    sol = solve_ivp(rhs, (p.t0_s, t[-1]), [p.h0_m], **kwargs)
    if not sol.success:
        return None
    return sol.y[0]


PAPER_PHYSICS = dict(h0_m=constants.PAPER_H0_M, drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
                     viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S, g_m_per_s2=constants.PAPER_G_M_PER_S2,
                     r_rbc_m=constants.PAPER_R_RBC_M)
"""The paper's fill height and physical constants, the same in every case."""
CASES = {
    # the paper's parameters (the headline case of the bar)
    "paper": dict(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER_PHYSICS),
    # corners of the extreme matrix of tests/test_collapse.py
    "dilute_fast": dict(phi0=0.05, phim=0.86, gamma=1e-4, t0_s=600.0, **PAPER_PHYSICS),
    "near_packing": dict(phi0=0.86 - 1e-6, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER_PHYSICS),
    "phim_1": dict(phi0=0.45, phim=1.0, gamma=0.42, t0_s=3600.0, **PAPER_PHYSICS),
}
SLOW_RUN_S = 3.0
"""Stop tightening a method's tolerance once one run takes longer than this."""
ODE_REPEATS = 10
"""Repeats of every ODE run shorter than 0.5 s (the closed form is re-timed after each)."""


def run_case(name, params):
    t = params.t0_s + np.geomspace(1e-3, 1e6, 10_000)
    closed = {label: np.inf for label in CLOSED_FORMS}

    def sample_closed(repeats):
        """Re-time every closed-form variant (best single call); their minima are kept over the whole case."""
        for label in CLOSED_FORMS:
            closed[label] = min(closed[label], best_time(lambda label=label: solve_closed(label, t, params).height_m,
                                                          repeats)[0])

    faults = {}
    for label in CLOSED_FORMS:  # minor page faults per call (memory given back and taken again)
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        closed[label] = best_time(lambda label=label: solve_closed(label, t, params).height_m, 20)[0]
        faults[label] = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 20
    sub = slice(0, None, 20)
    h_ref, dh_ref = mp_reference(t[sub], params)
    exact = collapse.solve(t, params)
    h_cf, dh_cf = exact.height_m, exact.plasma_layer_m
    closed_err = {}
    for label in CLOSED_FORMS:
        state = solve_closed(label, t, params)
        closed_err[label] = (
            max(float(np.max(np.abs(state.height_m[sub] - h_ref) / h_ref)),
                float(np.max(np.abs(state.height_m - h_cf) / h_cf))),
            max(float(np.max(np.abs(state.plasma_layer_m[sub] - dh_ref) / dh_ref)),
                float(np.max(np.abs(state.plasma_layer_m - dh_cf) / dh_cf))))
    rows = []
    rhs, jac = eq5_rhs(params)
    to_h, to_both = {}, {}
    for method in ("RK45", "Radau", "LSODA"):
        for rtol in RTOLS:
            start = time.perf_counter()
            try:
                y = run_ode(method, rtol, params, t, rhs, jac)
            except (RuntimeWarning, ValueError, ZeroDivisionError, FloatingPointError):
                y = None
            once = time.perf_counter() - start
            sample_closed(3)
            if y is None or not np.all(np.isfinite(y)):
                rows.append((name, method, rtol, np.nan, np.nan, np.nan))
                break
            wall = once
            if once < 0.5:
                for _ in range(ODE_REPEATS):
                    wall = min(wall, best_time(lambda m=method, r=rtol: run_ode(m, r, params, t, rhs, jac), 1)[0])
                    sample_closed(3)
            err_h = float(np.max(np.abs(y - h_cf) / h_cf))
            err_dh = float(np.max(np.abs((params.h0_m - y) - dh_cf) / dh_cf))
            rows.append((name, method, rtol, wall, err_h, err_dh))
            if err_h <= BAR_ODE_ERR:
                to_h[method] = min(to_h.get(method, np.inf), wall)
            if max(err_h, err_dh) <= BAR_ODE_ERR:
                to_both[method] = min(to_both.get(method, np.inf), wall)
            if once > SLOW_RUN_S:
                break
    for i, label in enumerate(CLOSED_FORMS):
        rows.insert(i, (name, label, "-", closed[label], *closed_err[label]))
    reaching = [label for label in CLOSED_FORMS if closed_err[label][0] <= BAR_CLOSED_ERR]
    best = min(reaching, key=closed.get) if reaching else None
    closed_s = closed[best] if best else np.inf

    def speedup(table):
        return (min(table.values()) / closed_s) if table else np.inf

    summary = {
        "closed_form_path": best, "closed_form_s": closed_s,
        "closed_form_s_by_path": dict(closed), "closed_form_page_faults_per_call": faults,
        "closed_form_max_rel_err_h": {k: v[0] for k, v in closed_err.items()},
        "closed_form_max_rel_err_dh": {k: v[1] for k, v in closed_err.items()},
        "ode_s_to_1e-8_in_h": to_h, "speedup_h": speedup(to_h),
        "ode_s_to_1e-8_in_h_and_dh": to_both, "speedup_h_and_dh": speedup(to_both),
        "pass": bool(best is not None and speedup(to_h) >= BAR_SPEEDUP),
    }
    return rows, summary


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    warnings.simplefilter("error")
    first_s, numba_cache = first_calls()                 # compile / cache load: before (and outside) any timing
    rows, summaries = [], {}
    for name, kw in CASES.items():
        case_rows, summaries[name] = run_case(name, collapse.validate_parameters(**kw))
        rows += case_rows
    with open(OUT / "collapse_work_precision.csv", "w") as fh:
        fh.write("case,method,rtol,wall_s,max_rel_err_h,max_rel_err_dh\n")
        for r in rows:
            fh.write(",".join(str(x) for x in r) + "\n")
    with open(OUT / "collapse_work_precision.md", "w") as fh:
        fh.write("| case | method | rtol | wall (ms) | max rel. error h | max rel. error dh |\n"
                 "|---|---|---|---|---|---|\n")
        for c, m, rtol, wall, eh, ed in rows:
            fh.write(f"| {c} | {m} | {rtol if isinstance(rtol, str) else f'{rtol:.0e}'} | {wall * 1e3:.3g} | "
                     f"{eh:.2e} | {ed:.2e} |\n")
    plot(rows)

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        return None if isinstance(x, float) and not np.isfinite(x) else x

    print(json.dumps({
        "benchmark": "collapse_work_precision", "n_times": 10_000, "bar_speedup": BAR_SPEEDUP,
        "first_call_s": first_s, "numba_cache": numba_cache,
        "pass_paper_case": summaries["paper"]["pass"], "pass_all_cases": all(s["pass"] for s in summaries.values()),
        "cases": clean(summaries), "table": str(OUT / "collapse_work_precision.md"),
        "plot": str(OUT / "collapse_work_precision.png")}))
    return 0  # the verdict is the JSON "pass_*" fields; `make bench` runs every benchmark


def plot(rows):
    """Error against wall time, one column per case; top row the error of h, bottom row that of dh."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r[0] for r in rows))
    fig, axes = plt.subplots(2, len(cases), figsize=(4.0 * len(cases), 7.0), sharey="row", squeeze=False)
    for col, case in enumerate(cases):
        mine = [r for r in rows if r[0] == case]
        for row, (label, k) in enumerate((("h", 4), ("dh", 5))):
            ax = axes[row][col]
            for method, marker in (("RK45", "o-"), ("Radau", "s-"), ("LSODA", "^-")):
                pts = [(r[3], r[k]) for r in mine if r[1] == method and np.isfinite(r[3])]
                if pts:
                    ax.loglog(*zip(*pts), marker, ms=4, label=f"solve_ivp {method}")
            for r, marker in zip((r for r in mine if r[1].startswith("closed form")), ("k*", "kP")):
                ax.loglog([r[3]], [max(r[k], 1e-17)], marker, ms=12, label=f"{r[1]} (Suppl. S2)")
            ax.axhline(BAR_ODE_ERR, color="0.6", ls=":", lw=0.8)
            ax.axhline(BAR_CLOSED_ERR, color="0.6", ls="--", lw=0.8)
            if row == 0:
                ax.set_title(case, fontsize=9)
            else:
                ax.set_xlabel("wall time, 10$^4$ points (s)")
            if col == 0:
                ax.set_ylabel(f"max relative error of {label}")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "collapse_work_precision.png", dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    raise SystemExit(main())
