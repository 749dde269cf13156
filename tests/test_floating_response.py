"""The floating-frame response of a free body after its last load (modalsuper.floating.response).

A free P2 box 1 x 0.4 x 0.3 m (E = 1 MPa, 8 elastic modes) hit at a corner by
a 1 ms half-sine pulse off every symmetry axis. Oracles and tolerances:

1. Just after the pulse the floating response agrees with the linear modal
   response (`modal_response` at the sensors) to second order in the
   amplitude: the difference scales with the square of the impulse (ratio
   16 +- 1 % for a 4x smaller impulse) and is below the second-order bound
   theta^2 |r| + theta |u_e| (displacement), |Omega| (theta |r| + |u_e|) +
   theta |u_e'| (velocity), theta the rotation reached (1.2e-3 rad). Later
   the body turns by radians: the distance of a material point from the centre
   of mass is |X - X_c + u_e| exactly (1e-13 m), the rigid part keeps it,
   while the linear theory's theta x r grows it by more than half.
2. Over 2000 s (about 250 turns) the linear momentum of the whole field (its
   exact modal form), the rigid angular momentum about the centre of mass and
   the total energy are constant to 1e-12 relative; m c' equals the impulse.
3. A very stiff box (E = 1e12 Pa) set spinning near its intermediate axis (a
   rigid initial velocity field, so u_e ~ 0): displacement and velocity of
   nodes and interior points equal c' t + R(X - X_c) - (X - X_c) and
   c' + Omega x R (X - X_c) from a `TorqueFreeRotation` built with the box's
   analytic inertia tensor (1e-11 of the largest speed); the acceleration
   matches a central difference of the velocity (1e-6).
4. Coupling estimates: omega_ratio = max |Omega| / omega_1 by hand (1e-15);
   the vibration angular momentum q^T G_k q' equals the direct nodal
   evaluation sum_a u_a x (M v)_a of the elastic fields (consistent M) at a
   few times to 1e-12 of its size, and its ratio to |L| is the reported one.
5. Bad inputs (a constrained model, t before t_start, t_start inside the
   load, an unknown quantity) raise with messages naming the parameter.
"""

import numpy as np
import pytest

from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import FloatingResponse, TorqueFreeRotation, floating_response
from modalsuper.floating.response import rotation_from_vector
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response
from modalsuper.sensors import Sensor, SensorSet, Signals

A, B, C = 1.0, 0.4, 0.3
MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
N_MODES = 8
CORNER = (A, B, C)
DIRECTION = np.array([0.3, 1.0, 0.5]) / np.linalg.norm([0.3, 1.0, 0.5])
IMPULSE = 20.0  # N s: about 0.8 rad/s
PULSE = 1e-3
POINTS = np.array([CORNER, (0.0, 0.0, 0.0), (0.7, 0.1, 0.2), (0.25, 0.33, 0.05)])


def _body():
    return box_mesh(A, B, C, n=(4, 2, 2), order=2)


@pytest.fixture(scope="module")
def free():
    model = FEModel.from_body(_body(), MAT)
    return model, ModalBasis.compute(model, n_modes=N_MODES)


@pytest.fixture(scope="module")
def sensors(free):
    model, _ = free
    return SensorSet.from_body(model.body, [Sensor(f"p{k}", point=tuple(p), quantity="displacement")
                                            for k, p in enumerate(POINTS)])


def _load(model, impulse=IMPULSE):
    return Load.build(model, PointForce(CORNER), DIRECTION, HalfSine(0.0, PULSE, impulse=impulse))


@pytest.fixture(scope="module")
def pulse(free):
    model, basis = free
    load = _load(model)
    return load, floating_response(basis, model, load)


