"""numba kernels of the coupled floating frame (`modalsuper.floating.coupled`): arrays in, arrays out.

State ``y = (e0, e1, e2, e3, l_1, l_2, l_3, q_1..q_N, p_1..p_N)``: the unit
quaternion of R (scalar first), the angular momentum in body axes, the
elastic modal coordinates and their conjugate momenta ``p = q' + H(q)^T w``.
The inertia invariants (``S0``, ``C1``, ``C2``, ``B``, ``G``) are those of
`modalsuper.floating.coupled.InertiaInvariants`. No validation here.
"""

from __future__ import annotations

import numpy as np

from .._numba import NJIT, njit


@njit(**NJIT)
def _solve3(A, b):
    """Solve the symmetric 3x3 system A x = b (Cramer's rule on the cofactors)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    c10 = A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]
    c11 = A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]
    c12 = A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]
    c20 = A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]
    c21 = A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]
    c22 = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    x = np.empty(3)
    x[0] = (c00 * b[0] + c10 * b[1] + c20 * b[2]) / det
    x[1] = (c01 * b[0] + c11 * b[1] + c21 * b[2]) / det
    x[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det
    return x


@njit(**NJIT)
def _contract(q, C2):
    """D_i = sum_j q_j C2_ij (N, 3, 3): the one pass over C2 that S(q) and the centrifugal
    force both need (S(q) = S0 + sum_i q_i (C1_i + C1_i^T + D_i))."""
    n = q.shape[0]
    D = np.zeros((n, 3, 3))
    for i in range(n):
        for j in range(n):
            qj = q[j]
            if qj != 0.0:
                for c in range(3):
                    for d in range(3):
                        D[i, c, d] += qj * C2[i, j, c, d]
    return D


@njit(**NJIT)
def _inertia_h_from(q, D, S0, C1, B, G):
    """J(q) and H(q) from D = `_contract`(q, C2) (`_inertia_and_h` when D is known)."""
    n = q.shape[0]
    S = S0.copy()
    for i in range(n):
        qi = q[i]
        for c in range(3):
            for d in range(3):
                S[c, d] += qi * (C1[i, c, d] + C1[i, d, c] + D[i, c, d])
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    J = -0.5 * (S + S.T)
    for c in range(3):
        J[c, c] += tr
    H = B.copy()
    for k in range(3):
        for i in range(n):
            if q[i] != 0.0:
                for j in range(n):
                    H[k, j] += q[i] * G[k, i, j]
    return J, H


@njit(**NJIT)
def _inertia_and_h(q, S0, C1, C2, B, G):
    """J(q) (3, 3) and H(q) (3, N): T = w.J w / 2 + w.H q' + q'.q' / 2."""
    return _inertia_h_from(q, _contract(q, C2), S0, C1, B, G)


@njit(**NJIT)
def _velocities(y, S0, C1, C2, B, G):
    """Body angular velocity w (3,) and q' (N,) from the state: the mass matrix solve."""
    n = C1.shape[0]
    q = y[7:7 + n]
    p = y[7 + n:7 + 2 * n]
    J, H = _inertia_and_h(q, S0, C1, C2, B, G)
    A = J - H @ H.T
    w = _solve3(A, y[4:7] - H @ p)
    qd = p - H.T @ w
    return w, qd, J, H


