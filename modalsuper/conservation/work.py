"""What the applied force puts in: impulse, moment of the impulse, and work over the pulse.

- `applied_impulse`, `applied_moment`: ``R^T F`` times the history's
  impulse (N s, N m s about the centre of mass).
- `applied_work`: ``int F . v(t) g(t) dt`` over the pulse by Gauss-Legendre
  quadrature of the closed-form modal velocities, by the modal and the nodal
  route (`Work`).

Every function takes a `Load` (``F g(t)``) or a `ForceHistories` (``sum_c
F[:, c] f_c(t)``, e.g. the contact force of `modalsuper.contact.solve_contact`):
for the latter the impulse is ``R^T`` times its nodal impulse vector, and the
power is ``sum_c f_c(t) F[:, c] . v(t)``, integrated exactly segment by segment
of the shared breakpoints.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..loads import ForceHistories, Load
from ..modal.basis import mode_positions
from ..response.modal import modal_response
from ..errors import InputError, InputTypeError

__all__ = ["applied_impulse", "applied_moment", "applied_work", "Work", "check_load"]

#: Target of the Gauss-Legendre error estimate of `applied_work`, relative to
#: ``h max |integrand|`` on each sub-interval (well below rounding).
_WORK_QUAD_TARGET = 1e-17
#: Largest phase ``omega h`` of one sub-interval of the work quadrature, rad,
#: and the number of Gauss points used there (estimate ~1e-20 at 20 rad).
_WORK_MAX_PHASE = 20.0
_WORK_MAX_POINTS = 20
#: Largest number of modal values evaluated per chunk (memory bound, 16 MB).
_CHUNK_VALUES = 2**21

# -- the applied force ------------------------------------------------------------------------
def check_load(model, load):
    """Check that `load` is a `Load` or a `ForceHistories` over the DOFs of `model`.

    Parameters
    ----------
    model : FEModel
    load : Load or ForceHistories

    Raises
    ------
    TypeError
        `load` is neither a `Load` nor a `ForceHistories`.
    ValueError
        ``load.F`` has another number of entries (rows) than the model has DOFs.
    """
    if isinstance(load, ForceHistories):
        if load.n_dofs != model.n_dofs:
            raise InputError(f"load.F has {load.n_dofs} rows, the model {model.n_dofs} DOFs")
        return
    if not isinstance(load, Load):
        raise InputTypeError(f"load must be a Load or a ForceHistories, got {type(load).__name__}")
    if load.F.size != model.n_dofs:
        raise InputError(f"load.F has {load.F.size} entries, the model {model.n_dofs} DOFs")


def applied_impulse(model, load) -> np.ndarray:
    """Impulse of the load, ``J = (sum_a F_a) int g dt``, N s.

    Parameters
    ----------
    model : FEModel
    load : Load or ForceHistories

    Returns
    -------
    ndarray, shape (3,)
        x, y, z components, N s (``R_t^T F`` times ``load.history.impulse``;
        for a ForceHistories ``R_t^T load.impulse()``).
    """
    return _rigid_impulse(model, load)[:3]


def applied_moment(model, load) -> np.ndarray:
    """Moment of the impulse about the centre of mass, ``sum_a (x_a - c) x F_a int g dt``.

    Parameters
    ----------
    model : FEModel
    load : Load or ForceHistories

    Returns
    -------
    ndarray, shape (3,)
        x, y, z components, N m s (``R_rot^T F`` times ``load.history.impulse``;
        for a ForceHistories ``R_rot^T load.impulse()``).
    """
    return _rigid_impulse(model, load)[3:]


def _rigid_impulse(model, load):
    """``R^T J`` over the six rigid fields: impulse (N s) and its moment (N m s)."""
    check_load(model, load)
    if isinstance(load, ForceHistories):
        return model.rigid_modes().T @ load.impulse()
    return (model.rigid_modes().T @ load.F) * float(load.history.impulse)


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
    `pl` has breakpoint times ``t`` (K,) and values ``f``: (K,) for one history
    (values of shape (n_nodes,)) or (n_c, K) for several on the same times (a
    `ForceHistories`; values of shape (n_c, n_nodes)).
    """
    f2 = np.atleast_2d(pl.f)
    a, b, fa, fb = pl.t[:-1], pl.t[1:], f2[:, :-1], f2[:, 1:]
    keep = b > a  # zero-length segments are jumps
    a, fa, fb, h = a[keep], fa[:, keep], fb[:, keep], (b - a)[keep]
    phase = omega_max * h
    n_sub = np.maximum(1, np.ceil(phase / _WORK_MAX_PHASE)).astype(np.int64)
    seg = np.repeat(np.arange(a.size), n_sub)
    k = np.arange(seg.size) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    lo = a[seg] + h[seg] * (k / n_sub[seg])
    hi = a[seg] + h[seg] * ((k + 1) / n_sub[seg])
    n_pts = (np.full(seg.size, int(points)) if points is not None
             else _gauss_points(phase[seg] / n_sub[seg]))
    nodes, weights, values = [np.zeros(0)], [np.zeros(0)], [np.zeros((f2.shape[0], 0))]
    for n in np.unique(n_pts):
        x, w = _leggauss(int(n))
        sel = np.flatnonzero(n_pts == n)
        half = 0.5 * (hi[sel] - lo[sel])[:, None]
        s = lo[sel][:, None] + half * (x + 1.0)
        j = seg[sel][:, None]
        nodes.append(s.ravel())
        weights.append((half * w).ravel())
        values.append((fa[:, j] + (fb[:, j] - fa[:, j]) * ((s - a[j]) / h[j])[None])
                      .reshape(f2.shape[0], -1))
    g = np.concatenate(values, axis=1)
    return np.concatenate(nodes), np.concatenate(weights), (g[0] if np.ndim(pl.f) == 1 else g)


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
    load : Load or ForceHistories
        The load of the response (same F and history/histories). For a
        `ForceHistories` the integrand is ``sum_c f_c(t) F[:, c] . v(t)``
        (modal route: ``sum_i (phi_i^T F f(t)) qd_i``), on its own
        breakpoints (`max_error` is not used).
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
    multi = isinstance(load, ForceHistories)
    if not multi and not isinstance(load, Load):
        raise InputTypeError(f"load must be a Load or a ForceHistories, got {type(load).__name__}")
    if points is not None and (int(points) != points or points < 1):
        raise InputError(f"points must be a positive integer, got {points!r}")
    if multi:
        return _applied_work_multi(basis, load, response, points)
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




