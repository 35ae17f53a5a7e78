"""`rbcsed collapse curve|fit|synth` as a user (and the workflow) calls them, SI units.

A few calls run as real subprocesses (exit code, exactly one JSON document on stdout, one-line error without a
traceback); the variations of bad input run in-process through ``rbcsed.cli.main`` to keep the suite fast.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from rbcsed.cli import main
from rbcsed.core import constants
from rbcsed.models import collapse, esr_fit

CURVE = ["collapse", "curve", "--phi0", "0.45", "--phim", "0.86", "--gamma", "0.42", "--t0", "600"]
FIT_KEYS = {"schema_version", "gamma", "gamma_err", "phim", "phim_err", "t0_s", "t0_err_s", "rms_residual_m"}
PHYSICS = dict(drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3, viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S,
               g_m_per_s2=constants.PAPER_G_M_PER_S2, r_rbc_m=constants.PAPER_R_RBC_M)
"""The CLI's defaults of the physics options: the paper's constants (Darras et al., Supplement)."""
PAPER = dict(h0_m=constants.PAPER_H0_M, **PHYSICS)
"""With the default --h0, the paper's 40 mm."""
SYNTH = dict(phim=constants.PAPER_PHIM, gamma=constants.PAPER_GAMMA, t0_s=constants.SYNTHETIC_T0_S,
             noise_m=constants.SYNTHETIC_NOISE_M, t_start_s=constants.SYNTHETIC_T_START_S,
             t_end_s=constants.SYNTHETIC_T_END_S, dt_s=constants.SYNTHETIC_DT_S,
             outlier_m=constants.SYNTHETIC_OUTLIER_M, **PAPER)
"""The synthetic recording of `rbcsed collapse synth` with its defaults, but phi0."""


def rbcsed(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rbcsed.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=120)


@pytest.fixture
def inprocess(capsys, monkeypatch):
    """Run ``rbcsed ARGS`` in this process; returns (exit code, stdout, stderr)."""

    def run(*args, cwd=None):
        if cwd is not None:
            monkeypatch.chdir(cwd)
        capsys.readouterr()
        code = main(list(args))
        out, err = capsys.readouterr()
        return code, out, err

    return run


def test_curve_json_matches_the_model():
    out = rbcsed(*CURVE, "--t", "0", "600", "3600", "1e5", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)  # exactly one JSON document on stdout: the collapse curve record
    kw = dict(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)
    assert doc == {"schema_version": 1, **kw, "t_s": doc["t_s"], "h_m": doc["h_m"], "dh_m": doc["dh_m"]}
    assert list(doc)[-3:] == ["t_s", "h_m", "dh_m"] and doc["t_s"] == [0.0, 600.0, 3600.0, 1e5]
    curve = collapse.CollapseCurve.from_json(doc)
    np.testing.assert_array_equal(curve.h_m, collapse.height_m(doc["t_s"], **kw))
    np.testing.assert_array_equal(curve.dh_m, collapse.plasma_layer_m(doc["t_s"], **kw))
    assert doc["h_m"][:2] == [0.04, 0.04] and doc["dh_m"][:2] == [0.0, 0.0]


def test_curve_physics_options_change_the_curve(inprocess):
    base = json.loads(inprocess(*CURVE, "--t", "3600", "--json")[1])
    heavy = json.loads(inprocess(*CURVE, "--t", "3600", "--drho", "160", "--json")[1])
    # doubling drho doubles K = drho g r^2 / (gamma eta): the same as halving gamma (Eq. 5)
    half_gamma = collapse.height_m([3600.0], phi0=0.45, phim=0.86, gamma=0.21, t0_s=600.0, **PAPER)
    assert heavy["h_m"][0] == pytest.approx(float(half_gamma[0]), rel=1e-14) and heavy["h_m"][0] < base["h_m"][0]
    assert heavy["drho_kg_per_m3"] == 160.0 and base["drho_kg_per_m3"] == constants.PAPER_DRHO_KG_PER_M3
    # halving the viscosity does the same; --eta is the old spelling of --viscosity-Pa-s
    for flag in ("--viscosity-Pa-s", "--eta"):
        thin = json.loads(inprocess(*CURVE, "--t", "3600", flag, "6e-4", "--json")[1])
        assert thin["viscosity_Pa_s"] == 6e-4 and thin["h_m"][0] == pytest.approx(heavy["h_m"][0], rel=1e-14)


@pytest.mark.parametrize("flag,value,range_text", [
    ("--phi0", "0", "0 < phi0 < phim"),
    ("--phi0", "0.86", "0 < phi0 < phim"),
    ("--phim", "1.5", "<= 1"),
    ("--gamma", "0", "> 0"),
    ("--gamma", "inf", "finite"),
    ("--h0", "-0.04", "> 0"),
    ("--t0", "-5", ">= 0"),
    ("--gamma", "zero.4", "finite real number"),
])
def test_curve_bad_input_exits_2_with_one_line(inprocess, flag, value, range_text):
    args = list(CURVE)
    if flag in args:
        args[args.index(flag) + 1] = value
    else:
        args += [flag, value]
    code, out, err = inprocess(*args, "--t", "0", "60", "--json")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert flag.lstrip("-") in lines[0] and value in lines[0] and range_text in lines[0]


