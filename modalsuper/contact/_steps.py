"""The contact stepping compiled: the LCP of one step and a contact segment's steps.

The numba kernels take arrays in and give arrays out, without validation
(`contact.lcp` and `contact.solver` check and prepare the inputs); `Steps`
holds a solve's inputs for them and `run_segment` drives `segment_steps`
through one segment (growing its arrays, the NNLS fallback in Python). The segment's steps were a Python loop of some twenty
numpy calls and one LCP per step; the demo's 16 contacts take about 8400
steps, which cost 1.6 s in Python.

`lcp_pivot` is the block principal pivoting of `contact.lcp.solve_lcp` (Judice
and Pires 1994, Murty's rule after three passes without progress), with the
Cholesky factor of the active block of D kept between calls while the active
set stays the same. It returns -1 where `solve_lcp` falls back to NNLS (the
caller does that in Python).

`segment_steps` takes the steps of one contact segment from its current state
and stops when the segment ends (the force has vanished long enough), when its
output arrays are full, when a step's LCP needs the NNLS fallback (the caller
solves it and calls again with that step's forces), or when the step budget is
spent. Its state lives in its arrays, so a call resumes where the last one
stopped.
"""

from __future__ import annotations

import numpy as np

from .. import tolerances as tol
from .._numba import NJIT, njit

#: `segment_steps` return codes.
DONE, FULL, NEEDS_NNLS, OUT_OF_STEPS = 0, 1, 2, 3


@njit(**NJIT)
def _cholesky(A, L, m):
    """Lower Cholesky factor of ``A[:m, :m]`` into ``L[:m, :m]``; False if not positive definite."""
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True


@njit(**NJIT)
def lcp_pivot(D, b, active, max_iter, rtol, lam, w, L, L_active, L_valid):
    """Block principal pivoting for ``w = b + D lam >= 0``, ``lam >= 0``, ``lam . w = 0``.

    `active` (bool, in: the guess; out: ``lam > 0``), `lam` and `w` are
    written. `L` (n, n), `L_active` (bool, n) and `L_valid` (int, 1) keep the
    factor of the last active block between calls with the same D. Returns
    the passes taken (0: b = 0; 1 for lam = 0 without pivoting), or -1 when the
    pivoting did not converge in `max_iter` passes or a block was not positive
    definite (`lam`, `w` and `active` are then undefined).
    """
    n = b.size
    scale_w = 0.0
    b_min = np.inf
    n_active = 0
    for i in range(n):
        lam[i] = 0.0
        scale_w = max(scale_w, abs(b[i]))
        b_min = min(b_min, b[i])
        if active[i]:
            n_active += 1
    if scale_w == 0.0:
        for i in range(n):
            active[i] = False
            w[i] = b[i]
        return 0
    eps_w = rtol * scale_w
    if n_active == 0 and b_min >= -eps_w:      # nothing active, nothing infeasible
        for i in range(n):
            w[i] = b[i]
        return 1
    idx = np.empty(n, dtype=np.int64)
    x = np.empty(n)
    best, backups = n + 1, 3
    for it in range(1, max_iter + 1):
        m = 0
        for i in range(n):
            lam[i] = 0.0
            if active[i]:
                idx[m] = i
                m += 1
        if m > 0:
            same = L_valid[0] == 1
            if same:
                for i in range(n):
                    if L_active[i] != active[i]:
                        same = False
                        break
            if not same:
                block = np.empty((m, m))
                for r in range(m):
                    for c in range(m):
                        block[r, c] = D[idx[r], idx[c]]
                L_valid[0] = 0
                if not _cholesky(block, L, m):
                    return -1
                for i in range(n):
                    L_active[i] = active[i]
                L_valid[0] = 1
            for r in range(m):                 # L y = -b[idx]
                s = -b[idx[r]]
                for c in range(r):
                    s -= L[r, c] * x[c]
                x[r] = s / L[r, r]
            for r in range(m - 1, -1, -1):     # L^T x = y
                s = x[r]
                for c in range(r + 1, m):
                    s -= L[c, r] * x[c]
                x[r] = s / L[r, r]
            for r in range(m):
                lam[idx[r]] = x[r]
            for i in range(n):
                s = b[i]
                for r in range(m):
                    s += D[i, idx[r]] * x[r]
                w[i] = s
        else:
            for i in range(n):
                w[i] = b[i]
        lam_max = 0.0
        for i in range(n):
            lam_max = max(lam_max, abs(lam[i]))
        eps_l = rtol * max(lam_max, 1e-300)
        n_bad, last_bad = 0, -1
        for i in range(n):
            if (active[i] and lam[i] < -eps_l) or (not active[i] and w[i] < -eps_w):
                n_bad += 1
                last_bad = i
        if n_bad == 0:
            for i in range(n):
                if not active[i] or lam[i] < 0.0:
                    lam[i] = 0.0
                active[i] = lam[i] > 0.0
            return it
        if n_bad < best or backups > 0:
            if n_bad < best:
                best, backups = n_bad, 3
            else:
                backups -= 1
            for i in range(n):
                if (active[i] and lam[i] < -eps_l) or (not active[i] and w[i] < -eps_w):
                    active[i] = not active[i]
        else:                                  # Murty: the largest infeasible index only
            active[last_bad] = not active[last_bad]
    return -1


