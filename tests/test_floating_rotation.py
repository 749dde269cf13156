"""The torque-free rotation in closed form (`modalsuper.floating`), against independent references.

Oracles (`tests/oracles/euler_poinsot.py`):
- DOP853 (`solve_ivp`, rtol 1e-12, atol 1e-14) of Euler's equations with the full
  tensor in the reference body axes (never diagonalised) and the quaternion
  kinematics: orientation (angle of R_cf^T R_ode) better than ORIENTATION_TOL =
  1e-8 rad over TURNS = 100 turns (t = 100 * 2 pi / |omega0|), and omega to
  1e-8 |omega0|, for distinct moments on both branches, two equal (oblate and
  prolate, given in a rotated frame), three equal, the tennis racket (a box
  1 x 2 x 3 spun about its intermediate axis, perturbation 0.5 %, m1 = 1.9e-5)
  and steady spins; backward in time too. Measured (max over the record): 4e-11 to
  6e-11 rad for the regular bodies, 4.6e-9 rad for the racket (3e-10 at the end),
  the integrator's own error: it shrinks with its rtol (distinct-minor 4.7e-11 at
  1e-12, 6.8e-12 at 1e-13; racket 1.3e-9 at 3e-14), while the closed form agrees
  with 75-digit mpmath to 1e-13 rad on the same racket.
  Closer to the separatrix the integrator is no reference: at a 5e-4 perturbation
  (m1 = 1.9e-7) it drifts in L^2 - 2 E I_2 by 5e-8 of itself, which shifts the flip
  period, and is off by 4.3e-7 rad at rtol 1e-12 (1.4e-7 at 1e-13, 3.6e-8 at
  3e-14); so the near-separatrix cases are checked against mpmath (below), the exact
  separatrix against DOP853 over the approach to the intermediate axis (|lambda t|
  <= 4.7, where the integrator's error grows like exp(lambda |t|) from 1e-14), on
  each of its four orbits, and both sides of it for continuity.
- mpmath (30 digits, more where m1 = 1 - m is tiny so that m holds m1 to 30
  digits): `ellipfun` for sn, cn, dn, `ellipf` for the inverse, `ellippi` (its
  own quasi-periodic continuation in the amplitude) for the third integral, at
  m1 from 0.9 down to 1e-200 and at m1 = 0. Error <= ELLIPTIC_TOL = 4 eps (1 + |u|
  + K) absolute in sn, cn, dn and in Pi: the rounding of u reduced modulo 2K,
  and of the Landen steps, which double the cn, dn error while k' is small
  (log2 log(1/m1) of them, about K eps); for 0 < n < 1 (unused by the rotation) times
  1 / (1 - n). Measured: 0.14 of it for sn, cn, dn, 0.33 for Pi at n <= 0, 0.61 at n = 0.6.
- `body_motion_mp`: the Euler–Poinsot body angular velocity and precession angle
  in mpmath (75 digits) from the same float inputs, for the racket with perturbations
  from 0.5 % to 5e-16 (m1 = 1.9e-5 ... 5e-31) on both branches: w to
  MP_OMEGA_RTOL = 2e-13 of |w|, the precession of the polhode axis about L to
  MP_PSI_TOL = 2e-12 rad after 100 turns (measured 3e-14 and 3e-13).

Invariants: energy and |L| (and L itself) constant to INVARIANT_RTOL = 1e-14
relative at random times over +-1e4 periods (measured 3e-15); R^T R = I to
ORTHO_TOL = 1e-14 with det R = 1; an inertia tensor given in a rotated reference
frame gives the same motion (1e-11 rad over 100 turns); restarting from the state
at any time gives the same motion; R(t + k T) = R_L(k dpsi) R(t) at k = 1e5 to
the rounding of the time itself. Bad inputs raise with messages naming the parameter.
"""

import mpmath as mp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from modalsuper.floating import (TorqueFreeRotation, complete_pi, jacobi, jacobi_inverse,
                                 jacobi_pi, quarter_period)
from tests.oracles.euler_poinsot import am_mp, body_motion_mp, integrate, rotation_angle

ORIENTATION_TOL = 1e-8
TURNS = 100
EPS = np.finfo(float).eps
ELLIPTIC_TOL = 4 * EPS
MP_OMEGA_RTOL = 2e-13
MP_PSI_TOL = 2e-12
INVARIANT_RTOL = 1e-14
ORTHO_TOL = 1e-14

