"""Numba kernels: modal coordinates at any times, exact for piecewise-linear forcing.

Every mode obeys ``q_i'' + omega_i^2 q_i = p_i g_i(t)`` with ``q(0) = q0``,
``q'(0) = v0`` and piecewise-linear histories ``g_i`` on shared breakpoint
times ``tb_k`` (right-continuous, zero before ``tb[0]`` and from ``tb[-1]``
on; ``tb[k] == tb[k+1]`` is a jump). The values ``fb`` are a 2-D array
(n_f, K): one row shared by every mode (n_f = 1, a separable load ``F g(t)``)
or one row per mode (n_f = n_modes, e.g. a contact force whose distribution
changes in time, projected on the modes). These kernels take float64 arrays,
never validate (the wrappers in `modalsuper.response.modal` do) and allocate
nothing large.

One formula for every omega >= 0
--------------------------------
With ``tau`` the time since an anchor, the three functions

    A0(tau) = sin(w tau) / w               = tau sinc(w tau)
    A1(tau) = (1 - cos(w tau)) / w^2       = int_0^tau A0
    A2(tau) = (w tau - sin(w tau)) / w^3   = int_0^tau A1

give the free propagator ``[[cos, A0], [-w^2 A0, cos]]`` and the response to
a ramp ``f + s (t - t_k)`` started from rest,
``dq = f A1 + s A2``, ``dv = f A0 + s A1``. For ``|w tau| < 1`` they are
evaluated as ``tau * sin(x)/x``, ``tau^2 * S1(x)``, ``tau^3 * S2(x)`` with
the Taylor series ``S1 = sum (-1)^k x^2k / (2k+2)!``,
``S2 = sum (-1)^k x^2k / (2k+3)!`` (10 terms, truncation < 1e-19), so
``w = 0`` (the rigid modes of Theorem 1) is the limit, not a branch:
``A0 = tau, A1 = tau^2/2, A2 = tau^3/6``. For ``|w tau| >= 1`` the reduced
half angle ``h`` gives ``sin = 2 sin h cos h`` and ``1 - cos = 2 sin^2 h``
(no cancellation near multiples of 2 pi), and ``A2 = (x - sin x) / w^3``
(no cancellation for ``x >= 1``).

Phases for long times
---------------------
``w * tau`` is formed exactly as a double-double (Dekker's product of ``w``
and the double-double ``tau = t - t_k`` from Knuth's two-sum) and reduced
modulo 2 pi with a three-part Cody-Waite constant (``2 pi`` to 93 bits, the
first two parts with 20 significant bits, so ``n * C1`` and ``n * C2`` are
exact for ``|n| < 2^33`` periods). The reduced phase is then correct to
about 1e-16 rad for ``|w t|`` up to ~5e10 rad; beyond 2^33 periods the
reduction degrades gracefully (n*C1 rounds). No fastmath anywhere: these
error-free transformations rely on IEEE rounding being respected.

Uniform fast path
-----------------
`uniform_block` advances the state of all modes with the exact one-step
propagator of ``dt`` (two-by-two, which is the complex rotation by
``exp(i w dt)`` for ``w > 0`` and the shear ``[[1, dt], [0, 1]]`` for
``w = 0``), re-anchored with the exact formula every ``anchor_every``
samples, at every sample inside the force window and when the record crosses
it. Sample ``j`` is at the exact real time ``t0 + j dt`` (formed in
double-double), not at its float rounding.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import NJIT, njit

__all__ = [
    "two_sum", "two_prod", "reduce_phase", "trig", "segment_index", "breakpoint_states",
    "mode_state", "history_row", "modal_general", "uniform_block", "project_block", "ANCHOR_EVERY", "SMALL_PHASE",
]

#: 2 pi = C1 + C2 + C3 to ~93 bits (residual 5e-29); C1, C2 have 20
#: significant bits so n*C1, n*C2 are exact for |n| < 2**33.
TWO_PI_C1 = 6.2831878662109375
TWO_PI_C2 = -2.55903069046326e-06
TWO_PI_C3 = -6.605598148970637e-13
INV_TWO_PI = 1.0 / (2.0 * math.pi)

#: Below this |w tau| the series forms of A0, A1, A2 are used.
SMALL_PHASE = 1.0

#: Default re-anchoring interval of the uniform recurrence, samples.
ANCHOR_EVERY = 1024

_SPLITTER = 134217729.0  # 2**27 + 1 (Veltkamp split)

# Taylor coefficients: S1 = sum c1[k] y^k, S2 = sum c2[k] y^k, y = x^2
_C1 = np.array([(-1.0) ** k / math.factorial(2 * k + 2) for k in range(10)])
_C2 = np.array([(-1.0) ** k / math.factorial(2 * k + 3) for k in range(10)])


@njit(**NJIT)
def two_sum(a, b):
    """s + e == a + b exactly, s = fl(a + b) (Knuth)."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    return s, e


