"""The report's comparison with the paper's statements (rbcsed.pipeline.paper_comparison): each verdict on constructed
tables whose answer is known, including the ones that must come out "does not agree" or "not tested"."""

from __future__ import annotations

import dataclasses
import json

import pandas as pd
import pytest

from artifact_docs import carman_kozeny, percolation_doc, scene_doc
from rbcsed.pipeline import paper_comparison as pc
from rbcsed.pipeline.config import sweep_points


def table(p_sed, p_eq, f2f=None):
    rows = []
    for kind, ps in (("sedimentation", p_sed), ("equilibrium", p_eq)):
        for phi, p in ps.items():
            rows.append({"kind": kind, "epsilon_kBT": 2.5, "phi": phi, "p_percolating": p,
                         "face_to_face_fraction": 0.30, "face_to_face_fraction_err": 0.01})
    for (kind, phi), (f, e) in (f2f or {}).items():
        rows.append({"kind": kind, "epsilon_kBT": 0.0, "phi": phi, "p_percolating": 0.0,
                     "face_to_face_fraction": f, "face_to_face_fraction_err": e})
    return pd.DataFrame(rows)


def perm_table(pairs):
    """Sedimentation k per (phi, seed): {(phi, seed): ((k at 2.5, err), (k at 0, err))}."""
    rows = []
    for (phi, seed), ((ka, ea), (k0, e0)) in pairs.items():
        rows.append({"phi": phi, "epsilon_kBT": 2.5, "seed": seed, "k_um2": ka, "k_err_um2": ea})
        rows.append({"phi": phi, "epsilon_kBT": 0.0, "seed": seed, "k_um2": k0, "k_err_um2": e0})
    return pd.DataFrame(rows)


FIT_CLOSE = carman_kozeny(a2_over_kappa0_um2=0.1, a2_over_kappa0_err_um2=0.01, phim=0.84, phim_err=0.03, chi2_red=1.2,
                          n_points=6, dof=4, phim_at_bound=False)
PHI = [0.15, 0.20, 0.25, 0.30, 0.35, 0.40]


def verdicts(df):
    return dict(zip(df["statement"].str.slice(0, 20), df["verdict"]))


def test_onset_and_jump():
    assert pc.percolation_onset({0.15: 0.0, 0.2: 0.95, 0.25: 0.5, 0.3: 1.0, 0.35: 0.92}) == 0.3
    assert pc.percolation_onset({0.15: 1.0, 0.2: 1.0}) == 0.15
    assert pc.percolation_onset({0.15: 1.0, 0.2: 0.3}) is None
    assert pc.largest_jump({0.15: 0.0, 0.2: 0.1, 0.25: 0.9}) == pytest.approx((0.8, 0.2, 0.25))


def test_a_study_like_the_paper_agrees_everywhere():
    sed = dict(zip(PHI, [0.0, 0.1, 0.3, 1.0, 1.0, 1.0]))
    eq = dict(zip(PHI, [0.0, 0.05, 0.95, 1.0, 1.0, 1.0]))
    perm = perm_table({(0.25, 1): ((0.80, 0.02), (0.60, 0.02))})
    df = pc.compare(table(sed, eq, {("equilibrium", 0.25): (0.02, 0.01)}), {2.5: FIT_CLOSE}, 30.0,
                    attraction_kBT=2.5, perm=perm)
    v = df.set_index("statement")["verdict"]
    assert list(v) == ["not a claim"] + ["agrees"] * 6, df.to_string()
    assert "+33%" in df.iloc[-1]["this_study"] and "+7.1 sigma" in df.iloc[-1]["this_study"]
    assert "0.60 of the paper's edge" in df.iloc[0]["this_study"]


def test_finite_size_percolation_everywhere_and_a_bounded_fit_do_not_agree():
    every = dict(zip(PHI, [1.0] * 6))
    at_bound = dataclasses.replace(FIT_CLOSE, phim=1.0, phim_err=0.2, chi2_red=35.0, phim_at_bound=True)
    perm = perm_table({(0.25, 1): ((0.80, 0.05), (0.60, 0.05))})  # higher, but by 2.8 sigma only
    df = pc.compare(table(every, every, {("equilibrium", 0.25): (0.29, 0.02)}), {2.5: at_bound}, 20.0,
                    attraction_kBT=2.5, perm=perm)
    v = list(df["verdict"])
    assert v[1:] == ["does not agree"] * 6, df.to_string()
    assert "onset lies below the range" in df.iloc[1]["this_study"]
    assert "at its bound" in df.iloc[3]["this_study"]


