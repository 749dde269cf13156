"""Repeated products of one sparse matrix with blocks of vectors.

The block Lanczos of `modalsuper.modal.lanczos` multiplies the mass matrix with
a block of 8 vectors about 1.5 times per block. scipy's CSR kernel runs one
scalar loop per vector over a row-major copy of the block; MKL's
inspector-executor sparse BLAS (``mkl_sparse_d_mm``, row-major layout, after
``mkl_sparse_optimize``) vectorises over the block. Measured with
``python benchmarks/bench_sparse_product.py --h 0.15 0.05 --block 1 8 16``
(one core, Fortran-ordered blocks in and out, layout copies included): the
horse's mass matrix at 92k DOFs (2.3 M entries), blocks of 8: 8.8 ms with
MKL, 13.8 ms with scipy (1.56 times); 35k DOFs: 1.9 and 3.4 ms (1.79); blocks
of 16: 1.45-1.54. For a single vector scipy's kernel is faster (MKL 0.84-0.86
times its speed) and is used.

`SparseProduct(A)` uses MKL where it loads (the runtime library that the
``fast`` extra's ``pypardiso`` installs, as for `modalsuper.linalg`) and
scipy otherwise; both give ``A @ X`` to rounding.
"""

from __future__ import annotations

import ctypes
import weakref

import numpy as np
import scipy.sparse as sp
from ..errors import InputError, InputTypeError

__all__ = ["SparseProduct"]

# sparse_operation_t, sparse_matrix_type_t, sparse_fill_mode_t, sparse_diag_type_t,
# sparse_layout_t, sparse_index_base_t of mkl_spblas.h
_NON_TRANSPOSE, _GENERAL, _LOWER, _NON_UNIT, _ROW_MAJOR, _ZERO_BASED = 10, 20, 40, 50, 101, 0
#: calls announced to ``mkl_sparse_set_mm_hint`` (it only selects the kernel)
_EXPECTED_CALLS = 1000


class _Descr(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("mode", ctypes.c_int), ("diag", ctypes.c_int)]


_LIB = []


def _mkl_spblas():
    """MKL's sparse BLAS entry points, or None where MKL does not load."""
    if not _LIB:
        try:
            import pypardiso

            lib = pypardiso.ps.libmkl
            create, mm = lib.mkl_sparse_d_create_csr, lib.mkl_sparse_d_mm
        except (ImportError, OSError, AttributeError):
            _LIB.append(None)
            return None
        c = ctypes
        create.restype = mm.restype = lib.mkl_sparse_optimize.restype = c.c_int
        lib.mkl_sparse_set_mm_hint.restype = lib.mkl_sparse_destroy.restype = c.c_int
        create.argtypes = [c.POINTER(c.c_void_p), c.c_int, c.c_int, c.c_int,
                           c.c_void_p, c.c_void_p, c.c_void_p, c.c_void_p]
        mm.argtypes = [c.c_int, c.c_double, c.c_void_p, _Descr, c.c_int, c.c_void_p, c.c_int,
                       c.c_int, c.c_double, c.c_void_p, c.c_int]
        lib.mkl_sparse_set_mm_hint.argtypes = [c.c_void_p, c.c_int, _Descr, c.c_int, c.c_int, c.c_int]
        lib.mkl_sparse_optimize.argtypes = [c.c_void_p]
        lib.mkl_sparse_destroy.argtypes = [c.c_void_p]
        _LIB.append(lib)
    return _LIB[0]


