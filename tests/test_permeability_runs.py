"""Permeability of simple cubic and random sphere arrays (coarse, default suite), the linear-regime check and the
run-length rule, with LAMMPS runs.

References: Zick & Homsy (1982) Table 2 (SC arrays) and the van der Hoef et al. (2005) fit (random arrays), via
rbcsed.validation.stokes_flow. The full-resolution figures are benchmarks (benchmarks/permeability_resolution.py:
bar 5 % at the finest resolution; benchmarks/permeability_random.py: bar 10 %). At the coarse resolution used here
(16 spacings per box, sphere radius 4.9 spacings) benchmarks/permeability_resolution.py measured +1.1 % at
phi = 0.125; the stated tolerance is 5 %.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from rbcsed.core.constants import FLUID_SPACING_UM, SPHERE_ARRAY_REYNOLDS
from rbcsed.validation import sphere_arrays as pm


def test_sc_array_coarse_within_5_percent_of_zick_homsy_via_cli():
    out = subprocess.run([sys.executable, "-m", "rbcsed.cli", "validate", "sphere-array", "--lattice", "sc",
                          "--phi", "0.125", "--resolution", "16", "--json"], capture_output=True, text=True, check=True)
    d = json.loads(out.stdout)
    assert {"k_over_a2", "k_over_a2_err", "reynolds", "wall_s"} <= set(d)
    assert abs(d["k_over_a2"] / d["k_over_a2_reference"] - 1) < 0.05, d
    assert d["k_over_a2_err"] < 0.01 * d["k_over_a2"]  # deterministic fluid: tiny statistical error
    assert d["reynolds"] < 0.1 and d["mach"] <= 0.1
    assert abs(d["drift_rel"]) < 0.01  # steady state reached
    # the run-length rule (rbcsed.validation.sphere_arrays.run_length_us) relaxed it before the sampling window began
    assert d["settle_time_us"] < d["run_us"] - d["relaxation_time_us"], d


def test_linear_regime_half_force_coarse():
    arr = pm.sc_array(0.125, 12, spacing_um=FLUID_SPACING_UM)
    full = pm.measure(arr, reynolds=SPHERE_ARRAY_REYNOLDS)
    half = pm.measure(arr, reynolds=SPHERE_ARRAY_REYNOLDS, acceleration_scale=0.5)
    assert half.reynolds == pytest.approx(full.reynolds / 2, rel=0.01)
    assert pm.linear_regime(full, half)
    assert half.k_over_a2 == pytest.approx(full.k_over_a2, rel=0.005)


def test_sc_array_same_k_along_every_axis():
    # cubic symmetry: the permuted geometry (rbcsed.validation.sphere_arrays.along_axis) must give the same k along
    # x, y, z; a wrong permutation (e.g. of sites without the solid mask) would break the sphere and change k by far
    # more
    arr = pm.sc_array(0.216, 12, spacing_um=FLUID_SPACING_UM)
    ks = [pm.measure(arr, reynolds=SPHERE_ARRAY_REYNOLDS, flow_axis=ax).k_over_a2 for ax in pm.FLOW_AXES]
    assert max(ks) / min(ks) - 1 < 1e-3, ks


def test_random_arrays_coarse_within_25_percent_of_van_der_hoef():
    # coarse version of the random arrays: 3 equilibrium hard-sphere packings of 8 spheres at phi 0.3 in 24 spacings
    # (radius 5.0 spacings), drag-averaged as van der Hoef et al. average the drag (k_drag = 1 / <1/k>). Measured:
    # packings +22.6, +15.3, +8.2 %, drag average +15 % (coarse: radius 5 spacings; 16 spheres at radius 6.9 give
    # +2.4 +- 3.0 %, benchmarks/permeability_random.py, docs/fluid.md). So this only catches gross errors: a wrong
    # Darcy convention (1/(1 - phi) = +43 %) or a slipping wall (factor 1: k ~ 2x) fails it.
    ratios = []
    for seed in (1, 2, 3):
        r = pm.measure(pm.random_array(0.3, 24, n_spheres=8, seed=seed, spacing_um=FLUID_SPACING_UM),
                       reynolds=SPHERE_ARRAY_REYNOLDS)
        assert abs(r.drift_rel) < 0.01
        ratios.append(r.k_over_a2 / r.k_over_a2_reference)
    drag_mean = 1.0 / np.mean(1.0 / np.array(ratios))
    assert abs(drag_mean - 1) < 0.25, ratios


@pytest.mark.slow
def test_random_arrays_dense_within_10_percent_of_van_der_hoef():
    # the random arrays at their densest fraction, phi 0.5 (narrow gaps): 6 equilibrium hard-sphere packings of 16
    # spheres in 52 spacings, sphere radius 10.2 spacings, as benchmarks/permeability_random.py --resolution 52
    # --spheres 16 --seeds 6 --phis 0.5 (docs/fluid.md): +5.0, +36.4 (a straight open channel), +3.7, +7.1, +0.8,
    # +5.5 %, drag average +8.6 +- 4.5 %. The fluid is deterministic and the packings seeded, so this reproduces those
    # runs. ~11 min on one core.
    ratios = []
    for seed in range(1, 7):
        r = pm.measure(pm.random_array(0.5, 52, n_spheres=16, seed=seed, spacing_um=FLUID_SPACING_UM),
                       reynolds=SPHERE_ARRAY_REYNOLDS)
        assert abs(r.drift_rel) < 0.005
        ratios.append(r.k_over_a2 / r.k_over_a2_reference)
    drag_mean = 1.0 / np.mean(1.0 / np.array(ratios))
    assert abs(drag_mean - 1) < 0.10, ratios
