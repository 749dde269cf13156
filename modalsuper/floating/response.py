"""The floating-frame response of a free body after its last load, in closed form at any time.

`floating_response(basis, model, load)` takes the linear modal state of a free
body at the end of the load (``t_start``: the load's last breakpoint) and lets
the body move on as a free body does: each material point X goes to

    x(X, t) = c(t) + R(t) (X - X_c + u_e(X, t)),

with ``c(t) = c(t_start) + c' (t - t_start)`` the uniformly moving centre of
mass, R(t) the torque-free rotation of the rigid body with the inertia tensor
J about the centre of mass (`TorqueFreeRotation`, exact at any time) and u_e
the elastic modal response in the body frame (free vibration from the state at
t_start, exact at any time through `modal_response`). The initial data come
from the H0 coordinates at t_start (linear theory, as during the load): the
centre-of-mass displacement and velocity, the angular velocity Omega and the
linearised rotation angle theta, which gives the orientation
``R(t_start) = exp([theta]x)`` (Rodrigues). ``FloatingResponse.at`` evaluates
the inertial displacement ``x - X``, velocity
``c' + Omega x R (X - X_c + u_e) + R u_e'`` or acceleration of any points or
sensors at any times ``t >= t_start``.

What it neglects (DESIGN rule 7), reported with every result in
``FloatingResponse.coupling`` and one line in ``note``: the gyroscopic and
centrifugal coupling between rotation and deformation, of relative size about
``Omega / omega_1`` and ``(Omega / omega_1)^2``, and the angular momentum the
vibration carries, ``h = integral rho u_e x u_e'``, which is quadratic in the
modal coordinates: ``h_k = q^T G_k q'`` with the skew matrices
``G_k = Phi^T (M_s (x) E_k) Phi`` (M_s the scalar mass matrix of the nodes,
E_k the Levi-Civita matrix of axis k) built once, so ``max |h| / |L|`` over
the record is evaluated exactly at each sampled time. The linearised rotation
at t_start is reported too (``theta_start``, rad); beyond
`tolerances.ROTATION_LIMIT` the linear theory during the load is doubtful and
a warning is logged.

Conservation in the inertial frame: ``momentum(t)`` is the linear momentum of
the whole field (``integral rho v``, evaluated exactly from the modal
coordinates: m c' up to the rounding of the M-orthogonality of the modes),
``angular_momentum(t)`` the rigid part ``R J R^T Omega`` about the centre of
mass (constant, = L; the vibration's own share is the coupling estimate above)
and ``energy(t)`` the rigid kinetic energy plus the elastic energy of the modes.

>>> import numpy as np
>>> from modalsuper.fem.model import FEModel, Material
>>> from modalsuper.geometry.structured import box_mesh
>>> from modalsuper.modal.basis import ModalBasis
>>> model = FEModel.from_body(box_mesh(1.0, 0.4, 0.3, n=(2, 1, 1), order=2),
...                           Material(E=1e6, nu=0.3, rho=1000.0))
>>> basis = ModalBasis.compute(model, n_modes=4)
>>> v0 = model.rigid_modes() @ [0.1, 0.0, 0.0, 0.0, 0.0, 2.0]  # moving along x, spinning about z
>>> fr = floating_response(basis, model, v0=v0)
>>> d = fr.at([[1.0, 0.4, 0.3]], [0.0, np.pi / 2])  # a corner, half a turn later
>>> (np.round(d[0, :, 1], 6) + 0.0).tolist()
[-0.84292, -0.4, 0.0]
>>> bool(np.abs(fr.momentum([0.0, 9.0]) - [[12.0, 0, 0]] * 2).max() < 1e-12)
True
"""

from __future__ import annotations

import logging
import weakref
from dataclasses import dataclass, field

import numpy as np

from ..response.modal import check_times, modal_response