Q = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()     # a rotated reference frame
R0 = Rotation.from_rotvec([-0.4, 0.2, 2.5]).as_matrix()    # an initial orientation
#: a box 1 x 2 x 3 m of 6 kg: moments 6.5, 5, 2.5 kg m^2 about x, y (intermediate), z
BOX = 6.0 / 12 * np.diag([2.0 ** 2 + 3 ** 2, 1 ** 2 + 3 ** 2, 1 ** 2 + 2 ** 2])
DISTINCT = Q @ np.diag([2.0, 3.0, 4.5]) @ Q.T

#: name: (inertia, omega0 (inertial frame: R0 times the body-frame vector), R0, regime)
CASES = {
    "distinct-major": (DISTINCT, R0 @ Q @ [0.3, 0.4, 2.0], R0, "major"),
    "distinct-minor": (DISTINCT, R0 @ Q @ [2.0, 0.4, 0.3], R0, "minor"),
    "two-equal-oblate": (Q @ np.diag([2.0, 2.0, 3.5]) @ Q.T, [0.3, 0.5, 1.0], R0, "symmetric"),
    "two-equal-prolate": (Q @ np.diag([1.0, 3.0, 3.0]) @ Q.T, [0.3, 0.5, 1.0], R0, "symmetric"),
    "three-equal": (2.5 * np.eye(3), [0.3, 0.5, 1.0], R0, "spherical"),
    "tennis-racket": (BOX, [1e-2, 2.0, 1e-2], np.eye(3), "major"),
}


def _turns(omega0, turns):
    return turns * 2 * np.pi / np.linalg.norm(omega0)


def _against_dop853(inertia, omega0, R0_, t):
    rot = TorqueFreeRotation(inertia, omega0, R0_)
    R_ref, om_ref, _ = integrate(inertia, omega0, R0_, t)
    R, om = rot.at(t)
    return (rotation_angle(R, R_ref).max(),
            np.abs(om - om_ref).max() / np.linalg.norm(omega0), rot)


# -- against DOP853 ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", CASES)
def test_orientation_against_dop853_after_100_turns(name):
    inertia, omega0, R0_, regime = CASES[name]
    t = np.linspace(0.0, _turns(omega0, TURNS), 201)
    angle, omega_err, rot = _against_dop853(inertia, omega0, R0_, t)
    assert rot.regime == regime
    assert angle < ORIENTATION_TOL, f"{name}: {angle:.2e} rad after {TURNS} turns"
    assert omega_err < ORIENTATION_TOL


def test_backward_in_time_against_dop853():
    inertia, omega0, R0_, _ = CASES["distinct-minor"]
    t = np.linspace(0.0, -_turns(omega0, 20), 101)
    angle, omega_err, _ = _against_dop853(inertia, omega0, R0_, t)
    assert angle < ORIENTATION_TOL and omega_err < ORIENTATION_TOL


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_steady_spin_about_a_principal_axis(axis):
    inertia = np.diag([2.0, 3.0, 4.5])
    omega0 = 1.7 * np.eye(3)[axis]
    t = np.linspace(0.0, _turns(omega0, 20), 41)
    angle, omega_err, rot = _against_dop853(inertia, omega0, np.eye(3), t)
    assert rot.regime == "steady" and np.isnan(rot.period)
    assert angle < ORIENTATION_TOL and omega_err < ORIENTATION_TOL
    R, _ = rot.at(t)
    assert np.allclose(R @ np.eye(3)[axis], np.eye(3)[axis], atol=1e-15)


@pytest.mark.parametrize("moments", [(3.4, 0.27, 3.4), (1.0, 3.0, 3.0), (2.0, 2.0, 3.5)])
@pytest.mark.parametrize("spin", [1e-17, 1e-9, 1e-5])
def test_symmetric_top_about_a_transverse_axis_with_a_rounding_spin(moments, spin):
    # a symmetric box spun about an axis of two equal moments: the spin about the symmetry axis
    # is rounding (a 1e-17 off-diagonal of the FE inertia); the body axis rotates at |L| / I_t,
    # which the difference Pi(u) - Pi(u0) of the elliptic form lost when lam t << u0 (it gave
    # |L| / I_s, 13 times too fast for the first case)
    inertia = np.diag(moments)
    equal = [i for i in range(3) if sum(m == moments[i] for m in moments) == 2]
    sym = ({0, 1, 2} - set(equal)).pop()
    omega0 = 1.3 * np.eye(3)[equal[0]] + spin * np.eye(3)[sym]
    t = np.linspace(0.0, _turns(omega0, 20), 41)
    angle, omega_err, rot = _against_dop853(inertia, omega0, np.eye(3), t)
    assert angle < ORIENTATION_TOL and omega_err < ORIENTATION_TOL, (rot.regime, angle)


