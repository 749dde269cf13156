"""Shift-invert block Lanczos for the lowest eigenpairs of (K, M), H0 deflated.

ARPACK applies the shift-invert operator to one vector at a time; a sparse
Cholesky solve with one right-hand side is bound by memory traffic through
the factor, and a block of b right-hand sides costs far less than b single
solves (92k-DOF horse, PARDISO: one solve 0.14 s, 16 together 0.9 s). This
solver grows the Krylov space of ``OP = P (K - sigma M)^{-1} M`` (P the
M-orthogonal projector off H0) a block at a time, with full
M-reorthogonalisation (two passes of block classical Gram-Schmidt) into
preallocated storage and no restarts. ``H = Q^T M OP Q`` comes from the
orthogonalisation coefficients; its Ritz pairs (theta, s) give
``lambda = sigma + 1 / theta``, and the block Lanczos relation gives each
pair's residual ``||OP y - theta y||_M = ||R_{j+1} s_j||`` without a solve.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["block_lanczos"]


def _orthonormalize(W, Q, MQ, M, m):
    """M-orthogonalise W against Q[:, :m] (two passes), then M-orthonormalise it.

    Returns (W, MW, C, R) with ``W_in = Q C + W_out R``.
    """
    C = np.zeros((m, W.shape[1]))
    for _ in range(2):
        if m:
            c = MQ[:, :m].T @ W
            W -= Q[:, :m] @ c
            C += c
    R = np.eye(W.shape[1])
    MW = M @ W
    for _ in range(2):  # Cholesky QR, twice; M W follows W through the same triangular solve
        G = W.T @ MW
        L = np.linalg.cholesky(0.5 * (G + G.T))
        W = sla.solve_triangular(L, W.T, lower=True).T
        MW = sla.solve_triangular(L, MW.T, lower=True).T
        R = L.T @ R
    return W, MW, C, R


def block_lanczos(solve, M, n_wanted, *, sigma, deflate=None, block=16, tol=1e-12,
                  max_dim=None, seed=0, progress=None):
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
        Largest Krylov dimension (default ``max(8 n_wanted, 20 block)``);
        `RuntimeError` beyond it.
    seed : int, optional
        Seed of the random starting block.
    progress : callable, optional
        Called with a message after each block.

    Returns
    -------
    lam : ndarray, shape (n_wanted,)
        Eigenvalues, ascending, (rad/s)^2.
    X : ndarray, shape (n, n_wanted)
        Ritz vectors (M-orthonormal).
    stats : dict
        ``n_blocks``, ``block``, ``dim``, ``max_residual``.
    """
    n = M.shape[0]
    b = int(block)
    r = 0 if deflate is None else deflate.shape[1]
    max_dim = int(min(max_dim or max(8 * n_wanted, 20 * b), n - r - b))
    Mdef = None if deflate is None else M @ deflate

    def project(W):
        if deflate is not None:
            for _ in range(2):
                W = W - deflate @ (Mdef.T @ W)
        return W

    Q = np.empty((n, max_dim + b))
    MQ = np.empty((n, max_dim + b))
    H = np.zeros((max_dim + b, max_dim + b))
    W = project(np.random.default_rng(seed).standard_normal((n, b)))
    W, MW, _, _ = _orthonormalize(W, Q, MQ, M, 0)
    Q[:, :b], MQ[:, :b] = W, MW
    m, n_blocks, worst = b, 0, np.inf
    while True:
        W = project(solve(MQ[:, m - b:m]))
        n_blocks += 1
        W, MW, C, R = _orthonormalize(W, Q, MQ, M, m)
        H[:m, m - b:m] = C
        Hm = 0.5 * (H[:m, :m] + H[:m, :m].T)
        theta, S = np.linalg.eigh(Hm)
        theta, S = theta[::-1], S[:, ::-1]  # largest theta first = lowest lambda
        if m >= n_wanted:
            resid = np.linalg.norm(R @ S[m - b:m, :n_wanted], axis=0) / np.abs(theta[:n_wanted])
            worst = float(resid.max())
            if progress is not None:
                progress(f"block Lanczos: dimension {m}, worst relative residual {worst:.1e}")
            if worst < tol:
                break
        if m + b > max_dim:
            raise RuntimeError(f"block Lanczos did not converge within dimension {max_dim} "
                               f"(worst relative residual {worst:.2e}, tol {tol:g})")
        Q[:, m:m + b], MQ[:, m:m + b] = W, MW
        H[m:m + b, m - b:m] = R
        m += b
    X = Q[:, :m] @ S[:, :n_wanted]
    lam = sigma + 1.0 / theta[:n_wanted]
    order = np.argsort(lam)
    return lam[order], X[:, order], {"n_blocks": n_blocks, "block": b, "dim": m,
                                     "max_residual": worst}