from ..loads import ForceHistories, Load
from ..sensors import SensorSet, Signals
from ..tolerances import FLOATING_OMEGA_RTOL, ROTATION_LIMIT, SYMMETRY_RTOL
from .rotation import TorqueFreeRotation
from ..errors import InputError, InputTypeError

__all__ = ["FloatingResponse", "floating_response", "rotation_from_vector", "observation_points",
           "FLOATING_QUANTITIES",
           "FLOATING_FRAMES"]

log = logging.getLogger(__name__)

#: The floating-frame models `floating_response(frame=...)` offers.
FLOATING_FRAMES = ("floating-decoupled", "floating", "floating-coupled")

#: Quantities `FloatingResponse.at` evaluates.
FLOATING_QUANTITIES = ("displacement", "velocity", "acceleration")

#: Default sampling of the coupling estimates: points per period of the fastest
#: kept mode, periods of the lowest, and the most samples.
_COUPLING_PER_PERIOD = 8
_COUPLING_PERIODS = 20
_COUPLING_MAX_SAMPLES = 20_000
_ROTATION_SAMPLES = 513
#: ... and the longest rotation period sampled whole, in units of the elastic span.
_ROTATION_PERIOD_CAP = 100.0


def _skew(v):
    """``[v]x`` for v of shape (..., 3)."""
    v = np.asarray(v, dtype=np.float64)
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return K