#: exactly on the separatrix: L^2 - 2 E I_2 = 6 * 2 * 1 - 3 * 1 * 4 = 0 in floating point
SEPARATRIX = (np.diag([3.0, 4.0, 6.0]), np.array([2.0, 1.0, 1.0]))


@pytest.mark.parametrize("signs", [(1, 1, 1), (-1, 1, 1), (1, -1, -1), (-1, -1, 1)])
def test_separatrix_against_dop853(signs):
    inertia, omega0 = SEPARATRIX
    omega0 = omega0 * signs          # the four asymptotic orbits of the (+-w_1, +-w_3) quadrants
    rot = TorqueFreeRotation(inertia, omega0)
    assert rot.regime == "separatrix" and rot.period == np.inf
    for t in (np.linspace(0.0, 6.0, 61), np.linspace(0.0, -6.0, 61)):
        R_ref, om_ref, _ = integrate(inertia, omega0, np.eye(3), t)
        R, om = rot.at(t)
        assert rotation_angle(R, R_ref).max() < ORIENTATION_TOL
        assert np.abs(om - om_ref).max() < ORIENTATION_TOL
    # it approaches the intermediate axis, from both ends of time
    W = rot.body_angular_velocity([-60.0, 60.0])
    assert np.allclose(np.abs(W[:, 1]), np.linalg.norm(W, axis=1), rtol=1e-12)


@pytest.mark.parametrize("delta, regime", [(1e-12, "major"), (-1e-12, "minor")])
def test_both_sides_of_the_separatrix_join_it(delta, regime):
    inertia, omega0 = SEPARATRIX
    near = TorqueFreeRotation(inertia, omega0 * [1 - delta, 1.0, 1.0])
    assert near.regime == regime and near.period > 60.0
    t = np.linspace(-6.0, 6.0, 121)
    R, om = near.at(t)
    R_s, om_s = TorqueFreeRotation(inertia, omega0).at(t)
    # the orbits part like delta exp(lambda |t|), lambda = 0.78 / s
    assert rotation_angle(R, R_s).max() < 1e-8
    assert np.abs(om - om_s).max() < 1e-8


# -- against mpmath ----------------------------------------------------------------------------
M1S = [0.9, 0.3, 1e-4, 1e-10, 1e-20, 1e-200, 0.0]


def _dps(m1):
    """Digits that keep 30 of m1 = 1 - m (at m = 1: of am(u) = gd(u) near pi/2, |u| <= 40)."""
    return 30 + int(-np.log10(m1)) if m1 > 0 else 80


def _arguments(m1):
    if m1 == 0:
        return np.array([-800.0, -37.5, -3.0, -0.1, 0.0, 0.2, 1.7, 12.0, 40.0, 800.0]), 1.0
    K = quarter_period(m1)
    n_generic = 9 if m1 > 1e-100 else 3           # mpmath at 230 digits is slow
    return np.concatenate([np.linspace(-3 * K, 3 * K, n_generic) + 0.123,
                           [K - 1e-3, K, K + 0.5, -K, 2 * K]]), K


@pytest.mark.parametrize("m1", M1S)
def test_jacobi_against_mpmath(m1):
    u, K = _arguments(m1)
    got = np.array(jacobi(u, 1.0 - m1, m1))
    with mp.workdps(_dps(m1)):
        m = 1 - mp.mpf(m1)
        ref = np.array([[float(mp.ellipfun(f, mp.mpf(x), m=m)) for x in u]
                        for f in ("sn", "cn", "dn")])
    bound = ELLIPTIC_TOL * (1 + np.abs(u) + K)
    assert np.all(np.abs(got - ref) <= bound), np.abs(got - ref) / bound


