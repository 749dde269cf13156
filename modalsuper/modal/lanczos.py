"""Shift-invert block Lanczos for the lowest eigenpairs of (K, M), H0 deflated.

`block_lanczos(solve, M, n_wanted, sigma=..., deflate=...)` returns the
`n_wanted` lowest eigenvalues above the shift ``sigma`` and M-orthonormal
Ritz vectors; ``solve`` applies ``(K - sigma M)^{-1}`` to a block of
right-hand sides (a `modalsuper.linalg.factorize_spd` factor's ``solve``).
`ModalBasis.compute` calls it (``method="block"``, or ``"auto"`` on large
models) and falls back to ARPACK when it does not converge.

>>> import numpy as np, scipy.sparse as sp, scipy.sparse.linalg as spla
>>> from modalsuper.modal.lanczos import block_lanczos
>>> n = 300  # a chain of unit masses and springs, both ends fixed
>>> K = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csc")
>>> M = sp.identity(n, format="csr")
>>> lam, X, stats = block_lanczos(spla.splu(K + 0.01 * M).solve, M, 5, sigma=-0.01, block=4)
>>> exact = 2 - 2 * np.cos(np.pi * np.arange(1, 6) / (n + 1))
>>> bool(np.allclose(lam, exact, rtol=1e-10)), bool(np.allclose(X.T @ (M @ X), np.eye(5)))
(True, True)

Why blocks: ARPACK applies the shift-invert operator to one vector at a
time, and a sparse Cholesky solve with one right-hand side is bound by
memory traffic through the factor, so a block of b right-hand sides costs far
less than b single solves. This solver grows the Krylov space of ``OP = P (K
- sigma M)^{-1} M`` (P the M-orthogonal projector off H0) a block at a time,
into preallocated column-major storage and with no restarts. The
measurements behind the design, and the variants tried and dropped, are in
``benchmarks/RESULTS_foundation.md`` (sections 6 and 7).

Orthogonalisation comes in pairs of blocks. Step A: ``W = OP Q_j``, a local
pass against ``Q_j`` and ``Q_{j-1}`` (where the block Lanczos recurrence puts
all of ``W`` in exact arithmetic), Cholesky QR: a tentative block ``Qt``,
orthonormal but still carrying rounding-level parts along the older blocks.
Its product with M is exact and is step B's right-hand side: ``W = OP Qt``,
a local pass against ``Qt`` and ``Q_j``, then one full M-orthogonalisation
pass of ``[Qt, W]`` together against every stored block (classical
Gram-Schmidt, repeated for a column whose removed part exceeds what remains:
"twice is enough"), a local pass of ``W`` against the final ``Q_{j+1}``,
and Cholesky QR (twice when ill-conditioned). The full pass reads the basis
twice whatever the number of columns, and a product of the tall basis with
twice the columns costs much less than twice as much, so the pair pays one
pass for two blocks. Only Q is stored: the coefficients come from ``Q^T (M
Z)``, a product with M of the block, which halves the memory and the pages
touched.

The relation ``OP Q = Q H`` for the final blocks: with ``c_a``, ``c_b`` the
full pass's coefficients, ``Q_{j+1} = (Qt - Q c_a) R_n^{-1}`` (R_n the
Cholesky factor of that difference; the identity, and ``M Qt`` standing for
``M Q_{j+1}``, when ``|c_a| <= TENTATIVE_MASS_REUSE``), so
``OP Q_j = Q (local_a + c_a R_a) + Q_{j+1} R_n R_a``; and since
``OP Q_{<=j} = Q H[:, <=j]`` is already known, ``OP Q_{j+1} = (OP Qt - Q
H[:, <=j] c_a) R_n^{-1}``, whose coefficients are the local, full and final
local passes' minus ``H[:, <=j] c_a``. Convergence is checked after each
block; after step A on ``H`` without the ``c_a R_a`` part (of the size of
the loss of orthogonality), and confirmed with it before stopping.

The price of the pair: OP acts on ``Qt`` before its full pass, so a defect
of orthogonality is amplified twice by ``||OP|| / ||R||`` between passes
instead of once, and when ``Qt`` is far from ``Q_{j+1}`` the relation gives
``OP Q_{j+1}`` only through a cancellation. On stiff shift-invert spectra
(``tests/test_eigensolver.py``: a cluster far below the rest) ``|c_a|``
grows from pair to pair, and starting from exact eigenvectors it is of order
one at once. Past `PAIR_LOSS_LIMIT` the pair's second block is dropped (one
solve lost) and the solver goes on one block at a time
(``stats["unpaired_at"]``), with the accuracy of the one-pass-per-block
version.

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

from ._sparse_product import SparseProduct
from ..tolerances import (CHOLQR_ONE_PASS_COND, PAIR_LOSS_LIMIT, REPEAT_PASS_RATIO,
                         SKIP_CHECK_ABOVE, TENTATIVE_MASS_REUSE)
from ..errors import InputError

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


def _local_pass(W, pairs):
    """W -= sum_i Q_i (MQ_i^T W) for the (Q_i, M Q_i) given; returns (W, [coefficients])."""
    cs = []
    for Qi, MQi in pairs:
        c = _gemm(1.0, MQi, W, trans_a=1)
        W = _gemm(-1.0, Qi, c, beta=1.0, c=W, overwrite_c=1)
        cs.append(c)
    return W, cs


def _full_pass(Z, MZ, Q, m, mass):
    """M-orthogonalise the columns of Z against Q[:, :m], in place.

    `Z` is Fortran-ordered and `MZ` is ``M Z`` (of Z as given; it is not
    updated). One classical Gram-Schmidt pass, ``Z -= Q (Q^T M Z)``, repeated
    for a column whose removed part is larger than `REPEAT_PASS_RATIO` times
    what remains ("twice is enough"; the repeat takes a fresh product with
    M). Returns (Z, c, repeated, loss) with ``Z_in = Q[:, :m] c + Z_out``;
    `repeated` flags the columns that took a second pass, `loss` is the
    largest removed coefficient relative to its column's remaining M-norm.
    """
    c = _gemm(1.0, Q[:, :m], MZ, trans_a=1)
    norm2 = np.einsum("ij,ij->j", Z, MZ)
    Z = _gemm(-1.0, Q[:, :m], c, beta=1.0, c=Z, overwrite_c=1)
    removed = np.sum(c * c, axis=0)
    rest = np.maximum(norm2 - removed, np.finfo(float).tiny)
    loss = float(np.max(np.abs(c) / np.sqrt(rest)))
    repeated = removed > REPEAT_PASS_RATIO ** 2 * rest
    if repeated.any():
        Za = np.asfortranarray(Z[:, repeated])
        c2 = _gemm(1.0, Q[:, :m], mass(Za), trans_a=1)
        Z[:, repeated] = _gemm(-1.0, Q[:, :m], c2, beta=1.0, c=Za, overwrite_c=1)
        c[:, repeated] += c2
    return Z, c, repeated, loss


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
        Largest Krylov dimension (default ``8 n_wanted + 20 block``, at most
        ``n - r - 2 block``; only the part of the storage in use is touched);
        `RuntimeError` beyond it.
    seed : int, optional
        Seed of the random part of the starting block.
    start : ndarray, shape (n, k), optional
        Fields to start from (``k <= block``; random columns fill the rest),
        e.g. approximations of the wanted modes; exact eigenvectors converge
        in one block. (Quadratic polynomial fields saved no block on the
        horse: the random start costs little.)
    progress : callable, optional
        Called with a message after each convergence check.

    Returns
    -------
    lam : ndarray, shape (n_wanted,)
        Eigenvalues, ascending, (rad/s)^2.
    X : ndarray, shape (n, n_wanted)
        Ritz vectors (M-orthonormal).
    stats : dict
        ``n_blocks`` (solves with a block), ``block``, ``dim`` (of the Krylov
        space the Ritz pairs come from), ``max_residual``,
        ``repeat_passes`` (columns that needed a second full pass),
        ``max_loss`` (the largest loss of orthogonality a full pass found,
        relative to the column norms), ``unpaired_at`` (the dimension from
        which blocks came one at a time, None when paired throughout),
        ``timings_s``
        (``solve``, ``orthogonalize`` with the storage of the basis and the
        products with M, ``ritz``: the projected eigenproblems and the Ritz
        vectors), ``mass_product`` (the `SparseProduct` backend).

    Raises
    ------
    RuntimeError
        No convergence within `max_dim`; `LanczosBreakdown` (a subclass) when
        a block loses rank.
    """
    n = M.shape[0]
    b = int(block)
    r = 0 if deflate is None else deflate.shape[1]
    if n_wanted < 1 or n_wanted > n - r - 2 * b:
        raise InputError(f"n_wanted must be between 1 and {n - r - 2 * b} for this problem, got {n_wanted}")
    max_dim = int(min(max_dim or 8 * n_wanted + 20 * b, n - r - 2 * b))
    mass = SparseProduct(M, block=b)
    if deflate is not None:
        deflate = np.asfortranarray(deflate, dtype=np.float64)
        Mdef = mass(deflate)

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
    Q = np.empty((n, max_dim + 2 * b), order="F")
    H = np.zeros((max_dim + 2 * b, max_dim + 2 * b))
    Z = np.empty((n, 2 * b), order="F")  # the pair's work blocks, reused
    MZ = np.empty((n, 2 * b), order="F")
    W = np.random.default_rng(seed).standard_normal((n, b))
    if start is not None:
        start = np.asarray(start, dtype=np.float64).reshape(n, -1)
        if start.shape[1] > b:
            raise InputError(f"start has {start.shape[1]} columns, more than block={b}")
        scale = np.abs(start).max(axis=0)
        if not (np.all(np.isfinite(start)) and np.all(scale > 0)):
            raise InputError("start must be finite and have no zero column")
        W[:, :start.shape[1]] = start / scale
    W = project(W, passes=2)
    W, MW, _ = _cholesky_qr(W, mass(W))
    Q[:, :b] = W
    MQ_prev, MQ_cur = None, MW  # M times the last two stored blocks: the local pass's partners
    m, n_blocks, n_repeat, unpaired_at = b, 0, 0, None
    max_loss = 0.0
    eye = np.eye(b)
    t = {"solve": 0.0, "orthogonalize": 0.0, "ritz": 0.0}
    clock = time.perf_counter
    state = {"check_next": True, "worst": np.inf, "clock": clock()}

    def lap(key):
        """Charge the time since the last lap to `key`."""
        now = clock()
        t[key] += now - state["clock"]
        state["clock"] = now

    def ritz_check(mc, R_last):
        """Ritz pairs of H[:mc, :mc] (residual block R_last); True when every
        wanted pair meets `tol`. After a check far from convergence the next
        one is skipped."""
        if mc < n_wanted:
            return False
        if not state["check_next"] and m + 2 * b <= max_dim:
            state["check_next"] = True  # skipped this one: far from converged at the last check
            return False
        Hm = 0.5 * (H[:mc, :mc] + H[:mc, :mc].T)
        theta, S = sla.eigh(Hm, subset_by_index=[mc - n_wanted, mc - 1], driver="evr",
                            check_finite=False)
        theta, S = theta[::-1], S[:, ::-1]  # largest theta first = lowest lambda
        worst = float((np.linalg.norm(R_last @ S[mc - b:mc], axis=0) / np.abs(theta)).max())
        state.update(theta=theta, S=S, worst=worst, mc=mc, check_next=worst < SKIP_CHECK_ABOVE * tol)
        if progress is not None:
            progress(f"block Lanczos: dimension {mc}, worst relative residual {worst:.1e}")
        return worst < tol

    while True:
        # Q[:, :m] final; H complete up to column m - b; j = the block Q[:, m-b:m]
        j0 = m - b
        near = [(Q[:, j0:m], MQ_cur)] + ([(Q[:, j0 - b:j0], MQ_prev)] if MQ_prev is not None else [])
        # step A: OP Q_j, local pass only -> the tentative block Qt (not yet off Q[:, :j0-b])
        state["clock"] = clock()
        W = solve(MQ_cur)
        n_blocks += 1
        lap("solve")
        W, c_near = _local_pass(project(W), near)
        Qt, MQt, R_a = _cholesky_qr(W, mass(W))
        lap("orthogonalize")
        # a check here too, on column j without its full-pass part (c_a R_a, at the
        # loss of orthogonality); confirmed with that part before stopping
        local_j = np.zeros((m, b))
        local_j[j0:m] = c_near[0]
        if len(c_near) > 1:
            local_j[j0 - b:j0] = c_near[1]
        H[:m, j0:m] = local_j
        if ritz_check(m, R_a):
            c_a = _gemm(1.0, Q[:, :m], MQt, trans_a=1)
            H[:m, j0:m] += c_a @ R_a
            # OP Q - Q H = (Qt - Q c_a) R_a, and |Qt - Q c_a|_M <= 1: R_a bounds the residuals
            if ritz_check(m, R_a):
                lap("ritz")
                break
        lap("ritz")
        # step B: OP Qt, local pass, then one full pass for Qt and the new block together
        Z[:, :b], MZ[:, :b] = Qt, MQt
        if unpaired_at is None:
            W = solve(MQt)
            n_blocks += 1
            lap("solve")
            W, (A_b, B_b) = _local_pass(project(W), [(Qt, MQt), near[0]])
            Z[:, b:] = W
            mass(W, out=MZ[:, b:])
            Zp, c, repeated, loss = _full_pass(Z, MZ, Q, m, mass)
        else:  # one block at a time from here: Qt's full pass alone
            Zp, c, repeated, loss = _full_pass(Z[:, :b], MZ[:, :b], Q, m, mass)
        n_repeat += int(repeated.sum())
        max_loss = max(max_loss, loss)
        c_a, c_b = c[:, :b], c[:, b:]
        # Q_{j+1} = (Qt - Q c_a) R_n^-1, stored in place
        Qn = Q[:, m:m + b]
        Qn[...] = Zp[:, :b]
        if repeated[:b].any() or np.abs(c_a).max() > TENTATIVE_MASS_REUSE:
            Qn, MQn, R_n = _cholesky_qr(Qn, mass(Qn))
        else:  # M Qn = MQt - M Q c_a differs by |c_a| <= 1e-8 in M-norm; see the module notes
            MQn, R_n = MQt, eye
        if not np.shares_memory(Qn, Q):
            Q[:, m:m + b] = Qn
        H[:m, j0:m] = local_j + c_a @ R_a
        H[m:m + b, j0:m] = R_n @ R_a
        if unpaired_at is None and np.abs(c_a).max() > PAIR_LOSS_LIMIT:
            # Qt was far from the final block (a stiff spectrum amplifying rounding, or a
            # near-invariant subspace): OP Qt would give OP Q_{j+1} only through a
            # cancellation, so step B's block is dropped, and no more pairs are formed
            unpaired_at = m
        if unpaired_at is not None:
            MQ_prev, MQ_cur = MQ_cur, MQn
            m += b
            lap("orthogonalize")
            if m + b > max_dim:
                raise RuntimeError(f"block Lanczos did not converge within dimension {max_dim} "
                                   f"(worst relative residual {state['worst']:.2e}, tol {tol:g})")
            continue
        Q2 = Q[:, m + b:m + 2 * b]
        Q2[...] = Zp[:, b:]
        Q2, (e,) = _local_pass(Q2, [(Qn, MQn)])
        Q2, MQ2, R_b = _cholesky_qr(Q2, mass(Q2))
        if not np.shares_memory(Q2, Q):  # BLAS wrappers work in place on these views
            Q[:, m + b:m + 2 * b] = Q2
        # the block Lanczos relation OP Q = Q H for the final blocks (module notes)
        col = np.zeros((m + b, b))
        col[:m] = c_b + c_a @ A_b
        col[j0:m] += B_b
        col[m:] = e + R_n @ A_b
        col -= H[:m + b, :m] @ c_a
        Rn_inv = sla.solve_triangular(R_n, eye)
        H[:m + b, m:m + b] = col @ Rn_inv
        H[m + b:m + 2 * b, m:m + b] = R_b @ Rn_inv
        MQ_prev, MQ_cur = MQn, MQ2
        m += 2 * b
        lap("orthogonalize")
        mc = m - b  # dimension with complete columns of H
        done = ritz_check(mc, H[mc:m, mc - b:mc])
        lap("ritz")
        if done:
            break
        if m + 2 * b > max_dim:
            raise RuntimeError(f"block Lanczos did not converge within dimension {max_dim} "
                               f"(worst relative residual {state['worst']:.2e}, tol {tol:g})")
    theta, S, worst, mc = state["theta"], state["S"], state["worst"], state["mc"]
    lam = sigma + 1.0 / theta
    order = np.argsort(lam)
    X = Q[:, :mc] @ S[:, order]  # ordered before the product: no copy of the tall result
    lap("ritz")
    stats = {"n_blocks": n_blocks, "block": b, "dim": mc, "max_residual": worst,
             "repeat_passes": n_repeat, "max_loss": max_loss, "unpaired_at": unpaired_at,
             "timings_s": t,
             "mass_product": mass.backend}
    return lam[order], X, stats
