"""Error against run time on series with known statistics.

References: for N independent samples of variance s^2 the standard error is s / sqrt(N), so over prefixes of
1/8, 1/4, 1/2, 1 of a run it falls as t^-1/2; a Bernoulli(p) series has binomial error sqrt(p (1 - p) / N).
"""

import json

import numpy as np
import pytest

from artifact_docs import permeability_meta_doc
from rbcsed.pipeline.analysis.convergence import (
    as_table,
    error_vs_time_from_runs,
    error_vs_time_from_series,
    plot_error_vs_time,
    scaling_exponent,
)
from rbcsed.pipeline.analysis.permeability import write_ave_time


def test_mean_error_falls_as_inverse_sqrt_time():
    x = np.random.default_rng(1).normal(loc=2.0, scale=0.5, size=32_000)
    rows = error_vs_time_from_series("k_um2", x, sample_dt_us=0.1, wall_s=1000.0, equilibration_wall_s=200.0)
    assert [r["fraction"] for r in rows] == [0.125, 0.25, 0.5, 1.0]
    assert [r["sim_time_us"] for r in rows] == pytest.approx([400, 800, 1600, 3200])
    assert [r["wall_s"] for r in rows] == pytest.approx([300, 400, 600, 1000])
    for r in rows:
        assert r["stderr"] == pytest.approx(0.5 / np.sqrt(r["n_samples"]), rel=0.25)
    assert scaling_exponent(rows) == pytest.approx(-0.5, abs=0.12)


def test_fraction_error_is_binomial():
    ind = (np.random.default_rng(2).uniform(size=4000) < 0.3).astype(float)
    rows = error_vs_time_from_series("p", ind, sample_dt_us=5.0, wall_s=100.0, kind="fraction")
    last = rows[-1]
    assert last["estimate"] == pytest.approx(0.3, abs=0.03)
    assert last["stderr"] == pytest.approx(np.sqrt(0.3 * 0.7 / 4000), rel=0.15)
    assert last["ci_half_width"] == pytest.approx(1.96 * last["stderr"], rel=0.05)


def test_runs_of_different_length_and_plot(tmp_path):
    runs = [{"sim_time_us": t, "wall_s": 10 * t, "estimate": 0.2, "stderr": 0.04 / np.sqrt(t / 100)}
            for t in (400, 100, 200)]
    rows = error_vs_time_from_runs("k_um2", runs)
    assert [r["sim_time_us"] for r in rows] == [100, 200, 400]
    assert scaling_exponent(rows, x="wall_s") == pytest.approx(-0.5)
    assert list(as_table(rows).columns)[:3] == ["observable", "fraction", "sim_time_us"]
    plot_error_vs_time(rows, tmp_path / "err.png")
    assert (tmp_path / "err.png").stat().st_size > 5000


def test_cli_convergence(tmp_path, capsys):
    from rbcsed.cli import main

    rng = np.random.default_rng(4)
    n = 4000
    series = tmp_path / "perm.dat"
    write_ave_time(series, {"TimeStep": np.arange(n) * 10, "v_vrel_z": 1e-3 * (1 + 0.05 * rng.normal(size=n)),
                            "v_fbody_z": np.full(n, 1e-3)})
    meta = tmp_path / "perm.json"
    meta.write_text(json.dumps(permeability_meta_doc(phi=0.3, viscosity_pg_per_um_us=1.2, dt_us=0.01, wall_s=500.0)))
    frames = tmp_path / "frames.csv"
    frames.write_text("frame,percolating\n" + "".join(f"{i},{int(rng.uniform() < 0.6)}\n" for i in range(400)))
    out, plot = tmp_path / "conv.csv", tmp_path / "conv.png"
    code = main(["analyze", "convergence", "--k", str(series), str(meta), "--p", str(frames), "--frame-dt-us", "2",
                 "--wall-s", "500", "--out", str(out), "--plot", str(plot), "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    k_rows = [r for r in doc["rows"] if r["observable"] == "k_um2"]
    assert k_rows[-1]["estimate"] == pytest.approx(0.7 * 1.2, rel=0.01)
    # default equilibration = first 20 % of the run: it costs 20 % of the wall time before any production
    assert k_rows[0]["wall_s"] == pytest.approx(100 + 0.125 * 400, rel=0.01)
    assert doc["exponents"]["k_um2"] == pytest.approx(-0.5, abs=0.2)
    assert out.exists() and plot.exists()