class SparseProduct:
    """``A @ X`` for one fixed sparse matrix and many blocks X.

    Parameters
    ----------
    A : scipy sparse matrix or array, shape (n_rows, n_cols)
    backend : {None, "mkl", "scipy"}, optional
        None: MKL where it loads and the indices fit in 32 bits, else scipy.
    block : int, optional
        Block width to tune MKL's kernel for (other widths work too).

    Attributes
    ----------
    backend : str
        ``"mkl"`` or ``"scipy"``.
    shape : tuple of int

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> from modalsuper.modal._sparse_product import SparseProduct
    >>> A = sp.random(50, 50, density=0.1, random_state=0, format="csr")
    >>> X = np.random.default_rng(0).standard_normal((50, 8))
    >>> bool(np.allclose(SparseProduct(A)(X), A @ X, rtol=1e-14, atol=1e-14))
    True
    """

    def __init__(self, A, *, backend=None, block=8):
        if not sp.issparse(A):
            raise InputTypeError(f"A must be a scipy sparse matrix, got {type(A).__name__}")
        if backend not in (None, "mkl", "scipy"):
            raise InputError(f"backend must be None, 'mkl' or 'scipy', got {backend!r}")
        A = sp.csr_matrix(A, dtype=np.float64)  # may share the caller's arrays:
        if not A.has_sorted_indices:            # sort a copy, never the caller's matrix
            A = A.sorted_indices()
        self.shape = A.shape
        self._A = A
        lib = _mkl_spblas() if backend != "scipy" else None
        fits = A.nnz < 2 ** 31 and max(A.shape) < 2 ** 31
        if backend == "mkl" and (lib is None or not fits):
            raise InputError("backend='mkl' needs MKL (the 'fast' extra) and 32-bit indices")
        self.backend = "mkl" if lib is not None and fits else "scipy"
        if self.backend == "mkl":
            self._init_mkl(lib, A, int(block))

    def _init_mkl(self, lib, A, block):
        self._ip = np.ascontiguousarray(A.indptr, dtype=np.int32)  # kept: MKL does not copy
        self._ix = np.ascontiguousarray(A.indices, dtype=np.int32)
        self._data = np.ascontiguousarray(A.data)
        h = ctypes.c_void_p()
        st = lib.mkl_sparse_d_create_csr(ctypes.byref(h), _ZERO_BASED, A.shape[0], A.shape[1],
                                         self._ip.ctypes.data, self._ip.ctypes.data + 4,
                                         self._ix.ctypes.data, self._data.ctypes.data)
        if st:
            raise RuntimeError(f"mkl_sparse_d_create_csr failed with status {st}")
        self._h, self._lib = h, lib
        weakref.finalize(self, lib.mkl_sparse_destroy, h)
        self._descr = _Descr(_GENERAL, _LOWER, _NON_UNIT)
        lib.mkl_sparse_set_mm_hint(h, _NON_TRANSPOSE, self._descr, _ROW_MAJOR, block, _EXPECTED_CALLS)
        lib.mkl_sparse_optimize(h)  # a failed hint or optimisation only leaves the default kernel
        self._work = {}

    def __call__(self, X, out=None) -> np.ndarray:
        """``A @ X``.

        Parameters
        ----------
        X : array_like, shape (n_cols,) or (n_cols, k)
        out : ndarray, shape (n_rows, k), optional
            Written in place (any layout) and returned.

        Returns
        -------
        ndarray, shape (n_rows,) or (n_rows, k)
            Fortran-ordered for 2-D input (unless `out` is given).
        """
        X = np.asarray(X, dtype=np.float64)
        if X.ndim not in (1, 2) or X.shape[0] != self.shape[1]:
            raise InputError(f"X must have shape ({self.shape[1]},) or ({self.shape[1]}, k), "
                             f"got {X.shape}")
        X2 = X.reshape(X.shape[0], -1)
        k = X2.shape[1]
        if out is not None and out.shape != (self.shape[0], k):
            raise InputError(f"out must have shape {(self.shape[0], k)}, got {out.shape}")
        if self.backend == "scipy" or k <= 1:
            Y = self._A @ X2
        else:
            if k not in self._work:  # row-major work blocks, reused: no fresh pages per call
                self._work = {k: (np.empty((self.shape[1], k)), np.empty((self.shape[0], k)))}
            Xc, Y = self._work[k]
            Xc[...] = X2
            st = self._lib.mkl_sparse_d_mm(_NON_TRANSPOSE, 1.0, self._h, self._descr, _ROW_MAJOR,
                                           Xc.ctypes.data, k, k, 0.0, Y.ctypes.data, k)
            if st:
                raise RuntimeError(f"mkl_sparse_d_mm failed with status {st}")
        if out is not None:
            out[...] = Y
            return out
        return np.array(Y, order="F").reshape(self.shape[0], *X.shape[1:])