def test_missing_runs_are_not_tested():
    df = pc.compare(table({0.35: 1.0, 0.45: 1.0}, {}), {}, None, attraction_kBT=2.5)
    assert list(df["verdict"]) == ["not a claim"] + ["not tested"] * 5, df.to_string()


def test_permeability_pairs_match_phi_and_seed_only():
    perm = perm_table({(0.25, 1): ((0.80, 0.02), (0.60, 0.02)), (0.35, 1): ((0.20, 0.01), (0.25, 0.01))})
    extra = pd.DataFrame([{"phi": 0.25, "epsilon_kBT": 2.5, "seed": 2, "k_um2": 9.0, "k_err_um2": 0.1}])
    pairs = pc.permeability_pairs(pd.concat([perm, extra]), 2.5)
    assert [(phi, seed) for phi, seed, *_ in pairs] == [(0.25, 1), (0.35, 1)]  # seed 2 has no control
    assert pairs[1][4] == pytest.approx(-0.05 / (0.01 * 2 ** 0.5))
    df = pc.compare(table({0.35: 1.0}, {}), {}, None, attraction_kBT=2.5, perm=perm)
    assert df.iloc[-1]["verdict"] == "does not agree"  # lower at phi 0.35
    assert pc.permeability_pairs(None, 2.5) == [] and pc.permeability_pairs(perm, 1.0) == []


def test_report_table_reads_runs_and_box(tmp_path):
    from rbcsed.pipeline.report import paper_comparison_table

    files = []
    for kind in ("sedimentation", "equilibrium"):
        for phi, p in zip(PHI, [0.0, 0.0, 0.2, 1.0, 1.0, 1.0]):
            d = tmp_path / "runs" / f"kind~{kind}" / f"phi~{phi}" / "epsilon_kBT~2.5" / "seed~1"
            (d / "scene").mkdir(parents=True)
            (d / "scene" / "scene.json").write_text(json.dumps(scene_doc(box_edge_um=30.0)))
            (d / "percolation.json").write_text(json.dumps(percolation_doc(
                frames=20, p_percolating=p, ci_low=0.0, ci_high=1.0, face_to_face_fraction=0.3,
                face_to_face_fraction_err=0.01)))
            files.append(d / "percolation.json")
    fit = tmp_path / "fits" / "carman_kozeny" / "epsilon_kBT~2.5.json"
    fit.parent.mkdir(parents=True)
    fit.write_text(json.dumps(FIT_CLOSE.to_json()))
    df = paper_comparison_table(files, [fit], attraction_kBT=2.5)
    assert df.iloc[0]["this_study"].startswith("L = 30 um")
    assert df.iloc[1]["verdict"] == "agrees"  # sedimentation onset at 0.30
    assert df.iloc[2]["verdict"] == "does not agree"  # equilibrium onset not below it


def test_sweep_controls_add_points_for_every_kind_and_seed_once():
    cfg = {"sweep": {"kinds": ["equilibrium", "sedimentation"], "phi": [0.25, 0.35], "epsilon_kBT": [2.5],
                     "seeds": [1, 2], "controls": [{"phi": 0.25, "epsilon_kBT": 0.0},
                                                   {"phi": 0.35, "epsilon_kBT": 2.5}]}}
    points = sweep_points(cfg)
    assert len(points) == 2 * 3 * 2  # the control at 2.5 kBT is already in the product
    zero = [p for p in points if p["epsilon_kBT"] == 0.0]
    assert {(p["kind"], p["seed"]) for p in zero} == {(k, s) for k in cfg["sweep"]["kinds"] for s in (1, 2)}
    cfg["sweep"]["controls"][0]["seeds"] = [2]  # a control's own seeds
    zero = [p for p in sweep_points(cfg) if p["epsilon_kBT"] == 0.0]
    assert {p["seed"] for p in zero} == {2} and len(zero) == 2