@pytest.mark.parametrize("m1", M1S)
def test_third_integral_against_mpmath(m1):
    u, K = _arguments(m1)
    u = u[np.abs(u) < 100] if m1 == 0 else u
    sn_cn_dn = np.array(jacobi(u, 1.0 - m1, m1))
    for n in (-0.3, -30.0, 0.6):
        *funcs, pi = jacobi_pi(u, n, 1.0 - m1, m1)
        assert np.array_equal(np.array(funcs), sn_cn_dn)
        with mp.workdps(_dps(m1)):
            m = 1 - mp.mpf(m1)
            ref = np.array([float(mp.ellippi(n, am_mp(mp.mpf(x), m), m)) for x in u])
        # 0 < n < 1 (not used by the rotation) is conditioned like the integrand's 1 / (1 - n)
        bound = ELLIPTIC_TOL * (1 + np.abs(u) + K) / (1 - max(n, 0.0))
        assert np.all(np.abs(pi - ref) <= bound), (n, np.abs(pi - ref) / bound)
        if m1 > 0:
            with mp.workdps(_dps(m1)):
                ref = float(mp.ellippi(n, 1 - mp.mpf(m1)))
            assert abs(complete_pi(n, 1.0 - m1, m1) - ref) <= ELLIPTIC_TOL * K / (1 - max(n, 0))


@pytest.mark.parametrize("m1", [0.9, 1e-4, 1e-20, 1e-200, 0.0])
def test_jacobi_inverse_against_mpmath(m1):
    phi = np.array([0.0, 0.4, -1.2, 1.5707, 2.0, -2.9, 3.1]) if m1 else np.array([-1.5, 0.3, 1.55])
    u = jacobi_inverse(np.sin(phi), np.cos(phi), 1.0 - m1, m1)
    with mp.workdps(_dps(m1)):
        m = 1 - mp.mpf(m1)
        ref = np.array([float(mp.ellipf(mp.atan2(mp.sin(x), mp.cos(x)), m))
                        for x in map(mp.mpf, phi)])
    assert np.all(np.abs(u - ref) <= ELLIPTIC_TOL * (1 + np.abs(ref)))


#: (inertia, omega0, regime): the racket ever closer to the separatrix, on both sides of it
RACKETS = {"racket-5e-3": (BOX, [1e-2, 2.0, 1e-2], "major"),
           "racket-5e-4": (BOX, [1e-3, 2.0, 1e-3], "major"),
           "racket-5e-10": (BOX, [1e-9, 2.0, 1e-9], "major"),
           "racket-5e-16": (BOX, [1e-15, 2.0, 1e-15], "major"),
           "racket-minor-1e-3": (BOX, [1e-3, 2.0, 2e-3], "minor"),
           "racket-minor-1e-9": (BOX, [1e-9, 2.0, -2e-9], "minor"),
           "distinct-major": (DISTINCT, Q @ [0.3, 0.4, 2.0], "major"),
           "distinct-minor": (DISTINCT, Q @ [2.0, 0.4, 0.3], "minor")}


@pytest.mark.parametrize("name", RACKETS)
def test_body_motion_and_precession_against_mpmath(name):
    inertia, w_body, regime = RACKETS[name]       # w_body: in the reference frame
    omega0 = R0 @ np.asarray(w_body)
    rot = TorqueFreeRotation(inertia, omega0, R0)
    assert rot.regime == regime
    t = np.linspace(0.0, _turns(omega0, TURNS), 15)
    P = rot.principal_axes
    # the oracle starts from the very floats the closed form starts from (near the separatrix
    # the motion is that sensitive to them: R0^T R0 w_body is not w_body to the last bit)
    w0 = P.T @ (rot.R0.T @ omega0)
    w_mp, psi_mp = body_motion_mp(rot.principal_moments, w0, t, dps=75)
    W = rot.body_angular_velocity(t) @ P
    assert np.abs(W - w_mp).max() <= MP_OMEGA_RTOL * np.linalg.norm(omega0)
    # psi is the precession of the polhode axis (3 for "major", 1 for "minor") about L
    R, _ = rot.at(t)
    v = R @ P[:, 2 if regime == "major" else 0]
    Lhat = rot.angular_momentum / np.linalg.norm(rot.angular_momentum)
    e1 = v[0] - (v[0] @ Lhat) * Lhat
    e1 /= np.linalg.norm(e1)
    azimuth = np.arctan2(v @ np.cross(Lhat, e1), v @ e1)
    assert np.abs(np.angle(np.exp(1j * (azimuth - psi_mp)))).max() <= MP_PSI_TOL


