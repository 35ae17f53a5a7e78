"""From Carman-Kozeny parameters to the predicted ESR (collapse model, Darras et al. 2022 Eq. 5).

References: (1) the identity a^2/kappa0 = r_rbc^2/gamma (Supplement): CK parameters equal to the paper's recording
fit (gamma = 0.42, phim = 0.86) must reproduce the ESR of those parameters exactly; (2) an independent numerical
integration of Eq. 5, dh/dt = -(drho g a^2/(kappa0 eta)) (phim - phi)^3/(phi (1 - phi)), phi = phi0 h0/h, with
scipy's solve_ivp; (3) the clinical trend (ESR falls with hematocrit, Darras Fig. 2).
"""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rbcsed.core import constants
from rbcsed.models.esr_prediction import DEFAULT_PHI0, esr_mm, gamma_from_ck, predict_esr_table

R_RBC_UM = 4.0
A_PAPER_UM2 = R_RBC_UM**2 / 0.42  # 38.1 um^2
PHYSICS = dict(h0_m=constants.PAPER_H0_M, drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
               viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S, g_m_per_s2=constants.PAPER_G_M_PER_S2,
               r_rbc_m=constants.PAPER_R_RBC_M)
"""The paper's fill height and physical constants of the collapse model (Darras et al., Supplement)."""
ESR = dict(t0_s=0.0, t_s=3600.0, **PHYSICS)
"""The 1-hour reading of a collapse that starts at once, with the paper's physics."""
TABLE = dict(phi0_values=DEFAULT_PHI0, t0_s=0.0, t_s=3600.0, gravity_amplification=1.0, **PHYSICS)
"""The table at the four hematocrits, 1-hour reading, no delay, real forcing, the paper's physics."""


def esr_by_integration(phi0, a2_um2, phim, t_s=3600.0, h0=0.04, drho=80.0, g=9.81, eta=1.2e-3):
    k = drho * g * a2_um2 * 1e-12 / eta

    def rhs(t, h):
        phi = phi0 * h0 / h
        return -k * (phim - phi) ** 3 / (phi * (1 - phi))

    sol = solve_ivp(rhs, (0, t_s), [h0], rtol=1e-11, atol=1e-14, method="LSODA")
    return (h0 - sol.y[0, -1]) * 1e3


def test_gamma_relation():
    assert gamma_from_ck(A_PAPER_UM2, r_rbc_m=constants.PAPER_R_RBC_M) == pytest.approx(0.42)
    assert gamma_from_ck(16.0, r_rbc_m=constants.PAPER_R_RBC_M) == pytest.approx(1.0)


def test_paper_parameters_give_the_reference_column():
    rows, note = predict_esr_table(A_PAPER_UM2, 0.86, **TABLE)
    assert [r["phi0"] for r in rows] == [0.35, 0.40, 0.45, 0.50]
    for r in rows:
        assert r["esr_sim_mm"] == pytest.approx(r["esr_ref_mm"], rel=1e-9)
        assert r["gamma_sim"] == pytest.approx(0.42)
    esr = [r["esr_sim_mm"] for r in rows]
    assert all(a > b for a, b in zip(esr, esr[1:]))  # falls with hematocrit
    assert "no amplification" in note


@pytest.mark.parametrize("phi0, a2, phim", [(0.35, 38.1, 0.86), (0.45, 5.0, 0.9), (0.5, 100.0, 0.8)])
def test_against_direct_integration_of_eq5(phi0, a2, phim):
    gamma = gamma_from_ck(a2, r_rbc_m=constants.PAPER_R_RBC_M)
    assert esr_mm(phi0, gamma=gamma, phim=phim, **ESR) == pytest.approx(esr_by_integration(phi0, a2, phim), rel=1e-6)


def test_delay_and_error_propagation():
    cov = np.array([[4.0, -0.01], [-0.01, 1e-4]])
    rows, _ = predict_esr_table(20.0, 0.85, covariance=cov, **dict(TABLE, t0_s=600.0))
    rows4, _ = predict_esr_table(20.0, 0.85, covariance=4 * cov, **dict(TABLE, t0_s=600.0))
    for r, r4 in zip(rows, rows4):
        assert r["esr_sim_err_mm"] > 0
        assert r4["esr_sim_err_mm"] == pytest.approx(2 * r["esr_sim_err_mm"], rel=1e-6)
    # a delay of 10 min = the same curve 10 min later: ESR(1 h, t0=600) = ESR(50 min, t0=0)
    gamma = gamma_from_ck(20.0, r_rbc_m=constants.PAPER_R_RBC_M)
    assert rows[0]["esr_sim_mm"] == pytest.approx(esr_mm(0.35, gamma=gamma, phim=0.85, **dict(ESR, t_s=3000.0)))


def test_amplified_forcing_is_said_and_bad_phim_reported():
    rows, note = predict_esr_table(10.0, 1.05, **dict(TABLE, gravity_amplification=3e4))
    assert "amplified 30000 times" in note
    assert all(np.isnan(r["esr_sim_mm"]) and "phim" in r["problem"] for r in rows)


def test_cli_fit_esr(tmp_path, capsys):
    from artifact_docs import carman_kozeny_doc
    from rbcsed.cli import main

    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps(carman_kozeny_doc(a2_over_kappa0_um2=A_PAPER_UM2, a2_over_kappa0_err_um2=3.0, phim=0.86,
                                                phim_err=0.02, correlation=-0.5, gravity_amplification=1e4)))
    out = tmp_path / "esr.csv"
    assert main(["fit", "predict-esr", str(fit), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["rows"]) == 4 and "amplified" in doc["note"]
    assert doc["rows"][2]["esr_sim_mm"] == pytest.approx(doc["rows"][2]["esr_ref_mm"])
    assert out.read_text().startswith("phi0,")


def test_reference_from_recording_fits():
    from rbcsed.models.esr_fit import fit_recording, synthetic_recording
    from rbcsed.models.esr_prediction import reference_from_fits

    sampling = dict(noise_m=constants.SYNTHETIC_NOISE_M, t_start_s=constants.SYNTHETIC_T_START_S,
                    t_end_s=constants.SYNTHETIC_T_END_S, dt_s=constants.SYNTHETIC_DT_S,
                    outlier_m=constants.SYNTHETIC_OUTLIER_M)
    t_s, h_m = synthetic_recording(phi0=0.45, phim=0.86, gamma=0.42, t0_s=1200.0, **PHYSICS,
                                   **sampling)  # the paper's values, noisy
    fit = fit_recording(t_s, h_m, phi0=0.45, **PHYSICS)
    ref = reference_from_fits([fit])
    assert ref[0]["gamma"] == pytest.approx(0.42, rel=0.1) and ref[0]["t0_s"] == pytest.approx(1200, rel=0.1)
    rows, _ = predict_esr_table(A_PAPER_UM2, 0.86, reference=ref, **dict(TABLE, phi0_values=[0.45], t0_s=1200.0))
    assert rows[0]["esr_ref_mm"] == pytest.approx(rows[0]["esr_sim_mm"], rel=0.1)
