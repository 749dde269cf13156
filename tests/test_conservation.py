"""Energy, momentum and angular momentum after the pulse, and their balance with the load.

A free P2 box (1365 DOFs, 120 elastic modes) hit by a wall and by an
off-centre point force; the same box with a rigid insert free along x only
(the paper's constrained horse). Every check is also shown to fail when a
coordinate, the load or the quadrature is perturbed.
"""

from dataclasses import replace

import numpy as np
import pytest

from modalsuper import conservation as cons
from modalsuper import tolerances as tol
from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.loads import HalfSine, Load, PointForce, Triangle, WallImpact
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response

MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
L, B, C = 1.0, 0.4, 0.3
N_MODES = 120
RTOL = 1e-12
POINT = (0.8, 0.35, 0.25)  # off every symmetry axis
DIRECTION = np.array([1.0, 0.6, -0.4]) / np.linalg.norm([1.0, 0.6, -0.4])


def _body():
    body = box_mesh(L, B, C, n=(6, 3, 2), order=2)
    return body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0.0))


@pytest.fixture(scope="module")
def free():
    model = FEModel.from_body(_body(), MAT)
    return model, ModalBasis.compute(model, n_modes=N_MODES)


@pytest.fixture(scope="module")
def constrained():
    body = _body()
    body = body.with_regions(insert=cells_in_box(body, (0.3, 0.1, 0.0), (0.7, 0.3, 0.15)))
    model = FEModel.from_body(body, MAT, constraint=RigidInsert(free=("x",)))
    return model, ModalBasis.compute(model, n_modes=N_MODES)


def _wall(model, basis, restitution=0.5):
    load, v0 = WallImpact(speed=2.0, restitution=restitution).build(model)
    T = load.history.duration
    t = np.concatenate([[0.0, 0.4 * T], np.linspace(T, 25 * T, 31)])
    return load, modal_response(basis, load, t, v0=v0, model=model)


def _point(model, basis):
    g = HalfSine(start=2e-3, duration=0.02, impulse=5.0)
    load = Load.build(model, PointForce(POINT), DIRECTION, g)
    t = np.concatenate([[0.0, 0.01], np.sort(np.random.default_rng(3).uniform(0.022, 1.5, 25))])
    return load, modal_response(basis, load, t)


# -- nodal quantities against hand-derivable values -----------------------------------------
def test_nodal_quantities_of_rigid_motions(free):
    model, basis = free
    m, c = model.total_mass, model.center_of_mass
    assert m == pytest.approx(MAT.rho * L * B * C, rel=1e-13)
    x = model.body.points - c
    # translation: P = m v, no angular momentum about the centre of mass
    v = np.tile([0.3, -0.2, 0.5], model.body.n_points)
    np.testing.assert_allclose(cons.linear_momentum(model, v), m * np.array([0.3, -0.2, 0.5]),
                               rtol=1e-13)
    assert np.abs(cons.angular_momentum(model, v)).max() <= 1e-13 * m
    # rotation w about z through c: L = I w with I_zz = m (L^2 + B^2) / 12 (M is exact)
    w = 1.7
    v = (w * np.column_stack([-x[:, 1], x[:, 0], np.zeros(len(x))])).ravel()
    Izz = m * (L**2 + B**2) / 12
    np.testing.assert_allclose(cons.angular_momentum(model, v), [0, 0, Izz * w], atol=1e-13 * Izz)
    assert np.abs(cons.linear_momentum(model, v)).max() <= 1e-13 * m
    assert cons.kinetic_energy(model, v) == pytest.approx(0.5 * Izz * w**2, rel=1e-13)
    # rigid displacements store no strain energy, even when large
    u = 1e3 * (model.rigid_modes() @ np.array([1.0, 2.0, -1.0, 0.1, 0.2, 0.3]))
    assert abs(cons.strain_energy(model, u, basis.phi0)) <= 1e-20 * cons.kinetic_energy(model, u)
    # uniform strain eps_xx = e: energy E e^2 (1 - nu) / ((1 + nu)(1 - 2 nu)) V / 2
    e = 1e-3
    u = np.column_stack([e * x[:, 0], 0 * x[:, 0], 0 * x[:, 0]]).ravel()
    lam2mu = MAT.lam + 2 * MAT.mu
    assert cons.strain_energy(model, u) == pytest.approx(0.5 * lam2mu * e**2 * L * B * C,
                                                         rel=1e-12)
    # batched columns agree with single fields
    V = np.column_stack([v, 2 * v])
    np.testing.assert_allclose(cons.kinetic_energy(model, V),
                               [cons.kinetic_energy(model, v), 4 * cons.kinetic_energy(model, v)],
                               rtol=1e-14)


