"""The fast path of rbcsed.models.collapse.solve (Hermite guess + one certified Newton step) on many time points.

References: (1) the 50-digit mpmath root of the raw Suppl. Eq. S2/S3 from tests/test_collapse.py (independent of
the solver's algebra); (2) the safeguarded solver of the same module (monotone Newton from proven bounds), which
the fast path must reproduce to rounding. Bars as in tests/test_collapse.py (h <= 1e-10, dh <= 1e-8), measured ~1e-15.
"""

import mpmath as mp
import numpy as np
import pytest

from rbcsed.models import collapse
from test_collapse import PAPER, matrix_cases, random_draws, reference

EPS = np.finfo(float).eps


def solve_safeguarded(t, params):
    """h, dh from the safeguarded solver alone (the reference path that the fast one replaces)."""
    tau = np.maximum(t - params.t0_s, 0.0) * params.reduced_rate_per_s
    h, dh = np.full_like(t, params.h0_m), np.zeros_like(t)
    moving = tau > 0
    w, d = collapse._safeguarded(tau[moving], params)
    dh[moving] = params.final_height_m * d
    h[moving] = np.where(d <= 0.5 * params.w0, params.h0_m - dh[moving], params.final_height_m * (1.0 + w))
    return h, dh


@pytest.mark.filterwarnings("error")
def test_fast_path_is_taken_and_needs_no_fallback_on_the_benchmark_grid(monkeypatch):
    # 10^4 log-spaced times as in benchmarks/collapse_work_precision.py: every point certified by the first step
    calls = []
    real = collapse._safeguarded
    monkeypatch.setattr(collapse, "_safeguarded", lambda tau, p: calls.append(tau.size) or real(tau, p))
    params = collapse.validate_parameters(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)
    t = 600.0 + np.geomspace(1e-3, 1e6, 10_000)
    state = collapse.solve(t, params)
    assert calls == []
    h, dh = solve_safeguarded(t, params)
    np.testing.assert_allclose(state.height_m, h, rtol=4 * EPS, atol=0)
    np.testing.assert_allclose(state.plasma_layer_m, dh, rtol=4 * EPS, atol=0)


@pytest.mark.filterwarnings("error")
def test_fast_path_matches_safeguarded_solver_over_the_matrix():
    # Dense grids (2000 points, 1 ms .. 1e8 s after t0) over the whole extreme matrix of tests/test_collapse.py
    t_rel = np.geomspace(1e-3, 1e8, 2000)
    worst_h = worst_dh = 0.0
    for phi0, phim, gamma, t0 in matrix_cases():
        params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
        state = collapse.solve(t0 + t_rel, params)
        h, dh = solve_safeguarded(t0 + t_rel, params)
        worst_h = max(worst_h, float(np.max(np.abs(state.height_m / h - 1))))
        worst_dh = max(worst_dh, float(np.max(np.abs(state.plasma_layer_m / dh - 1))))
    # both solvers are within ~1e-15 of the 50-digit root; they agree to a few ulps
    assert worst_h <= 1e-14 and worst_dh <= 1e-14, (worst_h, worst_dh)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("phi0,phim,gamma,t0", [
    (0.45, 0.86, 0.42, 600.0),       # paper
    (1e-3, 0.5, 1e-4, 0.0),          # dilute, fast
    (0.86 - 1e-6, 0.86, 0.42, 0.0),  # next to packing
    (0.45, 1.0, 0.42, 3600.0),       # Suppl. S3
    (0.7, 0.999999, 1e4, 0.0),       # slow, phim next to 1
])
def test_fast_path_against_50_digit_reference(phi0, phim, gamma, t0):
    t = t0 + np.geomspace(1e-3, 1e8, 3000)
    params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
    state = collapse.solve(t, params)
    pick = np.arange(0, t.size, 150)
    ref = reference(tuple(float(x) for x in t[pick]), phi0, phim, gamma, t0)
    for i, (hr, dr) in zip(pick, ref):
        assert abs(float((mp.mpf(float(state.height_m[i])) - hr) / hr)) <= 1e-14
        assert abs(float((mp.mpf(float(state.plasma_layer_m[i])) - dr) / dr)) <= 1e-14


