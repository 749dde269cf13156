"""Oracle tests of the response kernels (`modalsuper.response._kernels`).

The reference is `tests.naive.duhamel_mp`: the closed-form Duhamel integral
written with complex exponentials, evaluated with mpmath at 100 digits from
the exact values of the float64 inputs. Errors are measured against
`tests.naive.amplitude_scale` (a rigorous bound of each mode's values).
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath as mp
import numpy as np
import pytest

from modalsuper.response import _kernels as K
from modalsuper import tolerances as tol

from . import naive

OMEGAS = (0.0, 1e-9, 1e-3, 1.0, 1e3, 1e6)


def _pulse(kind, start, duration, rng):
    """Breakpoints of test forces: a sampled half-sine with noise, a jumpy table."""
    if kind == "smooth":
        u = np.linspace(0.0, 1.0, 7)
        f = np.sin(np.pi * u) + 0.2 * rng.standard_normal(u.size)
        f[0] = f[-1] = 0.0
    elif kind == "jumps":  # starts and ends with a jump, a jump in the middle
        u = np.array([0.0, 0.3, 0.5, 0.5, 0.8, 1.0])
        f = np.array([0.7, -0.4, 1.3, -0.9, 0.2, 0.5])
    else:  # rectangle
        u = np.array([0.0, 1.0])
        f = np.array([1.0, 1.0])
    return start + u * duration, f


def _general(omega, q0, v0, p, tb, fb, t):
    omega, q0, v0, p = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (omega, q0, v0, p))
    n = omega.size
    Qb = np.zeros((n, tb.size))
    Vb = np.zeros((n, tb.size))
    fb = np.atleast_2d(fb)
    K.breakpoint_states(omega, tb, fb, Qb, Vb)
    out = [np.empty((n, t.size)) for _ in range(3)]
    K.modal_general(omega, q0, v0, p, tb, fb, Qb, Vb, t, *out, True, True, True)
    return out, Qb, Vb


def _times(tb, T, duration):
    inside = tb[0] + duration * np.array([0.0, 0.13, 0.5, 0.77, 0.999])
    after = tb[-1] + T * np.array([1e-6, 0.25, 3.7, 1e3 + 0.1, 1e5 + 0.37, 1e7 + 0.77])
    return np.concatenate([[0.0, 0.5 * tb[0]], tb, inside, after])


def _check_grid(omegas, durations, kinds, starts, seed=0):
    """Worst error / scale over the grid, for (q, q', q'')."""
    rng = np.random.default_rng(seed)
    worst = np.zeros(3)
    where = [None] * 3
    for w in omegas:
        T = 1.0 if w == 0 else 2 * np.pi / w  # reference period (1 s for rigid modes)
        for dur_p in durations:
            for kind in kinds:
                for start_p in starts:
                    tb, fb = _pulse(kind, start_p * T, dur_p * T, rng)
                    q0, v0, p = 0.3, 0.7 * (w if w > 0 else 1.0), -1.3
                    t = _times(tb, T, dur_p * T)
                    (Q, V, A), _, _ = _general(w, q0, v0, p, tb, fb, t)
                    for j, tj in enumerate(t):
                        ref = naive.duhamel_mp(w, q0, v0, p, tb, fb, tj)
                        sc = naive.amplitude_scale(w, q0, v0, p, tb, fb, tj)
                        for m, got in enumerate((Q[0, j], V[0, j], A[0, j])):
                            e = abs(got - ref[m]) / sc[m]
                            if e > worst[m]:
                                worst[m] = e
                                where[m] = (w, dur_p, kind, start_p, tj / T)
    return worst, where


def test_kernel_matches_mpmath_over_the_grid():
    worst, where = _check_grid(OMEGAS, (1e-9, 1e-3, 1.0, 1e3), ("jumps", "smooth"), (0.25,))
    assert np.all(worst <= tol.KERNEL_RTOL), (worst, where)


@pytest.mark.slow
def test_kernel_matches_mpmath_full_sweep():
    worst, where = _check_grid(OMEGAS, (1e-9, 1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3),
                               ("jumps", "smooth", "rect"), (0.0, 0.25, 1e4), seed=1)
    assert np.all(worst <= tol.KERNEL_RTOL), (worst, where)


def test_naive_closed_form_agrees_with_quadrature():
    """The oracle itself: complex-exponential closed form against mp.quad."""
    rng = np.random.default_rng(3)
    for w in (0.0, 0.7, 20.0):
        tb, fb = _pulse("jumps", 0.1, 0.9, rng)
        for t in (0.35, 0.6, 2.5):
            a = naive.duhamel_mp(w, 0.2, -0.4, 1.1, tb, fb, t)
            b = naive.duhamel_quad(w, 0.2, -0.4, 1.1, tb, fb, t)
            assert abs(a[0] - b[0]) <= 1e-14 * (1 + abs(a[0]))
            assert abs(a[1] - b[1]) <= 1e-14 * (1 + abs(a[1]))


def test_acceleration_satisfies_the_equation_of_motion():
    rng = np.random.default_rng(4)
    tb, fb = _pulse("jumps", 0.2, 0.5, rng)
    t = np.linspace(0.0, 2.0, 201)
    omega = np.array([0.0, 3.0, 40.0])
    (Q, V, A), _, _ = _general(omega, [1.0, 0.1, -0.2], [0.5, 1.0, 3.0], [1.0, -2.0, 0.5], tb, fb,
                               t)
    g = np.array([naive.pl_value(tb, fb, x) for x in t])
    p = np.array([1.0, -2.0, 0.5])
    resid = A + omega[:, None] ** 2 * Q - p[:, None] * g[None]
    assert np.abs(resid).max() <= 1e-12 * (np.abs(A).max() + np.abs(omega[:, None] ** 2 * Q).max())


def test_one_formula_from_zero_to_tiny_omega():
    """w = 0 is the limit of the elastic formula: a subnormal w gives the same numbers."""
    rng = np.random.default_rng(5)
    tb, fb = _pulse("smooth", 0.1, 0.4, rng)
    t = np.array([0.0, 0.2, 0.35, 0.6, 10.0, 1e6])
    a, _, _ = _general(0.0, 0.3, 0.7, 1.1, tb, fb, t)
    for w in (5e-324, 1e-300, 1e-150, 1e-20):
        b, _, _ = _general(w, 0.3, 0.7, 1.1, tb, fb, t)
        assert np.allclose(a[0], b[0], rtol=1e-15, atol=0), w
        assert np.allclose(a[1], b[1], rtol=1e-15, atol=0), w
        # q'' differs by the physical -w^2 q
        assert np.allclose(a[2], b[2], rtol=1e-15, atol=2 * w**2 * np.abs(b[0]).max()), w


# -- error-free transformations --------------------------------------------------------
def test_two_prod_and_two_sum_are_exact():
    rng = np.random.default_rng(6)
    for _ in range(200):
        a, b = rng.standard_normal(2) * 10.0 ** rng.uniform(-8, 8, 2)
        p, e = K.two_prod(a, b)
        assert Fraction(p) + Fraction(e) == Fraction(a) * Fraction(b)
        s, e = K.two_sum(a, b)
        assert Fraction(s) + Fraction(e) == Fraction(a) + Fraction(b)


def test_cody_waite_constant_and_reduction():
    with mp.workdps(60):
        two_pi = 2 * mp.pi
        c = mp.mpf(K.TWO_PI_C1) + mp.mpf(K.TWO_PI_C2) + mp.mpf(K.TWO_PI_C3)
        assert abs(c - two_pi) < 1e-27
        rng = np.random.default_rng(7)
        for ph in np.concatenate([rng.uniform(0, 1e3, 20), rng.uniform(1e6, 5e10, 40)]):
            r = K.reduce_phase(ph, 0.0)
            exact = mp.mpf(ph) - two_pi * mp.nint(mp.mpf(ph) / two_pi)
            assert abs(r - exact) < 4e-15, ph


def test_segment_index_is_right_continuous():
    tb = np.array([0.0, 1.0, 1.0, 2.0])
    assert [K.segment_index(tb, x, 0.0) for x in (-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0)] == [
        -1, 0, 0, 2, 2, 3, 3]
    assert K.segment_index(tb, 1.0, -1e-20) == 0
    assert K.segment_index(np.zeros(0), 1.0, 0.0) == -1


# -- the uniform fast path ---------------------------------------------------------------
def _uniform(omega, q0, v0, p, tb, fb, t0, dt, n_t, quantity, anchor_every=1024, chunk=None):
    n = omega.size
    Qb = np.zeros((n, tb.size))
    Vb = np.zeros((n, tb.size))
    fb = np.atleast_2d(fb)
    K.breakpoint_states(omega, tb, fb, Qb, Vb)
    chunk = chunk or anchor_every
    out = np.empty((n_t, n))
    sq, sv = np.empty(n), np.empty(n)
    for j0 in range(0, n_t, chunk):
        m = min(chunk, n_t - j0)
        K.uniform_block(omega, q0, v0, p, tb, fb, Qb, Vb, t0, dt, j0, anchor_every, quantity,
                        sq, sv, out[j0:j0 + m])
    return out.T


@pytest.mark.parametrize("anchor_every,chunk", [(1024, 1024), (1024, 4096), (7, 7 * 50), (1, 64)])
def test_uniform_path_matches_general(anchor_every, chunk):
    rng = np.random.default_rng(8)
    omega = np.concatenate([[0.0, 0.0], np.sort(rng.uniform(1.0, 3e4, 30)), [7e4]])
    n = omega.size
    q0, v0, p = rng.standard_normal(n), rng.standard_normal(n) * 100, rng.standard_normal(n)
    dt = 2.0**-15  # dyadic: t0 + j dt is exact in float64, so both paths see the same times
    tb, fb = _pulse("jumps", 1500 * dt + 0.3 * dt, 300.7 * dt, rng)
    n_t = 5000
    t = dt * np.arange(n_t)
    (Q, V, A), _, _ = _general(omega, q0, v0, p, tb, fb, t)
    for code, ref in enumerate((Q, V, A)):
        got = _uniform(omega, q0, v0, p, tb, fb, 0.0, dt, n_t, code, anchor_every, chunk)
        err = np.abs(got - ref).max(axis=1) / np.abs(ref).max(axis=1)
        assert err.max() <= tol.FAST_PATH_RTOL, (code, err.max())


def test_uniform_path_long_record_far_from_origin():
    """2^20 samples (1024 re-anchorings), starting ~1e7 periods after t = 0."""
    rng = np.random.default_rng(9)
    omega = np.array([0.0, 2.0, 311.0, 5e3, 5e4])
    n = omega.size
    q0, v0, p = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
    tb, fb = _pulse("smooth", 0.125, 0.0625, rng)
    dt = 2.0**-14
    t0 = 2.0**10  # the w = 5e4 mode is ~8e6 periods in
    n_t = 2**20
    pick = np.unique(np.concatenate([np.arange(0, n_t, 997), np.arange(n_t - 3000, n_t),
                                     np.arange(1020, 1030)]))
    (Q, V, A), _, _ = _general(omega, q0, v0, p, tb, fb, t0 + dt * pick)
    for code, ref in ((0, Q), (1, V)):
        got = _uniform(omega, q0, v0, p, tb, fb, t0, dt, n_t, code)[:, pick]
        err = np.abs(got - ref).max(axis=1) / np.abs(ref).max(axis=1)
        assert err.max() <= tol.FAST_PATH_RTOL, (code, err)


def test_uniform_path_uses_exact_grid_times():
    """Non-dyadic step: sample j is at the real time t0 + j dt (checked with mpmath)."""
    w, q0, v0 = 2.0e4, 1.0, 0.0
    t0, dt, n_t = 0.1, 1e-4, 60000
    got = _uniform(np.array([w]), np.array([q0]), np.array([v0]), np.zeros(1), np.zeros(0),
                   np.zeros(0), t0, dt, n_t, 0)[0]
    with mp.workdps(40):
        for j in (0, 1, 1023, 1024, 1025, 33333, n_t - 1):
            ref = mp.cos(mp.mpf(w) * (mp.mpf(t0) + j * mp.mpf(dt)))
            assert abs(got[j] - float(ref)) < 1e-12, j


def test_project_block_matches_matmul():
    rng = np.random.default_rng(10)
    X = rng.standard_normal((1027, 37))
    C = rng.standard_normal((18, 37))
    Y = np.zeros((18, 2000))
    K.project_block(X, np.ascontiguousarray(C.T), Y, 500)
    assert np.allclose(Y[:, 500:1527], C @ X.T, rtol=1e-13, atol=1e-13)
    assert not Y[:, :500].any() and not Y[:, 1527:].any()


def test_breakpoint_states_match_mpmath():
    rng = np.random.default_rng(11)
    tb, fb = _pulse("jumps", 0.05, 0.3, rng)
    omega = np.array([0.0, 1.0, 77.0])
    _, Qb, Vb = _general(omega, np.zeros(3), np.zeros(3), np.ones(3), tb, fb, np.zeros(1))
    for i, w in enumerate(omega):
        for k, tk in enumerate(tb):
            ref = naive.duhamel_mp(w, 0.0, 0.0, 1.0, tb, fb, tk)
            sc = naive.amplitude_scale(w, 0.0, 0.0, 1.0, tb, fb, tk)
            assert abs(Qb[i, k] - ref[0]) <= tol.KERNEL_RTOL * sc[0]
            assert abs(Vb[i, k] - ref[1]) <= tol.KERNEL_RTOL * sc[1]
    assert math.isfinite(Qb.sum())


def test_many_segments_chain_without_drift():
    """A 1e-6 half-sine interpolant (~1300 segments): chained breakpoint states stay exact."""
    from modalsuper.loads import HalfSine

    pl = HalfSine(start=0.0, duration=1.0, impulse=1.0).piecewise_linear()
    assert pl.n_segments > 1000
    omega = np.array([0.0, 2.0, 300.0, 1e5])
    t = np.array([0.5, 1e4 + 0.3])
    (Q, V, _), _, _ = _general(omega, np.zeros(4), np.zeros(4), np.ones(4), pl.t, pl.f, t)
    for i, w in enumerate(omega):
        for j, tj in enumerate(t):
            ref = naive.duhamel_mp(w, 0.0, 0.0, 1.0, pl.t, pl.f, tj, dps=60)
            sc = naive.amplitude_scale(w, 0.0, 0.0, 1.0, pl.t, pl.f, tj)
            assert abs(Q[i, j] - ref[0]) <= tol.KERNEL_RTOL * sc[0], (w, tj)
            assert abs(V[i, j] - ref[1]) <= tol.KERNEL_RTOL * sc[1], (w, tj)


def test_trig_table_is_trig_mode_by_mode():
    """trig_table (the contact step's coefficients in one call) equals trig per mode, bit for
    bit, rigid modes (omega = 0) and large phases included."""
    from modalsuper.response import _kernels as kern

    omega = np.array([0.0, 0.0, 1e-9, 0.7, 3.0, 250.0, 2.0e4])
    for h in (1e-4, 0.37, 12.5):
        table = kern.trig_table(omega, h)
        want = np.array([kern.trig(float(w), h, 0.0, 0.0) for w in omega]).T
        np.testing.assert_array_equal(table, want)