def test_nodal_functions_validate_their_fields(free):
    model, _ = free
    with pytest.raises(ValueError, match=rf"v must be a nodal field of shape \({model.n_dofs},\)"):
        cons.kinetic_energy(model, np.zeros(7))
    with pytest.raises(ValueError, match="u must be finite"):
        cons.strain_energy(model, np.full(model.n_dofs, np.nan))
    with pytest.raises(ValueError, match="phi0 must have shape"):
        cons.strain_energy(model, np.zeros(model.n_dofs), np.zeros((5, 2)))


def test_modal_routes_equal_nodal_routes(free):
    model, basis = free
    load, r = _point(model, basis)
    kin, strain = cons.modal_energy(r)
    P = cons.modal_momentum(model, r)
    idx = np.arange(r.n_t)
    U, V = r.displacement(idx), r.velocity(idx)
    E = (kin + strain).max()
    assert np.abs(kin - cons.kinetic_energy(model, V)).max() <= RTOL * E
    assert np.abs(strain - cons.strain_energy(model, U, basis.phi0)).max() <= RTOL * E
    np.testing.assert_allclose(P[:3], cons.linear_momentum(model, V), rtol=0,
                               atol=RTOL * np.abs(P[:3]).max())
    np.testing.assert_allclose(P[3:], cons.angular_momentum(model, V), rtol=0,
                               atol=RTOL * np.abs(P[3:]).max())
    # the elastic modes of a free body carry no momentum
    G = cons.momentum_coefficients(model, basis)
    assert G.shape == (6, 6 + N_MODES)
    assert np.abs(G[:, 6:]).max() <= 1e-12 * np.abs(G[:, :6]).max()
    # the selected columns, in the order asked (equal to rounding: BLAS may block a column
    # subset differently from the whole)
    np.testing.assert_allclose(cons.momentum_coefficients(model, basis, modes=[3, 1]),
                               G[:, [0, 1, 2, 3, 4, 5, 8, 6]], rtol=0,
                               atol=1e-13 * np.abs(G).max())


def test_applied_impulse_and_moment_of_a_point_force(free):
    model, basis = free
    load, _ = _point(model, basis)
    J = 5.0 * DIRECTION
    np.testing.assert_allclose(cons.applied_impulse(model, load), J, rtol=1e-13)
    moment = np.cross(np.asarray(POINT) - model.center_of_mass, J)
    np.testing.assert_allclose(cons.applied_moment(model, load), moment, rtol=1e-12)
    assert np.linalg.norm(moment) > 0.5