@njit(**NJIT)
def two_prod(a, b):
    """p + e == a * b exactly, p = fl(a * b) (Dekker; no FMA needed)."""
    p = a * b
    c = _SPLITTER * a
    ah = c - (c - a)
    al = a - ah
    c = _SPLITTER * b
    bh = c - (c - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


@njit(**NJIT)
def reduce_phase(ph, pl):
    """The double-double phase ph + pl reduced to about [-pi, pi] (Cody-Waite)."""
    n = math.floor(ph * INV_TWO_PI + 0.5)
    r = ph - n * TWO_PI_C1  # exact (Sterbenz)
    r = r - n * TWO_PI_C2   # n*C2 exact; rounding relative to |r|
    r = r - n * TWO_PI_C3
    return r + pl


@njit(**NJIT)
def _series(y, c):
    acc = c[9]
    for k in range(8, -1, -1):
        acc = acc * y + c[k]
    return acc


@njit(**NJIT)
def trig(w, th, tl, tk):
    """cos, sin, A0, A1, A2 of ``w * tau`` for ``tau = (th + tl) - tk``.

    Returns ``(c, s, A0, A1, A2, tau)``, ``tau`` rounded to double.
    """
    dh, dl = two_sum(th, -tk)
    dl = dl + tl
    tau = dh + dl
    p, e = two_prod(w, dh)
    e = e + w * dl
    x = p + e
    if abs(x) < SMALL_PHASE:
        s = math.sin(x)
        c = math.cos(x)
        if x == 0.0:
            a0 = tau
        else:
            a0 = tau * (s / x)
        y = x * x
        a1 = tau * tau * _series(y, _C1)
        a2 = tau * tau * tau * _series(y, _C2)
    else:
        # half angle: 1 - cos = 2 sin^2(r/2) keeps its relative accuracy near
        # multiples of 2 pi, at the cost of nothing (two calls either way)
        r = 0.5 * reduce_phase(p, e)
        sh = math.sin(r)
        ch = math.cos(r)
        s = 2.0 * sh * ch
        one_minus_c = 2.0 * sh * sh
        c = 1.0 - one_minus_c
        a0 = s / w
        a1 = one_minus_c / (w * w)
        a2 = (x - s) / (w * w * w)
    return c, s, a0, a1, a2, tau


@njit(**NJIT)
def trig_table(omega, h):
    """`trig` of every mode over one step h: rows c, s, A0, A1, A2, tau, shape (6, n_modes)."""
    out = np.empty((6, omega.size))
    for i in range(omega.size):
        c, s, a0, a1, a2, tau = trig(omega[i], h, 0.0, 0.0)
        out[0, i] = c
        out[1, i] = s
        out[2, i] = a0
        out[3, i] = a1
        out[4, i] = a2
        out[5, i] = tau
    return out


@njit(**NJIT)
def segment_index(tb, th, tl):
    """Index k of the segment holding time th + tl: tb[k] <= t < tb[k+1].

    -1 before tb[0]; len(tb) - 1 from tb[-1] on (and always -1 for no
    breakpoints). Equal breakpoints (a jump) resolve to the later one, so
    g is right-continuous.
    """
    K = tb.size
    if K == 0:
        return -1
    k = np.searchsorted(tb, th, side="right") - 1
    while k >= 0 and tb[k] == th and tl < 0.0:
        k -= 1
    return k


@njit(**NJIT)
def history_row(fb, i):
    """The row of `fb` (n_f, K) that drives mode i (row 0 when n_f == 1)."""
    return fb[i] if fb.shape[0] > 1 else fb[0]


@njit(**NJIT)
def breakpoint_states(omega, tb, fb, Qb, Vb):
    """State at each breakpoint of the response to g alone (p = 1, at rest at -inf).

    Parameters
    ----------
    omega : (n_modes,) rad/s
    tb : (K,) breakpoint times, s
    fb : (n_f, K) breakpoint values, n_f = 1 or n_modes (`history_row`)
    Qb, Vb : (n_modes, K) output, filled: q and q' at ``tb[k]`` (left limit
        equals right limit: q, q' are continuous).
    """
    n = omega.size
    K = tb.size
    for i in range(n):
        w = omega[i]
        f = history_row(fb, i)
        q = 0.0
        v = 0.0
        if K > 0:
            Qb[i, 0] = 0.0
            Vb[i, 0] = 0.0
        for k in range(K - 1):
            dh, dl = two_sum(tb[k + 1], -tb[k])
            if dh != 0.0 or dl != 0.0:
                c, s, a0, a1, a2, h = trig(w, tb[k + 1], 0.0, tb[k])
                slope = (f[k + 1] - f[k]) / h
                qn = c * q + a0 * v + f[k] * a1 + slope * a2
                vn = -w * w * a0 * q + c * v + f[k] * a0 + slope * a1
                q = qn
                v = vn
            Qb[i, k + 1] = q
            Vb[i, k + 1] = v


@njit(**NJIT)
def mode_state(w, q0, v0, p, tb, fb, Qi, Vi, th, tl, k):
    """q, q', q'' of one mode at time th + tl (segment index k from `segment_index`).

    ``fb`` (K,) is this mode's history (`history_row`), ``Qi, Vi`` its rows
    of `breakpoint_states`.
    """
    w2 = w * w
    c, s, a0, a1, a2, tau = trig(w, th, tl, 0.0)
    q = c * q0 + a0 * v0
    v = -w2 * a0 * q0 + c * v0
    a = -w2 * q
    K = tb.size
    if K > 0 and k >= 0 and p != 0.0:
        if k >= K - 1:
            c, s, a0, a1, a2, tau = trig(w, th, tl, tb[K - 1])
            Q = Qi[K - 1]
            V = Vi[K - 1]
            qf = c * Q + a0 * V
            vf = -w2 * a0 * Q + c * V
            af = -w2 * qf
        else:
            c, s, a0, a1, a2, tau = trig(w, th, tl, tb[k])
            h = two_sum(tb[k + 1], -tb[k])[0]
            slope = (fb[k + 1] - fb[k]) / h
            f = fb[k]
            Q = Qi[k]
            V = Vi[k]
            qh = c * Q + a0 * V
            qf = qh + f * a1 + slope * a2
            vf = -w2 * a0 * Q + c * V + f * a0 + slope * a1
            af = -w2 * qh + f * c + slope * a0
        q += p * qf
        v += p * vf
        a += p * af
    return q, v, a


@njit(**NJIT)
def modal_general(omega, q0, v0, p, tb, fb, Qb, Vb, t, out_q, out_v, out_a,
                  want_q, want_v, want_a):
    """q, q', q'' of every mode at arbitrary times.

    Parameters
    ----------
    omega, q0, v0, p : (n_modes,)
    tb : (K,) breakpoint times (K = 0: no force)
    fb : (n_f, K) breakpoint values (`history_row`)
    Qb, Vb : (n_modes, K) from `breakpoint_states`
    t : (n_t,) times, s, any order
    out_q, out_v, out_a : (n_modes, n_t) outputs (any shape if not wanted)
    want_q, want_v, want_a : bool
    """
    n_t = t.size
    kidx = np.empty(n_t, dtype=np.int64)
    for j in range(n_t):
        kidx[j] = segment_index(tb, t[j], 0.0)
    for i in range(omega.size):
        Qi = Qb[i]
        Vi = Vb[i]
        for j in range(n_t):
            q, v, a = mode_state(omega[i], q0[i], v0[i], p[i], tb, history_row(fb, i), Qi, Vi,
                                 t[j], 0.0, kidx[j])
            if want_q:
                out_q[i, j] = q
            if want_v:
                out_v[i, j] = v
            if want_a:
                out_a[i, j] = a


@njit(**NJIT)
def _grid_time(t0, dt, j):
    p, e = two_prod(float(j), dt)
    s, e2 = two_sum(t0, p)
    return two_sum(s, e + e2)


@njit(**NJIT)
def uniform_block(omega, q0, v0, p, tb, fb, Qb, Vb, t0, dt, j0, anchor_every, quantity,
                  sq, sv, X):
    """One quantity of all modes at samples ``t0 + j dt``, j = j0 .. j0 + n - 1.

    Parameters
    ----------
    omega, q0, v0, p : (n_modes,)
    tb, fb, Qb, Vb : as in `modal_general`
    t0, dt : float, s
    j0 : int, first sample index
    anchor_every : int, re-anchor when ``j % anchor_every == 0``
    quantity : int, 0 displacement, 1 velocity, 2 acceleration
    sq, sv : (n_modes,) work arrays (the recurrence state)
    X : (n, n_modes) output, C-contiguous (time-major: a GEMM operand)
    """
    n_modes = omega.size
    n = X.shape[0]
    K = tb.size
    # exact one-step propagator
    cR = np.empty(n_modes)
    sR = np.empty(n_modes)
    mR = np.empty(n_modes)
    w2 = np.empty(n_modes)
    for i in range(n_modes):
        w = omega[i]
        c, s, a0, a1, a2, tau = trig(w, dt, 0.0, 0.0)
        cR[i] = c
        sR[i] = a0
        mR[i] = -w * w * a0
        w2[i] = w * w
    prev_region = -2
    for jj in range(n):
        j = j0 + jj
        th, tl = _grid_time(t0, dt, j)
        k = segment_index(tb, th, tl)
        if K == 0 or k < 0:
            region = 0
        elif k >= K - 1:
            region = 2
        else:
            region = 1
        anchor = jj == 0 or j % anchor_every == 0 or region == 1 or region != prev_region
        prev_region = region
        row = X[jj]
        if anchor:
            for i in range(n_modes):
                q, v, a = mode_state(omega[i], q0[i], v0[i], p[i], tb, history_row(fb, i),
                                     Qb[i], Vb[i], th, tl, k)
                sq[i] = q
                sv[i] = v
                if quantity == 0:
                    row[i] = q
                elif quantity == 1:
                    row[i] = v
                else:
                    row[i] = a
        else:
            if quantity == 0:
                for i in range(n_modes):
                    qn = cR[i] * sq[i] + sR[i] * sv[i]
                    vn = mR[i] * sq[i] + cR[i] * sv[i]
                    sq[i] = qn
                    sv[i] = vn
                    row[i] = qn
            elif quantity == 1:
                for i in range(n_modes):
                    qn = cR[i] * sq[i] + sR[i] * sv[i]
                    vn = mR[i] * sq[i] + cR[i] * sv[i]
                    sq[i] = qn
                    sv[i] = vn
                    row[i] = vn
            else:
                for i in range(n_modes):
                    qn = cR[i] * sq[i] + sR[i] * sv[i]
                    vn = mR[i] * sq[i] + cR[i] * sv[i]
                    sq[i] = qn
                    sv[i] = vn
                    row[i] = -w2[i] * qn


@njit(**NJIT)
def project_block(X, CmT, Y, j0):
    """``Y[:, j0:j0+n] = (X @ CmT).T`` without BLAS (single thread, deterministic).

    Parameters
    ----------
    X : (n, n_modes) time-major block from `uniform_block`
    CmT : (n_modes, n_obs) modal observation rows, transposed
    Y : (n_obs, n_t) output
    j0 : int, column of the block's first sample

    Four samples share each load of a row of ``CmT``; the accumulation order
    over modes is fixed (no reassociation).
    """
    n, n_modes = X.shape
    n_obs = CmT.shape[1]
    acc = np.zeros((4, n_obs))
    jj = 0
    while jj + 4 <= n:
        acc[:] = 0.0
        for i in range(n_modes):
            x0 = X[jj, i]
            x1 = X[jj + 1, i]
            x2 = X[jj + 2, i]
            x3 = X[jj + 3, i]
            for o in range(n_obs):
                c = CmT[i, o]
                acc[0, o] += c * x0
                acc[1, o] += c * x1
                acc[2, o] += c * x2
                acc[3, o] += c * x3
        for k in range(4):
            for o in range(n_obs):
                Y[o, j0 + jj + k] = acc[k, o]
        jj += 4
    for r in range(jj, n):
        for o in range(n_obs):
            s = 0.0
            for i in range(n_modes):
                s += CmT[i, o] * X[r, i]
            Y[o, j0 + r] = s
