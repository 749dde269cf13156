"""The coupled floating frame: rigid rotation and elastic modes with every coupling term kept.

`coupled_response(basis, model, load)` is the reduced floating-frame-of-reference
model (FFRF, as Exudyn's ``ObjectFFRFreducedOrder``) of a free body after its
last load: each node goes to ``x = c(t) + R(t) (X - X_c + Phi q(t))`` with the
frame origin at the centre of mass (c uniform: the elastic modes are
M-orthogonal to the translations, so the first moments vanish to rounding),
R(t) a finite rotation and q the N elastic modal coordinates of the free-body
modes (M-orthonormal, M-orthogonal to H0: the mean-axis condition to first
order). The kinetic energy, exact for the FE mass matrix M = M_s (x) I_3, is

    T = m |c'|^2 / 2 + w . J(q) w / 2 + w . H(q) q' + q' . q' / 2,
    J(q) = tr S(q) I - S(q),   S(q) = sum_ab M_s,ab y_a y_b^T,   y = X - X_c + Phi q,
    H(q) = B + (q^T G_k)_k,

with w the angular velocity in body axes, ``B_k = Phi^T M (r x e_k)``-type
first-order coupling (zero to rounding for mean-axis modes) and the skew
``G_k`` of `modalsuper.floating.response` (the vibration's angular momentum
``q^T G_k q'``). The inertia invariants ``S0 = S(0)``, ``C1_i = S(r, phi_i)``,
``C2_ij = S(phi_i, phi_j)`` (`InertiaInvariants`) are formed once from M, the
nodes and the modes; V = q . diag(omega^2) q / 2 (linear elasticity in the
body frame: the standard FFRF, no geometric stiffness). The equations of motion
in momentum form (Euler-Poincare for the rotation, Hamilton for q) are

    l' = l x w,  p' = (C1 + C2 q) : (|w|^2 I - w w^T) + G(w) q' - omega^2 q,
    e' = e (x) (0, w) / 2,   [J H; H^T I] (w, q') = (l, p),

l the body-frame angular momentum, p the modal momenta, e the unit quaternion
of R: the centrifugal softening, the gyroscopic (Coriolis) coupling
``G(w) = sum_k w_k G_k``, the inertia depending on q and the vibration's angular
momentum are all kept. The 7 + 2N states are integrated by scipy's DOP853 with
dense output (``rtol`` default 1e-10, atol scaled per state by the energy),
never the FE system; evaluation at later times continues the integration.
The explicit steps follow the fastest kept mode, so the cost grows with
``omega_max`` times the span (a very stiff body is expensive; there the
decoupled closed form is exact enough anyway). Against Exudyn's
ObjectFFRFreducedOrder built from the same matrices and state the orientation
agrees to about 1e-11 rad (tests/test_floating_exudyn.py,
benchmarks/RESULTS_floating.md).

The initial state is the one `floating_response` takes at t_start (the same
centre-of-mass motion, R(t_start) = exp([theta]x), angular velocity and elastic
modal state), so the velocity field at t_start is the same in both models; the
total angular momentum ``L = R (J(q) w + H(q) q')`` then includes the
vibration's share, which the decoupled form leaves out. `CoupledResponse` has
the evaluation API of `FloatingResponse` (``at``, ``com``, ``momentum``,
``angular_momentum`` (total), ``energy``, ``orientation``, ``note``).

`decoupling_error(fr)` estimates from the decoupled closed form the relative
error of its angular velocity; `floating_response(..., frame="floating")`
switches to this model when it exceeds ``tolerances.FLOATING_OMEGA_RTOL``.

>>> import numpy as np
>>> from modalsuper.fem.model import FEModel, Material
>>> from modalsuper.geometry.structured import box_mesh
>>> from modalsuper.modal.basis import ModalBasis
>>> model = FEModel.from_body(box_mesh(1.0, 0.4, 0.3, n=(2, 1, 1), order=2),
...                           Material(E=1e6, nu=0.3, rho=1000.0))
>>> basis = ModalBasis.compute(model, n_modes=4)
>>> v0 = model.rigid_modes() @ [0.1, 0.0, 0.0, 0.3, 0.0, 2.0]
>>> cr = coupled_response(basis, model, v0=v0)
>>> L = cr.angular_momentum([0.0, 1.0, 2.0])
>>> bool(np.abs(L - L[0]).max() < 1e-8 * np.abs(L[0]).max())
True
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .. import tolerances as tol
from ..errors import InputError, InputTypeError
from ._ffrf_kernels import _accelerations_many, _rates, _velocities_many
from .response import FloatingResponse, floating_response

__all__ = ["InertiaInvariants", "inertia_invariants", "CoupledRigidMotion", "CoupledResponse",
           "coupled_response", "coupled_from_floating", "decoupling_error", "spin_ratio"]

_LEVI = np.zeros((3, 3, 3))
_LEVI[0, 1, 2] = _LEVI[1, 2, 0] = _LEVI[2, 0, 1] = 1.0
_LEVI[0, 2, 1] = _LEVI[2, 1, 0] = _LEVI[1, 0, 2] = -1.0


@dataclass(frozen=True, eq=False)
class InertiaInvariants:
    """The inertia invariants of the reduced floating frame (see the module docstring).

    Attributes
    ----------
    S0 : ndarray, shape (3, 3)
        ``sum M_s,ab r_a r_b^T`` (r = X - X_c), kg m^2; ``J0 = tr S0 I - S0``.
    C1 : ndarray, shape (N, 3, 3)
        ``S(r, phi_i) = sum M_s,ab r_a phi_b,i^T``, sqrt(kg) m.
    C2 : ndarray, shape (N, N, 3, 3)
        ``S(phi_i, phi_j)``, dimensionless (``tr C2_ij = delta_ij``).
    B : ndarray, shape (3, N)
        ``B_k,i = eps_kcd C1_i,cd``: first-order rotation-mode coupling (zero for mean-axis modes).
    G : ndarray, shape (3, N, N)
        ``G_k,ij = eps_kcd C2_ij,cd`` (skew in i, j), the G_k of `floating_response`.
    first_moment : ndarray, shape (3,)
        ``sum M_s r`` (kg m), zero at the centre of mass.
    modal_first_moment : ndarray, shape (3, N)
        ``integral rho phi_i`` (sqrt(kg)), zero for modes M-orthogonal to the translations.
    omega : ndarray, shape (N,)
        Elastic circular frequencies, rad/s.
    """

    S0: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    B: np.ndarray
    G: np.ndarray
    first_moment: np.ndarray
    modal_first_moment: np.ndarray
    omega: np.ndarray

    @property
    def J0(self):
        """Inertia tensor about the centre of mass of the reference configuration, kg m^2."""
        return np.trace(self.S0) * np.eye(3) - self.S0

    def inertia(self, q):
        """The inertia tensor J(q) of the deformed body about the frame origin, kg m^2 (3, 3)."""
        q = np.asarray(q, dtype=np.float64)
        S = self.S0 + np.einsum("i,icd->cd", q, self.C1 + self.C1.transpose(0, 2, 1)) \
            + np.einsum("i,ijcd,j->cd", q, self.C2, q)
        S = 0.5 * (S + S.T)
        return np.trace(S) * np.eye(3) - S

    def coupling_matrix(self, q):
        """H(q) = B + (q^T G_k)_k, shape (3, N): the body-frame angular momentum of q' is H q'."""
        return self.B + np.einsum("i,kij->kj", np.asarray(q, dtype=np.float64), self.G)


#: basis -> (weakref to model, invariants): formed once per (basis, model) pair (a tumbling
#: body builds a coupled flight after every contact; the horse's take a second each)
_MEMO = weakref.WeakKeyDictionary()


def inertia_invariants(basis, model) -> InertiaInvariants:
    """The inertia invariants of a free body's reduced floating frame, from M, the nodes and the modes.

    Parameters
    ----------
    basis : ModalBasis
        Its elastic modes ``phi`` (n_dofs, N), M-orthonormal.
    model : FEModel
        ``M = M_s (x) I_3`` (interleaved x, y, z per node), ``body.points`` and
        ``center_of_mass``.

    Returns
    -------
    InertiaInvariants

    Examples
    --------
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.modal.basis import ModalBasis
    >>> model = FEModel.from_body(box_mesh(1.0, 0.4, 0.3, n=(2, 1, 1), order=2),
    ...                           Material(E=1e6, nu=0.3, rho=1000.0))
    >>> inv = inertia_invariants(ModalBasis.compute(model, n_modes=3), model)
    >>> J = 120.0 / 12 * np.diag([0.4**2 + 0.3**2, 1.0 + 0.3**2, 1.0 + 0.4**2])  # the box's
    >>> bool(np.abs(inv.J0 - J).max() < 1e-12 * J.max())
    True
    """
    for name in ("M", "body", "center_of_mass"):
        if not hasattr(model, name):
            raise InputTypeError(f"model must be an FEModel (with {name}), got {type(model).__name__}")
    try:
        hit = _MEMO.get(basis)
    except TypeError:  # a basis that cannot be weakly referenced: no memo
        hit = None
    if hit is not None and hit[0]() is model:
        return hit[1]
    phi = np.asarray(basis.phi, dtype=np.float64)
    M = model.M.tocsr() if hasattr(model.M, "tocsr") else np.asarray(model.M)
    if phi.shape[0] != M.shape[0]:
        raise InputError(f"basis has {phi.shape[0]} DOFs, model {M.shape[0]}")
    Ms = M[0::3, 0::3]  # isotropic per node (floating_response checks M = M_s (x) I_3)
    r = np.asarray(model.body.points, dtype=np.float64) - np.asarray(model.center_of_mass)
    Phi = [phi[c::3] for c in range(3)]                        # (n_nodes, N) per component
    MPhi = [np.asarray(Ms @ P) for P in Phi]
    Mr = np.asarray(Ms @ r)                                     # (n_nodes, 3)
    S0 = r.T @ Mr
    C1 = np.stack([np.stack([r[:, c] @ MPhi[d] for d in range(3)], axis=-1) for c in range(3)],
                  axis=-2)                                      # (N, 3, 3): [i, c, d]
    C2 = np.empty((phi.shape[1], phi.shape[1], 3, 3))
    for c in range(3):
        for d in range(3):
            C2[:, :, c, d] = Phi[c].T @ MPhi[d]
    B = np.einsum("kcd,icd->ki", _LEVI, C1)
    G = np.einsum("kcd,ijcd->kij", _LEVI, C2)
    ones = np.ones(r.shape[0])
    arrays = dict(S0=0.5 * (S0 + S0.T), C1=np.ascontiguousarray(C1), C2=np.ascontiguousarray(C2),
                  B=np.ascontiguousarray(B), G=np.ascontiguousarray(G),
                  first_moment=ones @ Mr, modal_first_moment=np.stack([ones @ m for m in MPhi]),
                  omega=np.asarray(basis.omega, dtype=np.float64).copy())
    for a in arrays.values():
        a.setflags(write=False)
    inv = InertiaInvariants(**arrays)
    try:
        _MEMO[basis] = (weakref.ref(model), inv)
    except TypeError:
        pass
    return inv


def _quaternion(R):
    """Unit quaternion (scalar first) of the rotation matrix R."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _rotation_matrices(e):
    """R of the quaternions e (n_t, 4), normalised first: (n_t, 3, 3)."""
    e = e / np.linalg.norm(e, axis=1, keepdims=True)
    w, x, y, z = e.T
    R = np.empty((e.shape[0], 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return R


class CoupledRigidMotion:
    """The rigid part R(t), Omega(t) of the coupled model, on its own clock (0 at t_start).

    Holds the DOP853 dense output of the 7 + 2N states and continues the
    integration when asked for later times. Build through `coupled_response`.

    Attributes
    ----------
    angular_momentum : ndarray, shape (3,)
        Total angular momentum about the centre of mass (rigid and vibration) in
        the inertial frame at the start, N m s: constant to the integrator's tolerance.
    energy : float
        Kinetic (rotation and vibration) plus elastic energy at the start, J.
    rtol : float
        The integrator's relative tolerance.
    n_steps : int
        DOP853 steps taken so far.
    period : float
        nan (the coupled motion has no closed-form period).
    """

    period = float("nan")

    def __init__(self, invariants, y0, rtol, atol):
        self._inv = invariants
        self._args = (invariants.omega**2, invariants.S0, invariants.C1, invariants.C2,
                      invariants.B, invariants.G)
        self.rtol, self._atol = float(rtol), atol
        self._segments = []          # (tau_0, tau_1, OdeSolution)
        self._y0 = np.asarray(y0, dtype=np.float64)
        self._end, self._y_end = 0.0, self._y0.copy()
        R = _rotation_matrices(self._y0[None, :4])[0]
        self.angular_momentum = R @ self._y0[4:7]
        self.energy = float(self.energies(self._y0[None])[0])
        self.n_steps = 0

    def _fun(self, tau, y):
        return _rates(y, *self._args)

    def _extend(self, tau_max):
        from scipy.integrate import solve_ivp
        if tau_max <= self._end:
            return
        sol = solve_ivp(self._fun, (self._end, tau_max), self._y_end, method="DOP853",
                        dense_output=True, rtol=self.rtol, atol=self._atol)
        if not sol.success:
            raise InputError(f"the coupled floating-frame integration failed at "
                             f"t - t_start = {sol.t[-1]!r} s: {sol.message}")
        self._segments.append((self._end, float(sol.t[-1]), sol.sol))
        self._end, self._y_end = float(sol.t[-1]), sol.y[:, -1].copy()
        self.n_steps += sol.t.size - 1

    def states(self, tau):
        """The 7 + 2N states at the times ``tau = t - t_start >= 0``, shape (n_t, 7 + 2N)."""
        tau = np.asarray(tau, dtype=np.float64).ravel()
        if tau.size == 0:
            return np.empty((0, self._y0.size))
        if tau.min() < 0:
            raise InputError(f"t must be >= t_start: got t - t_start = {float(tau.min())!r} s")
        self._extend(float(tau.max()))
        Y = np.empty((tau.size, self._y0.size))
        done = tau == 0.0  # the initial state itself (also before any integration)
        Y[done] = self._y0
        # each time to the first segment that ends at or after it
        ends = np.array([s[1] for s in self._segments])
        k = np.searchsorted(ends, tau, side="left")
        for j in np.unique(k[~done]):
            t0, t1, sol = self._segments[j]
            mask = ~done & (k == j)
            Y[mask] = sol(np.clip(tau[mask], t0, t1)).T if mask.sum() > 1 \
                else sol(float(np.clip(tau[mask][0], t0, t1)))[None]
        return Y

    def velocities(self, Y):
        """Body angular velocity (n_t, 3) and q' (n_t, N) of the states Y."""
        return _velocities_many(np.ascontiguousarray(Y), *self._args[1:])

    def accelerations(self, Y):
        """Body angular acceleration (n_t, 3) and q'' (n_t, N) of the states Y."""
        return _accelerations_many(np.ascontiguousarray(Y), *self._args)

    def energies(self, Y):
        """Kinetic (w . l + q' . p) / 2 plus elastic energy of the states Y, J, (n_t,)."""
        n = self._inv.omega.size
        w, qd = self.velocities(Y)
        q, p = Y[:, 7:7 + n], Y[:, 7 + n:]
        return 0.5 * (np.einsum("ti,ti->t", w, Y[:, 4:7]) + np.einsum("ti,ti->t", qd, p)
                      + np.einsum("ti,i->t", q**2, self._inv.omega**2))

    def at(self, tau):
        """R (n_t, 3, 3) and the inertial angular velocity (n_t, 3) at ``tau = t - t_start``."""
        Y = self.states(tau)
        R = _rotation_matrices(Y[:, :4])
        w, _ = self.velocities(Y)
        return R, np.einsum("tij,tj->ti", R, w)

    def kinematics(self, tau):
        """R, the inertial angular velocity and the elastic state at ``tau = t - t_start``.

        Parameters
        ----------
        tau : array_like, shape (n_t,)
            Times since t_start, s (>= 0).

        Returns
        -------
        R : ndarray, shape (n_t, 3, 3)
        Omega : ndarray, shape (n_t, 3)
            rad/s, inertial frame.
        q, qd : ndarray, each (n_t, N)
            Elastic modal coordinates (sqrt(kg) m) and their rates, body frame.
        """
        Y = self.states(tau)
        R = _rotation_matrices(Y[:, :4])
        w, qd = self.velocities(Y)
        n = self._inv.omega.size
        return R, np.einsum("tij,tj->ti", R, w), Y[:, 7:7 + n].copy(), qd

    def envelope(self, tau_a, tau_b):
        """Largest rotation rates and modal amplitudes over ``[tau_a, tau_b]`` (integrated first).

        Sampled at every DOP853 step in the interval, the midpoints between
        them and the ends: the step follows the fastest kept mode, and the
        quantities below change on the slow scales of the rotation and of the
        coupling (`floating.recontact` multiplies them by a safety factor to
        bound its gaps).

        Parameters
        ----------
        tau_a, tau_b : float
            The interval, s since t_start (0 <= tau_a <= tau_b).

        Returns
        -------
        dict
            ``omega`` (max |Omega|, rad/s), ``alpha`` (max |Omega'|, rad/s^2),
            ``amplitude`` (N,) (max of ``sqrt(q_k^2 + (q'_k / omega_k)^2)``,
            sqrt(kg) m: bounds |q_k| and |q'_k| / omega_k), ``amplitude_rate`` (N,)
            (max of ``sqrt(q'_k^2 + (q''_k / omega_k)^2) / omega_k``: bounds
            |q''_k| / omega_k^2), ``n_samples``.
        """
        tau_a, tau_b = float(tau_a), float(tau_b)
        if not (0.0 <= tau_a <= tau_b and np.isfinite(tau_b)):
            raise InputError(f"the envelope's interval must satisfy 0 <= tau_a <= tau_b, got "
                             f"[{tau_a!r}, {tau_b!r}] s")
        self._extend(tau_b)
        ts = [np.array([tau_a, tau_b])]
        for t0, t1, sol in self._segments:
            if t1 >= tau_a and t0 <= tau_b:
                ts.append(sol.ts[(sol.ts >= tau_a) & (sol.ts <= tau_b)])
        ts = np.unique(np.concatenate(ts))
        ts = np.unique(np.concatenate([ts, 0.5 * (ts[1:] + ts[:-1])]))
        Y = self.states(ts)
        w, qd = self.velocities(Y)
        wd, qdd = self.accelerations(Y)
        om = self._inv.omega
        w_pos = np.where(om > 0, om, 1.0)
        q = Y[:, 7:7 + om.size]
        amp = np.sqrt(q**2 + (qd / w_pos) ** 2).max(axis=0)
        rate = (np.sqrt(qd**2 + (qdd / w_pos) ** 2) / w_pos).max(axis=0)
        return dict(omega=float(np.linalg.norm(w, axis=1).max()),
                    alpha=float(np.linalg.norm(wd, axis=1).max()),
                    amplitude=amp, amplitude_rate=rate, n_samples=int(ts.size))


@dataclass(frozen=True, eq=False)
class CoupledResponse(FloatingResponse):
    """The coupled floating-frame motion of a free body after its last load (module docstring).

    The same evaluation API as `FloatingResponse` (``at``, ``com``, ``momentum``,
    ``energy``, ``orientation``, ``vibration_angular_momentum``); ``rotation``
    is the `CoupledRigidMotion` (R, Omega from the integration) and
    ``angular_momentum`` the total one, rigid and vibration. ``q_start``,
    ``qd_start`` and ``coupling`` are those of the decoupled model it starts
    from (``decoupled``), whose estimates are kept for the note.

    Attributes
    ----------
    decoupled : FloatingResponse
        The closed-form model from the same initial state.
    invariants : InertiaInvariants
    reason : str
        Why this model is used ("asked for", or the switch's estimate).
    """

    decoupled: FloatingResponse = None
    invariants: InertiaInvariants = None
    reason: str = "asked for"

    def _elastic_estimate(self, t):
        """The integrated q, q' (the decoupled free vibration does not hold here)."""
        return self._elastic_exact(t, (0, 1))

    def _elastic_exact(self, t, derivatives):
        Y = self.rotation.states(t - self.t_start)
        n = self.omega.size
        out = []
        for d in derivatives:
            if d == 0:
                out.append(Y[:, 7:7 + n].T.copy())
            elif d == 1:
                out.append(self.rotation.velocities(Y)[1].T.copy())
            else:
                out.append(self.rotation.accelerations(Y)[1].T.copy())
        return out

    def _angular_acceleration(self, R, Om):
        return self._alpha  # set by _kinematics for the times it evaluates

    def _kinematics(self, X, C, t, order):
        if order < 2:
            return super()._kinematics(X, C, t, order)
        # Omega' = R w' (Omega x R w = 0)
        Y = self.rotation.states(t - self.t_start)
        wd, _ = self.rotation.accelerations(Y)
        R = _rotation_matrices(Y[:, :4])
        alpha = np.einsum("tij,tj->ti", R, wd)
        object.__setattr__(self, "_alpha", alpha)
        try:
            return super()._kinematics(X, C, t, order)
        finally:
            object.__delattr__(self, "_alpha")

    def angular_momentum(self, t):
        """Total angular momentum about the centre of mass ``R (J(q) w + H(q) q')``, (n_t, 3), N m s.

        The rigid part and the vibration's share together: constant to the
        integrator's tolerance.
        """
        t = self._times(t)
        Y = self.rotation.states(t - self.t_start)
        return np.einsum("tij,tj->ti", _rotation_matrices(Y[:, :4]), Y[:, 4:7])

    def energy(self, t):
        """Total energy ``m |c'|^2 / 2 + T_rot+vib + V``, shape (n_t,), J."""
        t = self._times(t)
        Y = self.rotation.states(t - self.t_start)
        return 0.5 * self.total_mass * float(self.com_velocity @ self.com_velocity) \
            + self.rotation.energies(Y)

    @property
    def note(self):
        """One line: the coupled model, why, and the decoupled estimates it replaces."""
        c = self.coupling
        return (f"floating frame (coupled FFRF, {self.omega.size} modes, DOP853 rtol "
                f"{self.rotation.rtol:g}) from t = {self.t_start:.6g} s, {self.reason}; "
                f"decoupled estimates: Omega/omega_1 = {c['omega_ratio']:.3g}, vibration angular "
                f"momentum {100 * c['vibration_angular_momentum']:.3g} % of |L|, angular velocity "
                f"error {c.get('angular_velocity_error', float('nan')):.3g}")


def coupled_from_floating(fr, *, rtol=1e-10, reason="asked for",
                          invariants=None) -> CoupledResponse:
    """The coupled model from the initial state of a decoupled `FloatingResponse`.

    Parameters
    ----------
    fr : FloatingResponse
        The decoupled floating frame (its t_start, centre-of-mass motion,
        R(t_start), Omega(t_start), q and q' at t_start).
    rtol : float, optional
        DOP853 relative tolerance (1e-13 < rtol < 1e-3); atol is ``rtol`` times
        the scale of each state (1 for the quaternion, |l| for the angular
        momentum, sqrt(2 E) / omega_k and sqrt(2 E) for q_k and p_k, E the
        energy of the rotation and vibration).
    reason : str, optional
        Why the coupled model is used (goes into the note).
    invariants : InertiaInvariants, optional
        Those of ``fr``'s basis and model, if already formed (`inertia_invariants`).

    Returns
    -------
    CoupledResponse
    """
    if not isinstance(fr, FloatingResponse) or isinstance(fr, CoupledResponse):
        raise InputTypeError(f"fr must be a decoupled FloatingResponse, got {type(fr).__name__}")
    rtol = float(rtol)
    if not (tol.COUPLED_RTOL_MIN <= rtol <= tol.COUPLED_RTOL_MAX):
        raise InputError(f"rtol must lie in [{tol.COUPLED_RTOL_MIN:g}, {tol.COUPLED_RTOL_MAX:g}] "
                         f"(DOP853's useful range), got rtol = {rtol!r}")
    inv = inertia_invariants(fr._basis, fr._model) if invariants is None else invariants
    R0, Om0 = fr.rotation.at(0.0)
    w0 = R0.T @ Om0
    q0, qd0 = np.asarray(fr.q_start), np.asarray(fr.qd_start)
    H0 = inv.coupling_matrix(q0)
    l0 = inv.inertia(q0) @ w0 + H0 @ qd0
    p0 = qd0 + H0.T @ w0
    y0 = np.concatenate([_quaternion(R0), l0, q0, p0])
    n = q0.size
    w_pos = np.where(inv.omega > 0, inv.omega, np.inf)
    E = 0.5 * (w0 @ l0 + qd0 @ p0 + np.sum((inv.omega * q0) ** 2))
    e_scale = np.sqrt(2 * E) if E > 0 else 1.0
    l_scale = np.linalg.norm(l0) if np.linalg.norm(l0) > 0 else e_scale
    scale = np.concatenate([np.ones(4), np.full(3, l_scale), e_scale / w_pos, np.full(n, e_scale)])
    scale[7:7 + n] = np.where(np.isfinite(w_pos), scale[7:7 + n], e_scale)
    motion = CoupledRigidMotion(inv, y0, rtol, rtol * scale)
    arrays = {k: getattr(fr, k) for k in ("t_start", "com_start", "com_velocity", "theta_start",
                                          "inertia", "total_mass", "reference_com", "omega",
                                          "q_start", "qd_start")}
    return CoupledResponse(rotation=motion, coupling=dict(fr.coupling), _basis=fr._basis,
                           _model=fr._model, _G=inv.G, _A=inv.modal_first_moment,
                           _s=inv.first_moment, decoupled=fr, invariants=inv, reason=reason,
                           **arrays)


def coupled_response(basis, model, load=None, *, t_start=None, q_init=None, qd_init=None,
                     v0=None, rtol=1e-10, t_coupling=None) -> CoupledResponse:
    """The coupled floating-frame motion of a free body after the end of `load`.

    ``floating_response(..., frame="floating-coupled")``: the decoupled model
    supplies the initial state and its estimates (kept in ``coupling``).

    Parameters
    ----------
    basis : ModalBasis
        Of a free body (all six rigid motions in H0).
    model : FEModel
        M (the inertia invariants), the nodes and the geometry.
    load : Load or ForceHistories, optional
        The load; None: free motion from t = 0.
    t_start : float, optional
        Start of the force-free motion, s (default the load's end).
    q_init, qd_init : array_like, shape (6 + n,), optional
        Modal initial conditions at t = 0.
    v0 : array_like, shape (n_dofs,), optional
        Nodal initial velocity at t = 0, m/s.
    rtol : float, optional
        DOP853 relative tolerance (see `coupled_from_floating`).
    t_coupling : array_like, optional
        Times over which the decoupled estimates are sampled (as `floating_response`).

    Returns
    -------
    CoupledResponse

    Raises
    ------
    ValueError
        As `floating_response`; `rtol` outside [1e-13, 1e-3].
    TypeError
        `model` or `load` of the wrong type.
    """
    return floating_response(basis, model, load, t_start=t_start, q_init=q_init, qd_init=qd_init,
                             v0=v0, t_coupling=t_coupling, frame="floating-coupled", rtol=rtol)


def decoupling_error(fr, t=None, *, invariants=None) -> dict:
    """First-order estimate of the decoupled model's relative error in the angular velocity.

    With the exact closed-form modal solution of `fr` and the same L, the
    coupled model's body angular velocity differs by ``delta w = -J0^-1 (h +
    delta J w)``: h the vibration's angular momentum (``H(q) q'``), delta J the
    inertia change of the vibration (``dJ/dq q``) and of the quasi-static
    centrifugal deflection ``q_s = (C1 : (|w|^2 I - w w^T)) / omega^2`` of the
    current spin. The gyroscopic term enters only through q (a correction of
    relative order Omega/omega_1 to these).

    Parameters
    ----------
    fr : FloatingResponse
        The decoupled model.
    t : array_like, optional
        Times (>= t_start); default the interval and sample count of ``fr.coupling``.
    invariants : InertiaInvariants, optional
        Those of ``fr``'s basis and model, if already formed.

    Returns
    -------
    dict
        ``angular_velocity`` (max |delta w| / |w|, the sum of the three parts),
        ``vibration`` (the share of h), ``inertia`` (of delta J from q),
        ``centrifugal`` (of delta J from q_s).
    """
    if not isinstance(fr, FloatingResponse) or isinstance(fr, CoupledResponse):
        raise InputTypeError(f"fr must be a decoupled FloatingResponse, got {type(fr).__name__}")
    if t is None:
        t = fr.t_start + np.linspace(0.0, fr.coupling.get("t_span", 0.0),
                                     max(int(fr.coupling.get("n_samples", 2)), 2))
    t = fr._times(t)
    inv = inertia_invariants(fr._basis, fr._model) if invariants is None else invariants
    R, Om = fr.rotation.at(t - fr.t_start)
    w = np.einsum("tji,tj->ti", R, Om)
    q, qd = fr._elastic_exact(t, (0, 1))
    q, qd = q.T, qd.T
    J0inv = np.linalg.inv(inv.J0)
    dS = inv.C1 + inv.C1.transpose(0, 2, 1)                           # dS/dq_i at q = 0
    dJ = np.einsum("icd->i", dS * np.eye(3))[:, None, None] * np.eye(3) - dS  # (N, 3, 3)
    h = np.einsum("ki,ti->tk", inv.B, qd) + np.einsum("ti,kij,tj->tk", q, inv.G, qd)
    Jq_w = np.einsum("ti,icd,td->tc", q, dJ, w)
    W = np.einsum("ti,ti->t", w, w)[:, None, None] * np.eye(3) - np.einsum("tc,td->tcd", w, w)
    omega2 = np.where(inv.omega > 0, inv.omega**2, np.inf)
    qs = np.einsum("icd,tcd->ti", inv.C1, W) / omega2
    Jc_w = np.einsum("ti,icd,td->tc", qs, dJ, w)
    speed = np.linalg.norm(w, axis=1)
    ok = speed > 0
    if not ok.any():
        return dict(angular_velocity=0.0, vibration=0.0, inertia=0.0, centrifugal=0.0)

    def share(v):
        return float(np.max(np.linalg.norm(v[ok] @ J0inv.T, axis=1) / speed[ok]))

    parts = dict(vibration=share(h), inertia=share(Jq_w), centrifugal=share(Jc_w))
    return dict(angular_velocity=sum(parts.values()), **parts)


def spin_ratio(fr) -> float:
    """How much a floating-frame motion rotates at its start: ``|Omega| r_max / v_max``.

    ``r_max`` is the largest distance of a node from the centre of mass and
    ``v_max`` the fastest node's speed at t_start (rigid and elastic motion).
    A body that does not rotate (an axial kick through the centre of mass, a
    wall hit square) has a ratio of rounding size; `decoupling_error` is then
    relative to a vanishing angular velocity and means nothing, and the
    decoupled form is the linear theory's rigid motion to rounding
    (`tolerances.FLOATING_SPIN_RTOL`).

    Parameters
    ----------
    fr : FloatingResponse
        Decoupled or coupled (the state at t_start is the same).

    Returns
    -------
    float
        Dimensionless, 0 for a body at rest.

    Examples
    --------
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.modal.basis import ModalBasis
    >>> from modalsuper.floating import floating_response
    >>> model = FEModel.from_body(box_mesh(1.0, 0.4, 0.3, n=(2, 1, 1), order=2),
    ...                           Material(E=1e6, nu=0.3, rho=1000.0))
    >>> basis = ModalBasis.compute(model, n_modes=3)
    >>> r = spin_ratio(floating_response(basis, model, v0=model.rigid_modes() @ [0.1, 0, 0, 0, 0, 0]))
    >>> bool(r < 1e-12)   # a translation: the spin is rounding
    True
    >>> fr = floating_response(basis, model, v0=model.rigid_modes() @ [0, 0, 0, 0, 0, 1.0])
    >>> # a pure spin about z: r_max over the largest distance from the axis, sqrt(0.3125 / 0.29)
    >>> bool(abs(spin_ratio(fr) - np.sqrt(0.3125 / 0.29)) < 1e-9)
    True
    """
    if not isinstance(fr, FloatingResponse):
        raise InputTypeError(f"fr must be a FloatingResponse, got {type(fr).__name__}")
    dec = fr.decoupled if isinstance(fr, CoupledResponse) else fr
    R0, Om0 = dec.rotation.at([0.0])
    X = np.asarray(dec.model.body.points, dtype=np.float64)
    phi = np.asarray(dec.basis.phi, dtype=np.float64)
    y = X - dec.reference_com + (phi @ dec.q_start).reshape(-1, 3)
    Ry = y @ R0[0].T
    v = dec.com_velocity + np.cross(Om0[0], Ry) + (phi @ dec.qd_start).reshape(-1, 3) @ R0[0].T
    v_max = float(np.linalg.norm(v, axis=1).max())
    r_max = float(np.linalg.norm(X - dec.reference_com, axis=1).max())
    return float(np.linalg.norm(Om0[0])) * r_max / v_max if v_max > 0 else 0.0