# -- the balance of a free body ------------------------------------------------------------------
def test_wall_impact_balance(free):
    model, basis = free
    load, r = _wall(model, basis, restitution=0.5)
    b = cons.balance(model, basis, load, r)
    assert b.ok, b.summary()
    m = model.total_mass
    assert b.energy_drift <= RTOL and b.momentum_error <= RTOL
    assert b.angular_momentum_error <= RTOL and b.work_error <= RTOL and b.route_error <= RTOL
    # at rest from a rigid motion: E(0) = 1/2 m s^2, the bounce leaves +e s
    assert b.energy_before == pytest.approx(0.5 * m * 2.0**2, rel=1e-13)
    np.testing.assert_allclose(b.momentum[:3, -1], [0.5 * 2.0 * m, 0, 0], rtol=0,
                               atol=RTOL * m * 2.0)
    # work = energy change; it is negative (kinetic energy is lost to the wall and
    # partly stored as vibration)
    elastic = 0.5 * (r.qd[6:, -1] ** 2 + (r.omega_all[6:] * r.q[6:, -1]) ** 2).sum()
    dE = 0.5 * m * 1.0**2 + elastic - 0.5 * m * 2.0**2
    assert b.work.modal == pytest.approx(dE, rel=1e-12)
    assert b.work.nodal == pytest.approx(dE, rel=1e-12)
    assert elastic > 1e-3 * b.energy_before
    assert b.free == ("x", "y", "z", "rx", "ry", "rz") and b.held == ()
    assert np.all(b.reaction == 0.0)
    assert b.t[0] == b.t_end == pytest.approx(load.history.duration)
    assert b.t_nodal.size == 2 + 5


def test_off_centre_point_force_balance(free):
    model, basis = free
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, r, n_nodal=8)
    assert b.ok, b.summary()
    for err in (b.energy_drift, b.momentum_error, b.angular_momentum_error, b.work_error,
                b.route_error):
        assert err <= RTOL
    # the body was at rest: momenta after = impulse and its moment, energy = work
    np.testing.assert_allclose(b.momentum, np.repeat(b.applied[:, None], b.t.size, axis=1),
                               rtol=0, atol=RTOL * np.abs(b.applied).max())
    assert np.linalg.norm(b.applied[3:]) > 0.5
    assert b.energy_before == 0.0
    assert b.work.modal == pytest.approx(b.energy[0], rel=1e-12)
    # the work is converged: a finer rule changes it by rounding only
    fine = cons.applied_work(basis, load, r, points=20)
    assert fine.n_points > b.work.n_points
    assert fine.modal == pytest.approx(b.work.modal, rel=1e-13)


# -- every check can fail -------------------------------------------------------------------------
def _perturbed(r, name, row, factor, col=-1):
    a = np.array(getattr(r, name))
    a[row, col] *= factor
    return replace(r, **{name: a})


def test_energy_check_fails_on_a_perturbed_elastic_coordinate(free):
    model, basis = free
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, _perturbed(r, "q", 6 + 2, 1 + 1e-7))
    assert not b.ok_energy and not b.ok
    assert b.ok_momentum and b.ok_angular_momentum and b.ok_work
    assert b.energy_drift > 100 * tol.BALANCE_ENERGY_RTOL
    assert "energy drift" in b.summary() and "FAIL" in b.summary()


def test_momentum_check_fails_on_a_perturbed_translation(free):
    model, basis = free
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, _perturbed(r, "qd", 1, 1 + 1e-9))  # phi0 column y
    assert not b.ok_momentum and b.ok_angular_momentum and b.ok_work


def test_angular_momentum_check_fails_on_a_perturbed_rotation(free):
    model, basis = free
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, _perturbed(r, "qd", 4, 1 + 1e-9))  # a rotation
    assert not b.ok_angular_momentum and b.ok_momentum and b.ok_work


def test_work_check_fails_with_a_coarse_quadrature(free):
    model, basis = free
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, r, work_points=1)  # midpoint rule
    assert not b.ok_work and b.ok_energy and b.ok_momentum


def test_balance_fails_for_another_history_of_the_same_impulse(free):
    # the response is for a half-sine; the balance is asked about a triangle of the
    # same impulse: momenta balance, the energy after the pulse does not
    model, basis = free
    load, r = _point(model, basis)
    g = load.history
    other = Load(load.F, Triangle(g.start, g.duration, impulse=g.impulse))
    b = cons.balance(model, basis, other, r)
    assert b.ok_momentum and b.ok_angular_momentum
    assert not b.ok_energy