# -- invariants ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CASES)
def test_energy_momentum_and_orthonormality(name):
    inertia, omega0, R0_, _ = CASES[name]
    rot = TorqueFreeRotation(inertia, omega0, R0_)
    T = rot.period if np.isfinite(rot.period) else _turns(omega0, 1)
    t = np.random.default_rng(0).uniform(-1e4 * T, 1e4 * T, 500)
    R, om = rot.at(t)
    J = R @ rot.inertia @ np.transpose(R, (0, 2, 1))
    L = np.einsum("tij,tj->ti", J, om)
    E = 0.5 * np.einsum("ti,ti->t", om, L)
    L0 = rot.angular_momentum
    assert np.abs(E / rot.energy - 1).max() < INVARIANT_RTOL
    assert np.abs(np.linalg.norm(L, axis=1) / np.linalg.norm(L0) - 1).max() < INVARIANT_RTOL
    assert np.abs(L - L0).max() < INVARIANT_RTOL * np.linalg.norm(L0)
    assert np.abs(np.transpose(R, (0, 2, 1)) @ R - np.eye(3)).max() < ORTHO_TOL
    assert np.abs(np.linalg.det(R) - 1).max() < ORTHO_TOL
    assert np.allclose(np.einsum("tij,tj->ti", R, rot.body_angular_velocity(t)), om,
                       rtol=0, atol=1e-14 * np.linalg.norm(omega0))


@pytest.mark.parametrize("name", ["distinct-major", "two-equal-oblate", "three-equal",
                                  "tennis-racket", "steady"])
def test_inertia_in_a_rotated_frame_gives_the_same_motion(name):
    inertia, omega0, R0_, _ = CASES.get(name, (np.diag([2.0, 3.0, 4.5]), [0.0, 0.0, 1.3],
                                               np.eye(3), "steady"))
    G = Rotation.from_rotvec([1.9, 0.4, -0.8]).as_matrix()   # reference vectors X' = G X
    t = np.linspace(-_turns(omega0, TURNS), _turns(omega0, TURNS), 101)
    R, om = TorqueFreeRotation(inertia, omega0, R0_).at(t)
    R2, om2 = TorqueFreeRotation(G @ inertia @ G.T, omega0, R0_ @ G.T).at(t)
    assert rotation_angle(R2 @ G, R).max() < 1e-11
    assert np.abs(om2 - om).max() < 1e-11 * np.linalg.norm(omega0)


#: the racket's restart state, rounded, moves m1 = 1.9e-5 by eps / m1 relative: its flip period,
#: and so the phase, by about that much (the conditioning of the data near the separatrix)
@pytest.mark.parametrize("name, tol", [("distinct-minor", 1e-11), ("two-equal-prolate", 1e-11),
                                       ("tennis-racket", 1e-10)])
def test_restart_from_any_state_gives_the_same_motion(name, tol):
    inertia, omega0, R0_, _ = CASES[name]
    rot = TorqueFreeRotation(inertia, omega0, R0_)
    t1 = 0.37 * _turns(omega0, 7)
    (R1,), (om1,) = rot.at([t1])
    t = np.linspace(-_turns(omega0, 20), _turns(omega0, 20), 51)
    R, om = rot.at(t)
    R2, om2 = TorqueFreeRotation(inertia, om1, R1).at(t - t1)
    assert rotation_angle(R2, R).max() < tol
    assert np.abs(om2 - om).max() < tol * np.linalg.norm(omega0)