@njit(**NJIT)
def segment_steps(C, D, Wd, Wn, g0c, qn0, vn0, omega_n, h, lifted, moving_qs, lift_c,
                  Q, V, Lm, FK, LIFTS, state, pen, linger, linger_out, steps_left, max_iter,
                  rtol, lam_given, use_given, b_out, active, L, L_active, L_valid):
    """The steps of one contact segment from row ``state[0]`` of Q, V, Lm, FK; a return code.

    Step k -> k + 1 (as `contact.solver` wrote it in numpy): the free motion of
    the dynamic modes over h with the force of step k (``C[0..6]``, the step
    coefficients), the gaps ``b = g0c + Wd qf`` (+ the kept penetration
    `lift_c` when `lifted`, + ``Wn`` times the free motion of the quasi-static
    modes when `moving_qs`), the LCP, then the state with the new force.
    `state` holds [k, steps since the force vanished, steps taken], `pen[0]`
    the deepest penetration. The segment ends `linger` steps after the force
    vanished, and while `lifted` not before no node is left inside the wall
    (at most `linger_out` times longer). `use_given`: the first step's forces
    are `lam_given` (the caller's NNLS solution after a NEEDS_NNLS return, whose
    gaps were written to `b_out`).
    """
    n_c, n_dyn = Wd.shape
    n_qs = qn0.size
    cap = Q.shape[0] - 1
    k, zero_run, taken = state[0], state[1], state[2]
    qf = np.empty(n_dyn)
    vf = np.empty(n_dyn)
    b = np.empty(n_c)
    lam = np.empty(n_c)
    w = np.empty(n_c)
    qn = np.empty(n_qs)
    status = DONE
    while True:
        if zero_run >= linger:
            if not lifted or zero_run >= linger_out * linger:
                break
            inside = False
            for i in range(n_c):
                if lift_c[i] != 0.0:
                    inside = True
                    break
            if not inside:
                break
        if k >= cap:
            status = FULL
            break
        if taken >= steps_left:
            status = OUT_OF_STEPS
            break
        for j in range(n_dyn):
            qf[j] = C[0, j] * Q[k, j] + C[1, j] * V[k, j] + C[3, j] * FK[k, j]
            vf[j] = C[2, j] * Q[k, j] + C[0, j] * V[k, j] + C[5, j] * FK[k, j]
        for i in range(n_c):
            s = g0c[i]
            for j in range(n_dyn):
                s += Wd[i, j] * qf[j]
            b[i] = s
        if lifted:
            for i in range(n_c):
                b[i] += lift_c[i]
        if moving_qs:
            tau = (k + 1) * h
            for j in range(n_qs):
                wt = omega_n[j] * tau
                a0 = np.sin(wt) / omega_n[j] if omega_n[j] > 0 else tau
                qn[j] = np.cos(wt) * qn0[j] + a0 * vn0[j]
            for i in range(n_c):
                s = 0.0
                for j in range(n_qs):
                    s += Wn[i, j] * qn[j]
                b[i] += s
        if use_given:
            use_given = False
            for i in range(n_c):
                lam[i] = lam_given[i]
                active[i] = lam[i] > 0.0
            for i in range(n_c):
                s = b[i]
                for r in range(n_c):
                    s += D[i, r] * lam[r]
                w[i] = s
        elif lcp_pivot(D, b, active, max_iter, rtol, lam, w, L, L_active, L_valid) < 0:
            for i in range(n_c):
                b_out[i] = b[i]
            status = NEEDS_NNLS
            break
        any_force = False
        for j in range(n_dyn):
            s = 0.0
            for i in range(n_c):
                s += Wd[i, j] * lam[i]
            FK[k + 1, j] = s
            Q[k + 1, j] = qf[j] + C[4, j] * s
            V[k + 1, j] = vf[j] + C[6, j] * s
        for i in range(n_c):
            pen[0] = max(pen[0], -w[i])
            Lm[k + 1, i] = lam[i]
            if lam[i] != 0.0:
                any_force = True
        if lifted:
            for i in range(n_c):
                lift_c[i] = min(lift_c[i], max(lift_c[i] - w[i], 0.0))
                LIFTS[k + 1, i] = lift_c[i]
        k += 1
        taken += 1
        zero_run = 0 if any_force else zero_run + 1
    state[0], state[1], state[2] = k, zero_run, taken
    return status