def test_route_check_fails_for_another_stiffness(free):
    model, basis = free
    load, r = _point(model, basis)
    stiffer = FEModel.from_body(model.body, Material(E=MAT.E * (1 + 1e-6), nu=MAT.nu,
                                                     rho=MAT.rho))
    b = cons.balance(stiffer, basis, load, r)
    assert not b.ok_routes and b.ok_momentum


def test_balance_validates_its_inputs(free):
    model, basis = free
    load, r = _point(model, basis)
    with pytest.raises(ValueError, match="does not match the response"):
        cons.balance(model, basis, Load(2.0 * load.F, load.history), r)
    early = modal_response(basis, load, [0.0, 0.01])
    with pytest.raises(ValueError, match="no time at or after the end of the pulse"):
        cons.balance(model, basis, load, early)
    no_q = modal_response(basis, load, r.t, derivatives=(1,))
    with pytest.raises(ValueError, match="needs q and qd"):
        cons.balance(model, basis, load, no_q)
    with pytest.raises(ValueError, match="n_nodal must be a positive integer"):
        cons.balance(model, basis, load, r, n_nodal=0)
    with pytest.raises(TypeError, match="load must be a Load"):
        cons.balance(model, basis, load.F, r)
    with pytest.raises(ValueError, match="points must be a positive integer"):
        cons.applied_work(basis, load, r, points=0)


# -- the constrained body: x balances, the insert reacts in the other directions ------------------
def test_constrained_box_x_balances_and_the_insert_reacts(constrained):
    model, basis = constrained
    assert basis.n_rigid == 1
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, r)
    assert b.ok, b.summary()
    assert b.free == ("x",) and b.held == ("y", "z", "rx", "ry", "rz")
    assert b.momentum_error <= RTOL and b.energy_drift <= RTOL and b.work_error <= RTOL
    # x momentum after the pulse = x impulse
    np.testing.assert_allclose(b.momentum[0], b.applied[0], rtol=RTOL)
    # the reaction: change - applied in the held directions, nonzero, x entry 0
    change = b.momentum - b.momentum_before[:, None] - b.applied[:, None]
    np.testing.assert_array_equal(b.reaction[0], 0.0)
    np.testing.assert_allclose(b.reaction[1:], change[1:], rtol=0,
                               atol=RTOL * np.abs(change).max())
    worst = np.abs(b.reaction).max(axis=1)
    assert np.all(worst[1:3] > 0.05 * np.abs(b.applied[:3]).max())
    assert np.all(worst[3:] > 0.05 * np.abs(b.applied[3:]).max())
    # and the same reaction from the nodal fields
    i = np.flatnonzero(np.isin(r.t, b.t))
    V = r.velocity(i)
    P = np.vstack([cons.linear_momentum(model, V), cons.angular_momentum(model, V)])
    np.testing.assert_allclose(P[1:] - b.applied[1:, None], b.reaction[1:, 1:], rtol=0,
                               atol=RTOL * np.abs(P).max())
    # the elastic modes carry the held momenta, not the x momentum
    G = cons.momentum_coefficients(model, basis)
    assert np.abs(G[0, 1:]).max() <= 1e-12 * abs(G[0, 0])
    assert np.abs(G[1:, 1:]).max() > 1e-2 * abs(G[0, 0])
    assert "reaction impulse (held y, z, rx, ry, rz)" in b.summary()


def test_constrained_x_check_can_fail(constrained):
    model, basis = constrained
    load, r = _point(model, basis)
    b = cons.balance(model, basis, load, _perturbed(r, "qd", 0, 1 + 1e-9))
    assert not b.ok_momentum


def test_constrained_wall_impact_bounces(constrained):
    model, basis = constrained
    load, r = _wall(model, basis, restitution=1.0)
    b = cons.balance(model, basis, load, r)
    assert b.ok, b.summary()
    np.testing.assert_allclose(b.momentum[0], 2.0 * model.total_mass, rtol=RTOL)
