"""SparseProduct against scipy's own product (the oracle), for both backends."""

import numpy as np
import pytest
import scipy.sparse as sp

import modalsuper.modal._sparse_product as spm
from modalsuper.modal._sparse_product import SparseProduct

BACKENDS = ["scipy"] + (["mkl"] if spm._mkl_spblas() is not None else [])


def _matrix(n_rows=300, n_cols=300, seed=3):
    A = sp.random(n_rows, n_cols, density=0.05, random_state=seed, format="csr")
    A = A.tolil()
    A[7, :] = 0.0  # an empty row
    return A.tocsr()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("k", [1, 8, 13])
def test_matches_scipy_for_blocks_of_any_width_and_layout(backend, k):
    A = _matrix()
    P = SparseProduct(A, backend=backend)
    assert P.backend == backend
    rng = np.random.default_rng(k)
    for order in "CF":
        X = np.array(rng.standard_normal((300, k)), order=order)
        Y = P(X)
        assert Y.shape == (300, k) and Y.flags.f_contiguous
        np.testing.assert_allclose(Y, A @ X, rtol=1e-13, atol=1e-13 * np.abs(A @ X).max())
    x = rng.standard_normal(300)
    np.testing.assert_allclose(P(x), A @ x, rtol=1e-13, atol=1e-13 * np.abs(A @ x).max())
    assert P(x).shape == (300,)


@pytest.mark.parametrize("backend", BACKENDS)
def test_out_and_rectangular_matrices(backend):
    A = _matrix(120, 300, seed=5)
    P = SparseProduct(A, backend=backend)
    X = np.random.default_rng(1).standard_normal((300, 8))
    big = np.zeros((120, 20), order="F")
    out = P(X, out=big[:, 4:12])  # a column block of a larger array, written in place
    assert np.shares_memory(out, big)
    np.testing.assert_allclose(big[:, 4:12], A @ X, rtol=1e-13, atol=1e-13 * np.abs(A @ X).max())
    assert not big[:, :4].any() and not big[:, 12:].any()
    # widths alternate: the work blocks follow
    for k in (3, 8, 3):
        Xk = X[:, :k]
        np.testing.assert_allclose(P(Xk), A @ Xk, rtol=1e-13, atol=1e-13 * np.abs(A @ Xk).max())


def test_bad_input_is_named():
    A = _matrix()
    with pytest.raises(TypeError, match="A must be a scipy sparse matrix, got ndarray"):
        SparseProduct(A.toarray())
    with pytest.raises(ValueError, match="backend must be None, 'mkl' or 'scipy', got 'cuda'"):
        SparseProduct(A, backend="cuda")
    P = SparseProduct(A)
    with pytest.raises(ValueError, match=r"X must have shape \(300,\) or \(300, k\), got \(299, 2\)"):
        P(np.zeros((299, 2)))
    with pytest.raises(ValueError, match=r"out must have shape \(300, 2\), got \(300, 3\)"):
        P(np.zeros((300, 2)), out=np.zeros((300, 3)))


def test_without_mkl_the_scipy_backend_is_used(monkeypatch):
    monkeypatch.setattr(spm, "_LIB", [None])
    A = _matrix()
    assert SparseProduct(A).backend == "scipy"
    with pytest.raises(ValueError, match="backend='mkl' needs MKL"):
        SparseProduct(A, backend="mkl")


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_unsorted_matrix_is_used_as_given_and_left_untouched(backend):
    A = _matrix()
    # each row's entries in reverse column order
    data, indices = A.data.copy(), A.indices.copy()
    for i in range(A.shape[0]):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        data[lo:hi], indices[lo:hi] = data[lo:hi][::-1], indices[lo:hi][::-1]
    U = sp.csr_matrix((data, indices, A.indptr.copy()), shape=A.shape)
    U.has_sorted_indices = False
    before = U.indices.copy()
    X = np.random.default_rng(2).standard_normal((300, 8))
    np.testing.assert_allclose(SparseProduct(U, backend=backend)(X), A @ X, rtol=1e-13,
                               atol=1e-13 * np.abs(A @ X).max())
    np.testing.assert_array_equal(U.indices, before)
