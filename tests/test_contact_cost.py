"""What makes a tumbling body's repeated contacts cheap changes none of their results.

Oracles:
- the stability number from the small problem ``diag(alpha) Wd^T D^-1 Wd``
  against the dense generalised eigenvalues of (``Wd diag(alpha) Wd^T``, D),
  to 1e-10 relative;
- the in-memory factorisation (one per model) against a fresh computation of
  the flexibility, to 1e-12 relative, and no second factorisation;
- the candidates of a general start chosen by each node's own reach against
  a wide explicit set (every boundary node within half the body of the wall):
  the same episodes, impulse and forces to 1e-9 (the nodes left out carry no
  force);
- the LCP's returned ``w`` against ``b + D lam``.
"""

import gc

import numpy as np
import pytest
import scipy.linalg as sla

from modalsuper.contact import RigidWall, solve_contact
from modalsuper.contact import flexibility as fl
from modalsuper.contact import lcp, solver
from modalsuper.contact.wall import contact_time_estimate
from modalsuper.fem import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import boundary_nodes
from modalsuper.modal import ModalBasis


def _bar(n=(6, 1, 1)):
    return FEModel.from_body(box_mesh(1.0, 0.1, 0.1, n=n, order=2),
                             Material(E=1e6, nu=0.3, rho=1000.0))


@pytest.fixture(scope="module")
def bar():
    model = _bar()
    return model, ModalBasis.compute(model, n_modes=12)


def _end_nodes(model):
    return np.flatnonzero(np.isclose(model.body.points[:, 0], 0.0))


def test_stability_number_is_the_dense_generalised_one(bar):
    model, basis = bar
    normal = np.array([1.0, 0.0, 0.0])
    nodes = _end_nodes(model)
    B = solver._dof_rows(nodes, normal, model.n_dofs)
    Gc = fl.contact_flexibility(model, B)
    Phi = np.hstack([basis.phi0, basis.phi])
    Wc = solver._normal_rows(Phi, nodes, normal)
    omega_all = np.concatenate([np.zeros(basis.n_rigid), basis.omega])
    t_est = contact_time_estimate(model, normal)
    for dt in (t_est / 400, t_est / 20, t_est / 5):
        wall = RigidWall(0.1, dt=dt, n_modes_contact=basis.n_modes)
        try:
            h, N, R, D, C, rho, r_max = solver._choose_step(wall, Gc, Wc, omega_all,
                                                            basis.n_rigid, t_est)
        except solver.ContactError:
            continue   # unstable: the dense check below needs the returned D
        Wd = Wc[:, :basis.n_rigid + N]
        E = (Wd * C[3]) @ Wd.T
        ev = sla.eigh(0.5 * (E + E.T), D, eigvals_only=True)
        assert rho == pytest.approx(float(np.abs(ev).max()), rel=1e-10, abs=1e-14)
        assert r_max == pytest.approx(float(np.linalg.eigvalsh(R).max()), rel=1e-10)
    # a step that is unstable is refused with the dense number's verdict
    wall = RigidWall(0.1, dt=2 * t_est, n_modes_contact=basis.n_modes)
    with pytest.raises(solver.ContactError, match="unstable"):
        solver._choose_step(wall, Gc, Wc, omega_all, basis.n_rigid, t_est)


def test_flexibility_factorisation_is_kept_per_model(monkeypatch):
    model = _bar()
    nodes = _end_nodes(model)
    B1 = solver._dof_rows(nodes, np.array([1.0, 0.0, 0.0]), model.n_dofs)
    B2 = solver._dof_rows(nodes, np.array([0.8, 0.6, 0.0]), model.n_dofs)
    G1 = fl.contact_flexibility(model, B1)
    n_before = len(fl._MEMO)
    calls = []
    real = fl.factorize_spd
    monkeypatch.setattr(fl, "factorize_spd", lambda *a, **k: calls.append(1) or real(*a, **k))
    G2 = fl.contact_flexibility(model, B2)          # other directions, same model: no new factor
    assert calls == []
    fl._MEMO.clear()
    G2_fresh = fl.contact_flexibility(model, B2)    # the oracle: a fresh factorisation
    assert calls == [1]
    np.testing.assert_allclose(G2, G2_fresh, rtol=1e-12, atol=1e-12 * np.abs(G2_fresh).max())
    np.testing.assert_allclose(fl.contact_flexibility(model, B1), G1, rtol=1e-12,
                               atol=1e-12 * np.abs(G1).max())
    # the memo lets go of a model that is gone
    key = (id(model), None)
    assert key in fl._MEMO and n_before >= 1
    del model
    gc.collect()
    assert key not in fl._MEMO


