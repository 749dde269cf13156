"""Shift-invert block Lanczos for the lowest eigenpairs of (K, M), H0 deflated.

ARPACK applies the shift-invert operator to one vector at a time; a sparse
Cholesky solve with one right-hand side is bound by memory traffic through
the factor, and a block of b right-hand sides costs far less than b single
solves (92k-DOF horse, PARDISO on one core: one solve 0.064 s, 12 together
0.17 s). This solver grows the Krylov space of ``OP = P (K - sigma M)^{-1} M``
(P the M-orthogonal projector off H0) a block at a time, into preallocated
column-major storage and with no restarts.

Orthogonalisation, per block ``W = OP Q_j``: a local pass against the last
two blocks (where the block Lanczos recurrence puts all of ``W`` in exact
arithmetic), then a full M-orthogonalisation pass against every stored block
(the re-orthogonalisation that keeps the basis orthonormal to rounding),
repeated only for a column whose removed part is larger than what remains;
then Cholesky QR (twice when the block is ill-conditioned). This is
classical Gram-Schmidt applied twice ("twice is enough") with the first pass
restricted to where the recurrence puts the mass, so one full pass is paid
per block instead of two. Tried and dropped: skipping the full pass on
alternate blocks while the loss of orthogonality it measures stays small
(0.9 s faster at 101k DOFs and Ritz values unchanged to 3e-13, but the basis
only M-orthonormal to 2e-11 and the worst eigenvector residual
``|K phi - lambda M phi| / |K phi|`` 4.7e-6 instead of 2.4e-10 on the 26k-DOF
horse, where ARPACK gives 1.4e-10); keeping M Q for two blocks only (half
the memory, but a second product with M per block: 24 % of the time at 101k
against 23 %); a thick restart at dimension 200 (fewer columns to
re-orthogonalise against, more blocks and restart products: slower in all).

``H = Q^T M OP Q`` comes from the orthogonalisation coefficients; its Ritz
pairs (theta, s) give ``lambda = sigma + 1 / theta``, and the block Lanczos
relation gives each pair's residual ``||OP y - theta y||_M = ||R_{j+1} s_j||``
without a solve.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
from scipy.linalg.blas import dgemm as _gemm, dtrsm as _trsm

from .tolerances import CHOLQR_ONE_PASS_COND, REPEAT_PASS_RATIO, SKIP_CHECK_ABOVE

__all__ = ["block_lanczos", "LanczosBreakdown"]

class LanczosBreakdown(RuntimeError):
    """The Krylov block lost rank (an invariant subspace or a degenerate start)."""


def _cholesky_qr(W, MW):
    """M-orthonormalise W in place of its span by Cholesky QR.

    `W` and `MW` are Fortran-ordered (n, b) and overwritten. Returns
    (W, MW, R) with ``W_in = W_out R``; M W follows W through the same
    triangular solves, so no further product with M is needed. One pass
    leaves an M-orthonormality error of about eps * cond(W^T M W); a second
    pass runs when that condition number exceeds `CHOLQR_ONE_PASS_COND`.
    """
    R = np.eye(W.shape[1])
    for _ in range(2):
        G = _gemm(1.0, W, MW, trans_a=1)
        G = 0.5 * (G + G.T)
        try:
            L = np.linalg.cholesky(G)
        except np.linalg.LinAlgError:
            raise LanczosBreakdown("the new Krylov block is rank deficient") from None
        # W L^-T: a right-sided triangular solve (BLAS-3, in place)
        W = _trsm(1.0, L, W, side=1, lower=1, trans_a=1, overwrite_b=1)
        MW = _trsm(1.0, L, MW, side=1, lower=1, trans_a=1, overwrite_b=1)
        R = L.T @ R
        if np.linalg.cond(G) <= CHOLQR_ONE_PASS_COND:
            break
    return W, MW, R


def _orthogonalize(W, Q, MQ, M, m, b):
    """M-orthogonalise the new block W against Q[:, :m], then M-orthonormalise it.

    `W` is Fortran-ordered (n, b) and overwritten; ``MQ[:, :m]`` holds
    ``M Q[:, :m]``. Returns (W, MW, C, R, n_repeat, loss) with ``W_in =
    Q[:, :m] C + W_out R``; `n_repeat` counts the columns that needed a second
    full pass, `loss` is the largest coefficient the full pass removed
    relative to its column's M-norm: how far from M-orthogonal to the basis
    the local pass had left the block.
    """
    C = np.zeros((m, W.shape[1]))
    lo = max(m - 2 * b, 0)
    c = _gemm(1.0, MQ[:, lo:m], W, trans_a=1)  # local pass: the block recurrence's own terms
    W = _gemm(-1.0, Q[:, lo:m], c, beta=1.0, c=W, overwrite_c=1)
    C[lo:m] += c
    c = _gemm(1.0, MQ[:, :m], W, trans_a=1)  # full pass: re-orthogonalisation
    W = _gemm(-1.0, Q[:, :m], c, beta=1.0, c=W, overwrite_c=1)
    C += c
    MW = np.asfortranarray(M @ W)  # the one sparse product per block
    norm2 = np.einsum("ij,ij->j", W, MW)
    loss = float(np.max(np.abs(c) / np.sqrt(norm2)))
    again = np.sum(c * c, axis=0) > REPEAT_PASS_RATIO ** 2 * norm2
    n_repeat = int(again.sum())
    if n_repeat:
        Wa = np.asfortranarray(W[:, again])
        c = _gemm(1.0, MQ[:, :m], Wa, trans_a=1)
        Wa = _gemm(-1.0, Q[:, :m], c, beta=1.0, c=Wa, overwrite_c=1)
        W[:, again] = Wa
        C[:, again] += c
        MW = np.asfortranarray(M @ W)
    W, MW, R = _cholesky_qr(W, MW)
    return W, MW, C, R, n_repeat, loss


def block_lanczos(solve, M, n_wanted, *, sigma, deflate=None, block=16, tol=1e-12,
                  max_dim=None, seed=0, start=None, progress=None):
    """Lowest `n_wanted` eigenpairs of the pencil (K, M) above the shift `sigma`.

    Parameters
    ----------
    solve : callable
        ``solve(B) -> (K - sigma M)^{-1} B`` for B of shape (n, b).
    M : sparse matrix, shape (n, n)
        Symmetric positive definite mass matrix.
    n_wanted : int
    sigma : float
        Shift below the wanted eigenvalues, (rad/s)^2.
    deflate : ndarray, shape (n, r), optional
        M-orthonormal basis of a subspace kept out (H0).
    block : int, optional
        Block size.
    tol : float, optional
        Converged when every wanted pair has ``||OP y - theta y||_M / theta < tol``.
    max_dim : int, optional
        Largest Krylov dimension (default ``8 n_wanted + 20 block``; only the
        part of the storage in use is touched); `RuntimeError` beyond it.
    seed : int, optional
        Seed of the random part of the starting block.
    start : ndarray, shape (n, k), optional
        Fields to start from (``k <= block``; random columns fill the rest),
        e.g. approximations of the wanted modes; exact eigenvectors converge
        in one block. (Quadratic polynomial fields saved no block on the
        horse: the random start costs little.)
    progress : callable, optional
        Called with a message after each block.

    Returns
    -------
    lam : ndarray, shape (n_wanted,)
        Eigenvalues, ascending, (rad/s)^2.
    X : ndarray, shape (n, n_wanted)
        Ritz vectors (M-orthonormal).
    stats : dict
        ``n_blocks`` (solves with a block), ``block``, ``dim``, ``max_residual``,
        ``repeat_passes`` (columns that needed a second full pass),
        ``max_loss`` (the largest loss of orthogonality a full pass found,
        relative to the column norms), ``timings_s``
        (``solve``, ``orthogonalize`` with the storage of the basis, ``ritz``:
        the projected eigenproblems and the Ritz vectors).

    Raises
    ------
    RuntimeError
        No convergence within `max_dim`; `LanczosBreakdown` (a subclass) when
        a block loses rank.
    """
    n = M.shape[0]
    b = int(block)
    r = 0 if deflate is None else deflate.shape[1]
    if n_wanted < 1 or n_wanted > n - r - b:
        raise ValueError(f"n_wanted must be between 1 and {n - r - b} for this problem, got {n_wanted}")
    max_dim = int(min(max_dim or 8 * n_wanted + 20 * b, n - r - b))
    if deflate is not None:
        deflate = np.asfortranarray(deflate, dtype=np.float64)
        Mdef = np.asfortranarray(M @ deflate)

    def project(W, passes=1):
        """W off H0 (Fortran order, in place). One pass in the iteration: OP
        keeps the M-complement of H0 invariant, so only rounding is removed;
        two for the random start."""
        W = np.asfortranarray(W, dtype=np.float64)
        if deflate is not None:
            for _ in range(passes):
                W = _gemm(-1.0, deflate, _gemm(1.0, Mdef, W, trans_a=1), beta=1.0, c=W, overwrite_c=1)
        return W

    # column-major: a block is contiguous, and pages are touched only as the basis grows
    Q = np.empty((n, max_dim + b), order="F")
    MQ = np.empty((n, max_dim + b), order="F")
    H = np.zeros((max_dim + b, max_dim + b))
    W = np.random.default_rng(seed).standard_normal((n, b))
    if start is not None:
        start = np.asarray(start, dtype=np.float64).reshape(n, -1)
        if start.shape[1] > b:
            raise ValueError(f"start has {start.shape[1]} columns, more than block={b}")
        scale = np.abs(start).max(axis=0)
        if not (np.all(np.isfinite(start)) and np.all(scale > 0)):
            raise ValueError("start must be finite and have no zero column")
        W[:, :start.shape[1]] = start / scale
    W = project(W, passes=2)
    W, MW, _ = _cholesky_qr(W, np.asfortranarray(M @ W))
    Q[:, :b], MQ[:, :b] = W, MW
    m, n_blocks, worst, n_repeat = b, 0, np.inf, 0
    max_loss = 0.0
    check_next = True
    t = {"solve": 0.0, "orthogonalize": 0.0, "ritz": 0.0}
    clock = time.perf_counter
    while True:
        t0 = clock()
        W = solve(MQ[:, m - b:m])
        t1 = clock()
        W = project(W)
        n_blocks += 1
        W, MW, C, R, rep, loss = _orthogonalize(W, Q, MQ, M, m, b)
        n_repeat += rep
        max_loss = max(max_loss, loss)
        H[:m, m - b:m] = C
        t2 = clock()
        t["solve"] += t1 - t0
        t["orthogonalize"] += t2 - t1
        if m >= n_wanted and not check_next and m + b <= max_dim:
            check_next = True  # skipped this one: far from converged at the last check
        elif m >= n_wanted:
            Hm = 0.5 * (H[:m, :m] + H[:m, :m].T)
            theta, S = sla.eigh(Hm, subset_by_index=[m - n_wanted, m - 1], driver="evr",
                                check_finite=False)
            theta, S = theta[::-1], S[:, ::-1]  # largest theta first = lowest lambda
            resid = np.linalg.norm(R @ S[m - b:m], axis=0) / np.abs(theta)
            worst = float(resid.max())
            t["ritz"] += clock() - t2
            check_next = worst < SKIP_CHECK_ABOVE * tol
            if progress is not None:
                progress(f"block Lanczos: dimension {m}, worst relative residual {worst:.1e}")
            if worst < tol:
                break
        if m + b > max_dim:
            raise RuntimeError(f"block Lanczos did not converge within dimension {max_dim} "
                               f"(worst relative residual {worst:.2e}, tol {tol:g})")
        t2 = clock()
        Q[:, m:m + b], MQ[:, m:m + b] = W, MW
        H[m:m + b, m - b:m] = R
        m += b
        t["orthogonalize"] += clock() - t2
    t2 = clock()
    lam = sigma + 1.0 / theta
    order = np.argsort(lam)
    X = Q[:, :m] @ S[:, order]  # ordered before the product: no copy of the tall result
    t["ritz"] += clock() - t2
    stats = {"n_blocks": n_blocks, "block": b, "dim": m, "max_residual": worst,
             "repeat_passes": n_repeat, "max_loss": max_loss, "timings_s": t}
    return lam[order], X, stats