def rotation_from_vector(theta):
    """``exp([theta]x)`` (Rodrigues), the rotation by |theta| rad about theta.

    Parameters
    ----------
    theta : array_like, shape (3,)
        Rotation vector, rad.

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> np.round(rotation_from_vector([0.0, 0.0, np.pi / 2]), 12).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    theta = np.asarray(theta, dtype=np.float64)
    a2 = float(theta @ theta)
    K = _skew(theta)
    if a2 < 1e-8:  # series: sin a / a and (1 - cos a) / a^2 to rounding
        s, c = 1.0 - a2 / 6.0 + a2 * a2 / 120.0, 0.5 - a2 / 24.0 + a2 * a2 / 720.0
    else:
        a = np.sqrt(a2)
        s, c = np.sin(a) / a, (1.0 - np.cos(a)) / a2
    return np.eye(3) + s * K + c * (K @ K)


def observation_points(points, body, quantity=None):
    """Reference positions, observation rows and quantity of points or sensors.

    Parameters
    ----------
    points : array_like, shape (n_p, 3) or (3,), or SensorSet
        Reference positions X, m (inside `body`), or sensors.
    body : Body
        Locates the points (interpolation rows).
    quantity : str, optional
        Default: the sensors' one quantity, or "displacement" for points.

    Returns
    -------
    X : ndarray, shape (n_p, 3)
    C : sparse matrix, shape (3 n_p, n_dofs)
    quantity : str
        One of `FLOATING_QUANTITIES`.

    Raises
    ------
    ValueError
        Points of the wrong shape or not finite, a SensorSet of mixed quantities
        without `quantity`, an unknown `quantity`.
    """
    if isinstance(points, SensorSet):
        X, C = np.asarray(points.positions, dtype=np.float64), points.C
        if quantity is None:
            kinds = sorted(set(points.quantities))
            if len(kinds) != 1:
                raise InputError(f"the SensorSet mixes quantities {kinds}: give quantity=")
            quantity = kinds[0]
    else:
        from ..geometry.locate import interpolation_matrix
        X = np.asarray(points, dtype=np.float64)
        if X.ndim == 1:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != 3 or not np.all(np.isfinite(X)):
            raise InputError(f"points must be finite reference positions of shape (n_p, 3) "
                             f"in m, or a SensorSet; got shape {X.shape}")
        C = interpolation_matrix(body, X)
        quantity = "displacement" if quantity is None else quantity
    if quantity not in FLOATING_QUANTITIES:
        raise InputError(f"quantity must be one of {list(FLOATING_QUANTITIES)}, "
                         f"got {quantity!r}")
    return X, C, quantity


def _load_end(load):
    if load is None:
        return 0.0
    if isinstance(load, ForceHistories):
        return float(load.t[-1]) if load.t.size else 0.0
    if isinstance(load, Load):
        return float(load.history.piecewise_linear().t[-1])
    raise InputTypeError(f"load must be a Load, a ForceHistories or None, got {type(load).__name__}")


def _scalar_mass(M, n_dofs):
    """The nodal mass matrix M_s with ``M = M_s (x) I_3`` (consistent or lumped, isotropic)."""
    M = M.tocsr() if hasattr(M, "tocsr") else np.asarray(M)
    blocks = [[M[i::3, j::3] for j in range(3)] for i in range(3)]
    Ms = blocks[0][0]
    scale = abs(Ms).max() if hasattr(Ms, "nnz") else np.abs(Ms).max()
    for i in range(3):
        for j in range(3):
            d = blocks[i][j] - (Ms if i == j else 0 * Ms)
            err = abs(d).max() if hasattr(d, "nnz") else np.abs(d).max()
            if err > SYMMETRY_RTOL * scale:
                raise InputError("model.M must act on the three components alike "
                                 "(M = M_s (x) I_3, as the consistent and lumped mass "
                                 f"matrices do): block ({i}, {j}) differs by {err:.3g} of "
                                 f"{scale:.3g}")
    return Ms


def _check_model(basis, model):
    for name in ("M", "rigid_modes", "center_of_mass", "total_mass", "body"):
        if not hasattr(model, name):
            raise InputTypeError(f"model must be an FEModel (with {name}), got {type(model).__name__}")
    n_rigid = np.asarray(basis.phi0).shape[1]
    constrained = getattr(model, "constraint", None) is not None
    if n_rigid != 6 or constrained:
        raise InputError(f"floating_response needs a free body with all six rigid motions: "
                         f"basis.phi0 has n_rigid = {n_rigid} "
                         f"({', '.join(getattr(basis, 'rigid_labels', ()) or ())})"
                         f"{' and model has a constraint' if constrained else ''}; "
                         "build the model without constraints")
    if basis.phi.shape[0] != model.n_dofs:
        raise InputError(f"basis has {basis.phi.shape[0]} DOFs, model {model.n_dofs}")


@dataclass(frozen=True, eq=False)
class FloatingResponse:
    """The force-free motion of a free body after its last load (see the module docstring).

    Build with `floating_response`. Times are absolute (those of the load); every
    evaluation needs ``t >= t_start``.

    Attributes
    ----------
    rotation : TorqueFreeRotation
        R(t), Omega(t) of the rigid part, at ``t - t_start`` (its own clock starts at 0).
    t_start : float
        Start of the force-free motion, s.
    com_start : ndarray, shape (3,)
        Centre of mass at t_start, m.
    com_velocity : ndarray, shape (3,)
        Centre-of-mass velocity c', m/s (constant).
    theta_start : ndarray, shape (3,)
        Linearised rotation vector at t_start from H0, rad; ``R(t_start) = exp([theta]x)``.
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the reference centre of mass, kg m^2 (``T6^T M T6``).
    total_mass : float
        kg.
    reference_com : ndarray, shape (3,)
        Centre of mass X_c of the reference configuration, m.
    omega : ndarray, shape (n,)
        Elastic circular frequencies, rad/s.
    q_start, qd_start : ndarray, shape (n,)
        Elastic modal state (body frame) at t_start.
    coupling : dict
        ``omega_ratio`` (max |Omega| / omega_1), ``omega_ratio_squared``,
        ``vibration_angular_momentum`` (max |integral rho u_e x u_e'| / |L| over
        the sampled record), ``theta_start`` (|theta| at t_start, rad),
        ``t_span`` (the sampled interval after t_start, s), ``n_samples``.
    """

    rotation: TorqueFreeRotation
    t_start: float
    com_start: np.ndarray
    com_velocity: np.ndarray
    theta_start: np.ndarray
    inertia: np.ndarray
    total_mass: float
    reference_com: np.ndarray
    omega: np.ndarray
    q_start: np.ndarray
    qd_start: np.ndarray
    coupling: dict = field(default_factory=dict)
    _basis: object = field(default=None, repr=False)
    _model: object = field(default=None, repr=False)
    _G: np.ndarray = field(default=None, repr=False)      # (3, n, n) vibration angular momentum
    _A: np.ndarray = field(default=None, repr=False)      # (3, n) integral rho phi_i
    _s: np.ndarray = field(default=None, repr=False)      # (3,) integral rho (X - X_c)

    # -- evaluation helpers -------------------------------------------------------
    def _times(self, t):
        t = check_times(t)
        if t.size and t.min() < self.t_start:
            raise InputError(f"t must be >= t_start = {self.t_start!r} s (the floating frame "
                             f"holds after the last load), got min t = {float(t.min())!r} s")
        return t

    def _elastic_exact(self, t, derivatives):
        # the closed form of modalsuper.response.modal (phases reduced in double-double)
        zeros = np.zeros(6)
        r = modal_response(self._basis, None, t - self.t_start,
                           q_init=np.concatenate([zeros, self.q_start]),
                           qd_init=np.concatenate([zeros, self.qd_start]),
                           derivatives=tuple(sorted(set(derivatives) | {0})))
        return [np.asarray((r.q, r.qd, r.qdd)[d])[6:] for d in derivatives]

    @property
    def model(self):
        """The FEModel the response was built from."""
        return self._model

    @property
    def basis(self):
        """The ModalBasis the response was built from."""
        return self._basis

    def orientation(self, t):
        """R(t) (n_t, 3, 3) and the inertial angular velocity Omega(t) (n_t, 3), rad/s, at ``t >= t_start``."""
        return self.rotation.at(self._times(t) - self.t_start)

    def com(self, t):
        """Centre of mass c(t) at times ``t >= t_start``, shape (n_t, 3), m."""
        t = self._times(t)
        return self.com_start + np.outer(t - self.t_start, self.com_velocity)

    def at(self, points, t, quantity=None):
        """Inertial displacement, velocity or acceleration of material points.

        Parameters
        ----------
        points : array_like, shape (n_p, 3) or (3,), or SensorSet
            Reference positions X, m (inside the body), or sensors.
        t : array_like, shape (n_t,)
            Times, s, all ``>= t_start``.
        quantity : {"displacement", "velocity", "acceleration"}, optional
            Displacement ``x - X`` (m), velocity (m/s), acceleration (m/s^2) in
            the inertial frame. Default: the sensors' quantity, or "displacement".

        Returns
        -------
        ndarray, shape (n_p, 3, n_t), or Signals (for a SensorSet)
            Time on the last axis.

        Raises
        ------
        ValueError
            `t` before t_start, an unknown `quantity`, points of the wrong shape.
        modalsuper.geometry.locate.OutsideBodyError
            A point outside the body.
        """
        X, C, quantity = observation_points(points, self._model.body, quantity)
        t = self._times(t)
        order = FLOATING_QUANTITIES.index(quantity)
        values = self._kinematics(X, C, t, order)
        if isinstance(points, SensorSet):
            return Signals(t=t, values=values, names=points.names, positions=points.positions,
                           quantity=quantity)
        return values

    def _kinematics(self, X, C, t, order):
        n_p = X.shape[0]
        Ce = np.asarray(C @ self._basis.phi).reshape(n_p, 3, -1)  # elastic rows at the points
        coords = self._elastic_exact(t, tuple(range(order + 1)))
        r = X - self.reference_com
        y = r[None] + np.einsum("pcn,nt->tpc", Ce, coords[0])  # body-frame position from X_c
        R, Om = self.rotation.at(t - self.t_start)
        Ry = np.einsum("tij,tpj->tpi", R, y)
        if order == 0:
            out = (self.com(t) - self.reference_com)[:, None, :] + (Ry - r[None])
        else:
            Ryd = np.einsum("tij,tpj->tpi", R, np.einsum("pcn,nt->tpc", Ce, coords[1]))
            W = Om[:, None, :]
            if order == 1:
                out = self.com_velocity + np.cross(W, Ry) + Ryd
            else:
                alpha = self._angular_acceleration(R, Om)[:, None, :]
                Rydd = np.einsum("tij,tpj->tpi", R, np.einsum("pcn,nt->tpc", Ce, coords[2]))
                out = (np.cross(alpha, Ry) + np.cross(W, np.cross(W, Ry)) + 2.0 * np.cross(W, Ryd)
                       + Rydd)
        return np.ascontiguousarray(np.transpose(out, (1, 2, 0)))

    def _angular_acceleration(self, R, Om):
        """Omega' = -J(t)^-1 (Omega x L) (L = J(t) Omega fixed), rad/s^2, (n_t, 3)."""
        L = self.rotation.angular_momentum
        Jinv = np.linalg.inv(self.inertia)
        rhs = np.cross(Om, L)
        return -np.einsum("tij,jk,tlk,tl->ti", R, Jinv, R, rhs)

    # -- conservation -------------------------------------------------------------
    def momentum(self, t):
        """Linear momentum of the whole field ``integral rho v``, shape (n_t, 3), N s.

        Evaluated exactly from the modal coordinates:
        ``m c' + Omega x R (s + A q) + R A q'`` with ``s = integral rho (X - X_c)``
        and ``A = integral rho phi`` (both zero up to rounding), so it is m c'.
        """
        t = self._times(t)
        R, Om = self.rotation.at(t - self.t_start)
        q, qd = self._elastic_exact(t, (0, 1))
        first = self._s[None] + (self._A @ q).T
        return (self.total_mass * self.com_velocity
                + np.cross(Om, np.einsum("tij,tj->ti", R, first))
                + np.einsum("tij,tj->ti", R, (self._A @ qd).T))

    def angular_momentum(self, t):
        """Angular momentum of the rigid part about the centre of mass, (n_t, 3), N m s.

        ``R J R^T Omega``, evaluated from R(t), Omega(t): constant, equal to
        ``rotation.angular_momentum``. The vibration's own angular momentum is
        ``vibration_angular_momentum(t)`` (neglected by the decoupled model).
        """
        t = self._times(t)
        R, Om = self.rotation.at(t - self.t_start)
        return np.einsum("tij,jk,tlk,tl->ti", R, self.inertia, R, Om)

    def vibration_angular_momentum(self, t):
        """``integral rho u_e x u_e'`` in the inertial frame, (n_t, 3), N m s.

        Exact from the modal coordinates: ``R (q^T G_k q')_k``.
        """
        t = self._times(t)
        R, _ = self.rotation.at(t - self.t_start)
        return self._vibration_h(R, *self._elastic_exact(t, (0, 1)))

    def _vibration_h(self, R, q, qd):
        """`vibration_angular_momentum` from R (n_t, 3, 3) and the elastic q, q' (n, n_t)."""
        # (G_k q') first, then the sum with q: O(3 n^2 n_t), where the three-operand einsum
        # without a contraction order looped over all four indices at once
        h = np.einsum("it,kit->tk", q, np.tensordot(self._G, qd, axes=(2, 0)))
        return np.einsum("tij,tj->ti", R, h)

    def _elastic_estimate(self, t):
        """q, q' (n, n_t) for the coupling estimates: the free vibration in plain double.

        ``q0 cos(w tau) + q0' sin(w tau) / w``: the phase w tau is rounded to
        double (an error of about 1e-16 of the phase, 1e-11 rad at the demo's
        largest phases), where `_elastic_exact` reduces it in double-double;
        for a maximum over thousands of samples that is plenty, and it took a
        fifth of the demo's tumbling stage (20 000 samples a flight).
        """
        w = self.omega[:, None]
        wt = w * (t - self.t_start)[None, :]
        c, s = np.cos(wt), np.sin(wt)
        q0, qd0 = self.q_start[:, None], self.qd_start[:, None]
        q = q0 * c + np.divide(qd0 * s, w, out=qd0 * (t - self.t_start)[None, :],
                               where=w > 0)
        return q, qd0 * c - q0 * w * s

    def energy(self, t):
        """Total energy, rigid kinetic ``m |c'|^2 / 2 + Omega . J(t) Omega / 2`` plus
        elastic ``sum (q'^2 + omega^2 q^2) / 2``, shape (n_t,), J."""
        t = self._times(t)
        R, Om = self.rotation.at(t - self.t_start)
        q, qd = self._elastic_exact(t, (0, 1))
        rot = 0.5 * np.einsum("ti,tij,jk,tlk,tl->t", Om, R, self.inertia, R, Om)
        el = 0.5 * (np.sum(qd**2, axis=0) + np.sum((self.omega[:, None] * q) ** 2, axis=0))
        return 0.5 * self.total_mass * float(self.com_velocity @ self.com_velocity) + rot + el

    # -- coupling estimates -------------------------------------------------------
    def coupling_over(self, t):
        """The coupling estimates (see `coupling`) over the times `t` (>= t_start).

        Returns
        -------
        dict
            ``omega_ratio``, ``omega_ratio_squared``, ``vibration_angular_momentum``,
            ``theta_start``, ``t_span``, ``n_samples``.
        """
        t = self._times(t)
        R, Om = self.rotation.at(t - self.t_start)
        w1 = float(self.omega[self.omega > 0].min()) if np.any(self.omega > 0) else np.inf
        ratio = float(np.linalg.norm(Om, axis=1).max() / w1) if t.size else 0.0
        L = float(np.linalg.norm(self.rotation.angular_momentum))
        h = float(np.linalg.norm(self._vibration_h(R, *self._elastic_estimate(t)),
                                 axis=1).max()) if t.size else 0.0
        vib = h / L if L > 0 else (0.0 if h == 0 else np.inf)
        return dict(omega_ratio=ratio, omega_ratio_squared=ratio**2,
                    vibration_angular_momentum=vib,
                    theta_start=float(np.linalg.norm(self.theta_start)),
                    t_span=float(np.ptp(t)) if t.size else 0.0, n_samples=int(t.size))

    @property
    def note(self):
        """One line: the floating-frame model and its coupling estimates (DESIGN rule 7)."""
        c = self.coupling
        line = (f"floating frame (decoupled) from t = {self.t_start:.6g} s: "
                f"Omega/omega_1 = {c['omega_ratio']:.3g}, (Omega/omega_1)^2 = "
                f"{c['omega_ratio_squared']:.3g}, vibration angular momentum "
                f"{100 * c['vibration_angular_momentum']:.3g} % of |L|, rotation at the start "
                f"{c['theta_start']:.3g} rad")
        if "angular_velocity_error" in c:
            line += f", estimated angular-velocity error {c['angular_velocity_error']:.3g}"
        if c["theta_start"] > ROTATION_LIMIT:
            line += f" (> {ROTATION_LIMIT} rad: the linear theory during the load is doubtful)"
        return line


