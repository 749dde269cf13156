"""factorize_spd: every available backend solves like spsolve, and rejects bad input."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.linalg import (BACKEND_NAMES, NotPositiveDefiniteError, available_backends,
                               factorize_spd)

BACKENDS = [
    pytest.param(k, marks=pytest.mark.skipif(k not in available_backends(),
                                             reason=f"{k} is not installed"))
    for k in ("pardiso", "cholespy", "cvxopt", "superlu")
]


@pytest.fixture(scope="module")
def shifted():
    """K - sigma M of a small P2 elastic box, sigma < 0 (SPD)."""
    model = FEModel.from_body(box_mesh(1.0, 0.5, 0.4, n=(3, 2, 2), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    sigma = -(2 * np.pi * 5.0) ** 2
    return (model.K - sigma * model.M).tocsc()


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_matches_spsolve(shifted, backend):
    A = shifted
    f = factorize_spd(A, backend=backend)
    assert f.backend == BACKEND_NAMES[backend] and f.n == A.shape[0]
    rng = np.random.default_rng(0)
    b = rng.normal(size=A.shape[0])
    ref = spla.spsolve(A, b)
    x = f.solve(b)
    assert x.shape == b.shape
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    B = rng.normal(size=(A.shape[0], 5))
    X = f.solve(B)
    assert X.shape == B.shape
    np.testing.assert_allclose(X, spla.spsolve(A, B), rtol=1e-9, atol=1e-12 * np.abs(X).max())
    assert np.linalg.norm(A @ X - B) <= 1e-10 * np.linalg.norm(B)
    # Fortran-ordered and (n, 1) right-hand sides
    np.testing.assert_allclose(f.solve(np.asfortranarray(B)), X, rtol=1e-13, atol=0)
    assert f.solve(b[:, None]).shape == (A.shape[0], 1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rejects_indefinite(backend):
    A = sp.diags([4.0, -1.0, 3.0]).tocsc()
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        factorize_spd(A, backend=backend)


def test_default_backend_and_validation(shifted):
    f = factorize_spd(shifted)
    assert f.backend == BACKEND_NAMES[available_backends()[0]]
    with pytest.raises(ValueError, match="must be symmetric"):
        factorize_spd(sp.csc_matrix(np.array([[2.0, 1.0], [0.0, 2.0]])))
    with pytest.raises(ValueError, match="square"):
        factorize_spd(sp.csc_matrix(np.ones((2, 3))))
    with pytest.raises(ValueError, match="backend must be None or one of"):
        factorize_spd(shifted, backend="mumps")
    with pytest.raises(ValueError, match=r"b must have shape \(%d,\)" % shifted.shape[0]):
        f.solve(np.ones(3))


def test_pardiso_honours_its_settings(shifted):
    """Regression: pypardiso's own wrapper passes iparm[0] = 0, which makes PARDISO
    ignore every setting and run two iterative-refinement steps per solve (each
    another pass through the factor). Ours must run none."""
    if "pardiso" not in available_backends():
        pytest.skip("pypardiso is not installed")
    f = factorize_spd(shifted, backend="pardiso")
    b = np.random.default_rng(3).normal(size=(shifted.shape[0], 3))
    x = f.solve(b)
    d = f.details
    assert d["refinement_steps"] == 0
    assert shifted.shape[0] <= d["nnz_factor"] <= shifted.shape[0] ** 2
    # backward stable without refinement: residual at rounding level
    r = shifted @ x - b
    assert np.abs(r).max() <= 1e-13 * abs(shifted).max() * np.abs(x).max() * shifted.shape[0]


def test_details_are_empty_for_other_backends(shifted):
    assert factorize_spd(shifted, backend="superlu").details == {}


def test_default_is_the_first_available_backend():
    n = 500
    A = sp.diags([np.full(n - 1, -1.0), np.full(n, 4.0), np.full(n - 1, -1.0)], [-1, 0, 1])
    f = factorize_spd(A)
    assert f.backend == BACKEND_NAMES[available_backends()[0]]
    x = np.arange(n, dtype=float)
    np.testing.assert_allclose(f.solve(A @ x), x, rtol=1e-10, atol=1e-9)
    # COO input is converted, CSR used as it is
    np.testing.assert_allclose(factorize_spd(A.tocoo()).solve(A @ x), x, rtol=1e-10, atol=1e-9)