@pytest.mark.parametrize("name", ["distinct-major", "distinct-minor", "tennis-racket"])
def test_long_times_are_quasi_periodic(name):
    inertia, omega0, R0_, _ = CASES[name]
    rot = TorqueFreeRotation(inertia, omega0, R0_)
    k, T = 100_000, rot.period
    t = np.array([0.0, 0.3 * T, 0.71 * T])
    R, om = rot.at(t)
    Rk, omk = rot.at(t + k * T)
    Lhat = rot.angular_momentum / np.linalg.norm(rot.angular_momentum)
    RL = Rotation.from_rotvec(np.remainder(k * rot.precession_per_period, 2 * np.pi)
                              * Lhat).as_matrix()
    # the time k T itself is known to eps k T: that much rotation error is the floor
    floor = 20 * EPS * k * T * np.linalg.norm(omega0)
    assert rotation_angle(Rk, RL @ R).max() < floor
    assert np.abs(omk - om @ RL.T).max() < floor * np.linalg.norm(omega0)


def test_rest():
    rot = TorqueFreeRotation(np.diag([1.0, 2.0, 2.5]), [0.0, 0.0, 0.0], R0)
    R, om = rot.at([-3.0, 0.0, 5.0])
    assert rot.regime == "rest" and rot.energy == 0.0
    assert np.array_equal(R, np.broadcast_to(rot.R0, (3, 3, 3))) and not om.any()


def test_times_any_shape_and_order():
    rot = TorqueFreeRotation(*CASES["distinct-major"][:3])
    t = np.array([[5.0, -2.0, 0.3], [1e3, 0.0, -7.5]])
    R, om = rot.at(t)
    assert R.shape == (2, 3, 3, 3) and om.shape == (2, 3, 3)
    Rs, oms = rot.at(t.ravel())
    assert np.array_equal(Rs, R.reshape(-1, 3, 3)) and np.array_equal(oms, om.reshape(-1, 3))
    R1, om1 = rot.at(5.0)
    assert R1.shape == (3, 3) and np.array_equal(R1, R[0, 0])
    assert rot.body_angular_velocity(t).shape == (2, 3, 3)
    assert np.allclose(rot.at(0.0)[0], R0, atol=1e-15)


# -- inputs ----------------------------------------------------------------------------------------
GOOD = dict(inertia=np.diag([1.0, 2.0, 2.5]), omega0=[0.1, 0.2, 0.3])


@pytest.mark.parametrize("changes, error, match", [
    (dict(inertia=np.diag([1.0, 2.0, -2.5])), ValueError, "inertia must be symmetric positive"),
    (dict(inertia=[[1.0, 0.1, 0], [0, 2.0, 0], [0, 0, 2.5]]), ValueError,
     r"inertia must be symmetric \(max"),
    (dict(inertia=np.diag([1.0, 1.0, 3.0])), ValueError, r"violate I_3 <= I_1 \+ I_2"),
    (dict(inertia=np.eye(2)), ValueError, r"inertia must have shape \(3, 3\)"),
    (dict(inertia=np.diag([1.0, np.nan, 1.0])), ValueError, "inertia must be finite"),
    (dict(inertia="heavy"), TypeError, "inertia must be a real array"),
    (dict(omega0=[0.0, np.inf, 1.0]), ValueError, "omega0 must be finite"),
    (dict(omega0=[1.0, 2.0]), ValueError, r"omega0 must have shape \(3,\)"),
    (dict(R0=np.diag([1.0, 1.0, -1.0])), ValueError, r"R0 must be a rotation .*det = -1"),
    (dict(R0=2 * np.eye(3)), ValueError, r"R0 must be a rotation .*max \|R0\^T R0 - I\| = 3"),
    (dict(spin=1.0), TypeError, "spin"),
])
def test_bad_inputs_raise_clear_errors(changes, error, match):
    with pytest.raises(error, match=match):
        TorqueFreeRotation(**{**GOOD, **changes})


def test_bad_times_and_parameters():
    rot = TorqueFreeRotation(**GOOD)
    with pytest.raises(ValueError, match="t must be finite"):
        rot.at([0.0, np.nan])
    with pytest.raises(ValueError, match=r"parameter m must be in \[0, 1\]"):
        jacobi([0.0], 1.5)
    with pytest.raises(ValueError, match="characteristic n must be < 1"):
        jacobi_pi([0.0], 1.0, 0.5)


def test_nearly_rotation_R0_is_made_exact():
    noisy = R0 + 1e-11
    rot = TorqueFreeRotation(GOOD["inertia"], GOOD["omega0"], noisy)
    assert np.abs(rot.R0.T @ rot.R0 - np.eye(3)).max() < ORTHO_TOL
    assert np.abs(rot.R0 - R0).max() < 1e-10