# -- 1. against the linear theory; finite rotation ------------------------------------------
def test_agrees_with_linear_theory_to_second_order(free, sensors):
    model, basis = free
    diffs = []
    for impulse in (IMPULSE, IMPULSE / 4):
        load = _load(model, impulse)
        fr = floating_response(basis, model, load)
        assert fr.t_start == PULSE
        t = PULSE + np.array([0.0, 1e-4, 5e-4, 1e-3])
        lin = modal_response(basis, load, t)
        theta = np.linalg.norm(fr.theta_start) + np.linalg.norm(fr.rotation.omega0) * 1e-3
        W = np.linalg.norm(fr.rotation.omega0)
        r_max = np.linalg.norm(POINTS - model.center_of_mass, axis=1).max()
        ue, ued = (np.abs(lin.project(sensors, q, rigid=False)).max() * np.sqrt(3)
                   for q in ("displacement", "velocity"))
        bounds = (theta**2 * r_max + theta * ue, W * (theta * r_max + ue) + theta * ued)
        row = []
        for quantity, bound in zip(("displacement", "velocity"), bounds):
            sig = fr.at(sensors, t, quantity)
            assert isinstance(sig, Signals) and sig.quantity == quantity
            ref = lin.project(sensors, quantity).reshape(len(POINTS), 3, t.size)
            row.append((np.abs(sig.values - ref).max(), bound, np.abs(ref).max()))
        diffs.append(row)
    for k in range(2):
        (d_big, bound, size), (d_small, _, _) = diffs[0][k], diffs[1][k]
        assert d_big <= bound                # second order: theta and Omega times the motion
        assert d_big / d_small == pytest.approx(16.0, rel=1e-2)  # and quadratic in the impulse


def test_rigid_part_rotates_without_stretching(free, pulse, sensors):
    model, basis = free
    load, fr = pulse
    t = PULSE + np.array([0.5, 2.0, 5.0, 10.0])
    lin = modal_response(basis, load, t)
    X = sensors.positions
    d = fr.at(X, t)                                          # (n_p, 3, n_t)
    x_minus_c = X[:, :, None] + d - fr.com(t).T[None]
    ue = lin.project(sensors, "displacement", rigid=False).reshape(len(X), 3, t.size)
    r = (X - model.center_of_mass)[:, :, None]
    np.testing.assert_allclose(np.linalg.norm(x_minus_c, axis=1), np.linalg.norm(r + ue, axis=1),
                               rtol=0, atol=1e-13)
    # the rigid part alone keeps |X - X_c| exactly
    R, _ = fr.rotation.at(t - fr.t_start)
    Rr = np.einsum("tij,pj->tpi", R, r[:, :, 0])
    dist = np.linalg.norm(r[:, :, 0], axis=1)
    assert np.abs(np.linalg.norm(Rr, axis=2) / dist - 1).max() <= 1e-14
    # the linear theory stretches the body: |r + theta x r| grows with theta
    rigid_lin = lin.project(sensors, "displacement").reshape(len(X), 3, t.size) - ue
    dc = (fr.com(t) - model.center_of_mass).T[None]
    stretch = np.linalg.norm(r + rigid_lin - dc, axis=1) / np.linalg.norm(r, axis=1)
    assert stretch[:, -1].min() > 1.5
    assert np.abs(fr.theta_start).max() < 1e-3  # small during the pulse: linear theory fine


# -- 2. conservation over a long record ----------------------------------------------------
def test_conservation_over_many_turns(free, pulse):
    model, basis = free
    load, fr = pulse
    t = PULSE + np.sort(np.random.default_rng(1).uniform(0.0, 2000.0, 400))
    turns = 2000.0 * np.linalg.norm(fr.rotation.omega0) / (2 * np.pi)
    assert turns > 200
    P = fr.momentum(t)
    p0 = fr.total_mass * fr.com_velocity
    assert np.abs(P - p0).max() <= 1e-12 * np.linalg.norm(p0)
    np.testing.assert_allclose(p0, IMPULSE * DIRECTION, rtol=1e-9)
    Lt = fr.angular_momentum(t)
    L = fr.rotation.angular_momentum
    assert np.abs(Lt - L).max() <= 1e-12 * np.linalg.norm(L)
    E = fr.energy(t)
    assert np.abs(E / E[0] - 1).max() <= 1e-12
    # L is that of the linear theory up to O(theta); the impulse's moment about c
    L_lin = fr.inertia @ fr.rotation.omega0
    assert np.linalg.norm(L - L_lin) <= 3 * np.linalg.norm(fr.theta_start) * np.linalg.norm(L)
    arm = np.array(CORNER) - model.center_of_mass
    np.testing.assert_allclose(L_lin, np.cross(arm, IMPULSE * DIRECTION), rtol=1e-6)


