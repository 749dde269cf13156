"""Sparse symmetric positive definite factorisation with a fast optional backend.

`factorize_spd(A)` factors ``A`` once and returns an object whose ``solve(b)``
is reused for many right-hand sides (shift-invert Lanczos, implicit time
stepping). Backends, in the order tried by default (`PREFERENCE`):

``"pardiso(mkl)"``
    Intel MKL PARDISO through its C interface (``pypardiso`` installs and
    locates MKL; the extra ``fast`` on x86-64): supernodal LL' with METIS
    ordering, no iterative refinement. The fastest here at every size
    measured, to factorise and to solve (1.9k to 35k unknowns in
    ``benchmarks/RESULTS_foundation.md`` section 5; 92k in section 4).
``"cholmod(cholespy)"``
    The CHOLMOD bundled in the ``cholespy`` wheel (the extra ``fast``; BSD-3
    wrapper): simplicial LL' with nested-dissection (METIS) ordering.
``"cholmod(cvxopt)"``
    CHOLMOD through ``cvxopt.cholmod`` (GPL-3 package; used when installed,
    never required): supernodal LL' with AMD ordering and OpenBLAS.
``"superlu"``
    scipy's SuperLU (`scipy.sparse.linalg.splu`) in symmetric mode: minimum
    degree on ``A^T + A``, diagonal pivots only; positive definiteness is
    checked on the pivots. Always available.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["factorize_spd", "available_backends", "SPDFactor", "NotPositiveDefiniteError",
           "PREFERENCE", "BACKEND_NAMES"]

#: Backend keys in the order `factorize_spd` tries them.
PREFERENCE = ("pardiso", "cholespy", "cvxopt", "superlu")

#: The ``.backend`` string reported by each backend key.
BACKEND_NAMES = {"pardiso": "pardiso(mkl)", "cholespy": "cholmod(cholespy)", "cvxopt": "cholmod(cvxopt)",
                 "superlu": "superlu"}

from .tolerances import SYMMETRY_RTOL  # noqa: E402 (defined in tolerances.py)
from .errors import InputError, ModalsuperError


class NotPositiveDefiniteError(ModalsuperError, ValueError):
    """The matrix given to `factorize_spd` is not symmetric positive definite."""


def available_backends() -> tuple:
    """Backend keys importable here, in preference order (``"superlu"`` always last)."""
    mods = {"pardiso": "pypardiso", "cholespy": "cholespy", "cvxopt": "cvxopt"}
    out = [k for k in PREFERENCE[:-1] if importlib.util.find_spec(mods[k]) is not None]
    if "pardiso" in out:  # the wheel can be installed where MKL cannot load
        try:
            importlib.import_module("pypardiso")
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

    def __init__(self, n, backend, solve_2d, details=None):
        self.n = int(n)
        self.backend = backend
        self._solve_2d = solve_2d
        self._details = details

    @property
    def details(self) -> dict:
        """Backend facts: for PARDISO ``nnz_factor`` and the ``refinement_steps``
        of the last solve (always 0 here); empty for the other backends."""
        return {} if self._details is None else self._details()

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
            raise InputError(f"b must have shape ({self.n},) or ({self.n}, k), got {b.shape}")
        if b.ndim == 2 and b.shape[1] == 0:
            return np.empty_like(b)
        x = self._solve_2d(b.reshape(self.n, -1))  # each backend copies into the layout it needs
        return x.reshape(b.shape)

    def __repr__(self) -> str:
        return f"SPDFactor(n={self.n}, backend={self.backend!r})"


#: PARDISO error codes that mean the matrix is not positive definite.
_PARDISO_NOT_SPD = {-4: "zero or negative pivot", -7: "singular diagonal"}
_MKL = []


def _mkl_pardiso():
    """The ``pardiso`` and ``pardisoinit`` entry points of MKL's runtime library.

    pypardiso finds the library (``mkl_rt``, installed with it); its own
    wrapper is not used: it passes an ``iparm`` whose first entry is 0, which
    tells PARDISO to ignore every other setting and use its defaults, and
    those include two steps of iterative refinement per solve, each a
    residual and another pass through the factor (a solve three times too
    slow). It also converts the index arrays and searches the disk for the
    library on every call.
    """
    if not _MKL:
        import ctypes

        import pypardiso

        lib = pypardiso.ps.libmkl
        p_i32, p_i64 = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_int64)
        f = lib.pardiso
        f.argtypes = [p_i64, p_i32, p_i32, p_i32, p_i32, p_i32, ctypes.c_void_p, p_i32, p_i32,
                      p_i32, p_i32, p_i32, p_i32, ctypes.c_void_p, ctypes.c_void_p, p_i32]
        f.restype = None
        g = lib.pardisoinit
        g.argtypes = [p_i64, p_i32, p_i32]
        g.restype = None
        _MKL.extend([f, g, ctypes])
    return _MKL


def _pardiso_call(pt, iparm, n, phase, data=None, ia=None, ja=None, b=None):
    """One call of MKL's ``pardiso`` for a real SPD factor; returns (x, error)."""
    pardiso, _, c = _mkl_pardiso()
    i32 = c.c_int32
    if b is None:  # phases without a right-hand side (-1: release) still want valid pointers
        b = np.zeros((1, 1), order="F")
    x = np.empty_like(b, order="F")
    err = i32(0)

    def ptr(a, t=i32):
        return None if a is None else a.ctypes.data_as(c.POINTER(t))

    pardiso(ptr(pt, c.c_int64), c.byref(i32(1)), c.byref(i32(1)), c.byref(i32(_Pardiso.MTYPE)),
            c.byref(i32(phase)), c.byref(i32(n)), None if data is None else data.ctypes.data,
            ptr(ia), ptr(ja), None, c.byref(i32(b.shape[1])), ptr(iparm), c.byref(i32(0)),
            b.ctypes.data, x.ctypes.data, c.byref(err))
    return x, err.value


