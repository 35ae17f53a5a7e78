"""The report's percolation and permeability tables with the structure and stationarity columns, and the snapshots
in the report's index; on constructed per-run records (tests/artifact_docs.py) whose pooled values are computed by
hand."""

import json
import math
from pathlib import Path

import pytest

from artifact_docs import half_drift, percolation_doc, permeability_doc
from rbcsed.pipeline.provenance import collect
from rbcsed.pipeline.report import (
    drift_cell,
    percolation_markdown_frame,
    percolation_table,
    permeability_markdown_frame,
    permeability_table,
    write_index,
)


def _write(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


def run_json(p, mc, mc_err, ftf, rms, mc_drift, mc_drift_err, csd):
    return percolation_doc(
        frames=40, n_independent=20.0, p_percolating=p, ci_low=0.1, ci_high=0.9, largest_cluster_fraction_mean=0.8,
        mean_contacts=mc, mean_contacts_err=mc_err, face_to_face_fraction=ftf, face_to_face_fraction_err=0.01,
        rms_displacement_um=rms, weight_average_cluster_size=5.0, cluster_size_distribution=csd,
        stationarity={"p_percolating": half_drift(0.0, 0.1), "mean_contacts": half_drift(mc_drift, mc_drift_err),
                      "largest_cluster_fraction": half_drift(0.01, 0.02),
                      "face_to_face_fraction": half_drift(0.0, 0.0)})


def test_percolation_table_pools_structure_and_flags_drift(tmp_path):
    base = tmp_path / "runs" / "kind~equilibrium" / "phi~0.25" / "epsilon_kBT~2.5"
    a = _write(base / "seed~1" / "percolation.json", run_json(0.5, 2.0, 0.3, 0.2, 0.6, 0.5, 0.2, {"1": 0.5, "2": 0.5}))
    b = _write(base / "seed~2" / "percolation.json", run_json(0.5, 3.0, 0.4, 0.4, 0.8, 0.3, 0.2, {"2": 1.0}))
    nan = float("nan")  # a run whose structure is not determined (no frame with contacts, no drift)
    undetermined = _write(tmp_path / "runs" / "kind~sedimentation" / "phi~0.25" / "epsilon_kBT~2.5" / "seed~1"
                          / "percolation.json",
                          percolation_doc(frames=10, p_percolating=0.0, ci_low=0.0, ci_high=0.3, mean_contacts=nan,
                                          mean_contacts_err=nan, stationarity={
                                              name: half_drift(nan, nan) for name in
                                              ("p_percolating", "mean_contacts", "largest_cluster_fraction",
                                               "face_to_face_fraction")}))
    df = percolation_table([a, b, undetermined])
    eq = df[df.kind == "equilibrium"].iloc[0]
    assert eq.mean_contacts == pytest.approx(2.5) and eq.mean_contacts_err == pytest.approx(0.25)  # 0.5/2
    assert eq.face_to_face_fraction == pytest.approx(0.3)
    assert eq.rms_displacement_um == pytest.approx(math.sqrt((0.36 + 0.64) / 2))
    # pooled drift (0.5 + 0.3)/2 = 0.4 with error sqrt(0.2^2 + 0.2^2)/2 = 0.141: 2.8 sigma, flagged
    assert eq.mean_contacts_drift == pytest.approx(0.4)
    assert eq.mean_contacts_drift_err == pytest.approx(math.sqrt(0.08) / 2)
    assert eq.not_stationary == "mean_contacts"
    assert eq.cluster_size_distribution == "1:0.25 2:0.75"
    sed = df[df.kind == "sedimentation"].iloc[0]  # not determined: NaN, not flagged
    assert math.isnan(sed.mean_contacts) and sed.not_stationary == ""
    md = percolation_markdown_frame(df)
    row = md[md.kind == "equilibrium"].iloc[0]
    assert row["contacts drift"] == "**+0.4 ± 0.14 DRIFT**"
    assert row["p drift"] == "+0 ± 0.071" and "DRIFT" not in row["largest drift"]
    assert row["contacts per cell"] == "2.5 ± 0.25"


def test_drift_cell():
    assert drift_cell(0.1, 0.06) == "+0.1 ± 0.06"
    assert drift_cell(-0.13, 0.06) == "**-0.13 ± 0.06 DRIFT**"
    assert drift_cell(1.0, 0.0) == "**+1 ± 0 DRIFT**"  # two constant halves that differ
    assert drift_cell(None, None) == ""


def test_permeability_table_shows_the_drift(tmp_path):
    key = tmp_path / "runs" / "kind~sedimentation" / "phi~0.25" / "epsilon_kBT~2.5" / "seed~1"
    p = _write(key / "permeability.json", permeability_doc(k_um2=0.76, k_err_um2=0.018, k_stat_err_um2=0.009,
                                                           k_drift_um2=0.038, k_drift_err_um2=0.01,
                                                           drift_flagged=True))
    df = permeability_table([p])
    assert list(df.columns[:5]) == ["phi", "epsilon_kBT", "seed", "k_um2", "k_err_um2"]
    r = df.iloc[0]
    assert r.k_stat_err_um2 == 0.009 and r.drift_flagged
    md = permeability_markdown_frame(df).iloc[0]
    assert md["k drift (um^2)"] == "**+0.038 ± 0.01 DRIFT**" and md["k (um^2)"] == "0.76 ± 0.018"


def test_index_shows_the_snapshots(tmp_path):
    rep = tmp_path / "results" / "report"
    snap = rep / "snapshots" / "kind~equilibrium" / "phi~0.25" / "epsilon_kBT~2.5" / "seed~1.png"
    snap.parent.mkdir(parents=True)
    snap.write_bytes(b"png")
    table = rep / "tables" / "t.md"
    table.parent.mkdir(parents=True)
    table.write_text("## T\n")
    prov = rep / "provenance.json"
    collect(config={"preset": "tiny", "simulate": True}, with_lammps=False).write(prov)
    write_index(rep / "README.md", tables_md=[table], figures=[], provenance=prov, snapshots=[snap])
    text = (rep / "README.md").read_text()
    assert "## Snapshots" in text
    assert "(snapshots/kind~equilibrium/phi~0.25/epsilon_kBT~2.5/seed~1.png)" in text
    assert "kind equilibrium, phi 0.25, epsilon_kBT 2.5, seed 1" in text
