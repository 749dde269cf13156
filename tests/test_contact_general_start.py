"""The contact from a general start (a vibrating, rotating body, as a tumbling body returns).

Oracles and tolerances:
- Energy: the exact modal energies before and after the contact (every mode of
  the basis, closed form); a rigid frictionless wall does no work, asked to
  1e-5 of the energy (issue 14), also when the start is already inside the wall
  (a tumbling body's hand-over): that penetration is kept, not pushed out
  (pushing it out released 3e-3 of the energy on the demo's free horse).
- An independent integration: central difference with the consistent mass on
  every DOF of the same FE model and a stiff penalty spring at each boundary
  node of the wall end (gaps counted from the same kept penetration), from the
  same start. Impulse and the rigid velocities after the contact agree within
  `PENALTY_RTOL` (measured in the comments below); its energy error is its own.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from modalsuper.contact import RigidWall, solve_contact
from modalsuper.fem import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import boundary_nodes
from modalsuper.modal import ModalBasis

E, NU, RHO, L = 1.0e6, 0.3, 1000.0, 1.0
#: |work| / energy asked of the modal contact (issue 14).
WORK_RTOL = 1e-5
#: Modal contact (60 modes) against the penalty integration: impulse, and the rigid
#: velocities after relative to the approach speed (measured: see
#: test_general_start_against_penalty_integration).
PENALTY_RTOL = 0.01
#: Penalty spring per node, in m_node omega_max^2 of the model, and its step: omega_p dt.
K_FACTOR, RESOLUTION = 1.0, 0.2


@pytest.fixture(scope="module")
def rod():
    model = FEModel.from_body(box_mesh(L, 0.1, 0.1, n=(8, 1, 1), order=2),
                              Material(E=E, nu=NU, rho=RHO))
    return model, ModalBasis.compute(model, n_modes=60)


def _start(model, basis, depth):
    """A rod approaching the x = d plane at 0.1 m/s, pitching and vibrating (4 modes);
    the plane placed so that the deepest boundary node is `depth` m inside it."""
    rigid = model.rigid_modes() @ np.array([-0.1, 0.02, 0.0, 0.0, 0.0, 0.15])
    qd_r = basis.phi0.T @ (model.M @ rigid)
    n_el = basis.n_modes
    q_e = np.zeros(n_el)
    qd_e = np.zeros(n_el)
    q_e[:4] = [3e-3, -2e-3, 1.5e-3, 1e-3]
    qd_e[:4] = [0.05, 0.03, -0.04, 0.02]
    q = np.concatenate([np.zeros(basis.n_rigid), q_e])
    qd = np.concatenate([qd_r, qd_e])
    Phi = np.hstack([basis.phi0, basis.phi])
    nb = boundary_nodes(model.body.cells)
    x_n = model.body.points[nb, 0] + (Phi @ q)[3 * nb]
    return q, qd, float(x_n.min()) + depth


def _energy(q, qd, basis):
    w = np.concatenate([np.zeros(basis.n_rigid), basis.omega])
    return 0.5 * float(qd @ qd + (w * q) @ (w * q))


@pytest.mark.parametrize("depth", [0.0, 5e-4])
@pytest.mark.parametrize("n_modes", [20, 60])
def test_general_start_does_no_work(rod, depth, n_modes):
    model, basis = rod
    q, qd, d = _start(model, basis, depth)
    basis = basis.truncated(n_modes)
    q, qd = q[:basis.n_rigid + n_modes], qd[:basis.n_rigid + n_modes]
    res = solve_contact(basis, RigidWall(0.2), model, q_init=q, qd_init=qd, offset=d,
                        t_end=1e-3, cache=False)
    assert len(res.episodes) == 1
    assert res.energy_before == pytest.approx(_energy(q, qd, basis), rel=1e-12)
    assert abs(res.work) <= WORK_RTOL * res.energy_before, res.work / res.energy_before
    assert max(res.max_penetration, res.max_penetration_mid) <= 1e-6
    inside = [n for n in res.info["notes"] if "inside the wall" in n]
    assert bool(inside) == (depth > 0), res.info["notes"]


def _penalty(model, u0, v0, d, lift, nodes, t_end, k_factor, resolution=1.0):
    """Velocity Verlet (central difference) on every DOF with penalty springs along x at `nodes`.

    In the coordinates of the dense eigen-decomposition of (K, M) of the whole model (M = I,
    K diagonal: the same system as the FE one, every mode kept), from the nodal start
    ``u0 = Phi q``, ``v0 = Phi qd``; spring k = k_factor m_node omega_max^2.
    """
    K = model.K.toarray()
    M = model.M.toarray()
    w2, X = sla.eigh(K, M)
    w2 = np.maximum(w2, 0.0)
    dofs = 3 * nodes
    Xc = X[dofs]                                   # x-rows of the wall nodes
    k = k_factor * float(np.diag(M)[dofs].mean()) * w2[-1]
    dt = resolution / np.sqrt(w2[-1] + k * float(np.abs(Xc).sum(axis=0).max() ** 2))
    n = int(np.ceil(t_end / dt))
    dt = t_end / n
    XtM = X.T @ M                                  # nodal -> modal: y = X^T M u
    y, yd = XtM @ u0, XtM @ v0
    g0 = model.body.points[nodes, 0] - d + lift

    def accel(y):
        lam = k * np.maximum(-(g0 + Xc @ y), 0.0)
        return -w2 * y + Xc.T @ lam, lam.sum()

    a, F = accel(y)
    J = 0.5 * F * dt
    for _ in range(n):
        yd_half = yd + 0.5 * dt * a
        y = y + dt * yd_half
        a, F = accel(y)
        yd = yd_half + 0.5 * dt * a
        J += F * dt
    J -= 0.5 * F * dt
    return X @ y, X @ yd, J


def test_general_start_against_penalty_integration(rod):
    """Measured (8 x 1 x 1 P2, 60 modes, start 0.5 mm inside): impulse 1.2e-4, centre-of-mass
    velocity 2.2e-4 and angular velocity times L 2.2e-3 of the approach; the penalty itself
    moves them by up to 4e-3 between k_factor 1 and 10. With 20 modes the modal contact is
    0.6-0.8 % off in impulse (truncation: 60 and 120 modes agree to 0.06 %)."""
    model, basis = rod
    q, qd, d = _start(model, basis, 5e-4)
    res = solve_contact(basis, RigidWall(0.2), model, q_init=q, qd_init=qd, offset=d,
                        t_end=1e-3, cache=False)
    nb = boundary_nodes(model.body.cells)
    Phi = np.hstack([basis.phi0, basis.phi])
    g_start = model.body.points[res.nodes, 0] - d + (Phi @ q)[3 * res.nodes]
    lift = np.maximum(-g_start, 0.0)
    t_cmp = res.episodes[-1].t_end + 0.01
    u, v, J = _penalty(model, Phi @ q, Phi @ qd, d, lift, res.nodes, t_cmp, K_FACTOR,
                       RESOLUTION)
    # the rigid velocities after, from the momenta of the penalty run
    T6 = model.rigid_modes()
    I6 = T6.T @ (model.M @ T6)
    c_pen = np.linalg.solve(I6, T6.T @ (model.M @ v))
    ep = res.episodes[-1]
    c_mod = np.concatenate([ep.com_velocity, ep.angular_velocity])
    scale = 0.1
    assert J == pytest.approx(res.impulse, rel=PENALTY_RTOL)
    np.testing.assert_allclose(c_pen[:3], c_mod[:3], atol=PENALTY_RTOL * scale)
    np.testing.assert_allclose(c_pen[3:] * L, c_mod[3:] * L, atol=PENALTY_RTOL * scale)
    assert not np.any(model.body.points[nb, 0] - d + u[3 * nb] < -1e-3)


def test_a_start_inside_the_wall_and_receding_lasts_until_the_node_is_out(rod):
    """No force and no work, and the contact's record ends with every node out of the wall (a
    tumbling body's flight must not start inside it: it would return at once, again and again)."""
    model, basis = rod
    q, qd, d = _start(model, basis, 5e-4)
    qd = qd.copy()
    rigid = model.rigid_modes() @ np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])   # moving out
    qd[:basis.n_rigid] = basis.phi0.T @ (model.M @ rigid)
    qd[basis.n_rigid:] = 0.0
    res = solve_contact(basis, RigidWall(0.2), model, q_init=q, qd_init=qd, offset=d,
                        t_end=1e-3, cache=False)
    assert res.episodes == () and not res.force.any()
    assert abs(res.work) <= 1e-12 * res.energy_before
    assert any("inside the wall" in n for n in res.info["notes"])
    Phi = np.hstack([basis.phi0, basis.phi])
    nb = boundary_nodes(model.body.cells)
    t_last = float(res.load.t[-1])
    w = np.concatenate([np.zeros(basis.n_rigid), basis.omega])
    c, s = np.cos(w * t_last), np.sin(w * t_last)
    q_end = q * c + np.divide(qd * s, w, out=qd * t_last, where=w > 0)
    gap_end = model.body.points[nb, 0] - d + (Phi @ q_end)[3 * nb]
    assert gap_end.min() >= 0.0, gap_end.min()