def test_bad_input_in_a_real_process_has_no_traceback():
    out = rbcsed(*CURVE[:2], "--phi0", "0.9", "--phim", "0.86", "--gamma", "0.42", "--t0", "600", "--t", "0",
                 "--json")
    assert out.returncode == 2 and out.stdout == "" and "Traceback" not in out.stderr
    assert out.stderr.strip() == "rbcsed: error: phi0 = '0.9' is not allowed: must satisfy 0 < phi0 < phim = 0.86"


@pytest.fixture(scope="module")
def recording_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("esr") / "sample.csv"
    code = main(["collapse", "synth", str(path), "--phi0", "0.45", "--t0", "1200", "--noise-mm", "0.2", "--seed",
                 "7"])
    assert code == 0 and path.read_text().startswith("t_s,h_m\n")
    return path


def test_fit_json_prints_exactly_the_collapse_fit_record(recording_csv, tmp_path):
    out = rbcsed("collapse", "fit", str(recording_csv), "--phi0", "0.45", "--h0", "0.04", "--json", "--no-plot",
                 "--out-dir", str(tmp_path))
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert set(doc) == FIT_KEYS and esr_fit.CollapseFitRecord.from_json(doc).t0_s == doc["t0_s"]
    # the file was made with gamma 0.42, phim 0.86, t0 1200 s: within 3 standard errors
    assert abs(doc["gamma"] - 0.42) < 3 * doc["gamma_err"]
    assert abs(doc["phim"] - 0.86) < 3 * doc["phim_err"]
    assert abs(doc["t0_s"] - 1200.0) < 3 * doc["t0_err_s"]
    assert 1.5e-4 < doc["rms_residual_m"] < 2.5e-4
    # the same numbers as the library call
    (rec,) = esr_fit.read_recordings(recording_csv, phi0=0.45)
    fit = esr_fit.fit_recording(rec.t_s, rec.h_m, phi0=0.45, h0_m=rec.h0_m, **PHYSICS)
    assert doc["gamma"] == pytest.approx(fit.gamma, rel=1e-9)


def test_fit_table_and_plot_paths(inprocess, recording_csv, tmp_path):
    code, out, err = inprocess("collapse", "fit", str(recording_csv), "--phi0", "0.45", "--out-dir", str(tmp_path))
    assert code == 0, err
    assert "gamma" in out and "±" in out
    plots = [line.split(": ", 1)[1] for line in out.splitlines() if line.startswith("plot: ")]
    assert len(plots) == 2 and all((tmp_path / p.rsplit("/", 1)[1]).stat().st_size > 10_000 for p in plots)
    assert (tmp_path / "sample_fits.csv").is_file()


def test_fit_several_samples_in_one_table(inprocess, tmp_path):
    rows = ["sample,t_min,h_mm"]
    for name, seed in (("a", 1), ("b", 2)):
        t, h = esr_fit.synthetic_recording(phi0=0.45, seed=seed, **SYNTH)
        rows += [f"{name},{ti / 60},{hi * 1e3}" for ti, hi in zip(t, h)]
    path = tmp_path / "two.csv"
    path.write_text("\n".join(rows))
    code, out, err = inprocess("collapse", "fit", str(path), "--phi0", "0.45", "--json", "--no-plot", "--out-dir",
                               str(tmp_path))
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) == {"a", "b"} and all(set(v) == FIT_KEYS for v in doc.values())


def test_fit_undetermined_parameters_are_null_and_said(inprocess, tmp_path):
    t, h = esr_fit.synthetic_recording(phi0=0.45, seed=0, **dict(SYNTH, t_end_s=1800.0, dt_s=60.0))
    path = tmp_path / "short.csv"
    path.write_text("t_s,h_m\n" + "\n".join(f"{a},{b}" for a, b in zip(t, h)))
    code, out, err = inprocess("collapse", "fit", str(path), "--phi0", "0.45", "--json", "--no-plot", "--out-dir",
                               str(tmp_path))
    assert code == 0, err
    doc = json.loads(out)
    assert doc["gamma"] is None and doc["phim"] is None and doc["t0_s"] is not None
    assert "not determined" in err


@pytest.mark.parametrize("args,needle", [
    (["missing.csv", "--phi0", "0.45"], "missing.csv"),
    (["REC", "--phi0", "1.3"], "phi0"),
    (["REC"], "phi0"),
    (["REC", "--phi0", "0.45", "--bootstrap", "-3"], "bootstrap"),
])
def test_fit_bad_input_exits_2_with_one_line(inprocess, recording_csv, tmp_path, args, needle):
    args = [str(recording_csv) if a == "REC" else a for a in args]
    code, out, err = inprocess("collapse", "fit", *args, "--json", "--no-plot", "--out-dir", str(tmp_path),
                               cwd=tmp_path)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