def _bands(omega):
    """Octave bands of the elastic omega (positions), as in `applied_work`."""
    if omega.size:
        w_lo = max(float(omega.min()), 1e-300)
        band = np.floor(np.log2(np.maximum(omega, w_lo) / w_lo)).astype(np.int64)
        return [np.flatnonzero(band == k) for k in np.unique(band)]
    return [np.zeros(0, dtype=np.int64)]


def _applied_work_multi(basis, load, response, points):
    """`applied_work` for a `ForceHistories`: ``int sum_c f_c F[:, c] . v dt``.

    The same rule as for a `Load` (Gauss-Legendre on every segment of the
    shared breakpoints, split by phase, octave bands of omega): all histories
    are linear on each segment, so the integrand is smooth there.
    """
    r = response.n_rigid
    numbers = np.asarray(response.mode_numbers)
    omega = np.asarray(response.omega_all[r:])
    F = load.F.tocsr()
    nz = np.unique(load.F.indices)
    F_nz = F[nz].toarray()  # (n_nz, n_c)
    Phi_F = np.hstack([basis.phi0[nz], basis.phi[nz][:, mode_positions(basis, numbers)]])
    P = Phi_F.T @ F_nz  # modal participations of each column, (n_all, n_c)
    per_mode = np.zeros(r + numbers.size)
    nodal, n_points = 0.0, 0
    for k, idx in enumerate(_bands(omega)):
        w_b = float(omega[idx].max()) if idx.size else 0.0
        s, wq, g = _work_rule(load, w_b, points)  # g: (n_c, n_nodes)
        n_points += s.size
        rows = np.concatenate([np.arange(r), r + idx])
        q0 = response.q_init[rows]
        v0 = response.qd_init[rows]
        chunk = max(1, _CHUNK_VALUES // max(rows.size, g.shape[0]))
        for j0 in range(0, s.size, chunk):
            sl = slice(j0, j0 + chunk)
            qd = modal_response(basis, load, s[sl], q_init=q0, qd_init=v0,
                                modes=numbers[idx], derivatives=(1,)).qd
            gw = g[:, sl] * wq[sl]  # (n_c, n_chunk)
            if k > 0:  # rigid rows belong to the first band only
                qd = qd.copy()
                qd[:r] = 0.0
            per_mode[rows] += np.einsum("it,it->i", P[rows] @ gw, qd)
            v_F = Phi_F[:, rows] @ qd  # velocity at the loaded DOFs, (n_nz, n_chunk)
            nodal += float(np.einsum("ct,ct->", F_nz.T @ v_F, gw))
    per_mode.setflags(write=False)
    return Work(modal=float(per_mode.sum()), nodal=nodal, per_mode=per_mode, n_points=n_points)
