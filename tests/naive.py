"""Slow, obviously right references for the response kernels (STUMPY style).

Everything here is written for clarity, not speed: scalar loops, mpmath at
high precision, no shared code with `modalsuper.response._kernels`.

- `pl_value`: the piecewise-linear force, right-continuous, zero outside.
- `duhamel_mp`: q, q', q'' of ``q'' + w^2 q = p g(t)``, ``q(0) = q0,
  q'(0) = v0`` from the closed-form Duhamel integral written with complex
  exponentials (a different route from the kernels' A0/A1/A2 functions),
  evaluated in mpmath at `dps` digits from the exact values of the float64
  inputs. ``w = 0`` uses the polynomial formulas of Theorem 1.
- `duhamel_quad`: the same integral by mpmath numerical quadrature (an
  independent check of `duhamel_mp` for moderate parameters).
- `amplitude_scale`: the scale the kernel errors are measured against.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np


def pl_value(tb, fb, t):
    """g(t) of breakpoints (tb, fb): right-continuous, 0 before tb[0] and from tb[-1] on."""
    K = len(tb)
    if K == 0 or t < tb[0] or t >= tb[-1]:
        return 0.0
    for k in range(K - 1):
        if tb[k] <= t < tb[k + 1]:
            return fb[k] + (fb[k + 1] - fb[k]) * (t - tb[k]) / (tb[k + 1] - tb[k])
    raise AssertionError("unreachable")


def _pl_value_mp(tb, fb, t):
    K = len(tb)
    if K == 0 or t < tb[0] or t >= tb[-1]:
        return mp.mpf(0)
    for k in range(K - 1):
        if tb[k] <= t < tb[k + 1]:
            return fb[k] + (fb[k + 1] - fb[k]) * (t - tb[k]) / (tb[k + 1] - tb[k])
    raise AssertionError("unreachable")


def duhamel_mp(w, q0, v0, p, tb, fb, t, dps=100):
    """Exact (q, q', q'') at time t, as Python floats, from a `dps`-digit evaluation.

    Parameters are float64 scalars (w rad/s, q0, v0, p, t s) and sequences
    tb (s, nondecreasing) and fb of the force breakpoints.
    """
    with mp.workdps(dps):
        w, q0, v0, p, t = (mp.mpf(float(x)) for x in (w, q0, v0, p, t))
        tb = [mp.mpf(float(x)) for x in tb]
        fb = [mp.mpf(float(x)) for x in fb]
        if w == 0:
            q = q0 + v0 * t
            v = v0
        else:
            q = q0 * mp.cos(w * t) + v0 * mp.sin(w * t) / w
            v = -q0 * w * mp.sin(w * t) + v0 * mp.cos(w * t)
        qf = mp.mpf(0)
        vf = mp.mpf(0)
        for k in range(len(tb) - 1):
            a, b = tb[k], tb[k + 1]
            if b == a or t <= a:
                continue
            bb = min(b, t)
            s = (fb[k + 1] - fb[k]) / (b - a)
            if w == 0:
                T, h, f = t - a, bb - a, fb[k]
                qf += T * f * h + (T * s - f) * h**2 / 2 - s * h**3 / 3
                vf += f * h + s * h**2 / 2
            else:
                alpha, beta = fb[k] - s * a, s
                j = mp.mpc(0, 1)

                def G(tau):
                    return mp.exp(-j * w * tau) * (alpha * j / w + beta * (j * tau / w + 1 / w**2))

                Z = mp.exp(j * w * t) * (G(bb) - G(a))
                qf += Z.imag / w
                vf += Z.real
        q += p * qf
        v += p * vf
        acc = -w**2 * q + p * _pl_value_mp(tb, fb, t)
        return float(q), float(v), float(acc)


def duhamel_quad(w, q0, v0, p, tb, fb, t, dps=30):
    """(q, q') at time t by mpmath quadrature of the Duhamel integral (moderate cases)."""
    with mp.workdps(dps):
        w, q0, v0, p, t = (mp.mpf(float(x)) for x in (w, q0, v0, p, t))
        tb = [mp.mpf(float(x)) for x in tb]
        fb = [mp.mpf(float(x)) for x in fb]

        def kq(s):
            return (t - s) if w == 0 else mp.sin(w * (t - s)) / w

        def kv(s):
            return mp.mpf(1) if w == 0 else mp.cos(w * (t - s))

        if w == 0:
            q, v = q0 + v0 * t, v0
        else:
            q = q0 * mp.cos(w * t) + v0 * mp.sin(w * t) / w
            v = -q0 * w * mp.sin(w * t) + v0 * mp.cos(w * t)
        for k in range(len(tb) - 1):
            a, b = tb[k], tb[k + 1]
            if b == a or t <= a:
                continue
            bb = min(b, t)

            def g(s, k=k, a=a, b=b):
                return fb[k] + (fb[k + 1] - fb[k]) * (s - a) / (b - a)

            n_sub = 1 if w == 0 else int(mp.ceil((bb - a) * w / mp.pi)) + 1
            pts = mp.linspace(a, bb, n_sub + 1)
            q += p * mp.quad(lambda s: kq(s) * g(s), pts)
            v += p * mp.quad(lambda s: kv(s) * g(s), pts)
        return float(q), float(v)


def amplitude_scale(w, q0, v0, p, tb, fb, t):
    """Scale (for q, q', q'') against which kernel errors are measured.

    With ``L(tau) = min(|tau|, 1/w)`` (``|tau|`` for ``w = 0``), the force's
    absolute impulse ``J = int |g|`` (bounded by the trapezoid of ``|f_k|``),
    total variation ``TV = |f_0| + sum |f_k+1 - f_k| + |f_last|`` (jumps at
    both ends included) and largest value ``gmax``::

        scale_q  = |q0| + |v0| L(t) + |p| min(J L(t - tb0), 2 TV / w^2)
        scale_v  = |q0| w + |v0| + |p| min(J, TV / w)
        scale_a  = w^2 scale_q + |p| gmax

    Each is a rigorous bound of the corresponding exact quantity
    (``|int sin(w(t-s))/w g| <= J L`` and, integrating by parts,
    ``<= 2 TV / w^2``), so an error below 1e-13 of it is an error below
    1e-13 of the largest value the mode can take, whether the mode is rigid,
    slow, fast, forced by a short or a long pulse.
    """
    tb = np.asarray(tb, dtype=float)
    fb = np.asarray(fb, dtype=float)
    if tb.size:
        J = float(np.sum(0.5 * (np.abs(fb[1:]) + np.abs(fb[:-1])) * np.diff(tb)))
        TV = abs(fb[0]) + float(np.sum(np.abs(np.diff(fb)))) + abs(fb[-1])
        gmax = float(np.max(np.abs(fb)))
        tf = max(t - tb[0], 0.0)
    else:
        J = TV = gmax = tf = 0.0

    def L(tau):
        return abs(tau) if w == 0 else min(abs(tau), 1.0 / w)

    if w == 0:
        fq, fv = J * L(tf), J
    else:
        fq, fv = min(J * L(tf), 2 * TV / w**2), min(J, TV / w)
    sq = abs(q0) + abs(v0) * L(t) + abs(p) * fq
    sv = abs(q0) * w + abs(v0) + abs(p) * fv
    sa = w**2 * sq + abs(p) * gmax
    return sq, sv, sa


def uniform_naive(general, t0, dt, n):
    """Reference for the uniform path: the general evaluation at each exact sample time."""
    return general(t0 + dt * np.arange(n))
