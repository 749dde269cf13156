"""The torque-free rotation of a rigid body, in closed form at any time (Euler–Poinsot).

`TorqueFreeRotation(inertia, omega0, R0)` is the motion of a rigid body with
inertia tensor `inertia` about its centre of mass, which at t = 0 has the
orientation `R0` and the angular velocity `omega0`, and on which no torque acts
afterwards. ``rot.at(t)`` gives the rotation R(t) (mapping vectors of the
reference configuration, relative to the centre of mass, to their current
directions) and the angular velocity omega(t) in the inertial frame, for any
array of times (any order, negative too, however long).

The solution
------------
Let ``I_1 <= I_2 <= I_3`` be the principal moments (the tensor is diagonalised
once, in the reference frame, with right-handed axes; moments closer than
`tolerances.INERTIA_EQUAL_RTOL` are merged), w the body angular velocity in the
principal axes, ``2E = sum I_i w_i^2`` and ``L^2 = sum I_i^2 w_i^2``. Euler's
equations are solved by Jacobi's functions of ``u = lambda t + u0``: with c the
axis the polhode circles (c = 3 when ``L^2 > 2 E I_2``, rotation closer to the
major axis; c = 1 when ``L^2 < 2 E I_2``, closer to the minor axis) and a the
other extreme axis, ``w_a = A_a cn u``, ``w_2 = s A_2 sn u``, ``w_c = s A_c dn u``
(s the sign of w_c; on the separatrix, where w_a keeps its sign too, both signs
multiply). Every amplitude, lambda, the parameter m and its complement
``m1 = 1 - m`` are formed from sums of positive terms of the initial data
(``2 E I_3 - L^2 = I_1 (I_3 - I_1) w_1^2 + I_2 (I_3 - I_2) w_2^2``, and so on);
only ``L^2 - 2 E I_2``, which decides the branch and sets m1, is a difference.
The Jacobi functions take m1 as an accurate input (`modalsuper.floating.elliptic`:
Landen steps near m = 1), so the motion stays exact as it approaches the
separatrix ``L^2 = 2 E I_2`` (the intermediate-axis flip), where sn, cn, dn
become tanh, sech, sech. Two equal moments give m = 0 (exact trigonometric
precession), three equal a uniform rotation, as does a spin about a principal axis.

The orientation is ``R(t) = S R_z(psi(t)) A(t) P^T``: P the principal axes
(x, y, z), permuted cyclically so that z is the polhode axis c, A(t) the rotation
that takes the body-frame direction of the angular momentum, l(t), to e_z (two
Euler-type angles, written directly from l: its rows are
``(l_2, -l_1, 0) / rho``, ``(l_3 l_1, l_3 l_2, -rho^2) / rho``, l), S the constant
rotation that takes e_z to L / |L| and matches R(0) = R0, and psi the angle of
precession about L:

    psi' = |L| (I_x w_x^2 + I_y w_y^2) / (I_x^2 w_x^2 + I_y^2 w_y^2)
         = |L| / I_c + |L| (1 / I_a - 1 / I_c) / (1 - n sn^2 u),
    n = -I_c (I_2 - I_a) / (I_a (I_c - I_2)) <= 0,

so ``psi(t) = |L| t / I_c + |L| (1/I_a - 1/I_c) (Pi(n; u) - Pi(n; u0)) / lambda``
with the incomplete integral of the third kind from Carlson's `elliprj`; the
argument is reduced modulo the half period 2K and each whole half period adds
``2 Pi(n | m)`` exactly, so long times lose no accuracy. The angular momentum
``R J R^T omega = |L| S e_z`` is fixed by construction and the energy is
constant to rounding. Against DOP853 at rtol 1e-12 the orientation agrees to
6e-11 rad after 100 turns (5e-9 rad for a tennis racket at 0.5 % from its
intermediate axis, the integrator's error), and against 75-digit mpmath to 3e-13
rad however close to the separatrix (tests/test_floating_rotation.py).

>>> import numpy as np
>>> rot = TorqueFreeRotation(np.diag([1.0, 2.0, 3.0]), [0.1, 5.0, 0.1])
>>> rot.regime
'major'
>>> R, omega = rot.at(np.linspace(0.0, 10.0, 5))
>>> R.shape, omega.shape
((5, 3, 3), (5, 3))
>>> J = R @ np.diag([1.0, 2.0, 3.0]) @ np.transpose(R, (0, 2, 1))
>>> L = np.einsum("tij,tj->ti", J, omega)
>>> bool(np.abs(L - rot.angular_momentum).max() < 1e-13)
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .. import tolerances as tol
from .elliptic import complete_pi, jacobi_inverse, jacobi_pi, quarter_period
from ..errors import InputError, InputTypeError

__all__ = ["TorqueFreeRotation"]

def _show(value):
    """A one-line rendering of an input for an error message."""
    try:
        return repr(np.asarray(value).tolist())
    except Exception:  # noqa: BLE001 - anything printable will do
        return repr(value)


def _finite_array(name, value, shape, unit):
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real array of shape {shape} ({unit}), "
                        f"got {_show(value)}") from None
    if a.shape != shape:
        raise InputError(f"{name} must have shape {shape} ({unit}), got shape {a.shape}: "
                         f"{_show(value)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite, got {_show(value)}")
    return a


def _inertia(value):
    """Symmetrised, checked tensor; its principal moments (ascending, equal ones merged)
    and right-handed principal axes (columns)."""
    J = _finite_array("inertia", value, (3, 3), "kg m^2")
    scale = np.abs(J).max()
    if not scale > 0:
        raise InputError(f"inertia must be symmetric positive definite (kg m^2), "
                         f"got {_show(value)}")
    if np.abs(J - J.T).max() > tol.INERTIA_SYMMETRY_RTOL * scale:
        raise InputError(f"inertia must be symmetric (max |J - J^T| <= "
                         f"{tol.INERTIA_SYMMETRY_RTOL:g} max |J|), got {_show(value)}")
    J = 0.5 * (J + J.T)
    moments, axes = np.linalg.eigh(J)
    if not moments[0] > 0:
        raise InputError(f"inertia must be symmetric positive definite (kg m^2), "
                         f"got {_show(value)} with principal moments {moments.tolist()}")
    if moments[2] > (moments[0] + moments[1]) + tol.INERTIA_TRIANGLE_RTOL * moments[2]:
        raise InputError(f"inertia is not the inertia tensor of any body: its principal moments "
                         f"{moments.tolist()} violate I_3 <= I_1 + I_2, got {_show(value)}")
    close = tol.INERTIA_EQUAL_RTOL * moments[2]
    i1, i2, i3 = moments
    if i3 - i1 <= close:
        moments = np.full(3, moments.mean())
    elif i2 - i1 <= close:
        moments = np.array([0.5 * (i1 + i2)] * 2 + [i3])
    elif i3 - i2 <= close:
        moments = np.array([i1] + [0.5 * (i2 + i3)] * 2)
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return J, moments, axes


def _rotation(value):
    """The nearest rotation to a checked 3x3 `R0`."""
    R = _finite_array("R0", value, (3, 3), "a rotation matrix")
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > tol.ROTATION_ORTHO_TOL or not np.linalg.det(R) > 0:
        raise InputError(f"R0 must be a rotation (R0^T R0 = I to {tol.ROTATION_ORTHO_TOL:g}, "
                         f"det R0 = +1), got {_show(value)} with max |R0^T R0 - I| = {err:.3g} and "
                         f"det = {np.linalg.det(R):.6g}")
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def _axis_angle(axis, angle):
    """Rotation matrices (..., 3, 3) about the unit `axis` by `angle` (Rodrigues)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s = np.sin(angle)[..., None, None]
    h = (2.0 * np.sin(0.5 * angle) ** 2)[..., None, None]  # 1 - cos, without cancellation
    return np.eye(3) + s * K + h * (K @ K)