@pytest.mark.filterwarnings("error")
def test_uncertified_points_fall_back_and_stay_exact(monkeypatch):
    # Nodes 25x too coarse: most Hermite guesses are far off, the certificate rejects them and the second step /
    # safeguarded solver take over; the result must not change beyond rounding.
    params = collapse.validate_parameters(phi0=0.05, phim=0.86, gamma=1e-4, t0_s=0.0, **PAPER)
    t = np.geomspace(1e-3, 1e7, 3000)
    h, dh = solve_safeguarded(t, params)
    monkeypatch.setattr(collapse, "_NODE_SPACING", 0.5)
    state = collapse.solve(t, params)
    np.testing.assert_allclose(state.height_m, h, rtol=4 * EPS, atol=0)
    np.testing.assert_allclose(state.plasma_layer_m, dh, rtol=4 * EPS, atol=0)


def test_unsorted_and_shaped_input_gives_the_same_values():
    params = collapse.validate_parameters(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)
    t = np.concatenate([[0.0, 600.0, 1e300], 600.0 + np.geomspace(1e-3, 1e7, 997)])
    perm = np.random.default_rng(0).permutation(t.size)
    ref = collapse.solve(np.sort(t), params)
    shuffled = collapse.solve(t[perm].reshape(20, 50), params)
    order = np.argsort(t[perm], kind="stable")
    for name in ("height_m", "plasma_layer_m", "w", "d", "tau"):
        got = getattr(shuffled, name)
        assert got.shape == (20, 50)
        np.testing.assert_array_equal(got.ravel()[order], getattr(ref, name))


# --- the tolerance-driven path: solve(t, params, rtol=...) (quintic Hermite interpolant of exact node pairs) ---

from rbcsed.core.errors import ParameterError  # noqa: E402
from test_collapse import OFFSETS_S  # noqa: E402


def count_exact_calls(monkeypatch):
    """Record every call of the exact per-point path, so a test can assert that the interpolant was used."""
    calls = []
    real = collapse._moving
    monkeypatch.setattr(collapse, "_moving", lambda tau, *a, **kw: calls.append(tau.size) or real(tau, *a, **kw))
    return calls


def worst_errors(t, params, rtol):
    state = collapse.solve(t, params, rtol=rtol)
    exact = collapse.solve(t, params)
    return (float(np.max(np.abs(state.height_m / exact.height_m - 1))),
            float(np.max(np.abs(state.plasma_layer_m / exact.plasma_layer_m - 1))))


@pytest.mark.filterwarnings("error")
def test_tolerance_path_meets_rtol_over_the_matrix(monkeypatch):
    # Dense grids (4000 points, t0 + 1 ms .. t0 + 1e8 s) over the whole extreme matrix, against the exact path
    # (itself ~1e-15 from the 50-digit root): h and dh within rtol for every rtol of the allowed range.
    calls = count_exact_calls(monkeypatch)
    t_rel = np.geomspace(1e-3, 1e8, 4000)
    for rtol in (1e-12, 1e-10, 1e-8, 1e-6, 1e-3):
        worst = 0.0
        for phi0, phim, gamma, t0 in matrix_cases():
            params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
            n_exact = len(calls)
            state = collapse.solve(t0 + t_rel, params, rtol=rtol)
            assert len(calls) == n_exact, "the interpolated path was not used"
            exact = collapse.solve(t0 + t_rel, params)
            for got, ref in ((state.height_m, exact.height_m), (state.plasma_layer_m, exact.plasma_layer_m)):
                assert np.all(np.isfinite(got))
                worst = max(worst, float(np.max(np.abs(got / ref - 1))))
        # measured: 0.04 rtol for every rtol (the a priori bound on q is rtol/2, see collapse.py)
        assert worst <= rtol, (rtol, worst)


