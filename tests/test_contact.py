"""The rigid wall as a real contact, against analytic oracles.

Oracles and tolerances:
- LCP: brute force over every active set (n <= 6), complementarity to 1e-12.
- Residual flexibility: the dense generalised eigen-decomposition of (K, M)
  (all elastic modes: G_e = sum phi phi^T / omega^2), to 1e-8 relative.
- Saint-Venant rod (nu = 0, P2) end-on: contact time 2 L / c0 within 2 %,
  impulse 2 m v within 1 %, rebound speed in [0.98 v, 1.005 v], energy
  after / before within 0.5 %; nu = 0.3: contact time within 5 %.
- Penetration below 1e-3 of the approach over the contact, checked
  independently by the closed-form response at 4 samples per step.
"""

import itertools

import numpy as np
import pytest
import scipy.linalg as sla

from modalsuper.contact import (ContactError, RigidWall, contact_flexibility,
                                residual_flexibility, solve_contact, solve_lcp)
from modalsuper.fem import FEModel, Material, RigidInsert
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.modal import ModalBasis
from modalsuper.response.modal import observe

E, RHO, L, V = 1.0e6, 1000.0, 1.0, 0.1
C0 = np.sqrt(E / RHO)


# -- the LCP ---------------------------------------------------------------------------------
def _brute_lcp(D, b):
    n = b.size
    for k in range(n + 1):
        for A in itertools.combinations(range(n), k):
            A = list(A)
            lam = np.zeros(n)
            if A:
                lam[A] = np.linalg.solve(D[np.ix_(A, A)], -b[A])
            w = b + D @ lam
            if lam.min() >= -1e-12 and w.min() >= -1e-12:
                return lam
    raise AssertionError("no solution")


@pytest.mark.parametrize("seed", range(12))
def test_lcp_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    X = rng.standard_normal((n, n))
    D = X @ X.T + 0.1 * np.eye(n)
    b = rng.standard_normal(n)
    lam, active, it = solve_lcp(D, b)
    np.testing.assert_allclose(lam, _brute_lcp(D, b), atol=1e-10)
    w = b + D @ lam
    assert lam.min() >= 0 and w.min() >= -1e-12 * np.abs(b).max()
    assert abs(lam @ w) <= 1e-12 * (1 + np.abs(lam).max() * np.abs(b).max())
    # warm start from the answer: one pass
    assert solve_lcp(D, b, active)[2] == 1


def test_lcp_large_with_warm_start_and_fallback():
    rng = np.random.default_rng(3)
    X = rng.standard_normal((120, 120))
    D = X @ X.T / 120 + 0.05 * np.eye(120)
    b = rng.standard_normal(120)
    lam, active, it = solve_lcp(D, b)
    lam2, _, it2 = solve_lcp(D, b, max_iter=1)     # forced NNLS fallback
    assert it2 == -1
    np.testing.assert_allclose(lam2, lam, atol=1e-8 * np.abs(lam).max())
    w = b + D @ lam
    assert w.min() >= -1e-10 and lam.min() >= 0 and abs(lam @ w) < 1e-9


# -- residual flexibility ----------------------------------------------------------------------
def _box(n=(3, 2, 2), order=2, nu=0.3):
    return FEModel.from_body(box_mesh(0.6, 0.3, 0.2, n=n, order=order),
                             Material(E=E, nu=nu, rho=RHO))


def _dense_modes(model):
    K, M = (A.toarray() for A in model.reduced())
    lam, X = sla.eigh(K, M)
    n_r = model.rigid_modes_reduced().shape[1]
    return np.sqrt(np.maximum(lam[n_r:], 0.0)), X[:, n_r:]


