"""Tests of `modalsuper.response.modal`: an ODE oracle, invariants on a mesh, the wall impact."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from modalsuper import tolerances as tol
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import (HalfSine, Load, PatchTraction, PointForce, Rectangle, Tabulated,
                              WallImpact)
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import ModalResponse, modal_response, observe

MAT = Material(E=1e7, nu=0.3, rho=1000.0)


# -- a three-mass free chain against solve_ivp -------------------------------------------------
def _chain():
    m = np.array([1.0, 2.0, 1.5])
    k = np.array([1.0e3, 2.0e3])
    M = np.diag(m)
    K = np.zeros((3, 3))
    for i, ki in enumerate(k):
        K[i:i + 2, i:i + 2] += ki * np.array([[1, -1], [-1, 1]])
    w2, V = sla.eigh(K, M)
    phi0 = np.ones((3, 1)) / np.sqrt(m.sum())
    phi = V[:, 1:]
    phi -= phi0 @ (phi0.T @ M @ phi)
    basis = ModalBasis(omega=np.sqrt(w2[1:]), phi=phi, phi0=phi0, rigid_labels=("x",),
                       mode_numbers=np.array([1, 2]))
    return M, K, basis


def test_three_mass_chain_against_solve_ivp():
    M, K, basis = _chain()
    g = HalfSine(start=0.01, duration=0.05, impulse=1.0)
    pl = g.piecewise_linear(n_segments=32)
    load = Load(np.array([1.0, 0.0, 0.0]), pl)
    t_eval = np.concatenate([np.linspace(0.0, 0.06, 61), np.linspace(0.07, 2.0, 200)])
    r = modal_response(basis, load, t_eval)
    u = basis.phi0 @ r.q[:1] + basis.phi @ r.q[1:]
    v = basis.phi0 @ r.qd[:1] + basis.phi @ r.qd[1:]
    Minv = np.linalg.inv(M)

    def rhs(t, y):
        f = np.array([pl.value(t), 0.0, 0.0])
        return np.concatenate([y[3:], Minv @ (f - K @ y[:3])])

    # integrate segment by segment: the force is linear (smooth) on each
    knots = np.concatenate([[0.0], pl.t, [t_eval[-1]]])
    y = np.zeros(6)
    ref = np.empty((6, t_eval.size))
    for a, b in zip(knots[:-1], knots[1:]):
        sel = (t_eval >= a) & (t_eval <= b)
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-16,
                        t_eval=t_eval[sel], dense_output=False)
        assert sol.success
        ref[:, sel] = sol.y
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-16).y[:, -1]
    err_u = np.abs(u - ref[:3]).max() / np.abs(ref[:3]).max()
    err_v = np.abs(v - ref[3:]).max() / np.abs(ref[3:]).max()
    assert err_u < 1e-9 and err_v < 1e-9, (err_u, err_v)
    # the rigid velocity after the pulse is the impulse over the total mass
    assert np.isclose(r.qd[0, -1] * basis.phi0[0, 0], 1.0 / 4.5, rtol=1e-14)


# -- a P2 bar ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def bar():
    body = box_mesh(1.0, 0.2, 0.2, n=(8, 2, 2), order=2)
    body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0.0))
    model = FEModel.from_body(body, MAT)
    basis = ModalBasis.compute(model, n_modes=60)
    return model, basis


def _momentum(model, v):
    """Linear momentum 1^T M v along x, y, z, kg m/s (v: (n_dofs, n_t))."""
    Mv = model.M @ v
    return np.stack([Mv[k::3].sum(axis=0) for k in range(3)])


def test_momentum_change_equals_impulse(bar):
    model, basis = bar
    d = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    g = HalfSine(start=1e-3, duration=4e-3, impulse=2.5)
    load = Load.build(model, PointForce((0.7, 0.05, 0.15)), d, g)
    t = np.array([0.0, 3e-3, 6e-3, 0.05, 0.3])
    r = modal_response(basis, load, t)
    P = _momentum(model, np.column_stack([r.velocity(i) for i in range(t.size)]))
    assert np.abs(P[:, 0]).max() == 0.0
    J = g.impulse * d
    assert np.abs(P[:, 2:] - J[:, None]).max() <= 1e-12 * np.linalg.norm(J)
    # from modal coordinates: only the translations carry momentum
    m = model.total_mass
    Pm = basis.phi0[:, :3].T @ (model.M @ basis.phi0[:, :3])  # identity
    assert np.allclose(Pm, np.eye(3), atol=1e-13)
    trans = np.stack([(model.M @ basis.phi0[:, k])[k::3].sum() for k in range(3)])
    assert np.allclose(trans * r.qd[:3, -1], J, rtol=1e-12, atol=1e-12 * np.linalg.norm(J))
    assert np.allclose(trans**2, m, rtol=1e-13)


def test_energy_is_constant_after_the_pulse(bar):
    model, basis = bar
    g = HalfSine(start=0.0, duration=2e-3, impulse=1.0)
    load = Load.build(model, PatchTraction("wall_patch"), (1, 0.2, 0), g)
    rng = np.random.default_rng(0)
    v0 = 1e-3 * (basis.phi @ rng.standard_normal(basis.n_modes))
    t = np.concatenate([[2e-3], np.sort(rng.uniform(2e-3, 1.0, 30))])
    r = modal_response(basis, load, t, v0=v0, model=model)
    w = r.omega_all[:, None]
    E_modal = 0.5 * (r.qd**2).sum(axis=0) + 0.5 * (w**2 * r.q**2).sum(axis=0)
    assert np.ptp(E_modal) <= 1e-12 * E_modal.max()
    U = np.column_stack([r.displacement(i) for i in range(t.size)])
    V = np.column_stack([r.velocity(i) for i in range(t.size)])
    # strain energy is invariant under rigid motions: drop the (growing) rigid
    # part before applying K, or rounding of K times a large rigid field
    # (~eps |K| |u_rigid|^2) swamps the check
    Ue = U - basis.phi0 @ (basis.phi0.T @ (model.M @ U))
    E_nodal = 0.5 * np.einsum("it,it->t", V, model.M @ V) + 0.5 * np.einsum(
        "it,it->t", Ue, model.K @ Ue)
    assert np.ptp(E_nodal) <= 1e-12 * E_nodal.max()
    assert np.abs(E_nodal - E_modal).max() <= 1e-12 * E_modal.max()


def test_linear_in_the_load(bar):
    model, basis = bar
    g = HalfSine(start=0.0, duration=3e-3, impulse=1.0)
    F1 = PointForce((0.3, 0.1, 0.1)).force_vector(model, (0, 0, 1))
    F2 = PatchTraction().force_vector(model, (1, 0, 0))
    t = np.linspace(0.0, 0.1, 37)
    r1 = modal_response(basis, Load(F1, g), t)
    r2 = modal_response(basis, Load(F2, g), t)
    r12 = modal_response(basis, Load(2.0 * F1 - 3.0 * F2, g), t)
    rs = modal_response(basis, Load(F1, g.scaled(-1.7)), t)
    for a in ("q", "qd", "qdd"):
        x1, x2, x12 = getattr(r1, a), getattr(r2, a), getattr(r12, a)
        scale = np.abs(x12).max()
        assert np.abs(x12 - (2 * x1 - 3 * x2)).max() <= 1e-12 * scale
        assert np.abs(getattr(rs, a) + 1.7 * x1).max() <= 1e-12 * np.abs(x1).max()
    # initial conditions superpose with the load
    rng = np.random.default_rng(1)
    qi, qdi = rng.standard_normal(r1.omega_all.size), rng.standard_normal(r1.omega_all.size)
    ric = modal_response(basis, None, t, q_init=qi, qd_init=qdi)
    rall = modal_response(basis, Load(F1, g), t, q_init=qi, qd_init=qdi)
    assert np.abs(rall.q - r1.q - ric.q).max() <= 1e-12 * np.abs(rall.q).max()


def test_shift_in_time(bar):
    model, basis = bar
    F = PointForce((0.9, 0.1, 0.05)).force_vector(model, (0, 1, 1))
    for g in (HalfSine(0.0, 3e-3, impulse=1.0),
              Tabulated([0.0, 1e-3, 1e-3, 4e-3], [0.0, 5.0, -2.0, 1.0])):
        t = np.linspace(0.0, 0.2, 41)
        shift = 0.0371
        r0 = modal_response(basis, Load(F, g), t)
        r1 = modal_response(basis, Load(F, g.shifted(shift)), t + shift)
        for a in ("q", "qd", "qdd"):
            x0, x1 = getattr(r0, a), getattr(r1, a)
            assert np.abs(x1 - x0).max() <= 1e-12 * np.abs(x0).max(), a


def test_value_does_not_depend_on_the_grid(bar):
    model, basis = bar
    load = Load.build(model, PatchTraction(), (1, 0, 0), HalfSine(0.0, 2e-3, impulse=1.0))
    ta = np.linspace(0.0, 0.3, 301)
    tb = np.concatenate([ta[::-7], np.random.default_rng(2).uniform(0, 1, 50)])  # any order
    ra = modal_response(basis, load, ta)
    rb = modal_response(basis, load, tb)
    ia = np.arange(301)[::-7]
    for a in ("q", "qd", "qdd"):
        xa, xb = getattr(ra, a)[:, ia], getattr(rb, a)[:, :ia.size]
        assert np.abs(xa - xb).max() <= 1e-14 * np.abs(xa).max()


def test_observe_matches_the_general_response(bar):
    model, basis = bar
    load = Load.build(model, PatchTraction(), (1, 0, 0), HalfSine(0.0, 2e-3, impulse=1.0))
    C = sp.random(18, model.n_dofs, density=0.01, random_state=4, format="csr")
    dt, n_t = 2.0**-13, 3000
    v0 = np.zeros(model.n_dofs)
    v0[0::3] = -1.0
    r = modal_response(basis, load, dt * np.arange(n_t), v0=v0, model=model)
    for quantity in ("displacement", "velocity", "acceleration"):
        ref = r.project(C, quantity)
        for projection in ("blas", "numba"):
            obs = observe(basis, load, C, 0.0, dt, n_t, quantity, v0=v0, model=model,
                          projection=projection)
            assert obs.y.shape == (18, n_t)
            assert np.abs(obs.y - ref).max() <= tol.FAST_PATH_RTOL * np.abs(ref).max()
    dense = observe(basis, load, C.toarray(), 0.0, dt, 50, "velocity", v0=v0, model=model)
    assert np.allclose(dense.y, r.project(C, "velocity")[:, :50], rtol=0, atol=1e-13)
    assert dense.info["nyquist_hz"] == 0.5 / dt


@pytest.mark.parametrize("projection", ["blas", "numba"])
def test_observe_time_stamps_and_first_sample_by_hand(bar, projection):
    """Sample j is at exactly t0 + j dt, and its value is the motion at that time.

    No load, the bar drifting at -0.1 m/s along x and one elastic mode set ringing with
    q_i(0) = a, qd_i(0) = b: at any time every x row shows -0.1 t (a rigid translation is
    interpolated exactly) plus (C phi_i) (a cos(omega_i t) + b / omega_i sin(omega_i t)).
    """
    model, basis = bar
    t0, dt, n_t = 0.25, 0.01, 40
    C = sp.random(9, model.n_dofs, density=0.05, random_state=7, format="csr")
    rows_x = sp.csr_matrix((np.ones(3), (np.arange(3), 3 * np.array([0, 17, 200]))),
                           shape=(3, model.n_dofs))
    C = sp.vstack([C, rows_x]).tocsr()
    n_r = basis.n_rigid
    q_init, qd_init = np.zeros(n_r + basis.n_modes), np.zeros(n_r + basis.n_modes)
    v0 = np.zeros(model.n_dofs)
    v0[0::3] = -0.1
    # the rigid coordinates of the drift: phi0^T M v0 (phi0 M-orthonormal)
    qd_init[:n_r] = basis.phi0.T @ (model.M @ v0)
    i, a, b = 4, 1e-3, 0.2
    qd_init[n_r + i], q_init[n_r + i] = b, a
    obs = observe(basis, None, C, t0, dt, n_t, "displacement", q_init=q_init, qd_init=qd_init,
                  projection=projection)
    np.testing.assert_array_equal(obs.t, t0 + dt * np.arange(n_t))
    w = basis.omega[i]
    t = obs.t
    want = (np.asarray(C @ (basis.phi0 @ qd_init[:n_r]))[:, None] * t
            + np.asarray(C @ basis.phi[:, i])[:, None] * (a * np.cos(w * t) + b / w * np.sin(w * t)))
    scale = np.abs(want).max()
    assert np.abs(obs.y[:, 0] - want[:, 0]).max() <= 1e-12 * scale  # the first sample
    assert np.abs(obs.y - want).max() <= 1e-12 * scale
    # the x rows without the mode: -0.1 m/s x 0.25 s at the first sample
    x_only = observe(basis, None, rows_x, t0, dt, n_t, "displacement", v0=v0, model=model,
                     projection=projection)
    np.testing.assert_allclose(x_only.y[:, 0], -0.025, rtol=1e-12)
    np.testing.assert_allclose(x_only.y, np.broadcast_to(-0.1 * t, (3, n_t)), rtol=1e-12)


def test_initial_conditions_and_residual_report(bar):
    model, basis = bar
    rng = np.random.default_rng(5)
    inside = basis.phi0 @ rng.standard_normal(6) + basis.phi @ rng.standard_normal(60)
    r = modal_response(basis, None, [0.0], u0=inside, v0=2 * inside, model=model)
    assert r.info["u0_residual"] < 1e-13 and r.info["v0_residual"] < 1e-13
    assert np.allclose(r.displacement(0), inside, atol=1e-13 * np.abs(inside).max())
    assert np.allclose(r.velocity(0), 2 * inside, atol=1e-13 * np.abs(inside).max())
    outside = rng.standard_normal(model.n_dofs)
    r = modal_response(basis, None, [0.0], u0=outside, model=model, modes=[1, 2, 3])
    res = outside - basis.phi0 @ r.q_init[:6] - basis.phi[:, :3] @ r.q_init[6:]
    M = model.M
    expect = np.sqrt(res @ M @ res / (outside @ M @ outside))
    assert np.isclose(r.info["u0_residual"], expect, rtol=1e-12) and expect > 0.1
    assert r.mode_numbers.tolist() == [1, 2, 3] and r.q.shape == (9, 1)
    assert np.allclose(r.displacement(0), outside - res, atol=1e-14 * np.abs(outside).max())
    r = modal_response(basis, None, [0.0, 1.0], u0=outside, model=model, modes=list(range(5, 61)))
    part = outside - basis.phi0 @ r.q_init[:6] - basis.phi[:, 4:] @ r.q_init[6:]
    assert np.allclose(r.displacement(0), outside - part, atol=1e-13 * np.abs(outside).max())


def test_validation_messages(bar):
    model, basis = bar
    load = Load.build(model, PatchTraction(), (1, 0, 0), HalfSine(0.0, 2e-3, impulse=1.0))
    with pytest.raises(ValueError, match="t must be finite"):
        modal_response(basis, load, [0.0, np.nan])
    with pytest.raises(ValueError, match="t must be 1-D"):
        modal_response(basis, load, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="starts at t=-1.0 s < 0"):
        modal_response(basis, load.shifted(-1.0), [0.0])
    with pytest.raises(TypeError, match="need model="):
        modal_response(basis, load, [0.0], v0=np.zeros(model.n_dofs))
    with pytest.raises(ValueError, match=r"modes \[999\] are not in the basis"):
        modal_response(basis, load, [0.0], modes=[1, 999])
    with pytest.raises(ValueError, match="derivatives must be"):
        modal_response(basis, load, [0.0], derivatives=(3,))
    with pytest.raises(ValueError, match=r"v0 must be a finite nodal field of shape \(1275,\)"):
        modal_response(basis, load, [0.0], v0=np.zeros(5), model=model)
    with pytest.raises(TypeError):
        modal_response(basis, load, [0.0], speed=3)
    r = modal_response(basis, load, [0.0, 1.0], derivatives=(1,))
    assert r.q is None and r.qd.shape == (66, 2)
    with pytest.raises(ValueError, match="q was not computed"):
        r.displacement(0)
    with pytest.raises(ValueError, match="dt must be a finite step > 0"):
        observe(basis, load, np.eye(3, model.n_dofs), 0.0, 0.0, 10)
    with pytest.raises(ValueError, match="quantity must be one of"):
        observe(basis, load, np.eye(3, model.n_dofs), 0.0, 1e-3, 10, "strain")
    with pytest.raises(ValueError, match="chunk must be a positive multiple"):
        observe(basis, load, np.eye(3, model.n_dofs), 0.0, 1e-3, 10, chunk=1000)
    with pytest.raises(ValueError, match="C must have 1275 columns"):
        observe(basis, load, sp.eye(3, 10, format="csr"), 0.0, 1e-3, 10)
    assert isinstance(r, ModalResponse)


@pytest.mark.parametrize("e", [1.0, 0.5, 0.0])
def test_wall_impact_reverses_the_momentum(bar, e):
    model, basis = bar
    speed = 2.0
    load, v0 = WallImpact(speed=speed, restitution=e).build(model)
    T = load.history.duration
    t = np.array([0.0, 0.5 * T, T, 1.5 * T, 10 * T])
    r = modal_response(basis, load, t, v0=v0, model=model)
    assert r.info["v0_residual"] < 1e-14
    P = _momentum(model, np.column_stack([r.velocity(i) for i in range(t.size)]))
    m = model.total_mass
    assert np.isclose(P[0, 0], -m * speed, rtol=1e-14)
    assert np.abs(P[0, 2:] / m - e * speed).max() <= 1e-12 * speed
    assert np.abs(P[1:, 2:]).max() <= 1e-12 * m * speed
    assert np.isclose(load.history.impulse, (1 + e) * m * speed, rtol=1e-15)


def test_rectangle_rigid_displacement_closed_form():
    """Theorem 1 by hand: q = q0 + v0 t + int (t - s) f(s) ds for a rectangle."""
    basis = ModalBasis(omega=np.array([5.0]), phi=np.array([[0.0], [1.0]]),
                       phi0=np.array([[1.0], [0.0]]), rigid_labels=("x",),
                       mode_numbers=np.array([1]))
    load = Load([2.0, 0.0], Rectangle(1.0, 2.0, peak=3.0))
    t = np.array([0.5, 2.0, 3.0, 10.0])
    r = modal_response(basis, load, t, q_init=[0.1, 0.0], qd_init=[0.2, 0.0])
    s = np.clip(t - 1.0, 0, 2.0)
    expect = 0.1 + 0.2 * t + 2.0 * 3.0 * (s * (t - 1.0) - s**2 / 2)
    assert np.allclose(r.q[0], expect, rtol=1e-15)
    assert np.all(r.q[1] == 0.0)


@pytest.mark.slow
@pytest.mark.gmsh
def test_wall_impact_on_the_horse(coarse_horse):
    """The paper's scene on the built-in horse: momentum reversed, sensors observed."""
    from modalsuper.sensors import SensorSet, paper_sensors

    body = coarse_horse
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=20)
    e, speed = 0.8, 1.0
    load, v0 = WallImpact(speed=speed, restitution=e).build(model)
    T = load.history.duration
    r = modal_response(basis, load, [0.0, 2 * T, 5 * T], v0=v0, model=model)
    P = _momentum(model, r.velocity(np.arange(3))) / model.total_mass
    assert np.isclose(P[0, 0], -speed, rtol=1e-13)
    assert np.abs(P[0, 1:] - e * speed).max() <= 1e-12 * speed
    assert np.abs(P[1:, 1:]).max() <= 1e-12 * speed
    sensors = SensorSet.from_body(body, paper_sensors())
    dt = 2.0**-12
    obs = observe(basis, load, sensors, 0.0, dt, 4096, "velocity", v0=v0, model=model)
    ref = r.project(sensors, "velocity")  # at t = 0: the rigid approach velocity
    assert np.allclose(obs.y[:, 0], ref[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(obs.y[0::3, 0], -speed, atol=1e-12)
