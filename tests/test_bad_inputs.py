"""Bad inputs to every command: each is refused with exit code 2 and ONE line on stderr that names the
field (option, key, column or file) -- never a traceback, never a number from a degenerate input.

One case per line in CASES: (command line, text the single stderr line must contain). ``{name}`` in a command line
is a file of the FILES table below (written once per module into a temporary folder) or one of the good inputs
built by the ``files`` fixture. Commands run in this process (``rbcsed.cli.main``): no subprocess, no LAMMPS.
Add a case by adding a line.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from artifact_docs import carman_kozeny_doc, health_doc, permeability_doc, permeability_meta_doc, scene_doc
from rbcsed.cli import main
from rbcsed.core.errors import available_cores

GOOD_CK = "phi,k_um2,k_err_um2\n0.2,3.0,0.1\n0.3,1.0,0.05\n0.4,0.3,0.02\n0.5,0.08,0.01\n"
SERIES_HEAD = "# Time-averaged data for fix perm\n# TimeStep v_vrel_z v_fbody_z\n"


def _series(rows):
    return SERIES_HEAD + "".join(" ".join(map(str, r)) + "\n" for r in rows)


GOOD_ROWS = [(10 * i, 0.01 + 0.001 * np.sin(i), 0.5) for i in range(200)]
GOOD_META = permeability_meta_doc(phi=0.3, viscosity_pg_per_um_us=1.2, dt_us=0.05, wall_s=10.0)
HEALTH_OK = health_doc()
FIT_GOOD = carman_kozeny_doc(a2_over_kappa0_um2=2.0, phim=0.86, a2_over_kappa0_err_um2=0.1, phim_err=0.01)
RES_GOOD = permeability_doc(phi=0.3, k_um2=1.0, k_err_um2=0.1)


def _without(doc: dict, key: str) -> dict:
    return {k: v for k, v in doc.items() if k != key}
SPEC = {"kind": "equilibrium", "seed": 1, "box": {"L_um": 13.0, "phi": 0.15}, "run": {"n_steps": 100}}


def _j(doc) -> str:
    return json.dumps(doc)


# name -> file content (str, bytes) ; a name ending in "/" is a folder
FILES = {
    "empty.txt": "",
    "random.bin": bytes(range(256)) * 8,
    "a_dir/": None,
    # k(phi) tables
    "ck_good.csv": GOOD_CK,
    "ck_header_only.csv": "phi,k_um2,k_err_um2\n",
    "ck_nonnum.csv": GOOD_CK.replace("1.0,0.05", "abc,0.05"),
    "ck_short_row.csv": GOOD_CK.replace("0.3,1.0,0.05", "0.3,1.0"),
    "ck_long_row.csv": GOOD_CK.replace("0.3,1.0,0.05", "0.3,1.0,0.05,7"),
    "ck_nan.csv": GOOD_CK.replace("0.4,0.3", "nan,0.3"),
    "ck_inf.csv": GOOD_CK.replace("0.3,0.02", "inf,0.02"),
    "ck_no_err.csv": "phi,k_um2\n0.2,3\n0.3,1\n0.4,0.3\n",
    "ck_one_phi.csv": "phi,k_um2,k_err_um2\n" + "0.3,1.0,0.1\n0.3,1.1,0.1\n0.3,0.9,0.1\n" * 2,
    "ck_two_phi.csv": "phi,k_um2,k_err_um2\n0.2,3,0.1\n0.2,3.1,0.1\n0.4,0.3,0.02\n0.4,0.31,0.02\n",
    "ck_flat.csv": "phi,k_um2,k_err_um2\n0.2,1,0.1\n0.3,1,0.1\n0.4,1,0.1\n0.5,1,0.1\n",
    "ck_negative_k.csv": GOOD_CK.replace("0.3,1.0", "0.3,-1.0"),
    "ck_zero_err.csv": GOOD_CK.replace("0.08,0.01", "0.08,0"),
    "ck_phi_one.csv": GOOD_CK.replace("0.5,0.08", "1.2,0.08"),
    "ck_two_rows.csv": "phi,k_um2,k_err_um2\n0.2,3,0.1\n0.4,0.3,0.02\n",
    "ck_amp_text.csv": "phi,k_um2,k_err_um2,gravity_amplification\n0.2,3,0.1,x\n0.3,1,0.05,1\n0.4,0.3,0.02,1\n",
    # Carman-Kozeny fit JSON (input of fit predict-esr)
    "fit_good.json": _j(FIT_GOOD),
    "fit_truncated.json": _j(FIT_GOOD)[:-9],
    "fit_list.json": "[1, 2]",
    "fit_no_phim.json": _j(_without(FIT_GOOD, "phim")),
    "fit_phim_str.json": _j({**FIT_GOOD, "phim": "0.86"}),
    "fit_phim_nan.json": _j(FIT_GOOD).replace('"phim": 0.86', '"phim": NaN'),
    "fit_neg_a2.json": _j({**FIT_GOOD, "a2_over_kappa0_um2": -2.0}),
    "fit_phim_big.json": _j({**FIT_GOOD, "phim": 1.5}),
    "fit_misspelled.json": _j({**_without(FIT_GOOD, "phim_err"), "phim_error": 0.01}),
    "fit_old_version.json": _j({**FIT_GOOD, "schema_version": 0}),
    "ref_mapping.json": _j({"phi0": 0.45, "gamma": 0.4, "phim": 0.86}),
    "ref_no_gamma.json": _j([{"phi0": 0.45, "phim": 0.86}]),
    # permeability series and metadata
    "series_good.dat": _series(GOOD_ROWS),
    "series_no_header.dat": "".join(" ".join(map(str, r)) + "\n" for r in GOOD_ROWS),
    "series_short_row.dat": _series(GOOD_ROWS[:50] + [(500, 0.01)] + GOOD_ROWS[51:]),
    "series_nonnum.dat": _series(GOOD_ROWS[:50] + [(500, "abc", 0.5)] + GOOD_ROWS[51:]),
    "series_nan.dat": _series(GOOD_ROWS[:50] + [(500, "nan", 0.5)] + GOOD_ROWS[51:]),
    "series_inf.dat": _series(GOOD_ROWS[:50] + [(500, "inf", 0.5)] + GOOD_ROWS[51:]),
    "series_step0.dat": _series([(0, v, f) for _, v, f in GOOD_ROWS]),
    "series_backwards.dat": _series(GOOD_ROWS[:50] + [(10, 0.01, 0.5)] + GOOD_ROWS[51:]),
    "series_no_vrel.dat": "# x\n# TimeStep v_other\n" + "".join(f"{10 * i} 0.1\n" for i in range(50)),
    "series_cols_mismatch.dat": "# x\n# TimeStep v_vrel_z v_fbody_z v_more\n" + "".join(
        f"{10 * i} 0.1 0.5\n" for i in range(50)),
    "series_few.dat": _series(GOOD_ROWS[:10]),
    "series_fbody_zero.dat": _series([(s, v, 0.0) for s, v, _ in GOOD_ROWS]),
    "meta_good.json": _j(GOOD_META),
    "meta_truncated.json": _j(GOOD_META)[:20],
    "meta_no_phi.json": _j({k: v for k, v in GOOD_META.items() if k != "phi"}),
    "meta_phi_str.json": _j({**GOOD_META, "phi": "0.3"}),
    "meta_phi_big.json": _j({**GOOD_META, "phi": 1.5}),
    "meta_dt_zero.json": _j({**GOOD_META, "dt_us": 0}),
    "meta_wall_inf.json": _j(GOOD_META).replace("10.0", "Infinity"),
    "meta_list.json": "[]",
    # per-run permeability results (input of permeability-table)
    "res_no_k.json": _j(_without(RES_GOOD, "k_um2")),
    "res_phi_str.json": _j({**RES_GOOD, "phi": "0.3"}),
    # per-frame percolation CSV (input of convergence --p)
    "frames_good.csv": "frame,percolating\n" + "".join(f"{i},{i % 2}\n" for i in range(40)),
    "frames_no_col.csv": "frame,wraps\n" + "".join(f"{i},1\n" for i in range(40)),
    "frames_two.csv": "frame,percolating\n" + "".join(f"{i},2\n" for i in range(40)),
    "frames_text.csv": "frame,percolating\n0,1\n1,yes\n2,0\n",
    # ESR recordings (collapse fit)
    "rec_increasing.csv": "t_s,h_m\n" + "".join(f"{600 * i},{0.03 + 1e-4 * i}\n" for i in range(12)),
    "rec_flat.csv": "t_s,h_m\n" + "".join(f"{600 * i},0.03\n" for i in range(12)),
    "rec_nonnum.csv": "t_s,h_m\n0,0.04\n600,abc\n1200,0.039\n1800,0.038\n2400,0.037\n",
    "rec_inf.csv": "t_s,h_m\n0,0.04\ninf,0.039\n1200,0.039\n1800,0.038\n2400,0.037\n",
    "rec_no_time.csv": "time,h_m\n0,0.04\n600,0.039\n",
    "rec_two_heights.csv": "t_s,h_m,h_mm\n0,0.04,40\n600,0.039,39\n",
    "rec_negative_t.csv": "t_s,h_m\n-600,0.04\n0,0.04\n600,0.039\n1200,0.038\n1800,0.037\n2400,0.036\n",
    "rec_short.csv": "t_s,h_m\n0,0.04\n600,0.039\n1200,0.038\n",
    "rec_phi0_col.csv": "t_s,h_m,phi0\n0,0.04,0.45\n600,0.039,0.45\n1200,0.038,0.45\n1800,0.037,0.45\n"
                        "2400,0.036,0.45\n",
    "rec_h_too_big.csv": "t_s,h_m\n0,0.04\n600,0.039\n1200,0.5\n1800,0.037\n2400,0.036\n",
    # workflow configs and scene specs
    "cfg_list.yaml": "- 1\n- 2\n",
    "cfg_comments.yaml": "# nothing here\n",
    "cfg_bad_yaml.yaml": "scene: {box: [1, 2\n",
    "cfg_box_scalar.yaml": "scene:\n  box: 12\n",
    "cfg_scene_scalar.yaml": "scene: 12\n",
    "cfg_L_str.yaml": "scene:\n  box: {L_um: '20'}\n",
    "cfg_unknown.yaml": "scene:\n  boxx: {L_um: 20}\n",
    "cfg_by_kind_scalar.yaml": "scene:\n  by_kind: {sedimentation: {fluid: none}}\n",
    "cfg_bad_preset.yaml": "preset: huge\npresets: {demo: {}}\n",
    "cfg_good.yaml": "scene:\n  box: {L_um: 13.0}\n  run: {n_steps: 100}\n",
    "spec_phi_str.yaml": "kind: equilibrium\nseed: 1\nbox: {L_um: 13.0, phi: '0.15'}\n",
    "spec_list.yaml": "- kind\n",
    "spec_box_scalar.yaml": "kind: equilibrium\nbox: 12\n",
    "spec_steps_float.yaml": "kind: equilibrium\nrun: {n_steps: 1.5}\n",
    "spec_steps_bool.yaml": "kind: equilibrium\nrun: {n_steps: true}\n",
    "spec_temp_str.yaml": "kind: equilibrium\ntemperature_K: '310'\n",
    "spec_L_nan.yaml": "kind: equilibrium\nbox: {L_um: .nan}\n",
    "spec_kind.yaml": "kind: flowing\n",
    "spec_unknown.yaml": "kind: equilibrium\nbox: {L: 13}\n",
    # scene folders (scene run / scene check): a folder with these files
    "scene_no_json/": None,
    "scene_trunc/scene.json": '{"spec": {"run": {"n_steps": 10',
    "scene_no_spec/scene.json": _j(_without(scene_doc(), "spec")),
    "scene_steps_str/scene.json": _j(scene_doc(n_steps="10")),
    "scene_bad_spec/scene.json": _j({**scene_doc(), "spec": {**scene_doc()["spec"], "kind": "flowing"}}),
    "health_empty/health.json": "",
    "health_trunc/health.json": _j(HEALTH_OK)[:25],
    "health_list/health.json": "[]",
    "health_no_healthy/health.json": _j(_without(HEALTH_OK, "healthy")),
    "health_bad_status/health.json": _j({**HEALTH_OK, "status": "great"}),
    "health_healthy_str/health.json": _j({**HEALTH_OK, "healthy": "yes"}),
    # mesh --out targets
    "mesh_file.off": "OFF\n",
    "mesh_done/mesh.off": "OFF\n",
}

BIG = str(available_cores() + 1)

CASES = [
    # --- fit carman-kozeny -------------------------------------------------------------------------------------
    ("fit carman-kozeny {d}/nope.csv", "nope.csv: k(phi) table does not exist"),
    ("fit carman-kozeny {d}/a_dir", "is a directory"),
    ("fit carman-kozeny {d}/empty.txt", "empty.txt: k(phi) table is empty"),
    ("fit carman-kozeny {d}/random.bin", "not a text file"),
    ("fit carman-kozeny {d}/ck_header_only.csv", "0 data rows"),
    ("fit carman-kozeny {d}/ck_nonnum.csv", "column k_um2 line 3"),
    ("fit carman-kozeny {d}/ck_short_row.csv", "column k_err_um2 line 3"),
    ("fit carman-kozeny {d}/ck_long_row.csv", "not a valid CSV"),
    ("fit carman-kozeny {d}/ck_nan.csv", "column phi line 4"),
    ("fit carman-kozeny {d}/ck_inf.csv", "column k_um2 line 4"),
    ("fit carman-kozeny {d}/ck_no_err.csv", "column k_err_um2"),
    ("fit carman-kozeny {d}/ck_one_phi.csv", "distinct hematocrits"),
    ("fit carman-kozeny {d}/ck_two_phi.csv", "distinct hematocrits"),
    ("fit carman-kozeny {d}/ck_two_rows.csv", "number of points"),
    ("fit carman-kozeny {d}/ck_flat.csv", "k_um2 = 1.0 is not allowed: must vary"),
    ("fit carman-kozeny {d}/ck_negative_k.csv", "k_um2"),
    ("fit carman-kozeny {d}/ck_zero_err.csv", "k_err_um2"),
    ("fit carman-kozeny {d}/ck_phi_one.csv", "phi"),
    ("fit carman-kozeny {d}/ck_amp_text.csv", "column gravity_amplification line 2"),
    ("fit carman-kozeny {d}/ck_good.csv --out {d}/no/such/dir/fit.json", "No such file or directory"),
    # --- fit predict-esr --------------------------------------------------------------------------------------
    ("fit predict-esr {d}/nope.json", "nope.json: Carman-Kozeny fit does not exist"),
    ("fit predict-esr {d}/empty.txt", "is empty"),
    ("fit predict-esr {d}/fit_truncated.json", "not valid JSON"),
    ("fit predict-esr {d}/fit_list.json", "must hold a mapping"),
    ("fit predict-esr {d}/fit_no_phim.json", "key phim is missing"),
    ("fit predict-esr {d}/fit_phim_str.json", "key phim = '0.86'"),
    ("fit predict-esr {d}/fit_phim_nan.json", "key phim = nan"),
    ("fit predict-esr {d}/fit_neg_a2.json", "key a2_over_kappa0_um2 = -2.0"),
    ("fit predict-esr {d}/fit_phim_big.json", "key phim = 1.5"),
    ("fit predict-esr {d}/fit_misspelled.json", "fit_misspelled.json: key phim_err is missing"),
    ("fit predict-esr {d}/fit_old_version.json", "key schema_version = 0 is not allowed: must be 1"),
    ("fit predict-esr {d}/fit_good.json --phi0 1.5", "--phi0 = 1.5"),
    ("fit predict-esr {d}/fit_good.json --phi0 nan", "--phi0"),
    ("fit predict-esr {d}/fit_good.json --hours 0", "--hours = 0.0"),
    ("fit predict-esr {d}/fit_good.json --hours inf", "--hours"),
    ("fit predict-esr {d}/fit_good.json --t0 -5", "--t0 = -5.0"),
    ("fit predict-esr {d}/fit_good.json --gravity-amplification 0", "--gravity-amplification"),
    ("fit predict-esr {d}/fit_good.json --phi0 abc", "argument --phi0"),
    ("fit predict-esr {d}/fit_good.json --reference {d}/nope.json", "nope.json: --reference recording fits does not"),
    ("fit predict-esr {d}/fit_good.json --reference {d}/ref_mapping.json", "must be of type array"),
    ("fit predict-esr {d}/fit_good.json --reference {d}/ref_no_gamma.json", "key [0].gamma is missing"),
    # --- analyze percolation ---------------------------------------------------------------------------------
    ("analyze percolation {d}/nope.data {traj}", "nope.data: topology does not exist"),
    ("analyze percolation {top} {d}/nope.dcd", "nope.dcd: trajectory does not exist"),
    ("analyze percolation {top} {d}/empty.txt", "empty.txt: trajectory is empty"),
    ("analyze percolation {top} {d}/a_dir", "trajectory is a directory"),
    ("analyze percolation {d}/empty.txt {traj}", "empty.txt: topology is empty"),
    ("analyze percolation {top} {traj_cut}", "traj_cut.dcd: is truncated"),
    ("analyze percolation {top} {traj_cut_frame}", "is truncated: holds 4 frames, its header declares 5"),
    ("analyze percolation {top} {d}/random.bin", "random.bin: is not a DCD file"),
    ("analyze percolation {top} {traj_other}", "not a readable DCD of the topology's"),
    ("analyze percolation {top_bad} {traj}", "is not a readable LAMMPS data file"),
    ("analyze percolation {top} {traj} --step 0", "--step = 0"),
    ("analyze percolation {top} {traj} --step -2", "--step = -2"),
    ("analyze percolation {top} {traj} --start -1", "--start = -1"),
    ("analyze percolation {top} {traj} --start 3 --stop 2", "--stop = 2"),
    ("analyze percolation {top} {traj} --start 50", "--start = 50"),
    ("analyze percolation {top} {traj} --step 1.5", "argument --step"),
    ("analyze percolation {top} {traj} --axes ''", "--axes = ''"),
    ("analyze percolation {top} {traj} --axes xq", "--axes = 'xq'"),
    ("analyze percolation {top} {traj} --axes xx", "--axes = 'xx'"),
    ("analyze percolation {top} {traj} --cutoff 0", "--cutoff = 0.0"),
    ("analyze percolation {top} {traj} --cutoff nan", "--cutoff"),
    ("analyze percolation {top} {traj} --cutoff -inf", "--cutoff"),
    ("analyze percolation {top} {traj} --spec {d}/nope.yaml", "nope.yaml: --spec does not exist"),
    ("analyze percolation {top} {traj} --spec {d}/cfg_good.yaml", "key attraction.cutoff_um is missing"),
    ("analyze percolation {top} {traj} --spec {d}/cfg_list.yaml", "must hold a mapping"),
    ("analyze percolation {top} {traj} --spec {d}/cfg_bad_yaml.yaml", "is not valid YAML"),
    ("analyze percolation {top} {traj} --per-frame {d}/no/dir/f.csv", "non-existent directory"),
    # --- analyze permeability --------------------------------------------------------------------------------
    ("analyze permeability {d}/nope.dat {d}/meta_good.json", "nope.dat: time series does not exist"),
    ("analyze permeability {d}/empty.txt {d}/meta_good.json", "time series is empty"),
    ("analyze permeability {d}/random.bin {d}/meta_good.json", "not a text file"),
    ("analyze permeability {d}/series_no_header.dat {d}/meta_good.json", "header is missing"),
    ("analyze permeability {d}/series_short_row.dat {d}/meta_good.json", "number of columns changed"),
    ("analyze permeability {d}/series_nonnum.dat {d}/meta_good.json", "could not convert string 'abc'"),
    ("analyze permeability {d}/series_nan.dat {d}/meta_good.json", "column v_vrel_z data row 51 = nan"),
    ("analyze permeability {d}/series_inf.dat {d}/meta_good.json", "column v_vrel_z data row 51 = inf"),
    ("analyze permeability {d}/series_step0.dat {d}/meta_good.json", "column TimeStep data row 2"),
    ("analyze permeability {d}/series_backwards.dat {d}/meta_good.json", "column TimeStep data row 51"),
    ("analyze permeability {d}/series_no_vrel.dat {d}/meta_good.json", "column 'v_vrel_z'"),
    ("analyze permeability {d}/series_cols_mismatch.dat {d}/meta_good.json", "header names 4 columns"),
    ("analyze permeability {d}/series_few.dat {d}/meta_good.json", "production samples"),
    ("analyze permeability {d}/series_fbody_zero.dat {d}/meta_good.json", "body force density"),
    ("analyze permeability {d}/series_good.dat {d}/nope.json", "nope.json: run metadata does not exist"),
    ("analyze permeability {d}/series_good.dat {d}/meta_truncated.json", "not valid JSON"),
    ("analyze permeability {d}/series_good.dat {d}/meta_list.json", "must hold a mapping"),
    ("analyze permeability {d}/series_good.dat {d}/meta_no_phi.json", "key phi is missing"),
    ("analyze permeability {d}/series_good.dat {d}/meta_phi_str.json", "key phi = '0.3'"),
    ("analyze permeability {d}/series_good.dat {d}/meta_phi_big.json", "key phi = 1.5"),
    ("analyze permeability {d}/series_good.dat {d}/meta_dt_zero.json", "key dt_us = 0"),
    ("analyze permeability {d}/series_good.dat {d}/meta_wall_inf.json", "key wall_s = inf"),
    ("analyze permeability {d}/series_good.dat {d}/meta_good.json --n-blocks 0", "--n-blocks = 0"),
    ("analyze permeability {d}/series_good.dat {d}/meta_good.json --n-blocks 1", "--n-blocks = 1"),
    ("analyze permeability {d}/series_good.dat {d}/meta_good.json --n-blocks 100000", "n_blocks = 100000"),
    ("analyze permeability {d}/series_good.dat {d}/meta_good.json --n-blocks x", "argument --n-blocks"),
    ("analyze permeability {d}/series_good.dat {d}/meta_good.json --out {d}/no/dir/r.json", "No such file"),
    # --- analyze permeability-table / convergence ------------------------------------------------------------
    ("analyze permeability-table {d}/nope.json --out {d}/t.csv", "nope.json: permeability record does not exist"),
    ("analyze permeability-table {d}/empty.txt --out {d}/t.csv", "is empty"),
    ("analyze permeability-table {d}/res_no_k.json --out {d}/t.csv", "key k_um2 is missing"),
    ("analyze permeability-table {d}/res_phi_str.json --out {d}/t.csv", "key phi = '0.3'"),
    ("analyze convergence", "inputs"),
    ("analyze convergence --p {d}/frames_good.csv", "--frame-dt-us/--wall-s"),
    ("analyze convergence --p {d}/frames_good.csv --frame-dt-us 0 --wall-s 10", "--frame-dt-us = 0.0"),
    ("analyze convergence --p {d}/frames_good.csv --frame-dt-us 1 --wall-s -1", "--wall-s = -1.0"),
    ("analyze convergence --p {d}/frames_no_col.csv --frame-dt-us 1 --wall-s 10", "column percolating"),
    ("analyze convergence --p {d}/frames_two.csv --frame-dt-us 1 --wall-s 10", "column 'percolating' line 2"),
    ("analyze convergence --p {d}/frames_text.csv --frame-dt-us 1 --wall-s 10", "column percolating line 3"),
    ("analyze convergence --p {d}/nope.csv --frame-dt-us 1 --wall-s 10", "nope.csv: --p per-frame CSV"),
    ("analyze convergence --k {d}/series_nan.dat {d}/meta_good.json", "column v_vrel_z data row 51"),
    ("analyze convergence --k {d}/series_good.dat {d}/meta_phi_str.json", "key phi = '0.3'"),
    # --- collapse curve / fit / synth ------------------------------------------------------------------------
    ("collapse curve {curve} --t -100 600", "t = '-100'"),
    ("collapse curve {curve} --t 0 nan", "t = 'nan'"),
    ("collapse curve {curve} --t 0 inf", "t = 'inf'"),
    ("collapse curve {curve} --t 0 abc", "t = 'abc'"),
    ("collapse curve --phi0 0.9 --phim 0.86 --gamma 0.42 --t0 600 --t 0", "phi0 = '0.9'"),
    ("collapse curve --phi0 0.45 --phim 1.2 --gamma 0.42 --t0 600 --t 0", "phim = '1.2'"),
    ("collapse curve --phi0 0.45 --phim 0.86 --gamma 0 --t0 600 --t 0", "gamma = '0'"),
    ("collapse curve --phi0 0.45 --phim 0.86 --gamma abc --t0 600 --t 0", "gamma = 'abc'"),
    ("collapse curve --phi0 0.45 --phim 0.86 --gamma 0.42 --t0 -1 --t 0", "t0 = '-1'"),
    ("collapse curve {curve} --h0 0 --t 0", "h0 = '0'"),
    ("collapse curve {curve} --viscosity-Pa-s -1 --t 0", "viscosity = -1.0"),
    ("collapse curve {curve} --r-rbc nan --t 0", "r_rbc = 'nan'"),
    ("collapse fit {d}/rec_increasing.csv --phi0 0.45 {fitopts}", "heights must fall with time"),
    ("collapse fit {d}/rec_flat.csv --phi0 0.45 {fitopts}", "all heights are equal"),
    ("collapse fit {d}/nope.csv --phi0 0.45 {fitopts}", "nope.csv: ESR recording does not exist"),
    ("collapse fit {d}/a_dir --phi0 0.45 {fitopts}", "ESR recording is a directory"),
    ("collapse fit {d}/empty.txt --phi0 0.45 {fitopts}", "ESR recording is empty"),
    ("collapse fit {d}/random.bin --phi0 0.45 {fitopts}", "not a text file"),
    ("collapse fit {d}/rec_nonnum.csv --phi0 0.45 {fitopts}", "column h_m line 3 = 'abc'"),
    ("collapse fit {d}/rec_inf.csv --phi0 0.45 {fitopts}", "column t_s line 3"),
    ("collapse fit {d}/rec_no_time.csv --phi0 0.45 {fitopts}", "time column"),
    ("collapse fit {d}/rec_two_heights.csv --phi0 0.45 {fitopts}", "height column"),
    ("collapse fit {d}/rec_negative_t.csv --phi0 0.45 {fitopts}", "t = -600.0"),
    ("collapse fit {d}/rec_short.csv --phi0 0.45 {fitopts}", "number of points"),
    ("collapse fit {d}/rec_phi0_col.csv --phi0 0.45 {fitopts}", "phi0 = 0.45 is not allowed: give phi0 either"),
    ("collapse fit {d}/rec_h_too_big.csv --phi0 0.45 {fitopts}", "h = 0.5"),
    ("collapse fit {rec} --phi0 abc {fitopts}", "phi0 = 'abc'"),
    ("collapse fit {rec} --phi0 1.2 {fitopts}", "phi0"),
    ("collapse fit {rec} --phi0 0.45 --h0 -1 {fitopts}", "h0"),
    ("collapse fit {rec} --phi0 0.45 --bootstrap 1e9 {fitopts}", "bootstrap = '1e9'"),
    ("collapse fit {rec} --phi0 0.45 --bootstrap 1.5 {fitopts}", "bootstrap = '1.5'"),
    ("collapse fit {rec} --phi0 0.45 --seed -1 {fitopts}", "seed = '-1'"),
    ("collapse fit {rec} --phi0 0.45 --json --no-plot --out-dir {d}/mesh_file.off", "mesh_file.off"),
    ("collapse synth {d}/s.csv --noise-mm -1", "noise_mm = '-1'"),
    ("collapse synth {d}/s.csv --dt 0", "t_start, t_end, dt"),
    ("collapse synth {d}/s.csv --t-start 100 --t-end 50", "t_start, t_end, dt"),
    ("collapse synth {d}/s.csv --outliers -1", "outliers = '-1'"),
    ("collapse synth {d}/s.csv --phi0 0.95", "phi0 = '0.95'"),
    ("collapse synth {d}/ck_good.csv", "out = '{d}/ck_good.csv' is not allowed: already exists"),
    # --- mesh ----------------------------------------------------------------------------------------------
    ("mesh --nv 200 --out {d}/mesh_file.off", "--out = '{d}/mesh_file.off' is not allowed: is an existing file"),
    ("mesh --nv 200 --out {d}/mesh_done", "already holds mesh.off"),
    ("mesh --nv 5 --out {d}/mesh_new", "nv = 5"),
    ("mesh --nv 100000 --out {d}/mesh_new", "nv = 100000"),
    ("mesh --nv abc --out {d}/mesh_new", "argument --nv"),
    # --- scene spec ------------------------------------------------------------------------------------------
    ("scene spec {d}/nope.yaml {spec_opts}", "nope.yaml: config file does not exist"),
    ("scene spec {d}/a_dir {spec_opts}", "config file is a directory"),
    ("scene spec {d}/empty.txt {spec_opts}", "config file is empty"),
    ("scene spec {d}/cfg_list.yaml {spec_opts}", "must hold a mapping (key: value) at the top level, not a list"),
    ("scene spec {d}/cfg_comments.yaml {spec_opts}", "holds no document"),
    ("scene spec {d}/cfg_bad_yaml.yaml {spec_opts}", "is not valid YAML at line 2"),
    ("scene spec {d}/random.bin {spec_opts}", "not a text file"),
    ("scene spec {d}/cfg_box_scalar.yaml {spec_opts}", "box = 12 is not allowed: must be a mapping"),
    ("scene spec {d}/cfg_scene_scalar.yaml {spec_opts}", "key scene = 12"),
    ("scene spec {d}/cfg_L_str.yaml {spec_opts}", "box.L_um = '20'"),
    ("scene spec {d}/cfg_unknown.yaml {spec_opts}", "scene spec key = 'boxx'"),
    ("scene spec {d}/cfg_by_kind_scalar.yaml --kind sedimentation --phi 0.2 --epsilon-kBT 1 --seed 1 --out "
     "{d}/o.yaml", "by_kind.sedimentation.fluid = 'none'"),
    ("scene spec {d}/cfg_bad_preset.yaml {spec_opts}", "config key preset = 'huge'"),
    ("scene spec {d}/cfg_good.yaml --kind equilibrium --phi 0.9 --epsilon-kBT 1 --seed 1 --out {d}/o.yaml",
     "box.phi = 0.9"),
    ("scene spec {d}/cfg_good.yaml --kind equilibrium --phi nan --epsilon-kBT 1 --seed 1 --out {d}/o.yaml",
     "box.phi = nan"),
    ("scene spec {d}/cfg_good.yaml --kind equilibrium --phi 0.2 --epsilon-kBT -1 --seed 1 --out {d}/o.yaml",
     "attraction.epsilon_kBT = -1.0"),
    ("scene spec {d}/cfg_good.yaml --kind equilibrium --phi 0.2 --epsilon-kBT 1 --seed 0 --out {d}/o.yaml",
     "seed = 0"),
    ("scene spec {d}/cfg_good.yaml --kind flowing --phi 0.2 --epsilon-kBT 1 --seed 1 --out {d}/o.yaml",
     "argument --kind"),
    ("scene spec {d}/cfg_good.yaml --kind equilibrium --phi 0.2 --epsilon-kBT 1 --seed 1 --out {d}/no/x/o.yaml "
     "--json", None),  # a folder that does not exist yet is created: not an error (see test below)
    # --- scene render --------------------------------------------------------------------------------------
    ("scene render {d}/spec_phi_str.yaml --out {d}/r", "box.phi = '0.15' is not allowed: must be a number"),
    ("scene render {d}/nope.yaml --out {d}/r", "nope.yaml: scene spec does not exist"),
    ("scene render {d}/spec_list.yaml --out {d}/r", "must hold a mapping"),
    ("scene render {d}/spec_box_scalar.yaml --out {d}/r", "box = 12"),
    ("scene render {d}/spec_steps_float.yaml --out {d}/r", "run.n_steps = 1.5"),
    ("scene render {d}/spec_steps_bool.yaml --out {d}/r", "run.n_steps = True"),
    ("scene render {d}/spec_temp_str.yaml --out {d}/r", "temperature_K = '310'"),
    ("scene render {d}/spec_L_nan.yaml --out {d}/r", "key box.L_um = nan"),
    ("scene render {d}/spec_kind.yaml --out {d}/r", "kind = 'flowing'"),
    ("scene render {d}/spec_unknown.yaml --out {d}/r", "box key = 'L'"),
    ("scene render {d}/empty.txt --out {d}/r", "scene spec is empty"),
    # --- scene run -------------------------------------------------------------------------------------------
    ("scene run {d}/scene_no_json --np 100000", "--np = 100000 is not allowed: must be <= "),
    ("scene run {d}/scene_no_json --np " + BIG, "pass --oversubscribe"),
    ("scene run {d}/scene_no_json --np 0", "--np = 0"),
    ("scene run {d}/scene_no_json --np -3", "--np = -3"),
    ("scene run {d}/scene_no_json --np two", "argument --np"),
    ("scene run {d}/scene_no_json --timeout-s nan", "--timeout-s = nan"),
    ("scene run {d}/scene_no_json --timeout-s=-5", "--timeout-s = -5.0"),
    ("scene run {d}/scene_no_json --timeout-s 0", "--timeout-s = 0.0"),
    ("scene run {d}/scene_no_json --timeout-s inf", "--timeout-s = inf"),
    ("scene run {d}/nope", "scene directory = '{d}/nope'"),
    ("scene run {d}/empty.txt", "scene directory"),
    ("scene run {d}/scene_no_json", "must hold scene.json"),
    ("scene run {d}/scene_trunc", "scene.json: is not valid JSON"),
    ("scene run {d}/scene_no_spec", "key spec is missing"),
    ("scene run {d}/scene_steps_str", "key derived.n_steps = '10'"),
    ("scene run {d}/scene_bad_spec", "scene.json: key spec.kind = 'flowing' is not allowed"),
    ("scene run {d}/scene_no_json --launcher ssh", "argument --launcher"),
    # --- scene check -----------------------------------------------------------------------------------------
    ("scene check {d}/nope", "scene directory = '{d}/nope'"),
    ("scene check {d}/health_empty", "health.json: health record is empty"),
    ("scene check {d}/health_trunc", "health.json: is not valid JSON"),
    ("scene check {d}/health_list", "must hold a mapping"),
    ("scene check {d}/health_no_healthy", "key healthy is missing"),
    ("scene check {d}/health_bad_status", "key status = 'great'"),
    ("scene check {d}/health_healthy_str", "key healthy = 'yes'"),
    # --- config check and helpers ---------------------------------------------------------------------------
    ("config check {d}/a_dir", "config file is a directory"),
    ("config check {d}/cfg_list.yaml", "must hold a mapping"),
    ("config check {d}/cfg_bad_yaml.yaml", "is not valid YAML"),
    ("config check {d}/nope.yaml", "nope.yaml: config file does not exist"),
    ("config check --preset huge", "config key preset = 'huge'"),
    ("collapse master-curve --collapse {{}} --phi-min 0.5 --phi-max 0.2 --out {d}/m.csv", "--phi-max = 0.2"),
    ("collapse master-curve --collapse {{}} --phi-min 0.1 --phi-max 0.5 --n 1 --out {d}/m.csv", "--n = 1"),
    ("collapse master-curve --collapse {{ --phi-min 0.1 --phi-max 0.5 --out {d}/m.csv", "--collapse"),
    ("fit ck-input {d}/ck_nonnum.csv --epsilon-kBT 2.5 --out {d}/c.csv", "column epsilon_kBT"),
    ("fit ck-input {d}/nope.csv --epsilon-kBT 2.5 --out {d}/c.csv", "nope.csv: k(phi) table does not exist"),
    ("config write-yaml '{{' --out {d}/w.yaml", "document"),
    ("collapse master-curve --collapse '{{}}' --phi-min 0.1 --phi-max 0.5 --out {d}/m.csv", "key 'phim' is missing"),
    ("collapse master-curve --collapse [] --phi-min 0.1 --phi-max 0.5 --out {d}/m.csv", "--collapse = '[]'"),
    ("report table percolation {d}/nope.json --csv {d}/x.csv --md {d}/x.md",
     "nope.json: percolation record does not exist"),
    ("report table percolation {d}/empty.txt --csv {d}/x.csv --md {d}/x.md", "empty.txt: percolation record is empty"),
    ("report table percolation {d}/fit_truncated.json --csv {d}/x.csv --md {d}/x.md", "is not valid JSON"),
    ("report table percolation {d}/fit_good.json --csv {d}/x.csv --md {d}/x.md",
     "fit_good.json: key frames is missing"),
    ("report table permeability {d}/fit_list.json --csv {d}/x.csv --md {d}/x.md", "must hold a mapping"),
    ("report table carman_kozeny {d}/meta_good.json --csv {d}/x.csv --md {d}/x.md", "key 'epsilon_kBT'"),
    ("report table esr_fits {d}/meta_good.json --csv {d}/x.csv --md {d}/x.md",
     "meta_good.json: key gamma is missing"),
    ("report figure percolation {d}/nope.csv --out {d}/x.png", "nope.csv: No such file"),
    ("report figure percolation {d}/ck_good.csv --out {d}/x.png", "key 'kind' is missing"),
    ("report figure master_curve {d}/frames_good.csv --out {d}/x.png", "key 'phi' is missing"),
    ("report index --tables {d}/nope.md --figures {d}/x.png --provenance {d}/nope.json --out {d}/R.md",
     "nope.json: provenance record does not exist"),
    ("report provenance --attach {d}/nope.json --out {d}/p.json", "nope.json: --attach file does not exist"),
    ("report provenance --attach {d}/fit_truncated.json --out {d}/p.json", "is not valid YAML"),
    ("report provenance --config-json '{{' --out {d}/p.json", "--config-json"),
    # --- validate / validate sphere-array (checked before any LAMMPS run) ---------------------------------
    ("validate stretch --np 100000", "--np = 100000"),
    ("validate stretch --np 0", "--np = 0"),
    ("validate stretch --forces -1", "force_pN = -1.0"),
    ("validate stretch --forces 1e6", "force_pN"),
    ("validate stretch --contact-diameter 0", "contact_diameter = 0.0"),
    ("validate stretch --shear-modulus nan", "shear_modulus = nan"),
    ("validate stretch --nv 5", "nv = 5"),
    ("validate poiseuille --np 100000", "--np = '100000'"),
    ("validate poiseuille --nz 2", "nz = '2'"),
    ("validate poiseuille --spacing 0", "spacing = '0'"),
    ("validate poiseuille --peak-velocity nan", "peak-velocity = 'nan'"),
    ("validate poiseuille --fluid water", "water"),
    ("validate sphere-array --np 100000", "--np = '100000'"),
    ("validate sphere-array --phi 0.9", "phi = '0.9'"),
    ("validate sphere-array --phi abc", "phi = 'abc'"),
    ("validate sphere-array --resolution 2", "resolution = '2'"),
    ("validate sphere-array --reynolds 0", "reynolds = '0'"),
    ("validate sphere-array --lattice hex", "hex"),
    ("validate sphere-array --lattice random --phi 0.2 --spheres 0", "spheres = '0'"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The FILES table written into a folder, plus good inputs: a tiny membrane scene (DATA + DCD) and variants."""
    from rbcsed.core import constants
    from rbcsed.models import esr_fit
    from rbcsed.pipeline.analysis.universe import write_scene

    d = tmp_path_factory.mktemp("bad_inputs")
    for name, content in FILES.items():
        path = d / name
        if name.endswith("/"):
            path.mkdir(parents=True, exist_ok=True)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    rng = np.random.default_rng(0)
    ids = np.repeat([1, 2, 3], 10)
    centres = np.array([[2.0, 2.0, 2.0], [5.0, 5.0, 5.0], [8.0, 8.0, 8.0]])  # three compact cells in a 10 um box
    frames = centres[ids - 1][None] + rng.uniform(-1.0, 1.0, (5, 30, 3))
    write_scene(d / "top.data", d / "traj.dcd", frames, ids, (10.0, 10.0, 10.0))
    write_scene(d / "other.data", d / "traj_other.dcd", rng.uniform(0, 10, (3, 12, 3)), np.repeat([1, 2], 6),
                (10.0, 10.0, 10.0))
    raw = (d / "traj.dcd").read_bytes()
    (d / "traj_cut.dcd").write_bytes(raw[:-100])  # cut inside the last frame
    frame = (len(raw) - 356) // 5
    (d / "traj_cut_frame.dcd").write_bytes(raw[:-frame])  # cut at a frame boundary: the header still says 5
    (d / "top_bad.data").write_text("LAMMPS data file\n\n30 atoms\n\nAtoms\n\n1 1 1 x y z\n")
    t, h = esr_fit.synthetic_recording(
        phi0=0.45, phim=constants.PAPER_PHIM, gamma=constants.PAPER_GAMMA, t0_s=constants.SYNTHETIC_T0_S,
        h0_m=constants.PAPER_H0_M, drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
        viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S, g_m_per_s2=constants.PAPER_G_M_PER_S2,
        r_rbc_m=constants.PAPER_R_RBC_M, noise_m=1e-4, t_start_s=constants.SYNTHETIC_T_START_S,
        t_end_s=constants.SYNTHETIC_T_END_S, dt_s=600.0, outlier_m=constants.SYNTHETIC_OUTLIER_M)
    (d / "rec.csv").write_text("t_s,h_m\n" + "".join(f"{a},{b}\n" for a, b in zip(t, h)))
    return {
        "d": str(d), "top": str(d / "top.data"), "traj": str(d / "traj.dcd"), "traj_cut": str(d / "traj_cut.dcd"),
        "traj_cut_frame": str(d / "traj_cut_frame.dcd"), "traj_other": str(d / "traj_other.dcd"),
        "top_bad": str(d / "top_bad.data"), "rec": str(d / "rec.csv"),
        "curve": "--phi0 0.45 --phim 0.86 --gamma 0.42 --t0 600",
        "fitopts": f"--json --no-plot --out-dir {d}/fit_out",
        "spec_opts": f"--kind equilibrium --phi 0.2 --epsilon-kBT 1 --seed 1 --out {d}/o.yaml",
    }


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command, needle", [c for c in CASES if c[1] is not None], ids=lambda v: str(v)[:70])
def test_bad_input_is_refused_with_one_line(files, capsys, command, needle):
    argv = shlex.split(command.format(**files))
    code, out, err = run_cli(argv, capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, out, err)
    assert len(lines) == 1, err  # one line: no traceback, no usage block
    assert "Traceback" not in err
    assert needle.format(**files) in lines[0], lines[0]
    assert out == "", out  # nothing printed as if it were a result (no number from a degenerate fit)


