"""The collapse model h(t) (Darras et al., Eq. 5 and Suppl. Eqs. S1-S4) against an independent 50-digit reference.

Reference: the paper's raw inverse function f (Suppl. Eq. S2, S3 for phim = 1), evaluated with mpmath at 50
digits, and its root f(h) = f(h0) - G phim^3 (t - t0)/gamma found by bisection + Illinois on a logit variable of
the plasma layer (so that both tiny dh and tiny h - h_inf are resolved); the bracket is kept at every step, so the
returned root is certified to |dz| < 1e-16. None of the solver's algebra (w, d, D, the Newton starts) is used.
"""

import functools
import itertools

import mpmath as mp
import numpy as np
import pytest

from rbcsed.core import constants
from rbcsed.core.errors import ParameterError
from rbcsed.models import collapse

PHYSICS = dict(drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3, viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S,
               g_m_per_s2=constants.PAPER_G_M_PER_S2, r_rbc_m=constants.PAPER_R_RBC_M)
"""The paper's physical constants of the collapse model (Darras et al., Supplement)."""
PAPER = dict(h0_m=constants.PAPER_H0_M, **PHYSICS)
"""With the paper's fill height: every parameter of the model but phi0, phim, gamma and t0."""

PHIM = [0.5, 0.86, 0.999999, 1.0]
PHI0 = [1e-3, 0.05, 0.25, 0.45, 0.7, "phim-1e-6"]
GAMMA = [1e-4, 0.42, 1e4]
T0 = [0.0, 3600.0]
OFFSETS_S = 10.0 ** np.arange(-3, 8.01, 1.0)  # t - t0 from 1 ms to 1e8 s, one per decade


def matrix_cases():
    """The extreme matrix PHIM x PHI0 x GAMMA x T0 (phi0 values >= phim are skipped: they are invalid input)."""
    for phim, phi0, gamma, t0 in itertools.product(PHIM, PHI0, GAMMA, T0):
        phi0 = phim - 1e-6 if phi0 == "phim-1e-6" else phi0
        if phi0 < phim:
            yield phi0, phim, gamma, t0


@functools.cache
def reference(t_s: tuple, phi0, phim, gamma, t0_s, h0=0.04, drho=80.0, eta=1.2e-3, g=9.81, r=4e-6, dps=50):
    """(h, dh) at the times t_s from the raw Suppl. Eq. S2 (S3 if phim == 1) at ``dps`` digits."""
    with mp.workdps(dps):
        p0, pm, ga, h0m = mp.mpf(phi0), mp.mpf(phim), mp.mpf(gamma), mp.mpf(h0)
        c = p0 * h0m
        big_g = mp.mpf(drho) * mp.mpf(g) * mp.mpf(r) ** 2 / (mp.mpf(eta) * c)  # Suppl. S4

        if phim == 1.0:
            def f(x):  # Suppl. S3
                return mp.log(x - c) + c / (c - x)
        else:
            def f(x):  # Suppl. S2
                return mp.log(pm * x - c) + c * (c * (3 - pm) - 2 * (2 - pm) * pm * x) / (2 * (c - pm * x) ** 2)

        f_h0, h_inf = f(h0m), c / pm
        dh_max = h0m - h_inf
        out = []
        for t in t_s:
            elapsed = mp.mpf(t) - mp.mpf(t0_s)
            if elapsed <= 0:
                out.append((h0m, mp.mpf(0)))
                continue
            target = f_h0 - big_g * pm ** 3 * elapsed / ga  # Suppl. S1

            # > 0 while dh is below the root; dh = dh_max / (1 + e^-z), h - h_inf = dh_max/(1+e^z)
            def residual(z, target=target):
                return f(h_inf + dh_max / (1 + mp.exp(z))) - target

            a, b = mp.mpf(-100), mp.mpf(100)
            assert residual(a) > 0 > residual(b)
            while b - a > 1:
                mid = (a + b) / 2
                if residual(mid) > 0:
                    a = mid
                else:
                    b = mid
            fa, fb, side = residual(a), residual(b), 0
            for _ in range(200):  # Illinois: regula falsi that halves a stale end's value; keeps the bracket
                z = (a * fb - b * fa) / (fb - fa)
                fz = residual(z)
                if fz > 0:
                    a, fa = z, fz
                    if side == 1:
                        fb /= 2
                    side = 1
                else:
                    b, fb = z, fz
                    if side == -1:
                        fa /= 2
                    side = -1
                if b - a < mp.mpf("1e-16"):
                    break
            assert b - a < mp.mpf("1e-16")
            z = (a + b) / 2
            out.append((h_inf + dh_max / (1 + mp.exp(z)), dh_max / (1 + mp.exp(-z))))
        return tuple(out)