@pytest.mark.filterwarnings("error")
def test_tolerance_path_against_50_digit_reference_over_the_matrix(monkeypatch):
    # The bars (h <= 1e-10, dh <= 1e-8) at rtol = 1e-10, against the raw Suppl. S2/S3 at 50 digits, at the
    # matrix times t0 + 1 ms ... 1e8 s (one per decade) embedded in a 500-point grid so that the path applies.
    calls = count_exact_calls(monkeypatch)
    worst_h = worst_dh = 0.0
    for phi0, phim, gamma, t0 in matrix_cases():
        params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
        t_ref = t0 + OFFSETS_S
        t = np.concatenate([t_ref, t0 + np.geomspace(1e-3, 1e8, 500)])
        state = collapse.solve(t, params, rtol=1e-10)
        assert calls == []
        ref = reference(tuple(float(x) for x in t_ref), phi0, phim, gamma, t0)
        for i, (hr, dr) in enumerate(ref):
            worst_h = max(worst_h, abs(float((mp.mpf(float(state.height_m[i])) - hr) / hr)))
            worst_dh = max(worst_dh, abs(float((mp.mpf(float(state.plasma_layer_m[i])) - dr) / dr)))
    assert worst_h <= 1e-10 and worst_dh <= 1e-8, (worst_h, worst_dh)
    print(f"rtol 1e-10 against 50 digits: worst h {worst_h:.2e}, dh {worst_dh:.2e}")


def test_tolerance_check_can_fail(monkeypatch):
    # The error measurement above is sharp enough to see a wrong node spacing: 3x coarser nodes give errors
    # ~3^6 = 729x larger (the error scales as s^6), beyond rtol on the dilute corner.
    params = collapse.validate_parameters(phi0=1e-3, phim=0.5, gamma=1e-4, t0_s=0.0, **PAPER)
    t = np.geomspace(1e-3, 1e8, 4000)
    fine = max(worst_errors(t, params, 1e-8))
    spacing = collapse._node_spacing
    monkeypatch.setattr(collapse, "_node_spacing", lambda rtol: 3.0 * spacing(rtol))
    coarse = max(worst_errors(t, params, 1e-8))
    assert fine <= 1e-8 < coarse
    assert 100 < coarse / fine < 3000, (fine, coarse)


def test_tolerance_path_unsorted_shaped_and_outside_the_moving_range():
    params = collapse.validate_parameters(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, **PAPER)
    t = np.concatenate([[0.0, 600.0, 1e300], 600.0 + np.geomspace(1e-3, 1e7, 997)])
    ref = collapse.solve(np.sort(t), params, rtol=1e-9)
    perm = np.random.default_rng(1).permutation(t.size)
    shuffled = collapse.solve(t[perm].reshape(25, 40), params, rtol=1e-9)
    order = np.argsort(t[perm], kind="stable")
    for name in ("height_m", "plasma_layer_m", "w", "d", "tau"):
        got = getattr(shuffled, name)
        assert got.shape == (25, 40)
        np.testing.assert_array_equal(got.ravel()[order], getattr(ref, name))
    assert ref.height_m[0] == ref.height_m[1] == 0.04 and ref.plasma_layer_m[1] == 0.0
    assert ref.height_m[-1] == params.final_height_m


def test_tolerance_path_falls_back_to_the_exact_path(monkeypatch):
    # Few points, or a few points spread over 200 decades (more nodes than points): the exact path, to rounding.
    calls = count_exact_calls(monkeypatch)
    params = collapse.validate_parameters(phi0=0.45, phim=1.0, gamma=0.42, t0_s=0.0, **PAPER)
    for t in (np.array([1.0, 10.0, 100.0]), np.geomspace(1e-3, 1e200, 20)):
        state = collapse.solve(t, params, rtol=1e-10)
        exact = collapse.solve(t, params)
        np.testing.assert_array_equal(state.height_m, exact.height_m)
        np.testing.assert_array_equal(state.plasma_layer_m, exact.plasma_layer_m)
    assert len(calls) == 4