def _default_coupling_times(fr):
    w = fr.omega[fr.omega > 0]
    if w.size == 0:
        span = fr.rotation.period if np.isfinite(fr.rotation.period) else 1.0
        return fr.t_start + np.linspace(0.0, span, _ROTATION_SAMPLES)
    span = _COUPLING_PERIODS * 2 * np.pi / w.min()
    n = int(min(_COUPLING_MAX_SAMPLES,
                max(_ROTATION_SAMPLES, np.ceil(span * w.max() * _COUPLING_PER_PERIOD / (2 * np.pi)))))
    t = fr.t_start + np.linspace(0.0, span, n)
    period = fr.rotation.period
    # one whole period of |Omega(t)| too, unless it is far longer than the record's scale (a
    # body that barely turns, or a rounding-size rotation, has a period of 1e16 s: sampling
    # it put the coupling estimate at 1e17 periods of the fastest mode)
    if np.isfinite(period) and 0 < period <= _ROTATION_PERIOD_CAP * span:
        t = np.concatenate([t, fr.t_start + np.linspace(0.0, period, _ROTATION_SAMPLES)])
    return t


#: basis -> (model, invariants): the inertia invariants of a (basis, model) pair, computed
#: once (a tumbling body builds a floating response after every contact)
_INVARIANTS = weakref.WeakKeyDictionary()


