"""The modal basis against a dense eigh oracle, its invariants and its bad inputs."""

import numpy as np
import pytest
import scipy.linalg as sla

from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry import Body
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal.basis import ModalBasis, ModalError, effective_mass

RUBBER = Material(E=1.0e6, nu=0.3, rho=1000.0)


@pytest.fixture(scope="module")
def bar_model():
    body = box_mesh(1.0, 0.3, 0.2, n=(5, 2, 2), order=2)
    return FEModel.from_body(body, RUBBER)


@pytest.fixture(scope="module")
def slender_bar():
    """1 m x 0.2 m x 0.2 m, P2: enough unknowns for the block Lanczos of ``method="auto"``."""
    return FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=(10, 2, 2), order=2), RUBBER)


@pytest.fixture(scope="module")
def dense(bar_model):
    K, M = bar_model.K.toarray(), bar_model.M.toarray()
    w2, V = sla.eigh(K, M)
    return w2, V


def test_frequencies_match_dense_eigh(bar_model, dense):
    basis = ModalBasis.compute(bar_model, n_modes=25)
    w2, _ = dense
    assert basis.n_rigid == 6
    # the six smallest dense eigenvalues are the rigid ones, the rest elastic
    np.testing.assert_allclose(basis.omega**2, w2[6:31], rtol=1e-10)
    assert np.all(np.abs(w2[:6]) < 1e-8 * w2[6])
    assert list(basis.mode_numbers) == list(range(1, 26))


def test_orthonormality_and_null_space(bar_model):
    basis = ModalBasis.compute(bar_model, n_modes=25)
    K, M = bar_model.K, bar_model.M
    phi, phi0 = basis.phi, basis.phi0
    np.testing.assert_allclose(phi.T @ (M @ phi), np.eye(25), atol=1e-10)
    np.testing.assert_allclose(phi.T @ (K @ phi), np.diag(basis.omega**2), atol=1e-10 * basis.omega[-1] ** 2)
    np.testing.assert_allclose(phi0.T @ (M @ phi0), np.eye(6), atol=1e-12)
    np.testing.assert_allclose(phi0.T @ (M @ phi), 0.0, atol=1e-12)
    # H0 is in the null space of K
    assert np.abs(K @ phi0).max() < 1e-9 * abs(K).max()
    assert basis.rigid_labels == ("x", "y", "z", "rx", "ry", "rz")


def test_repeated_frequencies_give_an_orthonormal_cluster_basis():
    # a cube has many exactly repeated frequencies by symmetry
    body = box_mesh(1.0, 1.0, 1.0, n=(3, 3, 3), order=1)
    model = FEModel.from_body(body, RUBBER)
    basis = ModalBasis.compute(model, n_modes=12)
    w2, V = sla.eigh(model.K.toarray(), model.M.toarray())
    np.testing.assert_allclose(basis.omega**2, w2[6:18], rtol=1e-10)
    rel_gap = np.diff(basis.omega) / basis.omega[1:]
    assert np.any(rel_gap < 1e-8), "the test needs a repeated frequency"
    # the computed cluster spans the dense invariant subspace
    lam = basis.omega[0] ** 2
    cluster = np.abs(w2 / lam - 1) < 1e-8
    mine = np.abs(basis.omega**2 / lam - 1) < 1e-8
    assert cluster.sum() == mine.sum() >= 2
    M = model.M.toarray()
    Vd = V[:, cluster]
    P = basis.phi[:, mine]
    s = sla.svdvals(Vd.T @ M @ P)  # cosines of the principal angles
    np.testing.assert_allclose(s, 1.0, atol=1e-8)


def test_f_max_band_and_views(bar_model, dense):
    w2, _ = dense
    f_all = np.sqrt(w2[6:]) / (2 * np.pi)
    f_max = 0.5 * (f_all[9] + f_all[10])
    basis = ModalBasis.compute(bar_model, f_max=f_max)
    assert basis.n_modes == 10
    np.testing.assert_allclose(basis.freq, f_all[:10], rtol=1e-10)
    t = basis.truncated(4)
    assert t.n_modes == 4 and t.n_rigid == 6
    b = basis.band(f_all[3] * 0.999, f_all[6] * 1.001)
    assert list(b.mode_numbers) == [4, 5, 6, 7]
    with pytest.raises(ValueError, match="holds no mode"):
        basis.band(1e6, 2e6)
    with pytest.raises(ValueError, match="n must be an integer in 0..10"):
        basis.truncated(11)


