"""block_lanczos against dense eigh on a small generalized problem, and its failure mode."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from modalsuper.modal.lanczos import LanczosBreakdown, block_lanczos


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
    assert stats["unpaired_at"] is None  # blocks in pairs all the way
    # the loss of orthogonality the local pass leaves, which the full pass removes, is small
    assert 0.0 < stats["max_loss"] < 1e-10
    assert set(stats["timings_s"]) == {"solve", "orthogonalize", "ritz"}
    assert all(v >= 0 for v in stats["timings_s"].values())


def _factor(K, M, sigma=-1.0):
    lu = sla.cho_factor(K - sigma * M.toarray())
    return lambda B: sla.cho_solve(lu, B)


def test_stops_after_either_block_of_a_pair_and_the_tentative_mass_product_is_exact_enough(monkeypatch):
    """Blocks come in pairs with one full pass for both; convergence is checked
    after each. Here it comes after an odd number of blocks, i.e. after the first
    step of a pair. Taking the exact product with M for every re-orthogonalised
    tentative block instead of reusing M Qt (TENTATIVE_MASS_REUSE = 0) changes
    nothing beyond rounding."""
    import modalsuper.modal.lanczos as es

    K, M, d, null = _pencil()
    lam, X, st = block_lanczos(_factor(K, M), M, 20, sigma=-1.0, deflate=null, block=8, max_dim=320)
    assert st["n_blocks"] % 2 == 1 and st["dim"] == 8 * st["n_blocks"]
    np.testing.assert_allclose(lam, d[3:23], rtol=1e-12)
    np.testing.assert_allclose(X.T @ (M @ X), np.eye(20), atol=1e-12)
    monkeypatch.setattr(es, "TENTATIVE_MASS_REUSE", 0.0)
    lam0, X0, st0 = block_lanczos(_factor(K, M), M, 20, sigma=-1.0, deflate=null, block=8, max_dim=320)
    assert st0["n_blocks"] == st["n_blocks"]
    np.testing.assert_allclose(lam0, lam, rtol=1e-13)
    np.testing.assert_allclose(np.abs(np.sum(X0 * (M @ X), axis=0)), 1.0, atol=1e-10)


def test_a_stiff_spectrum_or_an_invariant_start_goes_on_one_block_at_a_time():
    """A cluster 1e4 times below the rest of the shift-invert spectrum: OP acting
    on the tentative block amplifies its defect of orthogonality pair after pair;
    past PAIR_LOSS_LIMIT the solver drops that pair's second block and goes on one
    block at a time. Starting from exact eigenvectors (a near-invariant subspace)
    does the same at once."""
    rng = np.random.default_rng(1)
    n = 400
    d = np.sort(rng.uniform(1.0, 1e4, n))
    d[:3], d[3:6] = 0.0, 1e-4
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    K, M = (Q * d) @ Q.T, sp.identity(n, format="csr")
    lam, X, st = block_lanczos(_factor(K, M, sigma=-1e-7), M, 20, sigma=-1e-7, deflate=Q[:, :3],
                               block=8, max_dim=320)
    assert st["unpaired_at"] is not None and st["unpaired_at"] < st["dim"]
    assert st["n_blocks"] <= st["dim"] // 8 + 1  # at most the dropped block's solve is lost
    np.testing.assert_allclose(lam, d[3:23], rtol=1e-8)  # the cluster: 3.4e-9, as without pairs
    np.testing.assert_allclose(X.T @ X, np.eye(20), atol=1e-12)

    K, M, d, null = _pencil()
    w, V = sla.eigh(K, M.toarray())
    lam, X, st = block_lanczos(_factor(K, M), M, 12, sigma=-1.0, deflate=null, block=8,
                               start=V[:, 3:11])
    assert st["unpaired_at"] == 8
    np.testing.assert_allclose(lam, d[3:15], rtol=1e-12)
    np.testing.assert_allclose(X.T @ (M @ X), np.eye(12), atol=1e-12)


def test_same_pairs_with_scipy_products_where_mkl_is_missing(monkeypatch):
    import modalsuper.modal._sparse_product as spm

    K, M, d, null = _pencil()
    lam, X, st = block_lanczos(_factor(K, M), M, 20, sigma=-1.0, deflate=null, block=8, max_dim=320)
    monkeypatch.setattr(spm, "_LIB", [None])
    lam_s, X_s, st_s = block_lanczos(_factor(K, M), M, 20, sigma=-1.0, deflate=null, block=8,
                                     max_dim=320)
    assert st_s["mass_product"] == "scipy"
    np.testing.assert_allclose(lam_s, d[3:23], rtol=1e-12)
    np.testing.assert_allclose(lam_s, lam, rtol=1e-13)
    np.testing.assert_allclose(X_s.T @ (M @ X_s), np.eye(20), atol=1e-12)


def test_eigenvectors_have_small_residuals_in_k():
    """Each Ritz pair satisfies K x = lambda M x to rounding (relative to |K x|), not
    only in the shift-invert norm the convergence test uses."""
    K, M, d, null = _pencil()
    lam, X, _ = block_lanczos(_factor(K, M), M, 20, sigma=-1.0, deflate=null, block=8, max_dim=320)
    r = K @ X - (M @ X) * lam
    assert np.max(np.linalg.norm(r, axis=0) / np.linalg.norm(K @ X, axis=0)) < 1e-11


def test_repeated_eigenvalues_come_out_as_an_orthonormal_cluster_basis():
    n = 300
    rng = np.random.default_rng(4)
    d = np.concatenate([[0.0, 0.0], np.full(5, 7.0), np.sort(rng.uniform(10.0, 1e3, n - 7))])
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    K, M = (Q * d) @ Q.T, sp.identity(n, format="csr")
    lam, X, _ = block_lanczos(_factor(K, M), M, 8, sigma=-1.0, deflate=Q[:, :2], block=6)
    np.testing.assert_allclose(lam, d[2:10], rtol=1e-11)
    np.testing.assert_allclose(X.T @ X, np.eye(8), atol=1e-11)
    # the five computed vectors of the cluster span the exact eigenspace
    cos = np.linalg.svd(Q[:, 2:7].T @ X[:, :5], compute_uv=False)
    np.testing.assert_allclose(cos, 1.0, atol=1e-10)


def test_start_fields():
    K, M, d, null = _pencil()
    solve = _factor(K, M)
    _, _, st_rand = block_lanczos(solve, M, 8, sigma=-1.0, deflate=null, block=8)
    # starting from the wanted eigenvectors themselves converges at once
    w, V = sla.eigh(K, M.toarray())
    lam, _, st = block_lanczos(solve, M, 8, sigma=-1.0, deflate=null, block=8, start=V[:, 3:11])
    np.testing.assert_allclose(lam, d[3:11], rtol=1e-10)
    # one block: the check after the first block's own step, confirmed with its full pass
    assert st["n_blocks"] == 1 and st_rand["n_blocks"] > 1
    with pytest.raises(ValueError, match="start has 9 columns, more than block=8"):
        block_lanczos(solve, M, 8, sigma=-1.0, deflate=null, block=8, start=V[:, :9])
    with pytest.raises(ValueError, match="start must be finite and have no zero column"):
        block_lanczos(solve, M, 8, sigma=-1.0, deflate=null, block=8, start=np.zeros((400, 2)))
    with pytest.raises(LanczosBreakdown, match="rank deficient"):
        block_lanczos(solve, M, 8, sigma=-1.0, deflate=null, block=8,
                      start=np.column_stack([V[:, 5]] * 8))


def test_rejects_impossible_n_wanted():
    K, M, d, null = _pencil()
    # 400 unknowns, 3 deflated, two blocks of 8 beyond the wanted pairs
    with pytest.raises(ValueError, match="n_wanted must be between 1 and 381 for this problem, got 390"):
        block_lanczos(_factor(K, M), M, 390, sigma=-1.0, deflate=null, block=8)
    with pytest.raises(ValueError, match="got 0"):
        block_lanczos(_factor(K, M), M, 0, sigma=-1.0, deflate=null, block=8)


def test_raises_when_the_dimension_is_too_small():
    K, M, d, null = _pencil()
    lu = sla.cho_factor(K + M.toarray())
    with pytest.raises(RuntimeError, match="did not converge within dimension"):
        block_lanczos(lambda B: sla.cho_solve(lu, B), M, 20, sigma=-1.0, deflate=null, block=4,
                      max_dim=24)


def test_a_block_nearly_inside_the_basis_gets_a_second_full_pass():
    """When the full pass removes more than it leaves, classical Gram-Schmidt is
    repeated for those columns ("twice is enough"), and the result is orthogonal."""
    from modalsuper.modal.lanczos import _full_pass
    from modalsuper.modal._sparse_product import SparseProduct

    n, b, m = 200, 4, 16
    rng = np.random.default_rng(7)
    M = sp.diags(rng.uniform(0.5, 2.0, n), format="csr")
    Q = np.asfortranarray(np.linalg.qr(rng.standard_normal((n, m)))[0] / np.sqrt(M.diagonal())[:, None])
    near = Q[:, :b] @ rng.standard_normal((b, b)) + 1e-6 * rng.standard_normal((n, b))
    fresh = rng.standard_normal((n, b))
    Z = np.asfortranarray(np.column_stack([near, fresh]))
    Z_in = Z.copy()
    Zo, c, repeated, loss = _full_pass(Z, M @ Z, Q, m, SparseProduct(M))
    np.testing.assert_array_equal(repeated, [True] * b + [False] * b)
    assert loss > 1e3
    assert np.abs(Q.T @ (M @ Zo)).max() < 1e-14 * np.abs(Zo).max()
    np.testing.assert_allclose(Q @ c + Zo, Z_in, atol=1e-14)