def _invariants(basis, model):
    """(P, J, G, A, s) of `floating_response`: model and basis invariants."""
    hit = _INVARIANTS.get(basis)
    if hit is not None and hit[0]() is model:
        return hit[1]
    T6 = model.rigid_modes()
    M = model.M
    MT6 = M @ T6
    I6 = T6.T @ MT6
    P = np.linalg.lstsq(I6, MT6.T @ basis.phi0, rcond=None)[0]  # phi0 q = T6 (P q)
    J = 0.5 * (I6[3:, 3:] + I6[3:, 3:].T)
    phi = np.asarray(basis.phi, dtype=np.float64)
    Ms = _scalar_mass(M, model.n_dofs)
    MP = [np.asarray(Ms @ phi[c::3]) for c in range(3)]
    G = np.stack([phi[1::3].T @ MP[2] - phi[2::3].T @ MP[1],
                  phi[2::3].T @ MP[0] - phi[0::3].T @ MP[2],
                  phi[0::3].T @ MP[1] - phi[1::3].T @ MP[0]])
    A = np.asarray(MT6[:, :3].T @ phi)
    Xc = np.asarray(model.center_of_mass, dtype=np.float64)
    s = np.asarray(MT6[:, :3].T @ (model.body.points - Xc).ravel())
    out = (P, J, G, A, s)
    for a in out:
        a.setflags(write=False)
    try:
        _INVARIANTS[basis] = (weakref.ref(model), out)
    except TypeError:  # a basis that cannot be weakly referenced: no memo
        pass
    return out


