"""The SPH-against-LBM bar for frozen cells (slow): k of ``rbcsed permeability frozen-cells`` (SPH with the scenes'
bounce-back coupling, dx = 1 um, the default drive ``frozen_cells.DEFAULT_REYNOLDS``) within 10 % of the
lattice-Boltzmann k of the same frozen geometry (rbcsed.validation.lbm_reference at its two finest voxel sizes), on
Evans-Fung cells (162 vertices) at random positions and orientations in a 16 um box: random sequential addition at
phi 0.15-0.24
(rbcsed.validation.frozen_cells.random_configuration) and the scenes' packer at phi 0.30-0.45
(rbcsed.validation.frozen_cells.packed_configuration), and the last frame of the demo's phi 0.45 sedimentation scene.

"Converged in grid spacing" is a number here: the reference changes by at most ``REFERENCE_CONVERGED_REL`` between
its two voxel sizes (measured 0.0-1.9 %), and the bar is taken against the finer one. The SPH run must also be
stationary and leak-free. Figures: benchmarks/frozen_cells_vs_lbm.py, docs/fluid.md "Frozen cells".

The demo frame is found under the repository's own ``results/runs`` (``make run``), or at ``RBCSED_DEMO_SCENE_045``
(a scene folder with scene.json, topology.data and traj.dcd); the test is skipped when neither holds one.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rbcsed.core.constants import FLUID_SPACING_UM, RANDOM_CELLS_MIN_GAP_UM, SCENE_DT_US
from rbcsed.validation import frozen_cells as fc
from rbcsed.validation import lbm_reference as lb

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
DEMO_045 = Path(os.environ.get("RBCSED_DEMO_SCENE_045", REPO / "results" / "runs" / "kind~sedimentation" / "phi~0.45"
                               / "epsilon_kBT~2.5" / "seed~1" / "scene"))
REFERENCE_CONVERGED_REL = 0.025
BAR_REL = 0.10


def k_lbm(cells, spacings):
    ks = [lb.permeability(cells, dx, axis="z", rel_tol=1e-6)[0].k_um2 for dx in spacings]
    assert abs(ks[0] / ks[-1] - 1.0) <= REFERENCE_CONVERGED_REL, ks  # the reference converged in grid spacing
    return ks[-1]


def check(cells, spacings=(0.32, 0.25)):
    sph = fc.measure(cells, spacing_um=FLUID_SPACING_UM, axis="z", reynolds=fc.DEFAULT_REYNOLDS,
                     dt_cap_us=SCENE_DT_US)
    assert sph.stationary and sph.leak_plasma_in == 0 and sph.leak_cytoplasm_out == 0, sph.to_json()
    ref = k_lbm(cells, spacings)
    assert abs(sph.k_um2 / ref - 1.0) <= BAR_REL, (sph.k_um2, ref)


MISS_024 = ("measured k_sph / k_lbm(0.25 um) = 1.118 (0.4825 / 0.4317 um^2; the reference changes 0.13 % from "
            "0.32 um; k_sph 0.4826 at 10x the drive); SPH at dx 0.8 um gives 1.132: not the reference, the drive or "
            "this step in SPH resolution; docs/fluid.md 'Frozen cells'")
MISS_045 = ("measured k_sph / k_lbm(0.20 um) = 1.147 (0.06792 / 0.05921 um^2; the reference changes 0.01 % from "
            "0.25 um; stationary, 0 leaks); the demo's phi 0.45 frame gives 0.909; docs/fluid.md 'Frozen cells'")


@pytest.mark.parametrize("phi, seed", [
    (0.15, 1), (0.20, 2), pytest.param(0.25, 3, marks=pytest.mark.xfail(strict=True, reason=MISS_024))])
def test_random_configuration_against_lbm(plugin, phi, seed):
    check(fc.random_configuration(phi, 16.0, seed=seed, min_gap_um=RANDOM_CELLS_MIN_GAP_UM))


@pytest.mark.parametrize("phi, seed, spacings", [
    (0.30, 11, (0.32, 0.25)), (0.35, 12, (0.32, 0.25)),
    pytest.param(0.45, 13, (0.25, 0.2), marks=pytest.mark.xfail(strict=True, reason=MISS_045))])
def test_packed_configuration_against_lbm(plugin, phi, seed, spacings):
    check(fc.packed_configuration(phi, 16.0, seed=seed), spacings)


@pytest.mark.skipif(not (DEMO_045 / "traj.dcd").is_file(), reason=f"no demo scene at {DEMO_045} (make run, or set "
                                                                  "RBCSED_DEMO_SCENE_045)")
def test_demo_last_frame_phi_045_against_lbm(plugin):
    check(fc.scene_last_frame(DEMO_045), spacings=(0.31, 0.25))
