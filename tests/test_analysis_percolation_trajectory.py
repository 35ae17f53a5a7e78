"""The Percolation analysis class over constructed trajectories (DATA topology + DCD written with MDAnalysis).

Known answers: frames alternate between a configuration that percolates in x and y (a cross of chains closed
through the periodic boundaries) and one that does not (the same cross with a gap in the y chain), so p, the
number of frames and the largest-cluster fraction are known exactly; the Wilson interval is checked against its
textbook value (Wilson 1927) for independent frames and must widen when frames are correlated.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from rbcsed.core.stats import binomial_interval
from rbcsed.pipeline.analysis.percolation import Percolation, percolation_summary
from rbcsed.pipeline.analysis.universe import open_scene, write_scene

L = 10.0
CUTOFF = 1.1


def cross(gap: bool):
    """20 two-vertex cells: 10 along x at y = 0.5 and 10 along y at x = 5.5 (overlapping at (5.5, 0.5)); cells are
    pairs of points 0.3 apart. With ``gap`` three cells of the y chain (y = 5-8) are moved 2 away in z: the y chain
    no longer closes, and the largest cluster is the other 16 cells."""
    pts, ids = [], []
    for k in range(10):
        pts += [[k + 0.35, 0.5, 5], [k + 0.65, 0.5, 5]]
        ids += [k, k]
    for k in range(1, 10):
        z = 7.0 if gap and k in (5, 6, 7) else 5.0
        pts += [[5.5, k + 0.35, z], [5.5, k + 0.65, z]]
        ids += [10 + k, 10 + k]
    return np.array(pts), np.array(ids) + 1  # molecule IDs start at 1, as in LAMMPS


def scene(tmp_path, pattern):
    frames = [cross(gap=not perc)[0] for perc in pattern]
    ids = cross(False)[1]
    data, dcd = tmp_path / "membranes.data", tmp_path / "membranes.dcd"
    write_scene(data, dcd, np.array(frames), ids, (L, L, L))
    return data, dcd


def test_constructed_frames_give_known_p(tmp_path):
    pattern = [True, False, True, True, False, True, False, True]  # 5 of 8 percolate
    data, dcd = scene(tmp_path, pattern)
    u = open_scene(data, dcd)
    assert len(u.trajectory) == 8 and len(np.unique(u.atoms.resids)) == 19
    perc = Percolation(u, cutoff_um=CUTOFF).run()
    res = perc.results
    np.testing.assert_array_equal(res.percolating, pattern)
    assert res.wraps[:, 0].all()  # the x chain always wraps
    np.testing.assert_array_equal(res.wraps[:, 1], pattern)
    assert res.p_percolating == pytest.approx(5 / 8)
    assert res.frames == 8 and res.n_disagree == 0
    np.testing.assert_allclose(res.largest_cluster_fraction, np.where(pattern, 1.0, 16 / 19))
    # alternating frames are anti-correlated: tau_int = 0.5, all 8 frames count
    assert res.n_independent == pytest.approx(8.0)
    assert (res.ci_low, res.ci_high) == pytest.approx(binomial_interval(5, 8))


def test_parallel_backend_gives_the_same_answer(tmp_path):
    pattern = [True, False, True, True, False, True, False, True]
    u = open_scene(*scene(tmp_path, pattern))
    serial = Percolation(u, cutoff_um=CUTOFF).run().results
    parallel = Percolation(u, cutoff_um=CUTOFF).run(backend="multiprocessing", n_workers=2).results
    np.testing.assert_array_equal(parallel.percolating, serial.percolating)
    assert (parallel.p_percolating, parallel.ci_low) == (serial.p_percolating, serial.ci_low)


def test_start_stop_step(tmp_path):
    pattern = [True, False] * 4
    data, dcd = scene(tmp_path, pattern)
    res = Percolation(open_scene(data, dcd), cutoff_um=CUTOFF).run(start=0, stop=8, step=2).results
    assert res.frames == 4 and res.p_percolating == 1.0


def test_correlated_frames_widen_the_interval():
    # 200 frames in runs of 20 identical values: far fewer than 200 independent frames
    ind = np.repeat(np.arange(10) % 2 == 0, 20)
    s = percolation_summary(ind)
    assert s["p_percolating"] == pytest.approx(0.5)
    assert s["n_independent"] < 50  # Sokal window: tau_int ~ 3 or more frames for runs of 20
    lo, hi = binomial_interval(100, 200)
    assert s["ci_high"] - s["ci_low"] > 2 * (hi - lo)


def test_cli_percolation_json(tmp_path, capsys):
    from rbcsed.cli import main

    pattern = [True, True, False, True]
    data, dcd = scene(tmp_path, pattern)
    per_frame = tmp_path / "frames.csv"
    code = main(["analyze", "percolation", str(data), str(dcd), "--cutoff", str(CUTOFF), "--per-frame",
                 str(per_frame), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    doc = json.loads(out.out)  # exactly one JSON document on stdout
    assert {"frames", "p_percolating", "ci_low", "ci_high", "largest_cluster_fraction_mean"} <= set(doc)
    assert doc["frames"] == 4 and doc["p_percolating"] == pytest.approx(0.75)
    assert doc["largest_cluster_fraction_mean"] == pytest.approx((3 + 16 / 19) / 4)
    assert per_frame.read_text().splitlines()[0].startswith("frame,percolating")
    code = main(["analyze", "percolation", str(data), str(dcd), "--cutoff", "-1", "--json"])
    err = capsys.readouterr().err
    assert code == 2 and "cutoff" in err and "Traceback" not in err


def test_cli_is_installed_and_prints_one_json_line(tmp_path):
    data, dcd = scene(tmp_path, [True, False])
    out = subprocess.run([sys.executable, "-m", "rbcsed.cli", "analyze", "percolation", str(data), str(dcd),
                          "--cutoff", str(CUTOFF), "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert len(out.stdout.strip().splitlines()) == 1 and json.loads(out.stdout)["p_percolating"] == 0.5
