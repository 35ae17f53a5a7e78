"""The fluid's viscosity from reverse Poiseuille flow, both fluid kinds (coarse, default suite).

Reference: the input viscosity eta = 1.2 pg/(um us) (plasma 1.2 mPa s) and the exact reverse Poiseuille profile
(Backer et al. 2005). The full-resolution figures (bar 3 %) come from benchmarks/poiseuille.py; here a small box
(24 spacings) must already be within 3 % for Morris and 5 % for SDPD (shorter sampling, thermal noise).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from rbcsed.core.constants import FLUID_SPACING_UM, POISEUILLE_PEAK_VELOCITY_UM_PER_US
from rbcsed.validation import poiseuille


def test_profile_shape_and_acceleration():
    L = 20.0
    z = np.array([0.0, 5.0, 10.0, 15.0, 20.0])
    np.testing.assert_allclose(poiseuille.profile_shape(z, L), [0, 25, 0, -25, 0])
    nu = 1.2 / 1.0205
    g = poiseuille.acceleration_for_peak_velocity(0.05, nu, L)
    assert g / (2 * nu) * 25.0 == pytest.approx(0.05)


def test_morris_viscosity_coarse():
    r = poiseuille.run("morris", spacing_um=FLUID_SPACING_UM, nz=24, nxy=6,
                       peak_velocity_um_per_us=POISEUILLE_PEAK_VELOCITY_UM_PER_US, relax_times=6, sample_times=2)
    assert abs(r.rel_err) < 0.03, r.to_json()
    assert r.eta_measured_err < 0.01 * r.eta_input


def test_sdpd_viscosity_coarse_via_cli():
    out = subprocess.run([sys.executable, "-m", "rbcsed.cli", "validate", "poiseuille", "--fluid", "sdpd", "--nz",
                          "16", "--sample-times", "2", "--json"], capture_output=True, text=True, check=True)
    d = json.loads(out.stdout)
    assert set(["eta_measured", "eta_input", "rel_err"]) <= set(d)
    assert d["eta_input"] == pytest.approx(1.2)
    assert abs(d["rel_err"]) < 0.05, d
