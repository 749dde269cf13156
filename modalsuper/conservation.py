"""Energy, momentum and angular momentum of a response, and their balance with the load.

After the pulse the body is free again, so its energy, linear momentum and
angular momentum are constant (Part II, Theorems 3-5); across the pulse they
change by the work, the impulse and the moment of the impulse of the applied
force. This module computes each quantity by two independent routes:

1. **modal**, from the coordinates of a `ModalResponse` (cheap):
   ``E = 1/2 sum qd^2 + 1/2 sum omega^2 q^2`` (the basis is M-orthonormal) and
   ``[P; L] = Gamma qd`` with the modal momentum coefficients ``Gamma = R^T M
   [phi0, phi]`` (`momentum_coefficients`);
2. **nodal**, from fields reconstructed at a subset of times:
   ``E = 1/2 v^T M v + 1/2 u_e^T K u_e`` (``u_e``: u with its H0 part removed by
   M-projection before K is applied, so that rounding of K times a large rigid
   drift does not swamp the strain energy) and ``[P; L] = R^T M v``.

Here R (n_dofs, 6) are the unit rigid motions of `FEModel.rigid_modes`:
translations along x, y, z and infinitesimal rotations ``e_k x (x - c)`` about
the centre of mass c. With the consistent mass, ``R^T M v`` is exactly
``int rho u' dx`` (kg m/s) and ``int rho (x - c) x u' dx`` (kg m^2/s, the
linearised angular momentum of Theorem 5: reference positions, not the
displaced ones), because the rigid fields are in the finite-element space.

Layout of six-vectors: ``[x, y, z, rx, ry, rz]`` (`constraints.MOTIONS`):
linear momentum (kg m/s) or impulse (N s) first, then angular momentum
(kg m^2/s) or moment of the impulse (N m s) about the centre of mass.

Constrained bodies
------------------
A rigid insert (`RigidInsert`) holds some whole-body motions: only the rigid
motions it leaves free (`FEModel.rigid_modes_free`, coefficients C on the six
generators) are conserved, ``C^T (change - applied) = 0``. The rest of
``change - applied`` is the impulse of the constraint's reaction, reported by
`balance` as ``reaction`` instead of being counted as an error (for the
paper's x-only block: the y and z impulses and all three moments).
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from . import tolerances as tol
from .fem.constraints import MOTIONS
from .loads import Load
from .modal.basis import mode_positions
from .response.modal import modal_response

__all__ = [
    "kinetic_energy", "strain_energy", "total_energy", "linear_momentum", "angular_momentum",
    "momentum_coefficients", "modal_energy", "modal_momentum", "applied_impulse",
    "applied_moment", "applied_work", "Work", "Balance", "balance",
]

log = logging.getLogger(__name__)

#: Target of the Gauss-Legendre error estimate of `applied_work`, relative to
#: ``h max |integrand|`` on each sub-interval (well below rounding).
_WORK_QUAD_TARGET = 1e-17
#: Largest phase ``omega h`` of one sub-interval of the work quadrature, rad,
#: and the number of Gauss points used there (estimate ~1e-20 at 20 rad).
_WORK_MAX_PHASE = 20.0
_WORK_MAX_POINTS = 20
#: Largest number of modal values evaluated per chunk (memory bound, 16 MB).
_CHUNK_VALUES = 2**21


# -- nodal quantities ---------------------------------------------------------------------
def _field(model, x, name):
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[0] != model.n_dofs:
        raise ValueError(f"{name} must be a nodal field of shape ({model.n_dofs},) or "
                         f"({model.n_dofs}, k), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    return x


def _quadratic(A, x):
    """``x^T A x`` per column (float for a 1-D x)."""
    Ax = A @ x
    if x.ndim == 1:
        return float(x @ Ax)
    return np.einsum("ik,ik->k", x, Ax)


def kinetic_energy(model, v):
    """Kinetic energy ``1/2 v^T M v`` of nodal velocities.

    Parameters
    ----------
    model : FEModel
    v : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal velocity, m/s (one field per column).

    Returns
    -------
    float or ndarray, shape (k,)
        J.
    """
    v = _field(model, v, "v")
    return 0.5 * _quadratic(model.M, v)


def strain_energy(model, u, phi0=None):
    """Strain energy ``1/2 u_e^T K u_e`` of nodal displacements.

    ``u_e = u - phi0 phi0^T M u`` is u without its rigid part (K annihilates
    it exactly, but K times a large rigid drift would leave rounding of order
    ``eps |K| |u_rigid|^2`` that can exceed the strain energy itself).

    Parameters
    ----------
    model : FEModel
    u : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal displacement, m.
    phi0 : ndarray, shape (n_dofs, n_rigid), optional
        M-orthonormal rigid motions to remove (``ModalBasis.phi0``); default:
        the free rigid motions of the model (`modes.rigid_basis`).

    Returns
    -------
    float or ndarray, shape (k,)
        J.
    """
    u = _field(model, u, "u")
    if phi0 is None:
        from .modal.basis import rigid_basis
        phi0 = rigid_basis(model)[0]
    phi0 = np.asarray(phi0, dtype=np.float64)
    if phi0.ndim != 2 or phi0.shape[0] != model.n_dofs:
        raise ValueError(f"phi0 must have shape ({model.n_dofs}, n_rigid), got {phi0.shape}")
    ue = u - phi0 @ (phi0.T @ (model.M @ u))
    return 0.5 * _quadratic(model.K, ue)


def total_energy(model, u, v, phi0=None):
    """Kinetic plus strain energy of nodal fields, J (see `kinetic_energy`, `strain_energy`).

    Parameters
    ----------
    model : FEModel
    u, v : array_like, shape (n_dofs,) or (n_dofs, k)
        Displacement (m) and velocity (m/s).
    phi0 : ndarray, shape (n_dofs, n_rigid), optional
        As in `strain_energy`.

    Returns
    -------
    float or ndarray, shape (k,)
        J.
    """
    return kinetic_energy(model, v) + strain_energy(model, u, phi0)


def _rigid(model):
    """(R, M R): the six unit rigid motions about the centre of mass and M times them."""
    R = model.rigid_modes()
    return R, np.asarray(model.M @ R)


def _momenta(model, v):
    """``R^T M v``, (6,) or (6, k)."""
    return _rigid(model)[1].T @ v


def linear_momentum(model, v):
    """Linear momentum ``int rho u' dx = R_t^T M v`` of nodal velocities.

    Parameters
    ----------
    model : FEModel
    v : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal velocity, m/s.

    Returns
    -------
    ndarray, shape (3,) or (3, k)
        x, y, z components, kg m/s.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.conservation import linear_momentum
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> model = FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=2, order=2),
    ...                           Material(E=1e6, nu=0.3, rho=1000.0))
    >>> v = np.zeros(model.n_dofs); v[0::3] = 2.0
    >>> np.round(linear_momentum(model, v), 9).tolist()  # 250 kg at 2 m/s
    [500.0, 0.0, 0.0]
    """
    return _momenta(model, _field(model, v, "v"))[:3]


def angular_momentum(model, v):
    """Angular momentum about the centre of mass, linearised (Theorem 5).

    ``int rho (x - c) x u' dx = R_rot^T M v`` with x the reference positions
    and c `FEModel.center_of_mass`.

    Parameters
    ----------
    model : FEModel
    v : array_like, shape (n_dofs,) or (n_dofs, k)
        Nodal velocity, m/s.

    Returns
    -------
    ndarray, shape (3,) or (3, k)
        x, y, z components, kg m^2/s.
    """
    return _momenta(model, _field(model, v, "v"))[3:]


# -- modal quantities -------------------------------------------------------------------------
def _columns(basis, pos):
    """``[phi0, phi[:, pos]]`` as a function applying it to coefficient arrays."""
    r = basis.phi0.shape[1]
    full = pos.size == basis.omega.size and np.array_equal(pos, np.arange(pos.size))
    phi = basis.phi if full else basis.phi[:, pos]

    def apply(c):
        return basis.phi0 @ c[:r] + phi @ c[r:]
    return apply


def momentum_coefficients(model, basis, modes=None) -> np.ndarray:
    """Modal momentum coefficients ``Gamma = R^T M [phi0, phi]``.

    ``Gamma @ qd`` is the linear and angular momentum of modal velocities qd
    (rigid rows first, as in `ModalResponse`). For a free body the elastic
    columns vanish (to rounding): elastic modes are M-orthogonal to the rigid
    motions. Under a rigid insert they carry the momentum of the held
    directions.

    Parameters
    ----------
    model : FEModel
    basis : ModalBasis
    modes : sequence of int, optional
        Elastic mode numbers (from 1), in the order of the response rows;
        all by default.

    Returns
    -------
    ndarray, shape (6, n_rigid + n_modes)
        Rows x, y, z in kg^1/2, rows rx, ry, rz in kg^1/2 m.
    """
    MR = _rigid(model)[1]
    pos = mode_positions(basis, modes)
    return np.hstack([MR.T @ basis.phi0, MR.T @ basis.phi[:, pos]])


def modal_energy(response) -> Tuple[np.ndarray, np.ndarray]:
    """Kinetic and strain energy from modal coordinates.

    ``1/2 sum_i qd_i^2`` and ``1/2 sum_i omega_i^2 q_i^2`` over all rows (the
    rigid rows have omega = 0 and no strain energy).

    Parameters
    ----------
    response : ModalResponse
        With q and qd computed.

    Returns
    -------
    kinetic, strain : ndarray, shape (n_t,)
        J.
    """
    q, qd = _need(response)
    w2 = (response.omega_all**2)[:, None]
    return 0.5 * np.einsum("it,it->t", qd, qd), 0.5 * np.einsum("it,it->t", w2 * q, q)


def modal_momentum(model, response) -> np.ndarray:
    """Linear and angular momentum from modal velocities, ``Gamma qd``.

    Parameters
    ----------
    model : FEModel
    response : ModalResponse
        With qd computed.

    Returns
    -------
    ndarray, shape (6, n_t)
        Rows x, y, z (kg m/s) and rx, ry, rz about the centre of mass (kg m^2/s).
    """
    if response.qd is None:
        raise ValueError("the response needs qd: pass derivatives including 1 to modal_response")
    return response.modal_rows(_rigid(model)[1].T) @ response.qd


def _need(response):
    if response.q is None or response.qd is None:
        raise ValueError("the response needs q and qd: pass derivatives including 0 and 1 "
                         "to modal_response")
    return response.q, response.qd


# -- the applied force ------------------------------------------------------------------------
def _check_load(model, load):
    if not isinstance(load, Load):
        raise TypeError(f"load must be a Load, got {type(load).__name__}")
    if load.F.size != model.n_dofs:
        raise ValueError(f"load.F has {load.F.size} entries, the model {model.n_dofs} DOFs")


def applied_impulse(model, load) -> np.ndarray:
    """Impulse of the load, ``J = (sum_a F_a) int g dt``, N s.

    Parameters
    ----------
    model : FEModel
    load : Load

    Returns
    -------
    ndarray, shape (3,)
        x, y, z components, N s (``R_t^T F`` times ``load.history.impulse``).
    """
    _check_load(model, load)
    return (_rigid(model)[0][:, :3].T @ load.F) * float(load.history.impulse)


def applied_moment(model, load) -> np.ndarray:
    """Moment of the impulse about the centre of mass, ``sum_a (x_a - c) x F_a int g dt``.

    Parameters
    ----------
    model : FEModel
    load : Load

    Returns
    -------
    ndarray, shape (3,)
        x, y, z components, N m s (``R_rot^T F`` times ``load.history.impulse``).
    """
    _check_load(model, load)
    return (_rigid(model)[0][:, 3:].T @ load.F) * float(load.history.impulse)


@functools.lru_cache(maxsize=None)
def _leggauss(n):
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _gauss_points(phase):
    """Smallest Gauss-Legendre orders (>= 2) whose error estimate meets the target.

    For ``f = exp(i omega t)`` on an interval of phase ``omega h``, ``|error| /
    (h max|f|) <= phase^2n (n!)^4 / ((2n+1) ((2n)!)^3)``; order 2 integrates
    the cubic integrand of a rigid mode exactly.
    """
    phase = np.asarray(phase, dtype=np.float64)
    n_out = np.full(phase.shape, _WORK_MAX_POINTS, dtype=np.int64)
    todo = np.ones(phase.shape, dtype=bool)
    with np.errstate(divide="ignore"):
        log_phase = np.log(phase)
    for n in range(2, _WORK_MAX_POINTS + 1):
        log_est = (2 * n * log_phase + 4 * math.lgamma(n + 1) - math.log(2 * n + 1)
                   - 3 * math.lgamma(2 * n + 1))
        hit = todo & (log_est <= math.log(_WORK_QUAD_TARGET))
        n_out[hit] = n
        todo &= ~hit
    return n_out


def _work_rule(pl, omega_max, points=None):
    """Nodes (s), weights (s) and g values (N) of the work quadrature over the pulse.

    Every segment of the piecewise-linear history (g linear there, the modal
    velocities smooth) is split into sub-intervals of at most
    `_WORK_MAX_PHASE` rad at `omega_max`, each with its own Gauss order.
    """
    a, b, fa, fb = pl.t[:-1], pl.t[1:], pl.f[:-1], pl.f[1:]
    keep = b > a  # zero-length segments are jumps
    a, fa, fb, h = a[keep], fa[keep], fb[keep], (b - a)[keep]
    phase = omega_max * h
    n_sub = np.maximum(1, np.ceil(phase / _WORK_MAX_PHASE)).astype(np.int64)
    seg = np.repeat(np.arange(a.size), n_sub)
    k = np.arange(seg.size) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    lo = a[seg] + h[seg] * (k / n_sub[seg])
    hi = a[seg] + h[seg] * ((k + 1) / n_sub[seg])
    n_pts = (np.full(seg.size, int(points)) if points is not None
             else _gauss_points(phase[seg] / n_sub[seg]))
    nodes, weights, values = [np.zeros(0)], [np.zeros(0)], [np.zeros(0)]
    for n in np.unique(n_pts):
        x, w = _leggauss(int(n))
        sel = np.flatnonzero(n_pts == n)
        half = 0.5 * (hi[sel] - lo[sel])[:, None]
        s = lo[sel][:, None] + half * (x + 1.0)
        j = seg[sel][:, None]
        nodes.append(s.ravel())
        weights.append((half * w).ravel())
        values.append((fa[j] + (fb[j] - fa[j]) * ((s - a[j]) / h[j])).ravel())
    return np.concatenate(nodes), np.concatenate(weights), np.concatenate(values)


@dataclass(frozen=True)
class Work:
    """The work of the applied force over the pulse, by two routes.

    Attributes
    ----------
    modal : float
        ``sum_i p_i int g qd_i dt``, J.
    nodal : float
        ``int g F . v dt`` with v reconstructed at the loaded DOFs, J.
    per_mode : ndarray, shape (n_rigid + n_modes,)
        The modal terms ``p_i int g qd_i dt``, J (rigid rows first).
    n_points : int
        Number of quadrature times evaluated (over all bands).
    """

    modal: float
    nodal: float
    per_mode: np.ndarray
    n_points: int


def applied_work(basis, load, response, *, max_error=None, points=None) -> Work:
    """Work ``int F . v(t) g(t) dt`` of the load on the response, over the pulse.

    The modal velocities are re-evaluated from the closed form (the response's
    initial conditions and modes, the load's piecewise-linear history) at
    Gauss-Legendre points of every history segment: the integrand is smooth
    inside a segment, and the segments are split so that each sub-interval
    holds at most 20 rad of phase of the fastest mode integrated. The modes
    are integrated in octave bands of omega, each with the rule its fastest
    mode needs. The estimated quadrature error is ~1e-17 of the integrand's
    scale (rounding dominates).

    Parameters
    ----------
    basis : ModalBasis
        The basis of the response.
    load : Load
        The load of the response (same F and history).
    response : ModalResponse
        Supplies the initial conditions and the modes kept.
    max_error : float, optional
        Passed to ``load.history.piecewise_linear``; give the value given to
        `modal_response` (default `tolerances.PL_MAX_ERROR`).
    points : int, optional
        Gauss points per sub-interval instead of the automatic choice (for
        studies; a low order makes the work inexact).

    Returns
    -------
    Work
    """
    if not isinstance(load, Load):
        raise TypeError(f"load must be a Load, got {type(load).__name__}")
    if points is not None and (int(points) != points or points < 1):
        raise ValueError(f"points must be a positive integer, got {points!r}")
    pl = load.history.piecewise_linear(max_error=max_error)
    r = response.n_rigid
    numbers = np.asarray(response.mode_numbers)
    omega = np.asarray(response.omega_all[r:])
    F = load.F
    nz = np.flatnonzero(F)
    Phi_F = np.hstack([basis.phi0[nz], basis.phi[nz][:, mode_positions(basis, numbers)]])
    per_mode = np.zeros(r + numbers.size)
    nodal, n_points = 0.0, 0
    # octave bands of the elastic omega; the rigid rows are integrated with the first
    if omega.size:
        w_lo = max(float(omega.min()), 1e-300)
        band = np.floor(np.log2(np.maximum(omega, w_lo) / w_lo)).astype(np.int64)
        bands = [np.flatnonzero(band == k) for k in np.unique(band)]
    else:
        bands = [np.zeros(0, dtype=np.int64)]
    load_pl = Load(F, pl)
    for k, idx in enumerate(bands):
        w_b = float(omega[idx].max()) if idx.size else 0.0
        s, wq, g = _work_rule(pl, w_b, points)
        n_points += s.size
        rows = np.concatenate([np.arange(r), r + idx])
        q0 = response.q_init[rows]
        v0 = response.qd_init[rows]
        chunk = max(1, _CHUNK_VALUES // rows.size)
        for j0 in range(0, s.size, chunk):
            sl = slice(j0, j0 + chunk)
            qd = modal_response(basis, load_pl, s[sl], q_init=q0, qd_init=v0,
                                modes=numbers[idx], derivatives=(1,)).qd
            wg = wq[sl] * g[sl]
            if k > 0:  # rigid rows belong to the first band only
                qd = qd.copy()
                qd[:r] = 0.0
            per_mode[rows] += response.p[rows] * (qd @ wg)
            v_F = Phi_F[:, rows] @ qd  # velocity at the loaded DOFs, (n_nz, n_chunk)
            nodal += float(F[nz] @ (v_F @ wg))
    per_mode.setflags(write=False)
    return Work(modal=float(per_mode.sum()), nodal=nodal, per_mode=per_mode, n_points=n_points)


# -- the balance ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Balance:
    """Conservation after the pulse and the balance with the load, by two routes.

    Six-vectors are ``[x, y, z, rx, ry, rz]``: linear momentum (kg m/s) or
    impulse (N s), then angular momentum about the centre of mass (kg m^2/s)
    or moment of the impulse (N m s). Errors are dimensionless (see the
    scales below); each ``ok_*`` compares one with its tolerance in
    `modalsuper.tolerances`.

    Attributes
    ----------
    t_start, t_end : float
        Start and end of the pulse, s.
    t : ndarray, shape (n_c,)
        The checked times: ``t_end`` and then the response's times after it, s.
    energy : ndarray, shape (n_c,)
        Modal total energy at `t`, J.
    energy_before : float
        Energy at t = 0 (modal), J.
    work : Work
        Work of the load over the pulse (`applied_work`).
    momentum : ndarray, shape (6, n_c)
        Modal momenta at `t`.
    momentum_before : ndarray, shape (6,)
        Modal momenta at t = 0.
    applied : ndarray, shape (6,)
        Impulse and moment of the impulse of the load (`applied_impulse`,
        `applied_moment`).
    residual : ndarray, shape (6, n_c)
        ``momentum - momentum_before - applied``, its part in the free
        directions (the part that must vanish).
    reaction : ndarray, shape (6, n_c)
        The rest of ``momentum - momentum_before - applied``: the impulse of
        the constraint's reaction up to each time (N s, N m s). Zero for a
        free body; for the paper's x-only insert its x entry is 0 and the
        others are whatever the insert held.
    free, held : tuple of str
        Free motions of the constraint (all six for a free body) and the
        generators ``MOTIONS`` not in their span.
    t_nodal : ndarray, shape (n_n,)
        Times of the nodal route: 0, ``t_end`` and up to `n_nodal` of `t`.
    energy_nodal : ndarray, shape (n_n,)
        ``1/2 v^T M v + 1/2 u_e^T K u_e``, J.
    momentum_nodal : ndarray, shape (6, n_n)
        ``R^T M v``.
    energy_scale : float
        ``max(|energy_before|, max |energy|)``, J.
    momentum_scale : float
        ``max(|J|, |P_before|, max |P|)``, kg m/s.
    angular_scale : float
        ``max(|moment|, |L_before|, max |L|, ell momentum_scale)``, kg m^2/s,
        with ell the rms distance of the mass from the centre of mass, m.
    energy_drift : float
        ``max |E(t) - E(t_end)| / energy_scale`` over both routes.
    momentum_error : float
        ``max |linear part of residual| / momentum_scale`` over both routes.
    angular_momentum_error : float
        ``max |angular part of residual| / angular_scale`` over both routes.
    work_error : float
        ``|energy_before + work - E(t_end)| / energy_scale``, worst route.
    route_error : float
        Largest difference of the modal and nodal routes (energy, momenta and
        work at the common times, each divided by its scale).
    ok_energy, ok_momentum, ok_angular_momentum, ok_work, ok_routes : bool
        ``energy_drift <= BALANCE_ENERGY_RTOL``, ``momentum_error <=
        BALANCE_MOMENTUM_RTOL``, ``angular_momentum_error <=
        BALANCE_MOMENTUM_RTOL``, ``work_error <= BALANCE_WORK_RTOL``,
        ``route_error <= BALANCE_ROUTE_RTOL``.
    """

    t_start: float
    t_end: float
    t: np.ndarray
    energy: np.ndarray
    energy_before: float
    work: Work
    momentum: np.ndarray
    momentum_before: np.ndarray
    applied: np.ndarray
    residual: np.ndarray
    reaction: np.ndarray
    free: Tuple[str, ...]
    held: Tuple[str, ...]
    t_nodal: np.ndarray
    energy_nodal: np.ndarray
    momentum_nodal: np.ndarray
    energy_scale: float
    momentum_scale: float
    angular_scale: float
    energy_drift: float
    momentum_error: float
    angular_momentum_error: float
    work_error: float
    route_error: float
    ok_energy: bool
    ok_momentum: bool
    ok_angular_momentum: bool
    ok_work: bool
    ok_routes: bool

    @property
    def ok(self) -> bool:
        """All checks pass."""
        return (self.ok_energy and self.ok_momentum and self.ok_angular_momentum
                and self.ok_work and self.ok_routes)

    def summary(self) -> str:
        """One line per check: value, tolerance, pass or FAIL."""
        rows = [("energy drift", self.energy_drift, tol.BALANCE_ENERGY_RTOL, self.ok_energy),
                ("momentum - impulse", self.momentum_error, tol.BALANCE_MOMENTUM_RTOL,
                 self.ok_momentum),
                ("angular momentum - moment", self.angular_momentum_error,
                 tol.BALANCE_MOMENTUM_RTOL, self.ok_angular_momentum),
                ("work - energy change", self.work_error, tol.BALANCE_WORK_RTOL, self.ok_work),
                ("modal vs nodal", self.route_error, tol.BALANCE_ROUTE_RTOL, self.ok_routes)]
        out = [f"{name:27s} {val:.3e} (tol {lim:.0e}) {'ok' if good else 'FAIL'}"
               for name, val, lim, good in rows]
        if self.held:
            worst = np.abs(self.reaction).max(axis=1)
            out.append("reaction impulse (held " + ", ".join(self.held) + "): max |.| " + ", ".join(
                f"{m}={worst[MOTIONS.index(m)]:.4g}" for m in self.held))
        return "\n".join(out)


def _free_projector(model, scales):
    """Projector onto the free directions in scaled momentum space, and the labels."""
    if model.constraint is None:
        return np.eye(6), MOTIONS, ()
    C = model.constraint.rigid_coefficients(model.center_of_mass)  # (6, n_free)
    Q, _ = np.linalg.qr(scales[:, None] * C)
    P = Q @ Q.T
    held = tuple(m for k, m in enumerate(MOTIONS)
                 if np.linalg.norm(P[:, k] - np.eye(6)[:, k]) > 1e-12)
    return P, model.constraint.free, held


def _subset(n, k):
    """Up to k indices spread over range(n), first and last included."""
    if k >= n:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, k)).astype(np.int64))


def balance(model, basis, load, response, *, n_nodal=5, max_error=None,
            work_points=None) -> Balance:
    """Check conservation after the pulse and the balance with the applied load.

    For t after the pulse: the energy equals its value at the end of the pulse,
    and that value is the energy at t = 0 plus the work of the load; the
    momenta equal their values at t = 0 plus the impulse and its moment
    (only in the free directions for a constrained body; the rest is
    reported as the constraint's reaction). Every quantity is computed from
    the modal coordinates and, at a subset of times, from reconstructed nodal
    fields; the two routes must agree.

    The state at the end of the pulse is re-evaluated from the closed form
    (the response's initial conditions, the load's piecewise-linear history);
    the response's own times after the pulse are then checked against it.

    Parameters
    ----------
    model : FEModel
    basis : ModalBasis
        The basis of the response.
    load : Load
        The applied load (its F must be the one of the response).
    response : ModalResponse
        With q and qd, and at least one time at or after the end of the pulse.
    n_nodal : int, optional
        Number of the response's post-pulse times at which nodal fields are
        reconstructed (besides t = 0 and the end of the pulse), >= 1.
    max_error : float, optional
        As given to `modal_response` (the history's interpolation bound).
    work_points : int, optional
        Gauss points per sub-interval of the work quadrature (`applied_work`).

    Returns
    -------
    Balance

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.conservation import balance
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import WallImpact
    >>> from modalsuper.modal.basis import ModalBasis
    >>> from modalsuper.response.modal import modal_response
    >>> body = box_mesh(1.0, 0.3, 0.3, n=(4, 1, 1), order=2)
    >>> body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0))
    >>> model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    >>> basis = ModalBasis.compute(model, n_modes=20)
    >>> load, v0 = WallImpact(speed=1.0).build(model)
    >>> t = np.linspace(0.0, 0.5, 11)
    >>> r = modal_response(basis, load, t, v0=v0, model=model)
    >>> b = balance(model, basis, load, r)
    >>> b.ok, bool(np.isclose(b.momentum[0, -1], model.total_mass))  # bounced at 1 m/s
    (True, True)
    """
    _check_load(model, load)
    q, qd = _need(response)
    if basis.phi0.shape[1] != response.n_rigid or basis.phi.shape[0] != model.n_dofs:
        raise ValueError(f"basis and response disagree: basis has {basis.phi0.shape[1]} rigid "
                         f"modes over {basis.phi.shape[0]} DOFs, the response "
                         f"{response.n_rigid} rigid rows, the model {model.n_dofs} DOFs")
    if int(n_nodal) != n_nodal or n_nodal < 1:
        raise ValueError(f"n_nodal must be a positive integer, got {n_nodal!r}")
    numbers = np.asarray(response.mode_numbers)
    pos = mode_positions(basis, numbers)
    fields = _columns(basis, pos)
    nz = np.flatnonzero(load.F)
    p = np.concatenate([basis.phi0[nz].T @ load.F[nz], basis.phi[nz][:, pos].T @ load.F[nz]])
    p_scale = max(float(np.abs(p).max(initial=0.0)), float(np.abs(response.p).max(initial=0.0)))
    if np.abs(p - response.p).max(initial=0.0) > 1e-12 * p_scale:
        raise ValueError("load.F does not match the response: its participations phi^T F "
                         "differ from response.p (the response was computed for another "
                         "spatial load, or with another basis)")
    pl = load.history.piecewise_linear(max_error=max_error)
    t_start, t_end = float(pl.t[0]), float(pl.t[-1])
    after = np.flatnonzero(response.t >= t_end)
    if after.size == 0:
        raise ValueError(f"the response has no time at or after the end of the pulse "
                         f"t_end={t_end!r} s (its times span {response.t.min()!r}.."
                         f"{response.t.max()!r} s): nothing to check after the pulse")
    after = after[np.argsort(response.t[after], kind="stable")]

    # the state at the end of the pulse, from the closed form
    end = modal_response(basis, Load(load.F, pl), [t_end], q_init=response.q_init,
                         qd_init=response.qd_init, modes=numbers, derivatives=(0, 1))
    t = np.concatenate([[t_end], response.t[after]])
    Q = np.column_stack([end.q[:, 0], q[:, after]])
    Qd = np.column_stack([end.qd[:, 0], qd[:, after]])
    w2 = (response.omega_all**2)[:, None]
    energy = 0.5 * np.einsum("it,it->t", Qd, Qd) + 0.5 * np.einsum("it,it->t", w2 * Q, Q)
    q0, v0 = response.q_init, response.qd_init
    energy_before = 0.5 * float(v0 @ v0) + 0.5 * float((w2[:, 0] * q0) @ q0)
    G = momentum_coefficients(model, basis, numbers)
    momentum = G @ Qd
    momentum_before = G @ v0
    applied = np.concatenate([applied_impulse(model, load), applied_moment(model, load)])

    # nodal route: t = 0, t_end, and a subset of the checked times after it
    sub = 1 + _subset(after.size, int(n_nodal))
    t_nodal = np.concatenate([[0.0], t[[0]], t[sub]])
    Cq = np.column_stack([q0, Q[:, 0], Q[:, sub]])
    Cv = np.column_stack([v0, Qd[:, 0], Qd[:, sub]])
    U, V = fields(Cq), fields(Cv)
    energy_nodal = total_energy(model, U, V, basis.phi0)
    momentum_nodal = _momenta(model, V)
    work = applied_work(basis, load, response, max_error=max_error, points=work_points)

    # scales
    R, MR = _rigid(model)
    m = model.total_mass
    ell = math.sqrt(float(np.einsum("ij,ij->", R[:, 3:], MR[:, 3:])) / (2.0 * m))
    e_scale = max(abs(energy_before), float(np.abs(energy).max()),
                  float(np.abs(energy_nodal).max()))
    e_scale = e_scale if e_scale > 0 else 1.0
    allm = np.column_stack([momentum, momentum_before, momentum_nodal, applied])
    s_p = float(np.linalg.norm(allm[:3], axis=0).max())
    s_p = s_p if s_p > 0 else 1.0
    s_l = max(float(np.linalg.norm(allm[3:], axis=0).max()), ell * s_p)
    scales = np.array([s_p] * 3 + [s_l] * 3)

    # free and held directions, in the scaled six-space
    Pf, free, held = _free_projector(model, scales)

    def split(change):
        if model.constraint is None:
            return change, np.zeros_like(change)
        d = change / scales[:, None]
        return scales[:, None] * (Pf @ d), scales[:, None] * ((np.eye(6) - Pf) @ d)

    residual, reaction = split(momentum - momentum_before[:, None] - applied[:, None])
    change_n = momentum_nodal[:, 1:] - momentum_nodal[:, [0]] - applied[:, None]
    residual_n, _ = split(change_n)
    res_all = np.column_stack([residual, residual_n])
    momentum_error = float(np.linalg.norm(res_all[:3], axis=0).max()) / s_p
    angular_error = float(np.linalg.norm(res_all[3:], axis=0).max()) / s_l

    drift = max(float(np.abs(energy - energy[0]).max()),
                float(np.abs(energy_nodal[1:] - energy_nodal[1]).max())) / e_scale
    work_error = max(abs(energy_before + work.modal - energy[0]),
                     abs(energy_nodal[0] + work.nodal - energy_nodal[1])) / e_scale
    common = np.concatenate([[0], sub])
    E_modal_common = np.concatenate([[energy_before], energy[common]])
    P_modal_common = np.column_stack([momentum_before, momentum[:, common]])
    route = max(float(np.abs(E_modal_common - energy_nodal).max()) / e_scale,
                float(np.abs((P_modal_common - momentum_nodal) / scales[:, None]).max()),
                abs(work.modal - work.nodal) / e_scale)

    for a in (t, energy, momentum, momentum_before, applied, residual, reaction, t_nodal,
              energy_nodal, momentum_nodal):
        a.setflags(write=False)
    out = Balance(
        t_start=t_start, t_end=t_end, t=t, energy=energy, energy_before=energy_before,
        work=work, momentum=momentum, momentum_before=momentum_before, applied=applied,
        residual=residual, reaction=reaction, free=tuple(free), held=held, t_nodal=t_nodal,
        energy_nodal=energy_nodal, momentum_nodal=momentum_nodal, energy_scale=e_scale,
        momentum_scale=s_p, angular_scale=s_l, energy_drift=drift,
        momentum_error=momentum_error, angular_momentum_error=angular_error,
        work_error=work_error, route_error=route,
        ok_energy=bool(drift <= tol.BALANCE_ENERGY_RTOL),
        ok_momentum=bool(momentum_error <= tol.BALANCE_MOMENTUM_RTOL),
        ok_angular_momentum=bool(angular_error <= tol.BALANCE_MOMENTUM_RTOL),
        ok_work=bool(work_error <= tol.BALANCE_WORK_RTOL),
        ok_routes=bool(route <= tol.BALANCE_ROUTE_RTOL),
    )
    log.info("conservation balance:\n%s", out.summary())
    return out