def max_relative_errors(phi0, phim, gamma, t0):
    t = t0 + OFFSETS_S
    params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
    state = collapse.solve(t, params)
    ref = reference(tuple(float(x) for x in t), phi0, phim, gamma, t0)
    err_h = max(abs(float((mp.mpf(float(h)) - hr) / hr)) for h, (hr, _) in zip(state.height_m, ref))
    err_dh = max(abs(float((mp.mpf(float(d)) - dr) / dr)) for d, (_, dr) in zip(state.plasma_layer_m, ref))
    return err_h, err_dh


@pytest.mark.filterwarnings("error")
def test_extreme_matrix_against_50_digit_reference():
    # The bars: relative error of h <= 1e-10 and of dh <= 1e-8 over the whole matrix (every case, every time).
    worst_h = worst_dh = 0.0
    failures = []
    for case in matrix_cases():
        err_h, err_dh = max_relative_errors(*case)
        worst_h, worst_dh = max(worst_h, err_h), max(worst_dh, err_dh)
        if err_h > 1e-10 or err_dh > 1e-8:
            failures.append((case, err_h, err_dh))
    assert not failures, failures[:5]
    # measured on this solver: both ~1e-15; keep the assertion at the bars, report the figures
    print(f"worst relative error: h {worst_h:.2e}, dh {worst_dh:.2e}")


@pytest.mark.filterwarnings("error")
def test_monotone_bounded_and_finite_on_dense_grids():
    # h non-increasing in t, h0 >= h >= h_inf = phi0 h0/phim, dh >= 0, no NaN/inf, no warning, over the matrix.
    t_rel = np.concatenate([[-10.0, 0.0], np.geomspace(1e-3, 1e8, 3000)])
    for phi0, phim, gamma, t0 in matrix_cases():
        params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
        state = collapse.solve(t0 + t_rel, params)
        h, dh = state.height_m, state.plasma_layer_m
        assert np.all(np.isfinite(h)) and np.all(np.isfinite(dh))
        assert np.all(np.diff(h) <= 0.0), (phi0, phim, gamma, t0)
        assert np.all(np.diff(dh) >= 0.0), (phi0, phim, gamma, t0)
        assert np.all(h >= phi0 * 0.04 / phim) and np.all(h <= 0.04)
        assert h[0] == 0.04 and h[1] == 0.04 and dh[0] == 0.0 and dh[1] == 0.0


def test_height_before_delay_and_far_future():
    kw = dict(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)
    h = collapse.height_m([0.0, 599.0, 600.0, 1e300], **kw)
    assert h[0] == h[1] == h[2] == 0.04
    assert h[3] == pytest.approx(0.45 * 0.04 / 0.86, rel=1e-15)
    assert collapse.plasma_layer_m([1e300], **kw)[0] == pytest.approx(0.04 - 0.45 * 0.04 / 0.86, rel=1e-14)