@pytest.mark.parametrize("rtol", [0.0, -1e-6, 1e-13, 0.01, float("nan"), float("inf"), "abc"])
def test_bad_rtol_names_parameter_and_range(rtol):
    params = collapse.validate_parameters(phi0=0.45, phim=0.86, gamma=0.42, t0_s=0.0, **PAPER)
    with pytest.raises(ParameterError) as exc:
        collapse.solve([1.0, 2.0], params, rtol=rtol)
    assert exc.value.name == "rtol" and str(rtol) in str(exc.value)


@pytest.mark.filterwarnings("error")
def test_tolerance_path_monotone_and_bounded_on_dense_grids():
    # h0 >= h >= h_inf holds by construction; monotonicity is measured here (as for the exact path in
    # tests/test_collapse.py), on the same 3000-point grids over the matrix, at the tightest and loosest rtol.
    t_rel = np.concatenate([[-10.0, 0.0], np.geomspace(1e-3, 1e8, 3000)])
    for rtol in (1e-12, 1e-3):
        for phi0, phim, gamma, t0 in matrix_cases():
            params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
            state = collapse.solve(t0 + t_rel, params, rtol=rtol)
            h, dh = state.height_m, state.plasma_layer_m
            assert np.all(np.diff(h) <= 0.0) and np.all(np.diff(dh) >= 0.0), (rtol, phi0, phim, gamma, t0)
            assert np.all(h >= params.final_height_m) and np.all(h <= 0.04)
            assert h[0] == h[1] == 0.04 and dh[0] == dh[1] == 0.0


def test_tolerance_path_leaves_extreme_reduced_times_to_the_exact_path(monkeypatch):
    # tau beyond 1e30 (here up to ~1e40, still before the fully packed cut at 1e100): c5 ~ q/tau^5 would leave the
    # range of normal doubles, so the exact path serves the call; results identical to it.
    calls = count_exact_calls(monkeypatch)
    params = collapse.validate_parameters(phi0=0.45, phim=1.0, gamma=0.42, t0_s=0.0, **PAPER)
    t = np.geomspace(1.0, 1e40 / params.reduced_rate_per_s, 200)
    np.testing.assert_array_equal(collapse.solve(t, params, rtol=1e-8).height_m, collapse.solve(t, params).height_m)
    assert len(calls) == 2


@pytest.mark.slow
@pytest.mark.filterwarnings("error")
def test_tolerance_path_on_random_parameters_far_beyond_the_matrix():
    # The draws of tests/test_collapse.py's slow test (phi0 down to 1e-5 phim and up to phim (1 - 1e-12), phim up
    # to 1 - 1e-12, gamma 1e-6 ... 1e6), on 3000-point grids over up to 14 decades of t - t0, against the exact
    # path (measured: worst 0.046 rtol over 300 draws at rtol = 1e-12, 1e-10 and 1e-6).
    rng = np.random.default_rng(1)
    worst = 0.0
    for phi0, phim, gamma, t0 in random_draws(rng, 150):
        params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
        t = t0 + np.geomspace(10 ** rng.uniform(-4, 0), 10 ** rng.uniform(4, 10), 3000)
        worst = max(worst, *worst_errors(t, params, 1e-10))
    assert worst <= 1e-10, worst


# --- the compiled array code of the tolerance path (numba; the only implementation) ------------------------------


def count_interpolate_calls(monkeypatch):
    """Record the ``sorted_input`` flag of every call of the compiled interpolant."""
    calls = []
    real = collapse._interpolate
    monkeypatch.setattr(collapse, "_interpolate", lambda *a: calls.append(a[1]) or real(*a))
    return calls


