"""The coupled floating frame (modalsuper.floating.coupled) and the switch of floating_response.

A free P2 box 1 x 0.4 x 0.3 m (E = 1 MPa, 8 elastic modes, omega_1 = 49 rad/s)
hit at a corner by a 1 ms half-sine pulse off every symmetry axis (as in
test_floating_response.py), then force-free. Oracles and tolerances:

1. Conservation over 2 s (about 300 periods of the lowest mode): the total
   angular momentum (rigid and vibration) to 1e-12 relative, the linear momentum
   to 1e-12, the energy to 1e-7 at rtol 1e-10 and at least ten times better at
   rtol 1e-12 (the drift is the integrator's, not the model's).
2. The invariants against the reconstructed nodal fields: at several times the
   angular momentum ``sum_a (x_a - c) x (M v)_a`` and the kinetic energy
   ``v^T M v / 2`` of the nodal positions and velocities that ``at`` returns
   (consistent M, no modal invariant used) equal ``angular_momentum`` and the
   kinetic part of ``energy`` to 1e-11 relative.
3. At t_start the coupled and the decoupled velocity fields are the same (1e-13);
   the coupled L equals the decoupled rigid L plus the vibration's share.
4. A stiffer box tends to the rigid body: started from a rigid velocity field
   near the intermediate axis, the coupled model's distance from the
   Euler-Poinsot closed form over 3 s falls tenfold for a tenfold E
   (measured 9.997; the relative angular-velocity difference is of the size
   (Omega/omega_1)^2). (A very stiff body is expensive for the explicit
   integrator: its steps follow the fastest mode.)
5. The acceleration equals a central difference of the velocity (1e-6 relative).
6. The switch: ``frame="floating"`` switches on this box (the estimate is 2 %
   and the measured angular-velocity difference 1.6 %: the estimate is within a
   factor 2 of it and scales with the impulse), keeps the closed form for a
   large omega_rtol or a small impulse on a stiff body; bad inputs raise.
"""

import numpy as np
import pytest

from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import (CoupledResponse, FloatingResponse, TorqueFreeRotation,
                                 coupled_response, decoupling_error, floating_response,
                                 inertia_invariants)
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal.basis import ModalBasis

A, B, C = 1.0, 0.4, 0.3
MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
CORNER = (A, B, C)
DIRECTION = np.array([0.3, 1.0, 0.5]) / np.linalg.norm([0.3, 1.0, 0.5])


def _load(model, impulse=20.0):
    return Load.build(model, PointForce(CORNER), DIRECTION, HalfSine(0.0, 1e-3, impulse=impulse))


@pytest.fixture(scope="module")
def free():
    model = FEModel.from_body(box_mesh(A, B, C, n=(4, 2, 2), order=2), MAT)
    return model, ModalBasis.compute(model, n_modes=8)


@pytest.fixture(scope="module")
def coupled(free):
    model, basis = free
    return coupled_response(basis, model, _load(model))


def _rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


def test_conservation(free, coupled):
    model, basis = free
    t = coupled.t_start + np.linspace(0.0, 2.0, 101)
    L, P, E = coupled.angular_momentum(t), coupled.momentum(t), coupled.energy(t)
    assert _rel(L, L[:1]) < 1e-12
    assert _rel(P, P[:1]) < 1e-12
    assert np.abs(P[0] - DIRECTION * 20.0).max() < 1e-9 * 20.0  # m c' = the impulse
    drift = float(np.abs(E / E[0] - 1).max())
    assert drift < 1e-7
    tight = coupled_response(basis, model, _load(model), rtol=1e-12)
    Et = tight.energy(t)
    assert float(np.abs(Et / Et[0] - 1).max()) < drift / 10