def test_inverse_function_S2_solves_Eq5():
    # Independent check of the paper's algebra: along f(h) = f(h0) - G phim^3 t / gamma, the implicit-function
    # theorem gives dh/dt = -G phim^3 / (gamma f'(h)); with f' from mpmath's numerical derivative of the raw S2
    # this must equal the right-hand side of Eq. 5, -(drho g r^2 / (gamma eta)) (phim - phi)^3/(phi (1 - phi)).
    phi0, phim, gamma, h0 = 0.45, 0.86, 0.42, 0.04
    with mp.workdps(40):
        pm, c = mp.mpf(phim), mp.mpf(phi0) * mp.mpf(h0)
        big_g = mp.mpf(80) * mp.mpf("9.81") * mp.mpf("4e-6") ** 2 / (mp.mpf("1.2e-3") * c)

        def f(x):
            return mp.log(pm * x - c) + c * (c * (3 - pm) - 2 * (2 - pm) * pm * x) / (2 * (c - pm * x) ** 2)

        for h in (0.039, 0.03, 0.025, 0.0215):
            rate_from_s2 = -big_g * pm ** 3 / (mp.mpf(gamma) * mp.diff(f, mp.mpf(h)))
            phi = phi0 * h0 / h
            v = collapse.interface_velocity_m_per_s(phi, phim=phim, gamma=gamma, **PHYSICS)
            assert float(v) == pytest.approx(float(rate_from_s2), rel=1e-12)


def test_solver_height_has_Eq5_derivative():
    # Central differences of h(t) reproduce the velocity of Eq. 5 at phi(t) = phi0 h0 / h(t).
    kw = dict(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)
    t = np.array([700.0, 2000.0, 5000.0, 20000.0])
    step = 1e-2
    numeric = (collapse.height_m(t + step, **kw) - collapse.height_m(t - step, **kw)) / (2 * step)
    phi = 0.45 * 0.04 / collapse.height_m(t, **kw)
    v = collapse.interface_velocity_m_per_s(phi, phim=0.86, gamma=0.42, **PHYSICS)
    np.testing.assert_allclose(numeric, v, rtol=1e-6)


def test_interface_velocity_paper_scale_and_limits():
    # Prefactor with the paper's values (Suppl.): 80 * 9.81 * (4e-6)^2 / (0.42 * 1.2e-3) = 2.49143e-5 m/s.
    k = collapse.velocity_scale_m_per_s(0.42, **PHYSICS)
    assert k == pytest.approx(2.491428571e-5, rel=1e-9)
    v = collapse.interface_velocity_m_per_s([0.45, 0.86, 0.95], phim=0.86, gamma=0.42, **PHYSICS)
    assert v[0] == pytest.approx(-k * 0.41 ** 3 / (0.45 * 0.55), rel=1e-14)
    assert v[1] == 0.0 and v[2] == 0.0  # packed gel does not move
    # phim = 1 (Suppl. S3): velocity -> 0 continuously at phi = 1, no 0/0
    v1 = collapse.interface_velocity_m_per_s([0.999, 1.0], phim=1.0, gamma=0.42, **PHYSICS)
    assert v1[1] == 0.0 and v1[0] == pytest.approx(-k * 1e-6 / 0.999, rel=1e-9)
    # velocity decreases in magnitude with phi (Fig. 3a master curve)
    phi = np.linspace(0.2, 0.85, 50)
    assert np.all(np.diff(np.abs(collapse.interface_velocity_m_per_s(phi, phim=0.86, gamma=0.42, **PHYSICS))) < 0)


def test_carman_kozeny_mapping():
    # a^2/kappa0 = r_rbc^2 / gamma (Suppl.: a = R r_rbc, gamma = kappa0/R^2): gamma 0.42 -> 3.8095e-11 m^2
    a2 = collapse.a2_over_kappa0_from_gamma(0.42, r_rbc_m=constants.PAPER_R_RBC_M)
    assert a2 == pytest.approx(16e-12 / 0.42, rel=1e-14)
    assert collapse.gamma_from_a2_over_kappa0(a2, r_rbc_m=constants.PAPER_R_RBC_M) == pytest.approx(0.42, rel=1e-14)
    assert collapse.gamma_from_a2_over_kappa0(1e-12, r_rbc_m=2e-6) == pytest.approx(4.0, rel=1e-14)
    with pytest.raises(ParameterError):
        collapse.gamma_from_a2_over_kappa0(-1.0, r_rbc_m=constants.PAPER_R_RBC_M)


GOOD = dict(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)