def _frame_of(l):
    """A(t) (..., 3, 3): the rotation with rows ``(l2, -l1, 0)/rho, (l3 l1, l3 l2, -rho^2)/rho,
    l`` that takes the unit vector l (its last axis) to e_z."""
    l = l / np.linalg.norm(l, axis=-1, keepdims=True)
    l1, l2, l3 = l[..., 0], l[..., 1], l[..., 2]
    rho = np.hypot(l1, l2)
    A = np.empty(l.shape[:-1] + (3, 3))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2] = l2 / rho, -l1 / rho, 0.0
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2] = l3 * l1 / rho, l3 * l2 / rho, -rho
    A[..., 2, :] = l
    return A


@dataclass(frozen=True, eq=False)
class TorqueFreeRotation:
    """The torque-free rotation of a rigid body about its centre of mass, exact at any time.

    Parameters
    ----------
    inertia : array_like, shape (3, 3)
        Inertia tensor about the centre of mass in the reference configuration,
        kg m^2: symmetric positive definite, in any orientation (it is
        diagonalised once), satisfying the triangle inequality of its moments.
    omega0 : array_like, shape (3,)
        Angular velocity at t = 0 in the inertial frame, rad/s.
    R0 : array_like, shape (3, 3), optional
        Orientation at t = 0: the rotation taking reference-configuration
        vectors to their directions at t = 0 (default identity). Replaced by
        its nearest rotation (it must be one to `tolerances.ROTATION_ORTHO_TOL`).

    Attributes
    ----------
    angular_momentum : ndarray, shape (3,)
        L in the inertial frame, N m s (fixed in space).
    energy : float
        Kinetic energy of the rotation, J.
    principal_moments : ndarray, shape (3,)
        I_1 <= I_2 <= I_3, kg m^2 (moments equal to `tolerances.INERTIA_EQUAL_RTOL` merged).
    principal_axes : ndarray, shape (3, 3)
        Right-handed principal axes in the reference frame (columns, in the order of the moments).
    regime : str
        ``"rest"`` (omega0 = 0), ``"spherical"`` (three equal moments), ``"steady"``
        (spin about a principal axis), ``"symmetric"`` (two equal moments:
        regular precession), ``"major"`` / ``"minor"`` (``L^2 >`` / ``< 2 E I_2``:
        the polhode circles the major / minor axis), ``"separatrix"``
        (``L^2 == 2 E I_2``: the intermediate-axis asymptotic motion).
    period : float
        Period of the body-frame motion (of the body angular velocity), s:
        ``4 K / lambda``; inf on the separatrix, nan when the body angular
        velocity is constant.
    precession_per_period : float
        Angle of rotation about L per `period`, rad (nan when the period is not finite).

    Raises
    ------
    ValueError
        `inertia` not symmetric positive definite (or not an inertia tensor),
        `R0` not a rotation, a non-finite entry or a wrong shape; the message
        names the parameter and the value.

    Examples
    --------
    A box 1 x 2 x 3 m of 6 kg spun about its intermediate axis with a small
    perturbation flips over (the tennis-racket effect):

    >>> import numpy as np
    >>> J = 6.0 / 12 * np.diag([2**2 + 3**2, 1**2 + 3**2, 1**2 + 2**2])
    >>> rot = TorqueFreeRotation(J, [1e-3, 2.0, 1e-3])
    >>> rot.regime, round(rot.period, 2)
    ('major', 38.02)
    >>> R, omega = rot.at([0.0, rot.period / 2])
    >>> (np.round(R[1] @ [0.0, 1.0, 0.0], 2) + 0.0).tolist()  # the spin axis points the other way
    [0.0, -1.0, 0.0]
    >>> E = 0.5 * omega[1] @ (R[1] @ J @ R[1].T) @ omega[1]
    >>> bool(abs(E / rot.energy - 1.0) < 1e-14)
    True
    """

    inertia: np.ndarray
    omega0: np.ndarray
    R0: Optional[np.ndarray] = None
    _orbit: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        J, moments, axes = _inertia(self.inertia)
        omega0 = _finite_array("omega0", self.omega0, (3,), "rad/s")
        R0 = np.eye(3) if self.R0 is None else _rotation(self.R0)
        for name, value in (("inertia", J), ("omega0", omega0), ("R0", R0)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_orbit", _orbit(moments, axes, R0, omega0))

    # -- invariants ----------------------------------------------------------------------

    @property
    def angular_momentum(self):
        """Angular momentum about the centre of mass in the inertial frame, N m s, shape (3,)."""
        return self._orbit["L"].copy()

    @property
    def energy(self):
        """Kinetic energy of the rotation ``omega . J omega / 2``, J."""
        return self._orbit["energy"]

    @property
    def principal_moments(self):
        """Principal moments I_1 <= I_2 <= I_3, kg m^2, shape (3,)."""
        return self._orbit["moments"].copy()

    @property
    def principal_axes(self):
        """Right-handed principal axes (columns) in the reference frame, shape (3, 3)."""
        return self._orbit["axes"].copy()

    @property
    def regime(self):
        """Which solution applies (see the class docstring)."""
        return self._orbit["regime"]

    @property
    def period(self):
        """Period of the body angular velocity, s (inf on the separatrix, nan if constant)."""
        return self._orbit["period"]

    @property
    def precession_per_period(self):
        """Rotation angle about L per `period`, rad (nan when the period is not finite)."""
        return self._orbit["precession_per_period"]

    # -- the motion ----------------------------------------------------------------------

    def _times(self, t):
        t = np.asarray(t, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            bad = t[~np.isfinite(t)]
            raise InputError(f"t must be finite (s), got {bad.size} non-finite of {t.size} "
                             f"values (first {bad.flat[0]!r})")
        return t

    def body_angular_velocity(self, t):
        """Angular velocity in body axes (those of the reference frame, as `inertia`), rad/s.

        Parameters
        ----------
        t : array_like
            Times, s (any shape, order and sign).

        Returns
        -------
        ndarray, shape ``t.shape + (3,)``
            ``R(t)^T omega(t)``: constant in the rest, spherical and steady regimes.

        Examples
        --------
        >>> rot = TorqueFreeRotation(np.diag([1.0, 2.0, 3.0]), [0.0, 0.0, 2.0])
        >>> rot.body_angular_velocity([0.0, 7.0]).tolist()
        [[0.0, 0.0, 2.0], [0.0, 0.0, 2.0]]
        """
        t = self._times(t)
        o = self._orbit
        if o["c"] is None:
            return np.broadcast_to(o["body_omega0"], t.shape + (3,)).copy()
        w, _ = _body_motion(o, t)
        return w @ o["axes_perm"].T

    def at(self, t):
        """Orientation and angular velocity at the times `t`.

        Parameters
        ----------
        t : array_like
            Times, s: any shape (an array of n_t times, or a scalar), order and sign.

        Returns
        -------
        R : ndarray, shape ``t.shape + (3, 3)``
            Rotation from the reference configuration (vectors relative to the
            centre of mass) to the current one; (n_t, 3, 3) for n_t times.
            ``np.moveaxis(R, 0, -1)`` is the time-last layout (3, 3, n_t).
        omega : ndarray, shape ``t.shape + (3,)``
            Angular velocity in the inertial frame, rad/s.

        Examples
        --------
        >>> rot = TorqueFreeRotation(np.eye(3), [0.0, 0.0, np.pi])  # half a turn per second
        >>> R, omega = rot.at(1.0)
        >>> np.round(R, 12).tolist(), omega.tolist()
        ([[-1.0, -0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]], [0.0, 0.0, 3.141592653589793])
        """
        t = self._times(t)
        o = self._orbit
        if o["c"] is None:
            w0 = o["omega0"]
            speed = np.linalg.norm(w0)
            if speed == 0.0:
                R = np.broadcast_to(o["R0"], t.shape + (3, 3)).copy()
            else:
                R = _axis_angle(w0 / speed, speed * t) @ o["R0"]
            return R, np.broadcast_to(w0, t.shape + (3,)).copy()
        w, psi = _body_motion(o, t)
        I = o["moments_perm"]
        A = _frame_of(w * I)
        c, s = np.cos(psi), np.sin(psi)
        Rz = np.zeros(t.shape + (3, 3))
        Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1] = c, -s, s, c
        Rz[..., 2, 2] = 1.0
        SRz = o["S"] @ Rz
        R = SRz @ (A @ o["axes_perm"].T)
        omega = np.einsum("...ij,...j->...i", SRz, np.einsum("...ij,...j->...i", A, w))
        return R, omega


def _body_motion(o, t):
    """(w in the permuted principal axes (..., 3), psi (...)) in the elliptic regimes."""
    u = o["lam"] * t + o["u0"]
    sn, cn, dn, pi = jacobi_pi(u, o["n"], o["m"], o["m1"])
    amp, sa, s = o["amplitudes"], o["sign_a"], o["sign_c"]
    if o["c"] == 0:    # axes (2, 3, 1)
        w = np.stack([sa * s * amp[0] * sn, sa * amp[1] * cn, s * amp[2] * dn], axis=-1)
    else:              # axes (1, 2, 3)
        w = np.stack([sa * amp[0] * cn, sa * s * amp[1] * sn, s * amp[2] * dn], axis=-1)
    if o["n"] == 0.0:  # two equal moments: Pi(u; 0 | m) = u, so psi = |L| t / I_a exactly
        psi = o["rate_a"] * t  # (the difference Pi(u) - Pi(u0) cancels when lam t << u0)
    else:
        psi = o["rate_c"] * t + o["pi_coef"] * (pi - o["pi0"])
    return w, psi


def _orbit(moments, axes, R0, omega0):
    """Every constant of the closed form, from the principal data and the initial state."""
    w = axes.T @ (R0.T @ omega0)            # body angular velocity, principal axes
    Iw = moments * w
    L = R0 @ (axes @ Iw)
    o = {"moments": moments, "axes": axes, "R0": R0, "omega0": omega0, "L": L,
         "energy": 0.5 * float(w @ Iw), "body_omega0": R0.T @ omega0, "c": None,
         "period": np.nan, "precession_per_period": np.nan}
    I1, I2, I3 = moments
    w1, w2, w3 = w
    # 2 E I_3 - L^2, L^2 - 2 E I_1 (sums of positive terms) and L^2 - 2 E I_2
    d3 = I1 * (I3 - I1) * w1 * w1 + I2 * (I3 - I2) * w2 * w2
    d1 = I2 * (I2 - I1) * w2 * w2 + I3 * (I3 - I1) * w3 * w3
    g = I3 * (I3 - I2) * w3 * w3 - I1 * (I2 - I1) * w1 * w1
    if not np.any(w):
        o["regime"] = "rest"
        return o
    if I1 == I3:
        o["regime"] = "spherical"
        return o
    if d3 == 0.0 or d1 == 0.0 or (g == 0.0 and w1 == 0.0 and w3 == 0.0):
        o["regime"] = "steady"
        return o
    if g >= 0.0:   # the polhode circles the major axis (or is the separatrix)
        c, a, perm = 2, 0, [0, 1, 2]
        dc, da = d3, d1
        m, m1 = (I2 - I1) * d3 / ((I3 - I2) * d1), (I3 - I1) * g / ((I3 - I2) * d1)
        regime = "symmetric" if I1 == I2 else ("separatrix" if g == 0.0 else "major")
    else:          # ... the minor axis
        c, a, perm = 0, 2, [1, 2, 0]
        dc, da = d1, d3
        m, m1 = (I3 - I2) * d1 / ((I2 - I1) * d3), (I3 - I1) * (-g) / ((I2 - I1) * d3)
        regime = "symmetric" if I2 == I3 else "minor"
    Ia, Ic = moments[a], moments[c]
    # m + m1 = 1 in exact arithmetic; m1 is the accurate one near the separatrix
    m = min(max(m, 0.0), 1.0)
    m1 = min(max(m1, 0.0), 1.0)
    if m1 == 0.0:
        m = 1.0
    amplitudes_ac = {a: np.sqrt(dc / (Ia * abs(Ic - Ia))), 1: np.sqrt(dc / (I2 * abs(Ic - I2))),
                     c: np.sqrt(da / (Ic * abs(Ic - Ia)))}
    lam = np.sqrt(abs(Ic - I2) * da / (I1 * I2 * I3))
    n = -Ic * abs(I2 - Ia) / (Ia * abs(Ic - I2))
    sign_c = 1.0 if w[c] > 0 else -1.0
    sign_a = (1.0 if w[a] > 0 else -1.0) if m1 == 0.0 else 1.0
    sn0 = sign_a * sign_c * w[1] / amplitudes_ac[1]
    cn0 = sign_a * w[a] / amplitudes_ac[a]
    u0 = float(jacobi_inverse(sn0, cn0, m, m1))
    Lnorm = float(np.linalg.norm(Iw))
    pi_coef = Lnorm * (1.0 / Ia - 1.0 / Ic) / lam
    o.update(regime=regime, c=c, m=m, m1=m1, n=n, lam=lam, u0=u0, sign_a=sign_a, sign_c=sign_c,
             amplitudes=np.array([amplitudes_ac[i] for i in perm]), rate_c=Lnorm / Ic,
             rate_a=Lnorm / Ia,
             pi_coef=pi_coef, pi0=float(jacobi_pi(u0, n, m, m1)[3]),
             moments_perm=moments[perm], axes_perm=axes[:, perm])
    if m1 > 0.0:
        K = quarter_period(m1)
        o["period"] = float(4.0 * K / lam)
        o["precession_per_period"] = float(Lnorm / Ic * o["period"]
                                            + pi_coef * 4.0 * complete_pi(n, m, m1))
    else:
        o["period"] = np.inf
    # S: the constant rotation with S e_z = L / |L| that makes R(0) = R0
    w_0, _ = _body_motion(o, np.float64(0.0))
    o["S"] = R0 @ o["axes_perm"] @ _frame_of(w_0 * o["moments_perm"]).T
    return o