@pytest.mark.filterwarnings("error")
def test_tolerance_path_against_50_digit_reference_for_every_rtol(monkeypatch):
    # h, dh, w, d of the interpolant (sorted mode; the test above covers the bisection mode) against the raw
    # Suppl. S2/S3 at 50 digits, at the matrix times t0 + 1 ms ... 1e8 s within a sorted 512-point grid, for the
    # tightest, the loosest and two middle tolerances: each within rtol (w and d carry the error of q/h_inf, see
    # solve; w = h/h_inf - 1 and d = dh/h_inf exactly).
    calls = count_interpolate_calls(monkeypatch)
    for rtol in (1e-12, 1e-10, 1e-6, 1e-3):
        worst = dict.fromkeys(("h", "dh", "w", "d"), 0.0)
        for phi0, phim, gamma, t0 in matrix_cases():
            params = collapse.validate_parameters(phi0=phi0, phim=phim, gamma=gamma, t0_s=t0, **PAPER)
            t = np.sort(np.concatenate([t0 + OFFSETS_S, t0 + np.geomspace(1e-3, 1e8, 500)]))
            n_calls = len(calls)
            state = collapse.solve(t, params, rtol=rtol)
            assert calls[n_calls:] == [True], "the interpolant (sorted mode) was not used"
            ref = reference(tuple(float(x) for x in t0 + OFFSETS_S), phi0, phim, gamma, t0)
            at = np.searchsorted(t, t0 + OFFSETS_S)
            with mp.workdps(50):
                h_inf = mp.mpf(phi0) * mp.mpf(0.04) / mp.mpf(phim)      # as in reference()
                for i, (hr, dr) in zip(at, ref):
                    for name, got, want in (("h", state.height_m, hr), ("dh", state.plasma_layer_m, dr),
                                            ("w", state.w, hr / h_inf - 1), ("d", state.d, dr / h_inf)):
                        err = abs(float((mp.mpf(float(got[i])) - want) / want))
                        worst[name] = max(worst[name], err)
        assert max(worst.values()) <= rtol, (rtol, worst)


def test_binary_search_on_unsorted_input_equals_the_sorted_walk(monkeypatch):
    # Unsorted times go to the interpolant's bisection mode without a sort; every value equals the sorted route's
    # (forward walk) bit for bit (same reduced times, same node range, same interval per point), also before t0
    # and fully packed.
    calls = count_interpolate_calls(monkeypatch)
    params = collapse.validate_parameters(phi0=0.05, phim=1.0, gamma=1e-4, t0_s=3600.0, **PAPER)
    t = np.concatenate([[0.0, 3600.0, -1.0, 1e300], 3600.0 + np.geomspace(1e-3, 1e8, 2996)])
    ref = collapse.solve(t, params, rtol=1e-10)                 # sorted except the first four: one bisection call
    sorted_ref = collapse.solve(np.sort(t), params, rtol=1e-10)
    assert calls == [False, True]
    order = np.argsort(t, kind="stable")
    for name in ("height_m", "plasma_layer_m", "w", "d", "tau"):
        np.testing.assert_array_equal(getattr(ref, name)[order], getattr(sorted_ref, name))
    assert ref.height_m[2] == 0.04 and ref.tau[2] == 0.0 and ref.height_m[3] == params.final_height_m


def test_compiled_without_a_writable_cache_directory(monkeypatch):
    # A read-only package directory and no writable user cache directory (nor NUMBA_CACHE_DIR): numba finds no
    # cache locator and raises RuntimeError at decoration; _jit then compiles in memory instead of failing.
    import numba.core.caching

    monkeypatch.setattr(numba.core.caching.CacheImpl, "_locator_classes", [])
    monkeypatch.setattr(numba.core.config, "CACHE_LOCATOR_CLASSES", "")

    def ident(x):
        return x

    with pytest.raises(RuntimeError, match="no locator"):         # numba alone fails at decoration (import)
        numba.njit(cache=True)(ident)
    compiled = collapse._jit(collapse._count_below.py_func)
    assert isinstance(compiled._cache, numba.core.caching.NullCache)
    x = np.array([0.0, 1.0, 1.0, 2.0])
    assert compiled(x, 1.0, False) == 3 and compiled(x, 1.0, True) == 1