def test_table_effective_mass_sums_to_one_with_all_modes():
    body = box_mesh(1.0, 0.4, 0.3, n=(2, 1, 1), order=1)
    model = FEModel.from_body(body, RUBBER)
    n = model.n_dofs - 6 - 1
    basis = ModalBasis.compute(model, n_modes=n)
    # elastic modes of a free body carry no effective mass: it is all in H0
    eff = effective_mass(model, basis.phi)
    assert eff.sum(axis=0).max() < 1e-10
    eff0 = effective_mass(model, basis.phi0).sum(axis=0)
    np.testing.assert_allclose(eff0, 1.0, rtol=1e-10)
    table = basis.table(model)
    assert table["mode"][0] == 1 and table.dtype.names[:2] == ("mode", "freq_hz")


def test_constrained_insert_leaves_one_rigid_mode_with_all_the_x_mass():
    body = box_mesh(1.2, 0.4, 0.4, n=(6, 2, 2), order=1)
    c = body.points[body.vertex_cells].mean(axis=1)
    inside = np.flatnonzero((np.abs(c[:, 0] - 0.6) < 0.2))
    body = body.with_regions(insert=inside)
    model = FEModel.from_body(body, RUBBER, constraint=RigidInsert("insert", free=("x",)))
    basis = ModalBasis.compute(model, n_modes=10)
    assert basis.n_rigid == 1
    eff = effective_mass(model, basis.phi0)
    np.testing.assert_allclose(eff[0, 0], 1.0, rtol=1e-12)
    np.testing.assert_allclose(eff[0, 1:3], 0.0, atol=1e-14)
    # the elastic modes carry no x momentum
    assert effective_mass(model, basis.phi)[:, 0].max() < 1e-12
    # and their frequencies agree with a dense solve of the reduced pair
    Kr, Mr = model.reduced()
    w2 = sla.eigh(Kr.toarray(), Mr.toarray(), eigvals_only=True)
    np.testing.assert_allclose(basis.omega**2, w2[1:11], rtol=1e-10)


def test_two_pieces_are_a_clear_error():
    a = box_mesh(1.0, 0.3, 0.3, n=(2, 1, 1))
    pts = np.vstack([a.points, a.points + [2.0, 0, 0]])
    cells = np.vstack([a.cells, a.cells + a.n_points])
    model = FEModel.from_body(Body(pts, cells), RUBBER)
    with pytest.raises(ModalError, match=r"12 zero-energy motions.*several pieces"):
        ModalBasis.compute(model, n_modes=8)


def test_bad_input(bar_model):
    with pytest.raises(ValueError, match="n_modes=100000 is more than this model allows"):
        ModalBasis.compute(bar_model, n_modes=100000)
    with pytest.raises(ValueError, match="f_max must be a positive frequency in Hz, got -1"):
        ModalBasis.compute(bar_model, f_max=-1.0)
    with pytest.raises(ValueError, match="f_max must be a positive frequency in Hz, got 0"):
        ModalBasis.compute(bar_model, f_max=0)
    with pytest.raises(ValueError, match="exactly one of n_modes and f_max"):
        ModalBasis.compute(bar_model)
    with pytest.raises(ValueError, match="n_modes must be a positive integer, got 2.5"):
        ModalBasis.compute(bar_model, n_modes=2.5)
    with pytest.raises(ValueError, match="f_max=0.001 Hz holds no elastic mode"):
        ModalBasis.compute(bar_model, f_max=1e-3)


def test_block_lanczos_agrees_with_arpack_and_dense(bar_model, dense):
    w2, _ = dense
    b = ModalBasis.compute(bar_model, n_modes=25, method="block")
    a = ModalBasis.compute(bar_model, n_modes=25, method="arpack")
    assert "block Lanczos" in b.info["solver"] and "ARPACK" in a.info["solver"]
    np.testing.assert_allclose(b.omega**2, w2[6:31], rtol=1e-10)
    np.testing.assert_allclose(b.omega, a.omega, rtol=1e-11)
    M, K = bar_model.M, bar_model.K
    np.testing.assert_allclose(b.phi.T @ (M @ b.phi), np.eye(25), atol=1e-10)
    np.testing.assert_allclose(b.phi0.T @ (M @ b.phi), 0.0, atol=1e-12)
    np.testing.assert_allclose(b.phi.T @ (K @ b.phi), np.diag(b.omega**2), atol=1e-10 * b.omega[-1] ** 2)
    with pytest.raises(ValueError, match='method must be "auto", "arpack" or "block"'):
        ModalBasis.compute(bar_model, n_modes=3, method="lobpcg")


def test_block_lanczos_on_the_constrained_model():
    body = box_mesh(1.2, 0.4, 0.4, n=(6, 2, 2), order=2)
    c = body.points[body.vertex_cells].mean(axis=1)
    body = body.with_regions(insert=np.flatnonzero(np.abs(c[:, 0] - 0.6) < 0.2))
    model = FEModel.from_body(body, RUBBER, constraint=RigidInsert("insert", free=("x",)))
    b = ModalBasis.compute(model, n_modes=12, method="block")
    a = ModalBasis.compute(model, n_modes=12, method="arpack")
    assert b.n_rigid == 1
    np.testing.assert_allclose(b.omega, a.omega, rtol=1e-10)


