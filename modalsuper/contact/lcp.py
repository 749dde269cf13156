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
from ..errors import InputError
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
        Kept by the caller between calls: it holds the Cholesky factor of the
        last active block of D, reused while D and the active set stay the
        same (a contact step's active set rarely changes).

    Returns
    -------
    lam : ndarray, shape (n,)
        Forces, >= 0 (N).
    active : ndarray of bool, shape (n,)
        ``lam > 0``.
    n_iter : int
        Pivoting passes (``-1`` when the NNLS fallback was used).

    Raises
    ------
    ValueError
        `b` is not a 1-D finite array, `D` not a finite (n, n) matrix, `active`
        not of shape (n,), or `max_iter` not an integer >= 0.

    Examples
    --------
    >>> import numpy as np
    >>> D = np.array([[2.0, 1.0], [1.0, 2.0]])
    >>> lam, active, _ = solve_lcp(D, np.array([-1.0, 1.0]))
    >>> lam.round(12).tolist(), active.tolist()
    ([0.5, 0.0], [True, False])
    """
    D, b, active, max_iter = _checked(D, b, active, max_iter)
    lam, active, it, _ = _solve(D, b, active, max_iter, factors)
    return lam, active, it


def _checked(D, b, active, max_iter):
    """The inputs of `solve_lcp`, checked: the compiled pivoting does not check its indices."""
    b = np.asarray(b, dtype=np.float64)
    D = np.asarray(D, dtype=np.float64)
    if b.ndim != 1 or not np.all(np.isfinite(b)):
        raise InputError(f"b must be a 1-D array of finite gaps, got shape {b.shape}")
    n = b.size
    if D.shape != (n, n) or not np.all(np.isfinite(D)):
        raise InputError(f"D must be a finite ({n}, {n}) matrix for b of size {n}, got shape "
                         f"{D.shape}")
    if active is not None:
        active = np.asarray(active)
        if active.shape != (n,):
            raise InputError(f"active must have shape ({n},) as b, got {active.shape}")
    if max_iter is not None and (isinstance(max_iter, bool) or not isinstance(
            max_iter, (int, np.integer)) or max_iter < 0):
        raise InputError(f"max_iter must be an integer >= 0, got {max_iter!r}")
    return D, b, active, max_iter


def _solve(D, b, active, max_iter, factors):
    """`solve_lcp`, also returning ``w = b + D lam`` (the contact stepping needs it)."""
    b = np.ascontiguousarray(b, dtype=np.float64)
    D = np.ascontiguousarray(D, dtype=np.float64)
    n = b.size
    max_iter = tol.LCP_MAX_ITER if max_iter is None else int(max_iter)
    A = (b < 0) if active is None else np.array(active, dtype=bool, copy=True)
    kept = factors.get("pivot") if factors is not None else None
    if kept is None or not np.array_equal(kept[0], D):   # a factor of this D only
        kept = (D.copy(), np.empty((n, n)), np.zeros(n, dtype=bool), np.zeros(1, dtype=np.int64))
        if factors is not None:
            factors["pivot"] = kept
    buffers = kept[1:]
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
