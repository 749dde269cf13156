"""block_lanczos against dense eigh on a small generalized problem, and its failure mode."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from modalsuper.eigensolver import block_lanczos


def _pencil(n=400, seed=1):
    rng = np.random.default_rng(seed)
    d = np.sort(rng.uniform(1.0, 1e4, n))
    d[:3] = 0.0  # a three-dimensional null space, like H0
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    M = sp.csr_matrix(np.diag(rng.uniform(0.5, 2.0, n)))
    Ms = np.sqrt(M.diagonal())
    K = (Q * d) @ Q.T
    K = Ms[:, None] * K * Ms[None, :]  # K = M^1/2 Q D Q^T M^1/2: eigenvalues d of (K, M)
    null = Q[:, :3] / Ms[:, None]
    return K, M, d, null


def test_matches_dense_eigh_with_deflation():
    K, M, d, null = _pencil()
    sigma = -1.0
    A = K - sigma * M.toarray()
    lu = sla.cho_factor(A)
    lam, X, stats = block_lanczos(lambda B: sla.cho_solve(lu, B), M, 20, sigma=sigma,
                                  deflate=null, block=8, max_dim=320)
    np.testing.assert_allclose(lam, d[3:23], rtol=1e-10)
    np.testing.assert_allclose(X.T @ (M @ X), np.eye(20), atol=1e-10)
    np.testing.assert_allclose(null.T @ (M @ X), 0.0, atol=1e-10)
    assert stats["max_residual"] < 1e-12 and stats["dim"] % 8 == 0


def test_raises_when_the_dimension_is_too_small():
    K, M, d, null = _pencil()
    lu = sla.cho_factor(K + M.toarray())
    with pytest.raises(RuntimeError, match="did not converge within dimension"):
        block_lanczos(lambda B: sla.cho_solve(lu, B), M, 20, sigma=-1.0, deflate=null, block=4,
                      max_dim=24)