@pytest.mark.parametrize("constrained", [False, True])
def test_contact_flexibility_is_the_elastic_spectral_sum(constrained):
    body = box_mesh(0.6, 0.3, 0.2, n=(3, 2, 2), order=1)
    if constrained:
        ins = cells_in_box(body, (0.2, 0.1, 0.05), (0.4, 0.2, 0.15))
        body = body.with_regions(insert=ins, flesh=np.setdiff1d(np.arange(body.n_cells), ins))
        model = FEModel.from_body(body, Material(E=E, nu=0.3, rho=RHO),
                                  constraint=RigidInsert(free=("x",)))
    else:
        model = FEModel.from_body(body, Material(E=E, nu=0.3, rho=RHO))
    nodes = np.flatnonzero(np.isclose(body.points[:, 0], 0.0))
    B = np.zeros((model.n_dofs, nodes.size))
    B[3 * nodes, np.arange(nodes.size)] = 1.0
    Gc = contact_flexibility(model, B)
    omega, Xr = _dense_modes(model)
    X = model.expand(Xr) if model.T is not None else Xr
    W = B.T @ X
    ref = (W / omega**2) @ W.T
    np.testing.assert_allclose(Gc, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
    # all modes kept: nothing left; none kept: all of it; PSD either way
    np.testing.assert_allclose(residual_flexibility(Gc, W, omega), 0.0,
                               atol=1e-7 * np.abs(ref).max())
    R5 = residual_flexibility(Gc, W[:, :5], omega[:5])
    assert np.linalg.eigvalsh(R5).min() >= 0
    np.testing.assert_allclose(R5, ref - (W[:, :5] / omega[:5]**2) @ W[:, :5].T,
                               atol=1e-8 * np.abs(ref).max())


def test_residual_flexibility_rejects_foreign_modes():
    from modalsuper.contact import ResidualFlexibilityError
    Gc = np.eye(3)
    with pytest.raises(ResidualFlexibilityError, match="eigenvalue .* below"):
        residual_flexibility(Gc, np.full((3, 1), 2.0), np.array([1.0]))


# -- the rod: Saint-Venant -------------------------------------------------------------------
@pytest.fixture(scope="module")
def rod():
    model = FEModel.from_body(box_mesh(L, 0.1, 0.1, n=(16, 1, 1), order=2),
                              Material(E=E, nu=0.0, rho=RHO))
    return model, ModalBasis.compute(model, n_modes=30)


def test_rod_end_on_matches_saint_venant(rod):
    model, basis = rod
    res = solve_contact(basis, RigidWall(V), model)
    m = model.total_mass
    assert len(res.episodes) == 1
    ep = res.episodes[0]
    assert ep.duration == pytest.approx(2 * L / C0, rel=0.02)
    assert ep.impulse == pytest.approx(2 * m * V, rel=0.01)
    assert 0.98 * V <= ep.com_velocity[0] <= 1.005 * V
    assert abs(res.energy_after / res.energy_before - 1) <= 5e-3
    assert abs(res.work) <= 5e-3 * res.energy_before
    assert res.stability <= 0.3
    assert max(res.max_penetration, res.max_penetration_mid) <= 1e-3 * V * 2 * L / C0
    # the force is a load of the closed form: the response leaves at the rebound velocity
    # and no candidate penetrates, sampled 4 times per contact step (independent of the grid)
    C = np.zeros((res.nodes.size, model.n_dofs))
    C[np.arange(res.nodes.size), 3 * res.nodes] = 1.0
    n_t = int(4 * ep.t_end / res.dt) + 8
    obs = observe(basis, res.load, C, 0.0, res.dt / 4, n_t, "displacement", v0=res.v0,
                  model=model)
    lam = np.column_stack([res.load.history_values(t) for t in obs.t])
    gap = (model.body.points[res.nodes, 0][:, None] - model.body.points[:, 0].min() + obs.y
           + res.residual_flexibility @ lam)
    assert gap.min() >= -1e-3 * V * 2 * L / C0
    vel = observe(basis, res.load, np.eye(model.n_dofs)[[0]], 2 * ep.t_end, 1.0, 1, "velocity",
                  v0=res.v0, model=model, modes=np.zeros(0, dtype=int)).y
    assert vel[0, 0] == pytest.approx(ep.com_velocity[0], rel=1e-6)


def test_rod_with_poisson_and_an_impact_between_grid_times():
    model = FEModel.from_body(box_mesh(L, 0.1, 0.1, n=(16, 1, 1), order=2),
                              Material(E=E, nu=0.3, rho=RHO))
    basis = ModalBasis.compute(model, n_modes=30)
    gap = 0.0123456
    res = solve_contact(basis, RigidWall(V, gap=gap), model)
    ep = res.episodes[0]
    assert ep.t_start == pytest.approx(gap / V, rel=1e-9)
    assert ep.duration == pytest.approx(2 * L / C0, rel=0.05)
    assert abs(res.energy_after / res.energy_before - 1) <= 5e-3


def test_rod_energy_error_converges_about_as_h_squared(rod):
    """Energy error of the wall's work against the step: a log-log slope of at least 1.5."""
    model, basis = rod
    h0 = 2 * L / C0 / 100
    hs = h0 / 2.0 ** np.arange(4)
    err = [abs(solve_contact(basis, RigidWall(V, dt=h), model, cache=False).work) for h in hs]
    slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert slope >= 1.5, (err, slope)


def test_rod_converges_in_the_number_of_modes():
    """The rebound's gap to Saint-Venant shrinks as modes are added (residual flexibility kept):
    measured 5.8 % with 10 modes and 0.4 % with 60 on this rod; asked: at least fivefold."""
    model = FEModel.from_body(box_mesh(L, 0.1, 0.1, n=(16, 1, 1), order=2),
                              Material(E=E, nu=0.0, rho=RHO))
    basis = ModalBasis.compute(model, n_modes=60)
    err = {N: abs(solve_contact(basis.truncated(N), RigidWall(V, dt=2 * L / C0 / 400), model,
                                cache=False).rebound_velocity[0] / V - 1) for N in (10, 60)}
    assert err[60] < err[10] / 5, err


def test_flexibility_cache_is_read_and_keyed_by_the_directions(rod, tmp_path, monkeypatch):
    from modalsuper.contact import flexibility as fl
    model, basis = rod
    nodes = np.flatnonzero(np.isclose(model.body.points[:, 0], 0.0))
    B = np.zeros((model.n_dofs, nodes.size))
    B[3 * nodes, np.arange(nodes.size)] = 1.0
    G1 = fl.contact_flexibility(model, B, cache=True, cache_dir=tmp_path)
    assert len(list((tmp_path / "contact").glob("*.npz"))) == 1

    def boom(*a, **k):
        raise AssertionError("recomputed despite the cache")
    monkeypatch.setattr(fl, "_compute", boom)
    np.testing.assert_array_equal(fl.contact_flexibility(model, B, cache=True,
                                                         cache_dir=tmp_path), G1)
    with pytest.raises(AssertionError, match="recomputed"):   # other directions: other key
        fl.contact_flexibility(model, 2.0 * B, cache=True, cache_dir=tmp_path)


def test_box_with_a_rigid_insert_bounces_without_work():
    """The paper's constrained set-up on a box: insert free along x only, dim H0 = 1."""
    body = box_mesh(0.8, 0.2, 0.2, n=(8, 2, 2), order=2)
    ins = cells_in_box(body, (0.3, 0.05, 0.05), (0.5, 0.15, 0.15))
    body = body.with_regions(insert=ins, flesh=np.setdiff1d(np.arange(body.n_cells), ins))
    model = FEModel.from_body(body, Material(E=E, nu=0.3, rho=RHO),
                              constraint=RigidInsert(free=("x",)))
    basis = ModalBasis.compute(model, n_modes=30)
    res = solve_contact(basis, RigidWall(V), model, cache=False)
    assert basis.n_rigid == 1
    assert abs(res.energy_after / res.energy_before - 1) <= 5e-3
    m = model.total_mass
    assert 0 < res.rebound_velocity[0] <= V
    assert res.impulse == pytest.approx(m * (V + res.rebound_velocity[0]), rel=1e-6)


# -- bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(speed=0.0), ValueError, "RigidWall speed must be > 0 m/s, got 0.0"),
    (dict(speed=float("nan")), ValueError, "RigidWall speed must be finite, got nan"),
    (dict(speed=0.1, normal=(0, 0, 0)), ValueError, "normal must be a finite non-zero"),
    (dict(speed=0.1, gap=-1.0), ValueError, "RigidWall gap must be >= 0 m, got -1.0"),
    (dict(speed=0.1, candidates=[]), ValueError, "candidates must be"),
    (dict(speed=0.1, candidates=[-1, 2]), ValueError, "candidates must be"),
    (dict(speed=0.1, dt=0.0), ValueError, "RigidWall dt must be > 0 s, got 0.0"),
    (dict(speed=0.1, n_modes_contact=-2), ValueError, "n_modes_contact must be an integer"),
    (dict(speed="fast"), TypeError, "RigidWall speed must be a real number in m/s, got 'fast'"),
])
def test_wall_validates(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        RigidWall(**kwargs)


def test_unknown_node_set_and_unstable_step_and_blocked_direction(rod):
    model, basis = rod
    with pytest.raises(KeyError, match="'muzzle' is not a node set"):
        solve_contact(basis, RigidWall(V, candidates="muzzle"), model)
    with pytest.raises(ContactError, match="unstable: stability number"):
        solve_contact(basis, RigidWall(V, dt=0.05, n_modes_contact=30), model)
    with pytest.raises(TypeError, match="wall must be a RigidWall"):
        solve_contact(basis, "wall", model)
    body = box_mesh(0.6, 0.3, 0.2, n=(3, 2, 2), order=1)
    ins = cells_in_box(body, (0.2, 0.1, 0.05), (0.4, 0.2, 0.15))
    body = body.with_regions(insert=ins, flesh=np.setdiff1d(np.arange(body.n_cells), ins))
    cm = FEModel.from_body(body, Material(E=E, nu=0.3, rho=RHO),
                           constraint=RigidInsert(free=("x",)))
    cb = ModalBasis.compute(cm, n_modes=5)
    with pytest.raises(ContactError, match="not a free rigid motion"):
        solve_contact(cb, RigidWall(V, normal=(0, 0, 1)), cm)


# -- the compiled stepping: resuming a segment ---------------------------------------------
def test_stepping_resumes_after_full_rows_and_after_the_nnls_fallback(rod, monkeypatch):
    """`_steps.segment_steps` stops when its rows are full and when a step's LCP needs NNLS;
    resumed, it gives the same contact: bit for bit after full rows (3 rows at first instead of
    512, so doubled many times), to 1e-9 of the peak with every step's LCP solved by NNLS."""
    from modalsuper import tolerances
    from modalsuper.contact import _steps

    model, basis = rod
    wall = RigidWall(V, gap=0.003)
    ref = solve_contact(basis, wall, model, cache=False)
    assert ref.info["n_steps"] > 512
    monkeypatch.setattr(_steps, "SEGMENT_ROWS", 3)
    small = solve_contact(basis, wall, model, cache=False)
    np.testing.assert_array_equal(small.t, ref.t)
    np.testing.assert_array_equal(small.force, ref.force)
    monkeypatch.setattr(tolerances, "LCP_MAX_ITER", 0)   # no pivoting: every step by NNLS
    nnls = solve_contact(basis, wall, model, cache=False)
    np.testing.assert_array_equal(nnls.t, ref.t)
    np.testing.assert_allclose(nnls.force, ref.force, rtol=0, atol=1e-9 * ref.force.max())
    assert nnls.impulse == pytest.approx(ref.impulse, rel=1e-9)


def test_lcp_checks_its_inputs_and_keeps_factors_of_its_own_matrix():
    """The compiled pivoting does not check indices: solve_lcp does. A factors dict used with
    another D of the same size gives that D's answer (the kept factor is dropped)."""
    D = np.array([[2.0, 1.0], [1.0, 2.0]])
    b = np.array([-1.0, -1.0])
    for args, match in [((D, b[:1]), r"D must be a finite \(1, 1\) matrix"),
                        ((D, b.reshape(2, 1)), "b must be a 1-D array"),
                        ((D * np.nan, b), "D must be a finite"),
                        ((D, b, np.ones(3, bool)), r"active must have shape \(2,\)")]:
        with pytest.raises(ValueError, match=match):
            solve_lcp(*args)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 0"):
        solve_lcp(D, b, max_iter=-1)
    factors = {}
    lam1, _, _ = solve_lcp(D, b, factors=factors)
    D2 = np.array([[4.0, 0.0], [0.0, 1.0]])
    lam2, _, _ = solve_lcp(D2, b, factors=factors)
    np.testing.assert_allclose(lam1, [1 / 3, 1 / 3], rtol=1e-14)
    np.testing.assert_allclose(lam2, [0.25, 1.0], rtol=1e-14)