def test_the_table_is_large_and_covers_every_command():
    commands = {" ".join(c.split()[:2]) for c, _ in CASES}
    for cmd in ("fit carman-kozeny", "fit predict-esr", "analyze percolation", "analyze permeability",
                "analyze permeability-table", "analyze convergence", "collapse curve", "collapse fit",
                "collapse synth", "scene spec", "scene render", "scene run", "scene check", "config check",
                "validate stretch", "validate poiseuille", "validate sphere-array"):
        assert cmd in commands, cmd
    assert "mesh --nv" in commands
    assert len(CASES) >= 200


def test_good_inputs_of_the_table_are_accepted(files, capsys):
    """The good files the bad cases are variants of pass, so each refusal is about the one thing changed."""
    f = files
    assert run_cli(["fit", "carman-kozeny", f"{f['d']}/ck_good.csv", "--json"], capsys)[0] == 0
    assert run_cli(["fit", "predict-esr", f"{f['d']}/fit_good.json", "--json"], capsys)[0] == 0
    assert run_cli(["analyze", "percolation", f["top"], f["traj"], "--json"], capsys)[0] == 0
    assert run_cli(["analyze", "permeability", f"{f['d']}/series_good.dat", f"{f['d']}/meta_good.json", "--json"],
                   capsys)[0] == 0
    assert run_cli(["analyze", "convergence", "--p", f"{f['d']}/frames_good.csv", "--frame-dt-us", "1", "--wall-s",
                    "10", "--json"], capsys)[0] == 0
    assert run_cli(shlex.split(f"collapse fit {f['rec']} --phi0 0.45 {f['fitopts']}"), capsys)[0] == 0
    assert run_cli(shlex.split(f"scene spec {f['d']}/cfg_good.yaml {f['spec_opts']}"), capsys)[0] == 0
    code, out, err = run_cli(shlex.split(f"scene spec {f['d']}/cfg_good.yaml --kind equilibrium --phi 0.2 "
                                         f"--epsilon-kBT 1 --seed 1 --out {f['d']}/no/x/o.yaml --json"), capsys)
    assert code == 0 and json.loads(out)["box"]["L_um"] == 13.0
    h = Path(f["d"]) / "health_ok"
    h.mkdir(exist_ok=True)
    (h / "health.json").write_text(json.dumps({**HEALTH_OK, "energy_drift_rel": None}))
    assert run_cli(["scene", "check", str(h)], capsys)[0] == 0  # a measurement not determined (null) is allowed