@pytest.mark.parametrize("name,key,value,range_text", [
    ("phi0", "phi0", 0.0, "0 < phi0 < phim"),
    ("phi0", "phi0", -0.1, "0 < phi0 < phim"),
    ("phi0", "phi0", 0.86, "0 < phi0 < phim"),
    ("phi0", "phi0", 0.9, "0 < phi0 < phim"),
    ("phim", "phim", 1.2, "<= 1"),
    ("gamma", "gamma", 0.0, "> 0"),
    ("gamma", "gamma", -1.0, "> 0"),
    ("gamma", "gamma", float("inf"), "finite"),
    ("gamma", "gamma", float("nan"), "finite"),
    ("h0", "h0_m", 0.0, "> 0"),
    ("t0", "t0_s", -1.0, ">= 0"),
    ("gamma", "gamma", "abc", "finite real number"),
])
def test_bad_input_names_parameter_value_and_range(name, key, value, range_text):
    kw = dict(GOOD, **{key: value})
    with pytest.raises(ParameterError) as exc:
        collapse.height_m([0.0, 1.0], **kw)
    assert exc.value.name == name
    assert range_text in str(exc.value) and str(value) in str(exc.value)


def test_final_height_is_the_packed_gel_and_checks_its_arguments():
    # h_inf = phi0 h0 / phim (volume conservation at phi = phim), the same number as the checked parameters give
    params = collapse.validate_parameters(**GOOD)
    assert collapse.final_height_m(phi0=0.45, phim=0.86, h0_m=0.04) == params.final_height_m == 0.45 * 0.04 / 0.86
    for kw, name in ((dict(phi0=0.9, phim=0.86, h0_m=0.04), "phi0"), (dict(phi0=0.45, phim=1.2, h0_m=0.04), "phim"),
                     (dict(phi0=0.45, phim=0.86, h0_m=0.0), "h0")):
        with pytest.raises(ParameterError) as exc:
            collapse.final_height_m(**kw)
        assert exc.value.name == name


def test_bad_times_rejected():
    with pytest.raises(ParameterError) as exc:
        collapse.height_m([0.0, float("nan")], **GOOD)
    assert exc.value.name == "t"


@pytest.mark.slow
@pytest.mark.filterwarnings("error")
def random_draws(rng, n):
    """(phi0, phim, gamma, t0) far beyond the matrix: phi0 from 1e-5 phim to phim (1 - 1e-12), phim in [0.3, 1]
    incl. 1 - 1e-12, gamma 1e-6..1e6, t0 0..1e4 s (draws with phi0 >= phim are skipped)."""
    for _ in range(n):
        phim = float(rng.choice([1.0, rng.uniform(0.3, 1.0), 1 - 10 ** rng.uniform(-12, -2)]))
        phi0 = float(phim * rng.choice([10 ** rng.uniform(-5, 0) * 0.999, 1 - 10 ** rng.uniform(-12, -1)]))
        gamma, t0 = float(10 ** rng.uniform(-6, 6)), float(rng.uniform(0, 1e4))
        if 0 < phi0 < phim:
            yield phi0, phim, gamma, t0


def test_random_parameters_far_beyond_the_matrix():
    # random_draws, t - t0 from 0.1 ms to 1e10 s: the same bars (measured: worst 1.6e-15 for h, 8.3e-16 for dh over
    # 150 draws).
    rng = np.random.default_rng(1)
    for phi0, phim, gamma, t0 in random_draws(rng, 150):
        t = t0 + np.sort(10 ** rng.uniform(-4, 10, 6))
        state = collapse.solve(t, collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER))
        for h, dh, (hr, dr) in zip(state.height_m, state.plasma_layer_m,
                                   reference(tuple(float(x) for x in t), phi0, phim, gamma, t0, dps=60)):
            assert abs(float((mp.mpf(float(h)) - hr) / hr)) <= 1e-10, (phi0, phim, gamma)
            assert abs(float((mp.mpf(float(dh)) - dr) / dr)) <= 1e-8, (phi0, phim, gamma)
