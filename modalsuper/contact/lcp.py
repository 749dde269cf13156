"""The linear complementarity problem of one contact step.

Find ``lam >= 0`` with ``w = b + D lam >= 0`` and ``lam . w = 0`` for a
symmetric positive definite D (n_c x n_c, a few hundred at most). D is an
SPD matrix, hence a P-matrix: the solution exists and is unique.

`solve_lcp` uses block principal pivoting (Judice & Pires 1994; compiled,
`contact._steps.lcp_pivot`, which the contact stepping calls too): guess the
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

from .. import tolerances as tol
from ._steps import lcp_pivot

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
        Kept by the caller between calls with the same D: it holds the
        Cholesky factor of the last active block of D, reused while the active
        set stays the same (a contact step's active set rarely changes).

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
    b = np.ascontiguousarray(b, dtype=np.float64)
    D = np.ascontiguousarray(D, dtype=np.float64)
    n = b.size
    max_iter = tol.LCP_MAX_ITER if max_iter is None else int(max_iter)
    A = (b < 0) if active is None else np.array(active, dtype=bool, copy=True)
    buffers = factors.get("pivot") if factors is not None else None
    if buffers is None or buffers[0].shape != (n, n):
        buffers = (np.empty((n, n)), np.zeros(n, dtype=bool), np.zeros(1, dtype=np.int64))
        if factors is not None:
            factors["pivot"] = buffers
    lam, w = np.empty(n), np.empty(n)
    it = lcp_pivot(D, b, A, max_iter, tol.LCP_RTOL, lam, w, *buffers)
    if it >= 0:
        return lam, A, it, w
    lam = _nnls(D, b)
    return lam, lam > 0, -1, b + D @ lam


def _nnls(D, b):
    from scipy.optimize import nnls   # the rare fallback: scipy.optimize takes 0.07 s to import

    L = sla.cholesky(D, lower=True, check_finite=False)
    rhs = -sla.solve_triangular(L, b, lower=True, check_finite=False)
    lam, _ = nnls(L.T, rhs, maxiter=50 * b.size)
    return lam