def test_mesh_out_refusal_keeps_the_existing_files(files, capsys):
    done = Path(files["d"]) / "mesh_done" / "mesh.off"
    before = done.read_text()
    assert run_cli(["mesh", "--nv", "200", "--out", str(done.parent)], capsys)[0] == 2
    assert done.read_text() == before and not (done.parent / "quality.json").exists()


def test_oversubscribe_lifts_the_core_limit(files, capsys):
    # past the rank check, the run stops at the next problem (the folder has no scene.json): exit 2, naming it
    code, _, err = run_cli(["scene", "run", f"{files['d']}/scene_no_json", "--np", BIG, "--oversubscribe"], capsys)
    assert code == 2 and "scene.json" in err and "--np" not in err


# --- the workflow: config errors as one line, exit 2, no Snakemake traceback header ------------------------------
REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")

WORKFLOW_CASES = [
    (["sweep={phi: [0.15, 0.8]}"], "config key sweep.phi[1] = 0.8 is not allowed: must be >= 0.05 and <= 0.55"),
    (["scene={box: 12}"], "config key scene.box (scene kind=equilibrium"),
    (["esr_recordings=[{name: up, path: rec_increasing.csv, phi0: 0.45}]"],
     "config key esr_recordings[0].path = 'rec_increasing.csv' is not allowed: must be a recording that `rbcsed "
     "collapse fit` accepts: h = "),
]


@pytest.mark.parametrize("config, needle", WORKFLOW_CASES, ids=lambda v: str(v)[:50])
def test_workflow_config_error_is_one_line(files, config, needle):
    cmd = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--directory", files["d"], "--configfile",
           str(REPO / "config" / "config.yaml"), "--workflow-profile", "none", "-n", "--cores", "1", "--config",
           *config]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=dict(os.environ))
    lines = [ln for ln in (out.stdout + out.stderr).splitlines() if ln.strip()]
    assert out.returncode == 2, out.stdout + out.stderr
    assert len(lines) == 1 and lines[0].startswith("rbcsed: config error: "), lines
    assert needle in lines[0], lines[0]