# -- 3. a stiff spinning box against the rigid body ------------------------------------------
def test_stiff_body_moves_as_the_rigid_body():
    model = FEModel.from_body(_body(), Material(E=1.0e12, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=4)
    cdot, Omega = np.array([0.2, -0.1, 0.05]), np.array([0.02, 3.0, 0.03])  # near the y axis
    fr = floating_response(basis, model, v0=model.rigid_modes() @ np.concatenate([cdot, Omega]))
    m = MAT.rho * A * B * C
    J = m / 12 * np.diag([B**2 + C**2, A**2 + C**2, A**2 + B**2])
    np.testing.assert_allclose(fr.inertia, J, rtol=0, atol=1e-13 * J.max())
    rot = TorqueFreeRotation(J, Omega)
    t = np.linspace(0.0, 20.0, 41)
    X = np.vstack([POINTS, model.body.points[::17]])
    R, W = rot.at(t)
    r = X - model.center_of_mass
    Rr = np.einsum("tij,pj->tpi", R, r)
    v_ref = cdot + np.cross(W[:, None, :], Rr)
    d_ref = t[:, None, None] * cdot + Rr - r[None]
    v = fr.at(X, t, "velocity").transpose(2, 0, 1)
    d = fr.at(X, t, "displacement").transpose(2, 0, 1)
    scale = np.abs(v_ref).max()
    assert np.abs(v - v_ref).max() <= 1e-11 * scale
    assert np.abs(d - d_ref).max() <= 1e-11 * np.abs(r).max()
    assert np.abs(fr.rotation.angular_momentum - J @ Omega).max() <= 1e-13 * np.linalg.norm(J @ Omega)
    # acceleration: a central difference of the velocity
    h = 1e-5
    tc = np.array([1.0, 7.3])
    a = fr.at(X, tc, "acceleration")
    fd = (fr.at(X, tc + h, "velocity") - fr.at(X, tc - h, "velocity")) / (2 * h)
    assert np.abs(a - fd).max() <= 1e-6 * np.abs(a).max()


# -- 4. the coupling estimates ------------------------------------------------------------
def test_coupling_estimates(free, pulse):
    model, basis = free
    load, fr = pulse
    c = fr.coupling
    assert set(c) >= {"omega_ratio", "omega_ratio_squared", "vibration_angular_momentum",
                      "theta_start"}
    t = PULSE + np.linspace(0.0, 3.0, 301)
    est = fr.coupling_over(t)
    _, W = fr.rotation.at(t - PULSE)
    by_hand = np.linalg.norm(W, axis=1).max() / basis.omega.min()
    assert est["omega_ratio"] == pytest.approx(by_hand, rel=1e-15)
    assert est["omega_ratio_squared"] == pytest.approx(by_hand**2, rel=1e-15)
    # the default sampling covers one period of the body angular velocity
    _, W = fr.rotation.at(np.linspace(0.0, fr.rotation.period, 4001))
    dense = np.linalg.norm(W, axis=1).max() / basis.omega.min()
    assert dense * (1 - 1e-4) <= c["omega_ratio"] <= dense * (1 + 1e-12)
    # vibration angular momentum: direct nodal evaluation with the consistent M
    tk = PULSE + np.array([0.0, 0.013, 0.37, 2.9])
    lin = modal_response(basis, load, tk)
    R, _ = fr.rotation.at(tk - PULSE)
    h_fr = np.einsum("tji,tj->ti", R, fr.vibration_angular_momentum(tk))  # body frame
    M = model.M
    h_direct = np.array([np.cross((basis.phi @ lin.q[6:, k]).reshape(-1, 3),
                                  (M @ (basis.phi @ lin.qd[6:, k])).reshape(-1, 3)).sum(axis=0)
                         for k in range(tk.size)])
    size = np.abs(h_direct).max()
    assert size > 0
    assert np.abs(h_fr - h_direct).max() <= 1e-12 * size
    ratio = np.linalg.norm(h_direct, axis=1).max() / np.linalg.norm(fr.rotation.angular_momentum)
    assert fr.coupling_over(tk)["vibration_angular_momentum"] == pytest.approx(ratio, rel=1e-12)
    note = fr.note
    assert "Omega/omega_1" in note and "angular momentum" in note and "\n" not in note


def test_rotation_vector():
    theta = np.array([0.3, -1.2, 0.7])
    R = rotation_from_vector(theta)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R @ theta, theta, atol=1e-15)
    small = np.array([1e-6, 2e-6, -3e-6])
    K = np.array([[0, -small[2], small[1]], [small[2], 0, -small[0]], [-small[1], small[0], 0]])
    np.testing.assert_allclose(rotation_from_vector(small), np.eye(3) + K + K @ K / 2, atol=1e-17)