class _Pardiso:
    """One PARDISO Cholesky factor (mtype 2), released when garbage-collected.

    Settings (0-based ``iparm`` index, PARDISO's 1-based number in brackets):
    ``iparm[0] = 1`` (use the settings given), METIS nested dissection
    ([2] = 2; pardisoinit's default 3 is its OpenMP variant), no iterative
    refinement ([8] = 0: a Cholesky solve is backward stable; pardisoinit's
    default is 2), zero-based indices ([35] = 1).
    """

    MTYPE = 2  # real symmetric positive definite

    def __init__(self, A):
        import weakref

        _, init, c = _mkl_pardiso()
        U = sp.triu(A, format="csr")
        U.sort_indices()
        if U.nnz >= 2 ** 31:
            raise InputError(f"the matrix has {U.nnz} stored entries, more than PARDISO's 32-bit indices allow")
        self._data = np.ascontiguousarray(U.data, dtype=np.float64)
        self._ia = np.ascontiguousarray(U.indptr, dtype=np.int32)
        self._ja = np.ascontiguousarray(U.indices, dtype=np.int32)
        self.n = U.shape[0]
        self._pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        init(self._pt.ctypes.data_as(c.POINTER(c.c_int64)), c.byref(c.c_int32(self.MTYPE)),
             self.iparm.ctypes.data_as(c.POINTER(c.c_int32)))
        self.iparm[0] = 1
        self.iparm[1] = 2
        self.iparm[7] = 0
        self.iparm[34] = 1
        err = self._call(12, np.zeros((self.n, 1), order="F"))[1]
        weakref.finalize(self, _pardiso_call, self._pt, self.iparm, self.n, -1)  # phase -1: free
        if err in _PARDISO_NOT_SPD:
            raise NotPositiveDefiniteError(
                f"A is not positive definite (pardiso: {_PARDISO_NOT_SPD[err]}, error {err})")
        if err:
            raise RuntimeError(f"PARDISO factorisation failed with error {err}")

    def _call(self, phase, b):
        return _pardiso_call(self._pt, self.iparm, self.n, phase, self._data, self._ia, self._ja, b)

    def solve(self, b):
        x, err = self._call(33, np.asfortranarray(b))
        if err:
            raise RuntimeError(f"PARDISO solve failed with error {err}")
        return x

    @property
    def details(self):
        """``nnz_factor`` (entries of L) and ``refinement_steps`` of the last solve."""
        return {"nnz_factor": int(self.iparm[17]), "refinement_steps": int(self.iparm[6])}


def _pardiso(A):
    f = _Pardiso(A)
    return f.solve, lambda: f.details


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
        b = np.array(b, order="C")  # a writable C-ordered copy: cholespy rejects read-only input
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
    lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options=dict(SymmetricMode=True))
    d = lu.U.diagonal()
    if not np.array_equal(lu.perm_r, lu.perm_c) or not np.all(d > 0):
        raise NotPositiveDefiniteError(
            f"A is not positive definite (superlu: {int(np.sum(d <= 0))} non-positive pivot(s))"
        )

    def solve(b):
        return lu.solve(np.asarray(b))

    return solve


_BUILDERS = {"pardiso": _pardiso, "cholespy": _cholespy, "cvxopt": _cvxopt, "superlu": _superlu}


def factorize_spd(A, *, backend=None) -> SPDFactor:
    """Factor a sparse symmetric positive definite matrix once, for many solves.

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray, shape (n, n)
        Symmetric (to `SYMMETRY_RTOL`) positive definite, real (CSR or CSC
        are used as they are, other formats converted). Only the lower
        triangle is used by the CHOLMOD backends, the upper by PARDISO.
    backend : {None, "pardiso", "cholespy", "cvxopt", "superlu"}, optional
        None (default): the first of `PREFERENCE` that is importable.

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
        backend = available_backends()[0]
    if backend not in _BUILDERS:
        raise InputError(f"backend must be None or one of {tuple(_BUILDERS)}, got {backend!r}")
    if backend not in available_backends():
        raise ImportError(f"backend {backend!r} is not installed (available: {available_backends()})")
    if not sp.issparse(A):
        A = sp.csr_matrix(A, dtype=np.float64)
    elif A.format not in ("csr", "csc"):
        A = A.tocsr()
    A = A.astype(np.float64, copy=False)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise InputError(f"A must be a non-empty square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A.data)):
        bad = np.flatnonzero(~np.isfinite(A.data))
        outer = int(np.searchsorted(A.indptr, bad[0], side="right") - 1)
        row, col = (outer, int(A.indices[bad[0]])) if A.format == "csr" else \
            (int(A.indices[bad[0]]), outer)
        raise InputError(f"A has NaN or infinite entries: {bad.size} of {A.nnz} stored "
                         f"(first A[{row}, {col}] = {float(A.data[bad[0]])!r})")
    scale = np.abs(A.data).max(initial=0.0)
    asym = abs(A - A.T).max() if A.nnz else 0.0
    if asym > SYMMETRY_RTOL * scale:
        raise InputError(
            f"A must be symmetric: max |A - A^T| = {asym:.3g} > {SYMMETRY_RTOL:g} * max |A| "
            f"= {SYMMETRY_RTOL * scale:.3g}"
        )
    built = _BUILDERS[backend](A)
    solve, details = built if isinstance(built, tuple) else (built, None)
    return SPDFactor(A.shape[0], BACKEND_NAMES[backend], solve, details)