def test_invariants_against_nodal_fields(free, coupled):
    model, _ = free
    X = np.asarray(model.body.points)
    t = coupled.t_start + np.array([0.0, 0.37, 1.3])
    x = X[:, :, None] + coupled.at(X, t, "displacement")        # (n, 3, n_t)
    v = coupled.at(X, t, "velocity")
    c = coupled.com(t)
    M = model.M.tocsr()
    Lref = coupled.angular_momentum(t)
    kin = coupled.energy(t) - 0.5 * (coupled.omega[:, None] ** 2
                                     * coupled._elastic_exact(t, (0,))[0] ** 2).sum(axis=0)
    for k in range(t.size):
        Mv = (M @ v[:, :, k].ravel()).reshape(-1, 3)
        L_nodal = np.cross(x[:, :, k] - c[k], Mv).sum(axis=0)
        assert _rel(L_nodal, Lref[k]) < 1e-11
        T_nodal = 0.5 * float(v[:, :, k].ravel() @ Mv.ravel())
        assert abs(T_nodal / kin[k] - 1) < 1e-11


def test_starts_from_the_decoupled_state(free, coupled):
    model, _ = free
    fr = coupled.decoupled
    X = np.asarray(model.body.points)
    t0 = [coupled.t_start]
    assert _rel(coupled.at(X, t0, "velocity"), fr.at(X, t0, "velocity")) < 1e-13
    assert np.abs(coupled.at(X, t0) - fr.at(X, t0)).max() < 1e-14 * A  # m: positions ~ 1 m
    L_dec = fr.angular_momentum(t0)[0] + fr.vibration_angular_momentum(t0)[0]
    # the rest of the difference is the inertia change J(q) - J0 of the deformation at t_start
    inv = coupled.invariants
    R0, Om0 = fr.orientation(t0)
    dJ = R0[0] @ (inv.inertia(fr.q_start) - inv.J0) @ R0[0].T @ Om0[0]
    assert _rel(coupled.angular_momentum(t0)[0], L_dec + dJ) < 1e-12
    # not a vacuous check: the two corrections are far above the tolerance
    assert _rel(coupled.angular_momentum(t0)[0], fr.angular_momentum(t0)[0]) > 1e-6


def test_stiffer_body_tends_to_the_rigid_body():
    # a rigid initial field near the intermediate axis: only the centrifugal coupling acts, and
    # the coupled model's departure from the Euler-Poinsot closed form falls like 1 / omega_1^2
    J = 120.0 / 12 * np.diag([B**2 + C**2, A**2 + C**2, A**2 + B**2])
    rot = TorqueFreeRotation(J, [0.05, 2.0, 0.05])
    tau = np.linspace(0.0, 3.0, 31)
    Rr, Omr = rot.at(tau)
    gaps = []
    for E in (1e7, 1e8):
        model = FEModel.from_body(box_mesh(A, B, C, n=(2, 1, 1), order=2),
                                  Material(E=E, nu=0.3, rho=1000.0))
        basis = ModalBasis.compute(model, n_modes=4)
        cr = coupled_response(basis, model, v0=model.rigid_modes() @ [0.1, 0, 0, 0.05, 2.0, 0.05])
        R, Om = cr.orientation(cr.t_start + tau)
        angle = np.arccos(np.clip((np.einsum("tij,tij->t", R, Rr) - 1) / 2, -1, 1))
        ratio2 = cr.coupling["omega_ratio_squared"]
        assert 0.3 * ratio2 < _rel(Om, Omr) < 3 * ratio2  # the (Omega / omega_1)^2 estimate
        gaps.append(angle.max())
    assert abs(gaps[0] / gaps[1] - 10.0) < 0.5  # measured 9.997


def test_acceleration_is_the_derivative_of_velocity(free, coupled):
    pts = [[1.0, 0.4, 0.3], [0.2, 0.1, 0.15]]
    t = coupled.t_start + np.array([0.05, 0.8])
    h = 1e-5
    a = coupled.at(pts, t, "acceleration")
    dv = (coupled.at(pts, t + h, "velocity") - coupled.at(pts, t - h, "velocity")) / (2 * h)
    assert _rel(a, dv) < 1e-6