#: Rows of a segment's arrays at first (doubled whenever `segment_steps` fills them).
SEGMENT_ROWS = 512


class Steps:
    """What `segment_steps` needs of one contact solve: its matrices, contiguous, and the
    LCP's factor buffers (D is the same for every step of the solve)."""

    def __init__(self, C, D, Wd, Wn, g0c, omega_n):
        n_c = D.shape[0]
        self.C = np.ascontiguousarray(np.stack(C[:7]), dtype=np.float64)
        self.D = np.ascontiguousarray(D, dtype=np.float64)
        self.Wd = np.ascontiguousarray(Wd, dtype=np.float64)
        self.Wn = np.ascontiguousarray(Wn, dtype=np.float64)
        self.g0c = np.ascontiguousarray(g0c, dtype=np.float64)
        self.omega_n = np.ascontiguousarray(omega_n, dtype=np.float64)
        self.active = np.zeros(n_c, dtype=bool)
        self.factor = (np.empty((n_c, n_c)), np.zeros(n_c, dtype=bool), np.zeros(1, np.int64))


def run_segment(steps, qd0, vd0, qn0, vn0, lift_c, lifted, moving_qs, steps_left, pen, h,
                linger, linger_out):
    """One contact segment's steps (`segment_steps`, the NNLS fallback of the LCP here):
    (Q, V, Lm, FK, LIFTS, steps after the force vanished, steps taken, penetration).

    Rows 0..k of Q, V (dynamic modes), Lm (forces), FK (modal forces) and LIFTS
    (kept penetrations, when `lifted`) are the segment's grid. `lift_c` is
    updated in place. More than `steps_left` steps: taken = steps_left + 1.
    """
    n_c, n_dyn = steps.Wd.shape
    cap = SEGMENT_ROWS
    Q, V, FK = np.empty((cap + 1, n_dyn)), np.empty((cap + 1, n_dyn)), np.empty((cap + 1, n_dyn))
    Lm = np.empty((cap + 1, n_c))
    LIFTS = np.empty((cap + 1 if lifted else 1, n_c))
    Q[0], V[0], FK[0], Lm[0], LIFTS[0] = qd0, vd0, 0.0, 0.0, lift_c
    state = np.zeros(3, dtype=np.int64)
    pen_a = np.array([float(pen)])
    steps.active[:] = False
    lam_given, b_out = np.zeros(n_c), np.zeros(n_c)
    use_given = False
    qn0 = np.ascontiguousarray(qn0, dtype=np.float64)
    vn0 = np.ascontiguousarray(vn0, dtype=np.float64)
    while True:
        status = segment_steps(
            steps.C, steps.D, steps.Wd, steps.Wn, steps.g0c, qn0, vn0, steps.omega_n, float(h),
            lifted, moving_qs, lift_c, Q, V, Lm, FK, LIFTS, state, pen_a, int(linger),
            int(linger_out), int(steps_left), tol.LCP_MAX_ITER, tol.LCP_RTOL, lam_given,
            use_given, b_out, steps.active, *steps.factor)
        use_given = False
        if status == DONE:
            break
        if status == OUT_OF_STEPS:
            state[2] += 1
            break
        if status == FULL:          # twice the rows, the state kept
            grown = []
            for A in (Q, V, FK, Lm, LIFTS):
                if A.shape[0] == 1:
                    grown.append(A)
                    continue
                B = np.empty((2 * (A.shape[0] - 1) + 1, A.shape[1]))
                B[:A.shape[0]] = A
                grown.append(B)
            Q, V, FK, Lm, LIFTS = grown
        else:                               # NEEDS_NNLS: this step's forces, then on
            lam_given = _nnls(steps.D, b_out)
            use_given = True
    k = int(state[0])
    rows = slice(0, k + 1)
    return (Q[rows], V[rows], Lm[rows], FK[rows], LIFTS[rows] if lifted else LIFTS,
            int(state[1]), int(state[2]), float(pen_a[0]))


def _nnls(D, b):
    from .lcp import _nnls as nnls   # lcp imports this module: imported when needed

    return nnls(D, b)
