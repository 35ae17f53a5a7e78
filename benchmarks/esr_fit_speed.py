"""Fitting 16 ESR recordings (bar: <= 2 s).

Sixteen synthetic recordings like the paper's set ("16 samples from seven independent blood drawings", Darras et
al., Fig. 3a): phi0 from 0.30 to 0.55, gamma 0.42 and phim 0.86 with a sample-to-sample spread of 15 % and 5 %
(the paper's Suppl. Fig. S2), delays t0 growing with phi0 (5-60 min), 6 h sampled every 2 min, 0.2 mm noise,
written to one CSV with a ``sample`` and a ``phi0`` column. Timed: reading the CSV and fitting all 16 (no plots);
separately, for information, the plots and the table. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from rbcsed.core import constants
from rbcsed.models import esr_fit

N_SAMPLES = 16
BAR_S = 2.0
PHYSICS = dict(drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3, viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S,
               g_m_per_s2=constants.PAPER_G_M_PER_S2, r_rbc_m=constants.PAPER_R_RBC_M)
"""The paper's physical constants of the collapse model, for the recordings and the fits."""
SYNTHETIC = dict(h0_m=constants.PAPER_H0_M, noise_m=constants.SYNTHETIC_NOISE_M,
                 t_start_s=constants.SYNTHETIC_T_START_S, t_end_s=constants.SYNTHETIC_T_END_S,
                 dt_s=constants.SYNTHETIC_DT_S, outlier_m=constants.SYNTHETIC_OUTLIER_M, **PHYSICS)
"""Every recording: 40 mm fill, 6 h sampled every 2 min, 0.2 mm noise (rbcsed.core.constants.SYNTHETIC_*)."""


def write_recordings(path: Path) -> dict:
    rng = np.random.default_rng(2024)
    truth = {}
    rows = ["sample,phi0,t_min,h_mm"]
    for i, phi0 in enumerate(np.linspace(0.30, 0.55, N_SAMPLES)):
        gamma = 0.42 * (1 + 0.15 * rng.uniform(-1, 1))
        phim = 0.86 * (1 + 0.05 * rng.uniform(-1, 1))
        t0 = 300.0 + (phi0 - 0.30) / 0.25 * 3300.0
        t, h = esr_fit.synthetic_recording(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, seed=i, **SYNTHETIC)
        name = f"S{i:02d}"
        truth[name] = (gamma, phim, t0)
        rows += [f"{name},{phi0:.4f},{ti / 60:.4f},{hi * 1e3:.4f}" for ti, hi in zip(t, h)]
    path.write_text("\n".join(rows) + "\n")
    return truth


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "esr16.csv"
        truth = write_recordings(csv)
        esr_fit.fit_recordings(esr_fit.read_recordings(csv)[:1], **PHYSICS)  # warm-up: imports, caches
        start = time.perf_counter()
        recordings = esr_fit.read_recordings(csv)
        fits = esr_fit.fit_recordings(recordings, **PHYSICS)
        fit_s = time.perf_counter() - start
        start = time.perf_counter()
        esr_fit.fit_table(fits).to_csv(Path(tmp) / "table.csv", index=False)
        for f in fits:
            esr_fit.plot_fit(f, Path(tmp) / f"{f.sample}.png")
        esr_fit.plot_master_curve(fits, Path(tmp) / "master.png")
        report_s = time.perf_counter() - start
    z = {k: [] for k in ("gamma", "phim", "t0")}
    for f in fits:
        for j, k in enumerate(z):
            value, err = f.estimate[k]
            z[k].append(abs(value - truth[f.sample][j]) / err)
    print(json.dumps({
        "benchmark": "esr_fit_speed", "n_recordings": len(fits), "points_per_recording": int(fits[0].t_s.size),
        "read_and_fit_s": fit_s, "per_recording_ms": 1e3 * fit_s / len(fits), "bar_s": BAR_S,
        "pass": bool(fit_s <= BAR_S), "all_identifiable": all(f.all_identifiable for f in fits),
        "max_abs_error_in_se": {k: float(np.max(v)) for k, v in z.items()},
        "plots_and_table_s": report_s}))
    return 0  # the verdict is the JSON "pass" field


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    raise SystemExit(main())
