"""The numba kernel of `modalsuper.response.penalty_wall`: central difference with penalty contact.

Arrays in, arrays out, no validation (the public wrapper validates). The mass
is diagonal (``minv``, ``md``) except a small dense block on the rows ``blk``
(the rigid insert's free motions), given as ``B`` and its inverse ``Binv``.
Sparse matrices come as CSR triples ``(indptr, indices, data)``.
"""

from __future__ import annotations

import numpy as np

from .._numba import NJIT, njit

__all__ = ["cd_penalty", "accel", "kinetic"]


@njit(**NJIT)
def accel(q, Kp, Ki, Kx, Wp, Wi, Wx, g0, kpen, minv, blk, Binv, Ku, r, a):
    """``a = M^-1 (W^T lambda - K q)``, ``lambda_i = k_i max(-g_i, 0)``, ``g = g0 + W q``.

    Writes ``Ku = K q``, ``r`` (the force) and ``a``; returns the total
    contact force, the smallest gap and the penalty energy.
    """
    n = q.size
    for i in range(n):
        s = 0.0
        for p in range(Kp[i], Kp[i + 1]):
            s += Kx[p] * q[Ki[p]]
        Ku[i] = s
        r[i] = -s
    ftot = 0.0
    gmin = np.inf
    epen = 0.0
    for i in range(g0.size):
        g = g0[i]
        for p in range(Wp[i], Wp[i + 1]):
            g += Wx[p] * q[Wi[p]]
        if g < gmin:
            gmin = g
        if g < 0.0:
            lam = -kpen[i] * g
            ftot += lam
            epen -= 0.5 * lam * g
            for p in range(Wp[i], Wp[i + 1]):
                r[Wi[p]] += Wx[p] * lam
    for i in range(n):
        a[i] = minv[i] * r[i]
    nb = blk.size
    for j in range(nb):
        s = 0.0
        for m in range(nb):
            s += Binv[j, m] * r[blk[m]]
        a[blk[j]] = s
    return ftot, gmin, epen


@njit(**NJIT)
def kinetic(v, md, blk, B):
    """``1/2 v^T M v`` for the diagonal-plus-block mass."""
    e = 0.0
    for i in range(v.size):
        e += md[i] * v[i] * v[i]
    nb = blk.size
    for j in range(nb):
        for m in range(nb):
            e += v[blk[j]] * B[j, m] * v[blk[m]]
    return 0.5 * e


@njit(**NJIT)
def _rows(Cp, Ci, Cx, x, out, col):
    for i in range(Cp.size - 1):
        s = 0.0
        for p in range(Cp[i], Cp[i + 1]):
            s += Cx[p] * x[Ci[p]]
        out[i, col] = s


@njit(**NJIT)
def cd_penalty(q, v, dt, n_steps, save_every, Kp, Ki, Kx, Wp, Wi, Wx, g0, kpen, minv, md,
               blk, B, Binv, Cp, Ci, Cx, f_step, g_step, kin, strain, pen, y_u, y_v):
    """Central difference (velocity form) over n_steps; q, v end at the last step.

    Per step k = 0 .. n_steps: the total force ``f_step[k]`` and smallest gap
    ``g_step[k]``; every `save_every` steps the energies and the rows C q,
    C v (C empty when ``Cp.size == 1``).
    """
    n = q.size
    Ku = np.empty(n)
    r = np.empty(n)
    a = np.empty(n)
    a_new = np.empty(n)
    h2 = 0.5 * dt * dt
    hh = 0.5 * dt
    for k in range(n_steps + 1):
        if k > 0:
            for i in range(n):
                q[i] += dt * v[i] + h2 * a[i]
        f, gmin, ep = accel(q, Kp, Ki, Kx, Wp, Wi, Wx, g0, kpen, minv, blk, Binv, Ku, r,
                            a_new)
        if k > 0:
            for i in range(n):
                v[i] += hh * (a[i] + a_new[i])
        for i in range(n):
            a[i] = a_new[i]
        f_step[k] = f
        g_step[k] = gmin
        if k % save_every == 0:
            s = k // save_every
            kin[s] = kinetic(v, md, blk, B)
            e = 0.0
            for i in range(n):
                e += q[i] * Ku[i]
            strain[s] = 0.5 * e
            pen[s] = ep
            if Cp.size > 1:
                _rows(Cp, Ci, Cx, q, y_u, s)
                _rows(Cp, Ci, Cx, v, y_v, s)