def test_m_orthonormalize_one_and_two_passes(bar_model):
    """Far-from-orthonormal input takes the second pass; either way the result is
    M-orthonormal, M-orthogonal to `against` and spans the same space off it."""
    from modalsuper.modal.basis import m_orthonormalize, rigid_basis

    M = bar_model.M
    phi0, _ = rigid_basis(bar_model)
    rng = np.random.default_rng(5)
    V = rng.standard_normal((M.shape[0], 7)) @ np.diag(10.0 ** np.arange(7)) + phi0[:, :1]
    for W in (V, m_orthonormalize(V, M, against=phi0)):  # raw, then already orthonormal
        Q = m_orthonormalize(W, M, against=phi0)
        np.testing.assert_allclose(Q.T @ (M @ Q), np.eye(7), atol=1e-13)
        assert np.abs(phi0.T @ (M @ Q)).max() < 1e-13
        off = V - phi0 @ (phi0.T @ (M @ V))
        coef = np.linalg.lstsq(Q, off, rcond=None)[0]
        assert np.linalg.norm(Q @ coef - off) <= 1e-10 * np.linalg.norm(off)


def test_auto_method_picks_block_for_few_modes_of_a_larger_model(slender_bar):
    from modalsuper import tolerances as tol

    model = slender_bar
    assert model.n_q >= tol.BLOCK_LANCZOS_MIN_DOFS
    few = int(tol.BLOCK_LANCZOS_MAX_FRACTION * model.n_q)
    a = ModalBasis.compute(model, n_modes=few)
    b = ModalBasis.compute(model, n_modes=few + 10)
    assert "block Lanczos" in a.info["solver"] and a.info["block_lanczos"]["block"] == tol.BLOCK_LANCZOS_SIZE
    assert "ARPACK" in b.info["solver"] and b.info["arpack"]["n_solves"] > few
    np.testing.assert_allclose(a.omega, b.omega[:few], rtol=1e-10)


def test_block_lanczos_eigenvectors_satisfy_k_phi_equals_lambda_m_phi(slender_bar):
    """The residual in K itself, which amplifies any high-frequency error in phi by
    lambda_max / lambda: the shift-invert residual alone does not bound it (skipping
    re-orthogonalisation passes kept the Ritz values but raised this to 5e-6)."""
    model = slender_bar
    b = ModalBasis.compute(model, n_modes=40, method="block")
    r = model.K @ b.phi - (model.M @ b.phi) * b.omega**2
    assert np.max(np.linalg.norm(r, axis=0) / np.linalg.norm(model.K @ b.phi, axis=0)) < 1e-9


def test_f_max_reports_the_method_of_its_last_solve(slender_bar):
    """The f_max path doubles the mode count; once it passes the block method's share
    of the DOFs the last solve is ARPACK's, and the info must say so."""
    from modalsuper import tolerances as tol

    model = slender_bar
    ref = ModalBasis.compute(model, n_modes=100, method="arpack")
    n_needed = int(tol.BLOCK_LANCZOS_MAX_FRACTION * model.n_q) + 5
    f_max = 0.5 * (ref.freq[n_needed - 1] + ref.freq[n_needed])
    b = ModalBasis.compute(model, f_max=f_max)
    assert b.n_modes == n_needed
    assert "ARPACK" in b.info["solver"] and "block_lanczos" not in b.info
    np.testing.assert_allclose(b.freq, ref.freq[:n_needed], rtol=1e-10)


def test_modes_up_to_doubles_until_past_f_max_and_cuts():
    """`modes_up_to` against a stand-in solver whose k-th eigenvalue is (2 pi k)^2 (k Hz)."""
    from modalsuper.errors import InputError
    from modalsuper.modal.basis import modes_up_to

    asked = []

    def solve(k):
        asked.append(k)
        f = np.arange(1, k + 1, dtype=float)
        return (2 * np.pi * f) ** 2, np.tile(f, (3, 1))

    vals, vecs = modes_up_to(solve, None, 50.5, 500)
    assert asked == [20, 40, 80] and vals.size == 50 and vecs.shape == (3, 50)
    asked.clear()
    assert modes_up_to(solve, 7, None, 500)[0].size == 7 and asked == [7]
    asked.clear()
    assert modes_up_to(solve, None, 1e6, 30)[0].size == 30 and asked == [20, 30]  # capped
    with pytest.raises(InputError, match=r"f_max=0.5 Hz holds no elastic mode: the lowest is 1 Hz"):
        modes_up_to(solve, None, 0.5, 500)