@njit(**NJIT)
def _rates(y, omega2, S0, C1, C2, B, G):
    """dy/dt of the coupled floating frame (see the module docstring)."""
    n = C1.shape[0]
    q = y[7:7 + n]
    D = _contract(q, C2)
    J, H = _inertia_h_from(q, D, S0, C1, B, G)
    w = _solve3(J - H @ H.T, y[4:7] - H @ y[7 + n:7 + 2 * n])
    qd = y[7 + n:7 + 2 * n] - H.T @ w
    l = y[4:7]
    out = np.empty_like(y)
    e0, e1, e2, e3 = y[0], y[1], y[2], y[3]
    # e' = e (x) (0, w) / 2
    out[0] = -0.5 * (e1 * w[0] + e2 * w[1] + e3 * w[2])
    out[1] = 0.5 * (e0 * w[0] + e2 * w[2] - e3 * w[1])
    out[2] = 0.5 * (e0 * w[1] + e3 * w[0] - e1 * w[2])
    out[3] = 0.5 * (e0 * w[2] + e1 * w[1] - e2 * w[0])
    # l' = l x w
    out[4] = l[1] * w[2] - l[2] * w[1]
    out[5] = l[2] * w[0] - l[0] * w[2]
    out[6] = l[0] * w[1] - l[1] * w[0]
    # p' = dT/dq - omega^2 q: centrifugal (C1 + C2 q) : (|w|^2 I - w w^T), gyroscopic G(w) q'
    W = -np.outer(w, w)
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    for c in range(3):
        W[c, c] += ww
    for i in range(n):
        f = 0.0
        for c in range(3):
            for d in range(3):
                f += (C1[i, c, d] + D[i, c, d]) * W[c, d]
        g = 0.0
        for k in range(3):
            for j in range(n):
                g += w[k] * G[k, i, j] * qd[j]
        out[7 + i] = qd[i]
        out[7 + n + i] = f + g - omega2[i] * q[i]
    return out


@njit(**NJIT)
def _accelerations(y, omega2, S0, C1, C2, B, G):
    """Body angular acceleration w' (3,) and q'' (N,): d/dt of the mass-matrix relation."""
    n = C1.shape[0]
    w, qd, J, H = _velocities(y, S0, C1, C2, B, G)
    dy = _rates(y, omega2, S0, C1, C2, B, G)
    q = y[7:7 + n]
    Sd = np.zeros((3, 3))
    for i in range(n):
        for c in range(3):
            for d in range(3):
                Sd[c, d] += qd[i] * (C1[i, c, d] + C1[i, d, c])
        for j in range(n):
            a = qd[i] * q[j] + q[i] * qd[j]
            for c in range(3):
                for d in range(3):
                    Sd[c, d] += a * C2[i, j, c, d]
    tr = Sd[0, 0] + Sd[1, 1] + Sd[2, 2]
    Jd = -0.5 * (Sd + Sd.T)
    for c in range(3):
        Jd[c, c] += tr
    Hd = np.zeros((3, n))
    for k in range(3):
        for i in range(n):
            for j in range(n):
                Hd[k, j] += qd[i] * G[k, i, j]
    r1 = dy[4:7] - Jd @ w - Hd @ qd
    r2 = dy[7 + n:] - Hd.T @ w
    wd = _solve3(J - H @ H.T, r1 - H @ r2)
    return wd, r2 - H.T @ wd


@njit(**NJIT)
def _velocities_many(Y, S0, C1, C2, B, G):
    """`_velocities` over the rows of Y (n_t, 7 + 2N): w (n_t, 3), q' (n_t, N)."""
    n_t, n = Y.shape[0], C1.shape[0]
    W = np.empty((n_t, 3))
    QD = np.empty((n_t, n))
    for t in range(n_t):
        w, qd, _, _ = _velocities(Y[t], S0, C1, C2, B, G)
        W[t] = w
        QD[t] = qd
    return W, QD


@njit(**NJIT)
def _accelerations_many(Y, omega2, S0, C1, C2, B, G):
    """`_accelerations` over the rows of Y: w' (n_t, 3), q'' (n_t, N)."""
    n_t, n = Y.shape[0], C1.shape[0]
    WD = np.empty((n_t, 3))
    QDD = np.empty((n_t, n))
    for t in range(n_t):
        wd, qdd = _accelerations(Y[t], omega2, S0, C1, C2, B, G)
        WD[t] = wd
        QDD[t] = qdd
    return WD, QDD