def floating_response(basis, model, load=None, *, t_start=None, q_init=None, qd_init=None,
                      v0=None, t_coupling=None, frame="floating-decoupled", omega_rtol=None,
                      rtol=1e-10) -> FloatingResponse:
    """The floating-frame motion of a free body after the end of `load`.

    Parameters
    ----------
    basis : ModalBasis
        Of a free body: ``phi0`` holds all six rigid motions (n_rigid = 6).
    model : FEModel
        Supplies M (inertia, projections), the rigid fields and the geometry.
    load : Load or ForceHistories, optional
        The load (e.g. `solve_contact(...).load`); None: free motion from t = 0.
    t_start : float, optional
        Start of the force-free motion, s; default the load's last breakpoint (0
        without a load). Must not precede it.
    q_init, qd_init : array_like, shape (6 + n,), optional
        Modal initial conditions at t = 0 (as `modal_response`).
    v0 : array_like, shape (n_dofs,), optional
        Nodal initial velocity at t = 0, m/s (e.g. ``ContactResult.v0``).
    t_coupling : array_like, optional
        Times (>= t_start) over which the coupling estimates are sampled;
        default 20 periods of the lowest elastic mode at 8 points per period of
        the fastest, and one period of the body angular velocity.
    frame : {"floating-decoupled", "floating", "floating-coupled"}, optional
        The model: the closed form above (default); ``"floating"``: the closed
        form unless `coupled.decoupling_error` estimates its relative error in
        the angular velocity above `omega_rtol`, then the coupled model (with
        the reason in its note); ``"floating-coupled"``: the coupled FFRF model
        (`modalsuper.floating.coupled`) from the same initial state.
    omega_rtol : float, optional
        The switch's tolerance for ``frame="floating"``; default
        `tolerances.FLOATING_OMEGA_RTOL` (1e-3).
    rtol : float, optional
        DOP853 relative tolerance of the coupled model.

    Returns
    -------
    FloatingResponse
        A `coupled.CoupledResponse` (same API) when the coupled model is used.

    Raises
    ------
    ValueError
        The body is not free (n_rigid != 6 or a constrained model), `t_start`
        before the end of the load, M not isotropic per node.
    TypeError
        `model` or `load` of the wrong type.
    """
    _check_model(basis, model)
    if frame not in FLOATING_FRAMES:
        raise InputError(f"frame must be one of {list(FLOATING_FRAMES)}, got {frame!r}")
    limit = FLOATING_OMEGA_RTOL if omega_rtol is None else omega_rtol
    if not (isinstance(limit, (int, float, np.floating)) and np.isfinite(limit) and limit > 0):
        raise InputError(f"omega_rtol must be a positive relative tolerance (e.g. 1e-3), "
                         f"got {omega_rtol!r}")
    end = _load_end(load)
    if t_start is None:
        t_start = end
    t_start = float(t_start)
    if not np.isfinite(t_start) or t_start < end:
        raise InputError(f"t_start must be finite and >= the end of the load ({end!r} s): after "
                         f"it the body is force-free; got t_start = {t_start!r} s")
    from ..response.modal import modal_response
    res = modal_response(basis, load, [t_start], q_init=q_init, qd_init=qd_init, v0=v0,
                         model=model if v0 is not None else None, derivatives=(0, 1))
    q, qd = np.asarray(res.q)[:, 0], np.asarray(res.qd)[:, 0]
    P, J, G, A, s = _invariants(basis, model)
    disp, vel = P @ q[:6], P @ qd[:6]
    m = float(model.total_mass)
    Xc = np.asarray(model.center_of_mass, dtype=np.float64)
    theta = disp[3:]
    if np.linalg.norm(theta) > ROTATION_LIMIT:
        log.warning("the linearised rotation at t_start is %.3g rad > %g rad: the linear theory "
                    "during the load is doubtful", np.linalg.norm(theta), ROTATION_LIMIT)
    rotation = TorqueFreeRotation(J, vel[3:], R0=rotation_from_vector(theta))
    arrays = dict(com_start=Xc + disp[:3], com_velocity=vel[:3], theta_start=theta, inertia=J,
                  reference_com=Xc, omega=np.asarray(basis.omega, dtype=np.float64).copy(),
                  q_start=q[6:].copy(), qd_start=qd[6:].copy())
    for a in arrays.values():
        a.setflags(write=False)
    fr = FloatingResponse(rotation=rotation, t_start=t_start, total_mass=m, _basis=basis,
                          _model=model, _G=G, _A=A, _s=s, **arrays)
    tc = _default_coupling_times(fr) if t_coupling is None else t_coupling
    fr.coupling.update(fr.coupling_over(tc))
    if frame != "floating-decoupled":
        from .coupled import coupled_from_floating, decoupling_error, inertia_invariants
        inv = inertia_invariants(basis, model)
        err = decoupling_error(fr, tc, invariants=inv)["angular_velocity"]
        fr.coupling["angular_velocity_error"] = err
        if frame == "floating-coupled" or err > limit:
            reason = ("asked for" if frame == "floating-coupled" else
                      f"switched from the decoupled form: its estimated angular-velocity error "
                      f"{err:.3g} > omega_rtol = {limit:g}")
            fr = coupled_from_floating(fr, rtol=rtol, reason=reason, invariants=inv)
    log.info("%s", fr.note)
    return fr