# -- 5. bad inputs --------------------------------------------------------------------------
def test_bad_inputs(free, pulse):
    model, basis = free
    load, fr = pulse
    assert isinstance(fr, FloatingResponse)
    with pytest.raises(ValueError, match="t must be >= t_start"):
        fr.at(POINTS, [0.5 * PULSE])
    with pytest.raises(ValueError, match="t must be >= t_start"):
        fr.energy([PULSE, 0.0])
    with pytest.raises(ValueError, match="quantity must be one of"):
        fr.at(POINTS, [PULSE], "jerk")
    with pytest.raises(ValueError, match="points must be"):
        fr.at(np.zeros((2, 2)), [PULSE])
    with pytest.raises(ValueError, match="t_start must be .* end of the load"):
        floating_response(basis, model, load, t_start=0.5 * PULSE)
    with pytest.raises(TypeError, match="load must be"):
        floating_response(basis, model, "pulse")
    body = _body().with_regions(insert=cells_in_box(_body(), (0.25, 0.1, 0.0), (0.75, 0.3, 0.15)))
    constrained = FEModel.from_body(body, MAT, constraint=RigidInsert(free=("x",)))
    cbasis = ModalBasis.compute(constrained, n_modes=2)
    with pytest.raises(ValueError, match="free body .*n_rigid = 1"):
        floating_response(cbasis, constrained)


def test_invariants_are_computed_once_per_basis_and_model():
    import modalsuper.floating.response as fresp
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.modal.basis import ModalBasis
    body = box_mesh(0.5, 0.2, 0.1, n=(2, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=4)
    v0 = model.rigid_modes() @ [0.0, 0.0, 0.0, 0.3, 0.0, 1.0]
    first = fresp._invariants(basis, model)
    assert fresp._invariants(basis, model) is first           # memoised
    fr = floating_response(basis, model, v0=v0)
    assert fr.basis is basis and fr.model is model
    # another model with the same basis (here: a heavier copy) is not served the first's values
    heavy = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=2000.0))
    second = fresp._invariants(basis, heavy)
    assert second is not first and np.allclose(second[1], 2.0 * first[1], rtol=1e-12)


def test_a_body_that_barely_turns_is_not_sampled_over_its_rotation_period():
    # a translation only: rounding gives |Omega| ~ 1e-16 rad/s and a period of ~1e16 s, which the
    # coupling estimate used to sample (1e17 periods of the fastest mode, with a phase warning)
    model = FEModel.from_body(box_mesh(0.5, 0.2, 0.1, n=(2, 1, 1), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=4)
    fr = floating_response(basis, model, v0=model.rigid_modes() @ [0.1, 0, 0, 0, 0, 0])
    w1 = basis.omega.min()
    assert fr.coupling["t_span"] <= 20 * 2 * np.pi / w1 * (1 + 1e-12)


def test_coupling_estimate_of_the_vibration_matches_the_exact_one_far_out(free, pulse):
    """coupling_over evaluates q, q' in plain double (`_elastic_estimate`), the response in
    double-double (`_elastic_exact`): the two agree to 1e-9 of the estimate up to 500 s after
    the pulse (phases of 1e3-1e4 rad), here and in the sample arrays themselves."""
    _, basis = free
    _, fr = pulse
    t = PULSE + np.concatenate([np.linspace(0.0, 2.0, 41), np.linspace(480.0, 500.0, 41)])
    assert float((basis.omega.max() * (t - PULSE)).max()) > 1e3
    q, qd = fr._elastic_estimate(t)
    qe, qde = fr._elastic_exact(t, (0, 1))
    scale = np.abs(qde).max()
    assert np.abs(qd - qde).max() <= 1e-9 * scale
    assert np.abs(q - qe).max() <= 1e-9 * np.abs(qe).max()
    h = np.linalg.norm(fr.vibration_angular_momentum(t), axis=1).max()
    L = np.linalg.norm(fr.rotation.angular_momentum)
    assert fr.coupling_over(t)["vibration_angular_momentum"] == pytest.approx(h / L, rel=1e-9)