def test_switch_follows_the_estimate(free):
    model, basis = free
    sw = floating_response(basis, model, _load(model), frame="floating")
    assert isinstance(sw, CoupledResponse) and "switched" in sw.note
    est = sw.coupling["angular_velocity_error"]
    t = sw.t_start + np.linspace(0.0, 0.5, 200)
    _, Oc = sw.orientation(t)
    _, Od = sw.decoupled.orientation(t)
    actual = float(np.max(np.linalg.norm(Oc - Od, axis=1) / np.linalg.norm(Od, axis=1)))
    assert actual / 2 < est < 2 * actual
    # the estimate is linear in the impulse (h / |L| grows like q^2 / q)
    small = floating_response(basis, model, _load(model, 5.0), frame="floating", omega_rtol=0.1)
    assert type(small) is FloatingResponse and "angular-velocity error" in small.note
    assert abs(small.coupling["angular_velocity_error"] / est - 0.25) < 0.05
    # the default frame is the closed form, whatever the estimate
    assert type(floating_response(basis, model, _load(model))) is FloatingResponse


def test_decoupled_kept_where_exact_enough():
    model = FEModel.from_body(box_mesh(A, B, C, n=(2, 1, 1), order=2),
                              Material(E=1e10, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=4)
    fr = floating_response(basis, model, _load(model, 1.0), frame="floating")
    assert type(fr) is FloatingResponse
    assert fr.coupling["angular_velocity_error"] < 1e-3
    err = decoupling_error(fr)
    assert set(err) == {"angular_velocity", "vibration", "inertia", "centrifugal"}


def test_inertia_invariants(free):
    model, basis = free
    inv = inertia_invariants(basis, model)
    m = model.total_mass
    J = m / 12 * np.diag([B**2 + C**2, A**2 + C**2, A**2 + B**2])
    assert _rel(inv.J0, J) < 1e-12
    assert np.abs(np.einsum("ijcc->ij", inv.C2) - np.eye(8)).max() < 1e-12  # Phi^T M Phi = I
    assert np.abs(inv.G + inv.G.transpose(0, 2, 1)).max() < 1e-13            # skew
    assert np.abs(inv.B).max() < 1e-10 and np.abs(inv.modal_first_moment).max() < 1e-10
    # J(q) is the inertia tensor of the deformed nodes: a finite check along mode 3
    q = np.zeros(8)
    q[3] = 0.05
    y = (np.asarray(model.body.points) - model.center_of_mass
         + 0.05 * basis.phi[:, 3].reshape(-1, 3))
    Ms = model.M.tocsr()[0::3, 0::3]
    S = y.T @ (Ms @ y)
    assert _rel(inv.inertia(q), np.trace(S) * np.eye(3) - S) < 1e-12
    # formed once per (basis, model) pair; another model (or basis) gets its own
    assert inertia_invariants(basis, model) is inv
    other = FEModel.from_body(model.body, Material(E=2e6, nu=0.3, rho=2000.0))
    inv2 = inertia_invariants(basis, other)
    assert inv2 is not inv and _rel(inv2.J0, 2 * J) < 1e-12


def test_bad_inputs(free, coupled):
    model, basis = free
    with pytest.raises(ValueError, match="frame must be one of"):
        floating_response(basis, model, frame="coupled")
    with pytest.raises(ValueError, match="omega_rtol must be a positive"):
        floating_response(basis, model, frame="floating", omega_rtol=-1.0)
    with pytest.raises(ValueError, match=r"rtol must lie in \[1e-13, 0.001\]"):
        coupled_response(basis, model, _load(model), rtol=1e-2)
    with pytest.raises(ValueError, match="t must be >= t_start"):
        coupled.at([CORNER], [0.0])
    with pytest.raises(TypeError, match="fr must be a decoupled FloatingResponse"):
        decoupling_error(coupled)
