"""The linear complementarity problem of one contact step.

Find ``lam >= 0`` with ``w = b + D lam >= 0`` and ``lam . w = 0`` for a
symmetric positive definite D (n_c x n_c, a few hundred at most). D is an
SPD matrix, hence a P-matrix: the solution exists and is unique.

`solve_lcp` uses block principal pivoting (Judice & Pires 1994): guess the
active set (warm-started from the previous step, where it rarely changes),
solve the active block, swap every infeasible index; after three swaps that
do not reduce the number of infeasibilities it falls back to Murty's
single-index rule, which terminates for a P-matrix. If that still has not
converged after `max_iter` passes the problem is solved as the equivalent
non-negative least-squares problem (``D = L L^T``; scipy's NNLS).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import dpotrs as _potrs

from .. import tolerances as tol

__all__ = ["solve_lcp"]


def solve_lcp(D, b, active=None, *, max_iter=None, factors=None):
    """Solve ``w = b + D lam``, ``lam >= 0``, ``w >= 0``, ``lam . w = 0``.

    Parameters
    ----------
    D : ndarray, shape (n, n)
        Symmetric positive definite (m/N for a contact compliance).
    b : ndarray, shape (n,)
        The gaps without the unknown forces, m.
    active : ndarray of bool, shape (n,), optional
        Initial guess of ``lam > 0`` (default: ``b < 0``).
    max_iter : int, optional
        Pivoting passes before the NNLS fallback (default
        `tolerances.LCP_MAX_ITER`).
    factors : dict, optional
        A cache of Cholesky factors of the active blocks of D, keyed by the
        active set, kept by the caller between calls with the same D (a
        contact step's active set rarely changes).

    Returns
    -------
    lam : ndarray, shape (n,)
        Forces, >= 0 (N).
    active : ndarray of bool, shape (n,)
        ``lam > 0``.
    n_iter : int
        Pivoting passes (``-1`` when the NNLS fallback was used).

    Examples
    --------
    >>> import numpy as np
    >>> D = np.array([[2.0, 1.0], [1.0, 2.0]])
    >>> lam, active, _ = solve_lcp(D, np.array([-1.0, 1.0]))
    >>> lam.round(12).tolist(), active.tolist()
    ([0.5, 0.0], [True, False])
    """
    lam, active, it, _ = _solve(D, b, active, max_iter, factors)
    return lam, active, it


def _solve(D, b, active, max_iter, factors):
    """`solve_lcp`, also returning ``w = b + D lam`` (the contact stepping needs it)."""
    b = np.asarray(b, dtype=np.float64)
    n = b.size
    max_iter = tol.LCP_MAX_ITER if max_iter is None else int(max_iter)
    A = (b < 0) if active is None else np.array(active, dtype=bool, copy=True)
    scale_w = float(np.abs(b).max()) if n else 0.0
    if scale_w == 0.0:
        return np.zeros(n), np.zeros(n, dtype=bool), 0, b.copy()
    eps_w = tol.LCP_RTOL * scale_w
    if not A.any() and b.min() >= -eps_w:   # nothing active, nothing infeasible: lam = 0
        return np.zeros(n), np.zeros(n, dtype=bool), 1, b.copy()
    best, backups = n + 1, 3
    for it in range(1, max_iter + 1):
        lam = np.zeros(n)
        if A.any():
            idx = np.flatnonzero(A)
            key = A.tobytes() if factors is not None else None
            try:
                hit = factors.get(key) if factors is not None else None
                if hit is None:
                    # the active block's Cholesky factor and D's active columns, for w
                    hit = (sla.cho_factor(D[np.ix_(idx, idx)], lower=True, check_finite=False)[0],
                           np.ascontiguousarray(D[:, idx]))
                    if factors is not None:
                        if len(factors) >= tol.LCP_FACTOR_CACHE:
                            factors.clear()
                        factors[key] = hit
                x, info = _potrs(hit[0], -b[idx], lower=1)
                if info != 0:
                    raise sla.LinAlgError(f"potrs info {info}")
                lam[idx] = x
            except (sla.LinAlgError, ValueError):
                break
            w = b + hit[1] @ lam[idx]
        else:
            w = b.copy()
        eps_l = tol.LCP_RTOL * max(float(np.abs(lam).max()), 1e-300)
        bad = (A & (lam < -eps_l)) | (~A & (w < -eps_w))
        n_bad = int(bad.sum())
        if n_bad == 0:
            lam[~A] = 0.0
            np.maximum(lam, 0.0, out=lam)
            return lam, lam > 0, it, w
        if n_bad < best:
            best, backups = n_bad, 3
            A ^= bad
        elif backups > 0:
            backups -= 1
            A ^= bad
        else:  # Murty: the largest infeasible index only
            j = int(np.flatnonzero(bad)[-1])
            A[j] = not A[j]
    lam = _nnls(D, b)
    return lam, lam > 0, -1, b + D @ lam


def _nnls(D, b):
    from scipy.optimize import nnls   # the rare fallback: scipy.optimize takes 0.07 s to import

    L = sla.cholesky(D, lower=True, check_finite=False)
    rhs = -sla.solve_triangular(L, b, lower=True, check_finite=False)
    lam, _ = nnls(L.T, rhs, maxiter=50 * b.size)
    return lam
