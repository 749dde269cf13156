"""Sparse symmetric positive definite factorisation with a fast optional backend.

`factorize_spd(A)` factors ``A`` once and returns an object whose ``solve(b)``
is reused for many right-hand sides (shift-invert Lanczos, implicit time
stepping). Backends, in the order tried by default (`PREFERENCE`; from
`PARDISO_MIN_DOFS` unknowns on, PARDISO first):

``"cholmod(cholespy)"``
    The CHOLMOD bundled in the ``cholespy`` wheel (the extra ``fast``; BSD-3
    wrapper): simplicial LL' with nested-dissection (METIS) ordering. Slower
    to factorise than cvxopt, faster to solve (less fill), many right-hand
    sides per call.
``"cholmod(cvxopt)"``
    CHOLMOD through ``cvxopt.cholmod`` (GPL-3 package; used when installed,
    never required): supernodal LL' with AMD ordering and OpenBLAS, 2.5-3x
    faster to factorise than cholespy, 1.4-4x slower to solve.
``"superlu"``
    scipy's SuperLU (`scipy.sparse.linalg.splu`) in symmetric mode: minimum
    degree on ``A^T + A``, diagonal pivots only; positive definiteness is
    checked on the pivots. Always available.

See ``benchmarks/RESULTS_foundation.md`` for the measurements behind the
order.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["factorize_spd", "available_backends", "SPDFactor", "NotPositiveDefiniteError",
           "PREFERENCE", "BACKEND_NAMES"]

#: Backend keys in the order `factorize_spd` tries them.
PREFERENCE = ("cholespy", "pardiso", "cvxopt", "superlu")

#: From this size on, ``backend=None`` prefers PARDISO: its supernodal
#: factorisation is 20-30 times faster than cholespy's simplicial one there,
#: which outweighs cholespy's faster single-vector solves (measured on the P2
#: horse: at 35k DOFs cholespy factors in 2.4 s and solves in 17 ms, PARDISO
#: 1.1 s and 29 ms; at 92k DOFs cholespy factors in 63 s, PARDISO in 3.4 s).
PARDISO_MIN_DOFS = 60_000

#: The ``.backend`` string reported by each backend key.
BACKEND_NAMES = {"pardiso": "pardiso(mkl)", "cholespy": "cholmod(cholespy)", "cvxopt": "cholmod(cvxopt)",
                 "superlu": "superlu"}

#: A matrix counts as symmetric when max |A - A^T| <= SYMMETRY_RTOL * max |A|.
SYMMETRY_RTOL = 1e-12


class NotPositiveDefiniteError(ValueError):
    """The matrix given to `factorize_spd` is not symmetric positive definite."""


def available_backends() -> tuple:
    """Backend keys importable here, in preference order (``"superlu"`` always last)."""
    mods = {"pardiso": "pypardiso", "cholespy": "cholespy", "cvxopt": "cvxopt"}
    out = [k for k in PREFERENCE[:-1] if importlib.util.find_spec(mods[k]) is not None]
    if "pardiso" in out:  # the wheel can be installed where MKL cannot load
        try:
            import pypardiso  # noqa: F401
        except (ImportError, OSError):
            out.remove("pardiso")
    return tuple(out) + ("superlu",)


class SPDFactor:
    """A factorised SPD matrix. Build with `factorize_spd`.

    Attributes
    ----------
    backend : str
        ``"cholmod(cholespy)"``, ``"cholmod(cvxopt)"`` or ``"superlu"``.
    n : int
        Order of the matrix.
    """

    def __init__(self, n, backend, solve_2d):
        self.n = int(n)
        self.backend = backend
        self._solve_2d = solve_2d

    def solve(self, b) -> np.ndarray:
        """Solve ``A x = b``.

        Parameters
        ----------
        b : array_like, shape (n,) or (n, k)
            Right-hand side(s), in the units of ``A x``.

        Returns
        -------
        ndarray, shape of `b`
            Solution(s), float64.
        """
        b = np.asarray(b, dtype=np.float64)
        if b.ndim not in (1, 2) or b.shape[0] != self.n:
            raise ValueError(f"b must have shape ({self.n},) or ({self.n}, k), got {b.shape}")
        if b.ndim == 2 and b.shape[1] == 0:
            return np.empty_like(b)
        x = self._solve_2d(np.array(b.reshape(self.n, -1), order="C"))  # writable copy: cholespy rejects read-only input
        return x.reshape(b.shape)

    def __repr__(self) -> str:
        return f"SPDFactor(n={self.n}, backend={self.backend!r})"


def _pardiso(A):
    import pypardiso

    U = sp.triu(A, format="csr")
    U.sort_indices()
    solver = pypardiso.PyPardisoSolver(mtype=2)  # real symmetric positive definite
    solver.set_iparm(8, 0)  # no iterative refinement steps: a Cholesky solve is backward stable
    try:
        solver.factorize(U)
    except pypardiso.pardiso_wrapper.PyPardisoError as exc:
        raise NotPositiveDefiniteError(f"A is not positive definite (pardiso: {exc})") from None
    solver.set_phase(33)  # solve with the stored factor; skips pypardiso's matrix hashing

    def solve(b):
        return solver._call_pardiso(U, np.asfortranarray(b))

    return solve


def _cholespy(A):
    from cholespy import CholeskySolverD, MatrixType

    L = sp.tril(A, format="csc")
    L.sort_indices()
    try:
        solver = CholeskySolverD(A.shape[0], L.indptr.astype(np.int32), L.indices.astype(np.int32),
                                 L.data.astype(np.float64), MatrixType.CSC)
    except ValueError as exc:
        raise NotPositiveDefiniteError(f"A is not positive definite (cholespy: {exc})") from None

    def solve(b):
        x = np.empty_like(b)
        solver.solve(b, x)
        return x

    return solve


def _cvxopt(A):
    from cvxopt import cholmod, matrix, spmatrix

    L = sp.tril(A, format="coo")
    As = spmatrix(matrix(L.data.astype(np.float64)), matrix(L.row.astype(np.int64)),
                  matrix(L.col.astype(np.int64)), size=A.shape, tc="d")
    try:
        F = cholmod.symbolic(As, uplo="L")
        cholmod.numeric(As, F)
    except ArithmeticError as exc:
        raise NotPositiveDefiniteError(f"A is not positive definite (cvxopt: {exc})") from None

    def solve(b):
        B = matrix(np.asfortranarray(b))
        cholmod.solve(F, B)
        return np.array(B, dtype=np.float64).reshape(b.shape)

    return solve


def _superlu(A):
    lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options=dict(SymmetricMode=True))
    d = lu.U.diagonal()
    if not np.array_equal(lu.perm_r, lu.perm_c) or not np.all(d > 0):
        raise NotPositiveDefiniteError(
            f"A is not positive definite (superlu: {int(np.sum(d <= 0))} non-positive pivot(s))"
        )

    def solve(b):
        return lu.solve(b)

    return solve


_BUILDERS = {"pardiso": _pardiso, "cholespy": _cholespy, "cvxopt": _cvxopt, "superlu": _superlu}


def factorize_spd(A, *, backend=None) -> SPDFactor:
    """Factor a sparse symmetric positive definite matrix once, for many solves.

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray, shape (n, n)
        Symmetric (to `SYMMETRY_RTOL`) positive definite, real. Only the
        lower triangle is used by the CHOLMOD backends.
    backend : {None, "pardiso", "cholespy", "cvxopt", "superlu"}, optional
        None (default): PARDISO for ``n >= PARDISO_MIN_DOFS`` when installed,
        else the first of `PREFERENCE` that is importable.

    Returns
    -------
    SPDFactor
        ``.solve(b)`` for b of shape (n,) or (n, k); ``.backend`` names the
        backend used.

    Raises
    ------
    NotPositiveDefiniteError
        When the factorisation meets a non-positive pivot.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> from modalsuper.linalg import factorize_spd
    >>> A = sp.diags([[-1.0] * 3, [4.0] * 4, [-1.0] * 3], [-1, 0, 1])
    >>> f = factorize_spd(A, backend="superlu")
    >>> f.backend, f.solve(A @ [1.0, 2.0, 3.0, 4.0]).round(12).tolist()
    ('superlu', [1.0, 2.0, 3.0, 4.0])
    """
    if backend is None:
        avail = available_backends()
        n = A.shape[0]
        backend = "pardiso" if ("pardiso" in avail and n >= PARDISO_MIN_DOFS) else avail[0]
    if backend not in _BUILDERS:
        raise ValueError(f"backend must be None or one of {tuple(_BUILDERS)}, got {backend!r}")
    if backend not in available_backends():
        raise ImportError(f"backend {backend!r} is not installed (available: {available_backends()})")
    A = sp.csc_matrix(A, dtype=np.float64) if not sp.issparse(A) else A.tocsc().astype(np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A must be a non-empty square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A.data)):
        raise ValueError("A has NaN or infinite entries")
    scale = abs(A).max()
    asym = abs(A - A.T).max() if A.nnz else 0.0
    if asym > SYMMETRY_RTOL * scale:
        raise ValueError(
            f"A must be symmetric: max |A - A^T| = {asym:.3g} > {SYMMETRY_RTOL:g} * max |A| "
            f"= {SYMMETRY_RTOL * scale:.3g}"
        )
    return SPDFactor(A.shape[0], BACKEND_NAMES[backend], _BUILDERS[backend](A))