def test_general_start_candidates_by_their_own_reach_give_the_same_contact():
    model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2),
                              Material(E=1e5, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=12)
    # a box arriving corner first, pitching and vibrating, at a wall at an angle
    normal = np.array([1.0, 0.3, 0.0]) / np.hypot(1.0, 0.3)
    rigid = model.rigid_modes() @ np.array([-0.1, 0.0, 0.0, 0.0, 0.0, -0.3])
    qd = np.concatenate([basis.phi0.T @ (model.M @ rigid), 0.02 * np.ones(basis.n_modes)])
    q = np.concatenate([np.zeros(basis.n_rigid), 1e-3 * np.ones(basis.n_modes)])
    Phi = np.hstack([basis.phi0, basis.phi])
    nb = boundary_nodes(model.body.cells)
    W = solver._normal_rows(Phi, nb, normal)
    g = model.body.points[nb] @ normal + W @ q
    d = float(g.min()) - 0.002                       # 2 mm clear: the touch is found
    speed = float(np.abs(W @ qd).max())
    t_est = contact_time_estimate(model, normal)
    wide = nb[g - d <= 0.5]      # every node within half the box's length of the wall
    t_end = t_est
    auto = solve_contact(basis, RigidWall(speed, normal=normal), model, q_init=q, qd_init=qd,
                         offset=d, t_end=t_end, cache=False)
    # the sampled search in chunks of a few samples finds the same candidates
    omega_all = np.concatenate([np.zeros(basis.n_rigid), basis.omega])
    args = (nb, g - d, W, q, qd, omega_all, basis.n_rigid, 3.0 * t_est)
    whole = solver._reaching_nodes(*args)
    solver._SAMPLE_BUDGET, budget = 1, solver._SAMPLE_BUDGET
    try:
        np.testing.assert_array_equal(solver._reaching_nodes(*args), whole)
    finally:
        solver._SAMPLE_BUDGET = budget
    np.testing.assert_array_equal(whole, auto.nodes)
    full = solve_contact(basis, RigidWall(speed, normal=normal, candidates=wide), model,
                         q_init=q, qd_init=qd, offset=d, t_end=t_end, cache=False)
    assert auto.nodes.size < full.nodes.size / 2      # the parts moving away are left out
    assert np.all(np.isin(auto.nodes, full.nodes))
    assert auto.info["n_widen"] == 0
    assert auto.dt == full.dt and auto.n_modes_contact == full.n_modes_contact
    assert len(auto.episodes) == len(full.episodes) >= 1
    assert auto.impulse == pytest.approx(full.impulse, rel=1e-9)
    for a, b in zip(auto.episodes, full.episodes):
        assert (a.t_start, a.t_end) == pytest.approx((b.t_start, b.t_end), rel=1e-12)
    f_full = full.force[np.searchsorted(full.nodes, auto.nodes)]
    np.testing.assert_allclose(auto.force, f_full, rtol=0, atol=1e-9 * full.force.max())
    left_out = np.setdiff1d(np.arange(full.nodes.size), np.searchsorted(full.nodes, auto.nodes))
    assert not full.force[left_out].any()
    assert auto.work == pytest.approx(full.work, rel=1e-6, abs=1e-12 * auto.energy_before)


def test_lcp_returns_its_gap(seed=3):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((12, 12))
    D = A @ A.T + 12 * np.eye(12)
    factors = {}
    active = None
    for _ in range(5):
        b = rng.standard_normal(12)
        lam, active, it, w = lcp._solve(D, b, active, None, factors)
        np.testing.assert_allclose(w, b + D @ lam, rtol=0, atol=1e-12 * np.abs(b).max())
        assert lam.min() >= 0 and w.min() >= -1e-12 * np.abs(b).max()
        assert abs(lam @ w) <= 1e-10 * np.abs(b).max() * max(lam.max(), 1e-300)
        lam2, active2, _ = lcp.solve_lcp(D, b)
        np.testing.assert_allclose(lam, lam2, rtol=1e-10, atol=1e-14)
