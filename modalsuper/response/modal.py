"""Modal response: the closed-form solution of Theorems 1 and 2 at any times.

Each kept mode obeys ``q_i'' + omega_i^2 q_i = p_i g(t)`` with ``p_i =
phi_i^T F`` (rigid modes: ``omega = 0``, the same formula). For a
piecewise-linear g (`modalsuper.loads` turns every history into one, and
reports how far it is from a smooth shape) the modal coordinates are exact to
rounding at every requested time, whatever the sampling: each sample is
computed from the closed form on its own (`_kernels.modal_general`), so the
value at a time never depends on the other times of the grid.

Accuracy
--------
Errors are measured against the amplitude scale of each mode,
``scale_q = |q0| + |v0| L(t) + |p| min(J L(t - t_start), 2 TV / omega^2)``,
``scale_v = |q0| omega + |v0| + |p| min(J, TV / omega)`` and
``scale_a = omega^2 scale_q + |p| g_max``, with ``L(tau) = min(|tau|, 1 /
omega)`` (``|tau|`` for rigid modes), J the absolute impulse and TV the total
variation of g: rigorous bounds of the exact values. Tested: error <= 1e-13
of the scale for omega from 0 to 1e6 rad/s, pulses of 1e-9 to 1e3 periods and
times up to 1e7 periods (phases are reduced in double-double). The uniform
fast path (`observe`) agrees with the general kernel to 1e-12 of the record's
largest value.

Initial conditions
------------------
Nodal fields ``u0, v0`` (n_dofs,) at t = 0 are projected with ``phi^T M`` and
``phi0^T M`` (M from the `model` keyword), the rigid coordinates first. What
the kept modes cannot represent is reported as the relative M-norm of the
residual (``u0_residual``, ``v0_residual`` in `ModalResponse.info`).
Alternatively modal initial coordinates can be given as ``q_init``, ``qd_init``.

Times may be in any order (the kernel evaluates each on its own); they must be
finite. The force must be zero before t = 0 (the initial conditions are at
t = 0): a history starting before 0 is an error.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import scipy.sparse as sp

from .. import tolerances as tol
from ..conventions import QUANTITY_CODES
from . import _kernels as kern
from ..loads import ForceHistories, Load, PiecewiseLinear
from ..modal.basis import mode_positions
from ..errors import InputError, InputTypeError

__all__ = ["ModalResponse", "Observation", "modal_response", "observe", "QUANTITIES"]

log = logging.getLogger(__name__)

#: Quantities `observe` and `ModalResponse.project` know, with their kernel codes.
QUANTITIES = QUANTITY_CODES


# -- validation -------------------------------------------------------------------------
def _check_basis(basis):
    for name in ("omega", "phi", "phi0"):
        if not hasattr(basis, name):
            raise InputTypeError(f"basis must be a ModalBasis (with omega, phi, phi0), got "
                            f"{type(basis).__name__}")
    omega = np.asarray(basis.omega, dtype=np.float64)
    if omega.ndim != 1 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise InputError(f"basis.omega must be finite, >= 0 rad/s, 1-D, got shape {omega.shape}"
                         f"{f', min {float(np.min(omega))!r}' if omega.size else ''}")
    phi, phi0 = np.asarray(basis.phi), np.asarray(basis.phi0)
    if phi.shape[1] != omega.size or phi0.shape[0] != phi.shape[0]:
        raise InputError(f"basis shapes disagree: omega {omega.shape}, phi {phi.shape}, "
                         f"phi0 {phi0.shape}")


def check_times(t):
    """`t` as a contiguous 1-D float64 copy (a scalar becomes one time), finite, in s."""
    t = np.array(t, dtype=np.float64, copy=True)
    if t.ndim == 0:
        t = t[None]
    if t.ndim != 1:
        raise InputError(f"t must be 1-D (n_t,) in s, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"t must be finite, got {t[~np.isfinite(t)][:3]!r}")
    return np.ascontiguousarray(t)


def _breakpoints(load, n_dofs, max_error):
    if load is None:
        return np.zeros(0), np.zeros((1, 0)), np.zeros(n_dofs), None
    if isinstance(load, ForceHistories):
        if load.n_dofs != n_dofs:
            raise InputError(f"load.F has {load.n_dofs} rows, the basis {n_dofs} DOFs")
        return np.ascontiguousarray(load.t), None, load, None
    if not isinstance(load, Load):
        raise InputTypeError(f"load must be a Load, a ForceHistories or None, "
                        f"got {type(load).__name__}")
    if load.F.size != n_dofs:
        raise InputError(f"load.F has {load.F.size} entries, the basis {n_dofs} DOFs")
    pl = load.history.piecewise_linear(max_error=max_error)
    if not isinstance(pl, PiecewiseLinear):
        raise InputTypeError("history.piecewise_linear() must return a PiecewiseLinear")
    if pl.t[0] < 0:
        raise InputError(f"the load starts at t={float(pl.t[0])!r} s < 0; the initial conditions "
                         "are at t = 0, so the force must vanish before 0 (shift the load)")
    return (np.ascontiguousarray(pl.t), np.ascontiguousarray(pl.f[None, :]), load.F, pl)


def _mass_of(model):
    M = getattr(model, "M", None)
    if M is None:
        raise InputTypeError("u0/v0 need model= (an FEModel, or any object with a mass matrix M) "
                        "to project with phi^T M")
    return M


def _initial(basis, sel, model, u0, v0, q_init, qd_init, n_all):
    n_dofs = basis.phi.shape[0]
    info = {}
    out = []
    for name, field_, modal in (("u0", u0, q_init), ("v0", v0, qd_init)):
        if field_ is not None and modal is not None:
            raise InputTypeError(f"give {name} (nodal) or its modal form, not both")
        if modal is not None:
            q = np.asarray(modal, dtype=np.float64)
            if q.shape != (n_all,) or not np.all(np.isfinite(q)):
                raise InputError(f"modal initial condition must be finite, shape ({n_all},), "
                                 f"got {q.shape}")
            out.append(q.copy())
            continue
        if field_ is None:
            out.append(np.zeros(n_all))
            continue
        x = np.asarray(field_, dtype=np.float64)
        if x.shape != (n_dofs,) or not np.all(np.isfinite(x)):
            raise InputError(f"{name} must be a finite nodal field of shape ({n_dofs},), "
                             f"got {x.shape}")
        M = _mass_of(model)
        Mx = M @ x
        n_rigid = basis.phi0.shape[1]
        q = np.concatenate([basis.phi0.T @ Mx, (basis.phi.T @ Mx)[sel]])
        r = x - basis.phi0 @ q[:n_rigid] - _phi_times(basis.phi, sel, q[n_rigid:])
        nx = float(np.sqrt(max(x @ Mx, 0.0)))
        nr = float(np.sqrt(max(r @ (M @ r), 0.0)))
        info[f"{name}_residual"] = 0.0 if nx == 0 else nr / nx
        out.append(q)
    return out[0], out[1], info


class _ColumnView:
    """``phi[:, sel]`` read row-block by row-block, without copying all of phi."""

    def __init__(self, phi, sel):
        self.phi, self.sel = phi, sel

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.phi[:, self.sel], dtype=dtype)

    def __getitem__(self, rows):
        return self.phi[rows][:, self.sel]


def _phi_times(phi, sel, c):
    """``phi[:, sel] @ c`` without copying the selected columns of a large phi."""
    n = phi.shape[1]
    if sel.size == n and np.array_equal(sel, np.arange(n)):
        return phi @ c
    if 4 * sel.size < n:
        return phi[:, sel] @ c
    full = np.zeros((n,) + c.shape[1:])
    full[sel] = c
    return phi @ full


def _prepare(basis, load, *, u0, v0, q_init, qd_init, model, modes, max_error):
    _check_basis(basis)
    sel = mode_positions(basis, modes)
    n_rigid = basis.phi0.shape[1]
    n_all = n_rigid + sel.size
    n_dofs = basis.phi.shape[0]
    tb, fb, F, pl = _breakpoints(load, n_dofs, max_error)
    omega = np.ascontiguousarray(np.concatenate([np.zeros(n_rigid), basis.omega[sel]]))
    if isinstance(F, ForceHistories):  # one history per mode: p = 1, fb = phi^T F f
        fb = np.ascontiguousarray(np.vstack([F.modal_histories(basis.phi0),
                                             F.modal_histories(_ColumnView(basis.phi, sel))]))
        p = np.ones(n_all)
    else:
        nz = np.flatnonzero(F)  # loads touch few DOFs: O(nnz(F) n_modes), not O(n_dofs n_modes)
        p = np.ascontiguousarray(np.concatenate([basis.phi0[nz].T @ F[nz],
                                                 basis.phi[nz][:, sel].T @ F[nz]]))
    q0, v0m, info = _initial(basis, sel, model, u0, v0, q_init, qd_init, n_all)
    Qb = np.zeros((n_all, tb.size))
    Vb = np.zeros((n_all, tb.size))
    kern.breakpoint_states(omega, tb, fb, Qb, Vb)
    info.update(omega_max=float(omega.max()) if omega.size else 0.0, n_rigid=int(n_rigid),
                n_modes=int(sel.size))
    if pl is not None:
        info.update(pl_max_error=pl.max_error, pl_impulse_error=pl.impulse_error,
                    pl_segments=pl.n_segments)
    elif tb.size:
        info.update(pl_max_error=0.0, pl_impulse_error=0.0, pl_segments=int(tb.size - 1))
    return dict(sel=sel, omega=omega, p=p, q0=np.ascontiguousarray(q0),
                v0=np.ascontiguousarray(v0m), tb=tb, fb=fb, Qb=Qb, Vb=Vb, pl=pl, info=info)


# -- the general response ---------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModalResponse:
    """Modal coordinates of a response, rigid first, time on the last axis.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Times, s.
    q, qd, qdd : ndarray, shape (n_rigid + n_modes, n_t), or None
        Modal displacement (m kg^1/2), velocity and acceleration; None when
        not requested. Rows: the H0 coordinates (``basis.phi0`` columns), then
        the selected elastic modes in the order asked.
    omega_all : ndarray, shape (n_rigid + n_modes,)
        rad/s (0 for the rigid rows).
    p : ndarray, shape (n_rigid + n_modes,)
        Participations ``phi^T F`` (kg^-1/2 per N of g).
    q_init, qd_init : ndarray, shape (n_rigid + n_modes,)
        Modal initial conditions at t = 0.
    mode_numbers : ndarray of int, shape (n_modes,)
        Elastic mode numbers of the rows after the rigid ones.
    breakpoints : PiecewiseLinear or None
        The force history the response is exact for.
    info : dict
        ``omega_max`` (rad/s), ``nyquist_hz`` when t is uniform, the
        interpolation errors ``pl_max_error``, ``pl_impulse_error``,
        ``pl_segments``, and ``u0_residual``, ``v0_residual`` (relative
        M-norm of the part of u0, v0 outside the kept modes).
    """

    t: np.ndarray
    q: Optional[np.ndarray]
    qd: Optional[np.ndarray]
    qdd: Optional[np.ndarray]
    omega_all: np.ndarray
    p: np.ndarray
    q_init: np.ndarray
    qd_init: np.ndarray
    mode_numbers: np.ndarray
    breakpoints: Optional[PiecewiseLinear]
    info: dict = field(default_factory=dict)
    _basis: object = field(default=None, repr=False)
    _sel: np.ndarray = field(default=None, repr=False)

    @property
    def n_rigid(self) -> int:
        """Number of H0 rows."""
        return self.omega_all.size - self.mode_numbers.size

    @property
    def n_t(self) -> int:
        """Number of times."""
        return self.t.size

    def _coords(self, name):
        a = getattr(self, name)
        if a is None:
            order = {"q": 0, "qd": 1, "qdd": 2}[name]
            raise InputError(f"{name} was not computed: pass derivatives including {order} "
                             "to modal_response")
        return a

    def _field(self, name, i_t):
        a = self._coords(name)
        cols = a[:, i_t]
        r = self.n_rigid
        b = self._basis
        return b.phi0 @ cols[:r] + _phi_times(b.phi, self._sel, cols[r:])

    def displacement(self, i_t) -> np.ndarray:
        """Nodal displacement at time index `i_t`.

        Parameters
        ----------
        i_t : int or array of int
            Index (indices) into `t`.

        Returns
        -------
        ndarray, shape (n_dofs,) or (n_dofs, len(i_t))
            m.
        """
        return self._field("q", i_t)

    def velocity(self, i_t) -> np.ndarray:
        """Nodal velocity at time index `i_t`, (n_dofs,) or (n_dofs, k), m/s."""
        return self._field("qd", i_t)

    def acceleration(self, i_t) -> np.ndarray:
        """Nodal acceleration at time index `i_t`, (n_dofs,) or (n_dofs, k), m/s^2."""
        return self._field("qdd", i_t)

    def modal_rows(self, C_rows) -> np.ndarray:
        """Observation rows in modal coordinates, ``C_rows @ [phi0, phi_sel]``.

        Parameters
        ----------
        C_rows : array_like or sparse, shape (n_obs, n_dofs)

        Returns
        -------
        ndarray, shape (n_obs, n_rigid + n_modes)
        """
        return _modal_rows(self._basis, self._sel, C_rows)

    def signals(self, sensor_set, quantity=None, *, rigid=True):
        """The response at a `SensorSet`, as named `Signals` (time last).

        Parameters
        ----------
        sensor_set : SensorSet
            Sensors of one quantity.
        quantity : str, optional
            Default: the sensors' quantity.
        rigid : bool, optional
            As in `project`.
        """
        kinds = sorted(set(getattr(sensor_set, "quantities", ())))
        if len(kinds) != 1:
            raise InputError(f"sensor_set must be a SensorSet of one quantity, got {kinds}")
        return sensor_set.signals(self.t, self.project(sensor_set, quantity or kinds[0],
                                                       rigid=rigid))

    def project(self, C_rows, quantity="displacement", *, rigid=True) -> np.ndarray:
        """The response seen through observation rows.

        Parameters
        ----------
        C_rows : array_like or sparse, shape (n_obs, n_dofs), or SensorSet
            E.g. sensor interpolation rows (one per sensor component).
        quantity : {"displacement", "velocity", "acceleration"}
        rigid : bool, optional
            False: the H0 columns of the modal rows are zeroed, so the output
            is the elastic part alone (the rigid-body motion removed exactly).

        Returns
        -------
        ndarray, shape (n_obs, n_t)
            m, m/s or m/s^2 (per unit of whatever the rows weigh).
        """
        if quantity not in QUANTITIES:
            raise InputError(f"quantity must be one of {list(QUANTITIES)}, got {quantity!r}")
        name = ("q", "qd", "qdd")[QUANTITIES[quantity]]
        rows = self.modal_rows(C_rows)
        if not rigid:
            rows[:, :self.n_rigid] = 0.0
        return rows @ self._coords(name)


def modal_rows(basis, sel, C):
    """Observation rows in modal coordinates, ``C @ [phi0, phi[:, sel]]``.

    Parameters
    ----------
    basis : ModalBasis
    sel : array_like of int
        Positions of the elastic modes (`modalsuper.modal.basis.mode_positions`).
    C : array_like or sparse, shape (n_obs, n_dofs), or SensorSet
        Observation rows (a 1-D array is one row); only the DOFs they touch
        are read.

    Returns
    -------
    ndarray, shape (n_obs, n_rigid + n_sel)
    """
    C = getattr(C, "C", C)  # a modalsuper.sensors.SensorSet gives its observation matrix
    n_dofs = basis.phi.shape[0]
    if sp.issparse(C):
        C = sp.csr_matrix(C)
        if C.shape[1] != n_dofs:
            raise InputError(f"C must have {n_dofs} columns (DOFs), got shape {C.shape}")
        if not np.all(np.isfinite(C.data)):
            raise InputError(f"C must be finite: {int(np.sum(~np.isfinite(C.data)))} NaN or "
                             "infinite entries")
        nz = np.unique(C.indices)  # only the DOFs the rows touch: O(nnz n_modes)
        Cs = C[:, nz]
        return np.hstack([np.asarray(Cs @ basis.phi0[nz]), np.asarray(Cs @ basis.phi[nz][:, sel])])
    C = np.asarray(C, dtype=np.float64)
    if C.ndim == 1:
        C = C[None]
    if C.ndim != 2 or C.shape[1] != n_dofs or not np.all(np.isfinite(C)):
        raise InputError(f"C must be finite, shape (n_obs, {n_dofs}), got {C.shape}")
    nz = np.flatnonzero(np.any(C != 0, axis=0))  # only the DOFs the rows touch
    return np.hstack([C[:, nz] @ basis.phi0[nz], C[:, nz] @ basis.phi[nz][:, sel]])


_modal_rows = modal_rows  # the old name


from ..tolerances import MAX_PERIODS  # noqa: E402 (defined in tolerances.py)


def _check_periods(info, omega_max, t_max):
    periods = omega_max * t_max / (2 * np.pi)
    info["max_periods"] = float(periods)
    if periods > MAX_PERIODS:
        log.warning("the record reaches %.3g periods of the fastest kept mode, beyond the "
                    "2^33 periods up to which phases are reduced exactly; expect phase "
                    "errors ~ %.1e rad", periods, periods * 2 * np.pi * 2.0**-53)


def _uniform_step(t):
    if t.size < 3:
        return None
    d = np.diff(t)
    if np.all(d > 0) and np.ptp(d) <= tol.UNIFORM_RTOL * d.mean():
        return float(d.mean())
    return None


def modal_response(basis, load, t, *, v0=None, u0=None, model=None, modes=None,
                   derivatives=(0, 1, 2), q_init=None, qd_init=None,
                   max_error=None) -> ModalResponse:
    """Modal coordinates of the response to a load and initial conditions.

    Parameters
    ----------
    basis : ModalBasis
        ``omega`` (n,), ``phi`` (n_dofs, n), ``phi0`` (n_dofs, n_rigid), M-orthonormal.
    load : Load or None
        ``F g(t)``; None for free motion. The history must vanish before t = 0.
    t : array_like, shape (n_t,)
        Times, s, finite, any order (each is evaluated on its own).
    v0, u0 : array_like, shape (n_dofs,), optional
        Nodal initial velocity (m/s) and displacement (m) at t = 0; need `model`.
    model : FEModel, optional
        Supplies M for projecting u0, v0 (any object with a matrix ``M``).
    modes : sequence of int, optional
        Elastic mode numbers (``basis.mode_numbers``, from 1) to keep; all by
        default. H0 is always kept.
    derivatives : tuple of {0, 1, 2}
        Which of q, q', q'' to compute.
    q_init, qd_init : array_like, shape (n_rigid + n_modes,), optional
        Modal initial conditions instead of u0, v0.
    max_error : float, optional
        Passed to ``history.piecewise_linear`` (default 1e-6 of the peak).

    Returns
    -------
    ModalResponse

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.modal.basis import ModalBasis
    >>> from modalsuper.loads import Load, Rectangle
    >>> from modalsuper.response.modal import modal_response
    >>> basis = ModalBasis(omega=np.array([2.0]), phi=np.array([[0.0], [1.0]]),
    ...                    phi0=np.array([[1.0], [0.0]]), rigid_labels=("x",),
    ...                    mode_numbers=np.array([1]))
    >>> load = Load([1.0, 1.0], Rectangle(0.0, 1.0, peak=1.0))
    >>> r = modal_response(basis, load, [2.0])
    >>> r.qd[:, 0].round(12).tolist()  # rigid: the impulse; elastic: (sin 4 - sin 2) / 2
    [1.0, -0.833049961067]
    """
    t = check_times(t)
    ders = tuple(sorted(set(derivatives)))
    if not ders or any(d not in (0, 1, 2) for d in ders):
        raise InputError(f"derivatives must be a non-empty subset of (0, 1, 2), "
                         f"got {derivatives!r}")
    S = _prepare(basis, load, u0=u0, v0=v0, q_init=q_init, qd_init=qd_init, model=model,
                 modes=modes, max_error=max_error)
    n_all = S["omega"].size
    shape = (n_all, t.size)
    outs = [np.empty(shape) if d in ders else np.empty((0, 0)) for d in (0, 1, 2)]
    kern.modal_general(S["omega"], S["q0"], S["v0"], S["p"], S["tb"], S["fb"], S["Qb"],
                       S["Vb"], t, outs[0], outs[1], outs[2], 0 in ders, 1 in ders, 2 in ders)
    info = S["info"]
    _check_periods(info, info["omega_max"], float(np.abs(t).max()) if t.size else 0.0)
    dt = _uniform_step(t)
    if dt is not None:
        info["nyquist_hz"] = 0.5 / dt
        if info["omega_max"] / (2 * np.pi) > info["nyquist_hz"]:
            log.info("highest kept mode %.4g Hz is above the Nyquist frequency %.4g Hz of t",
                     info["omega_max"] / (2 * np.pi), info["nyquist_hz"])
    arrs = [o if d in ders else None for d, o in zip((0, 1, 2), outs)]
    for a in arrs:
        if a is not None:
            a.setflags(write=False)
    t.setflags(write=False)
    numbers = np.asarray(getattr(basis, "mode_numbers", np.arange(1, basis.omega.size + 1)))
    return ModalResponse(t=t, q=arrs[0], qd=arrs[1], qdd=arrs[2], omega_all=S["omega"],
                         p=S["p"], q_init=S["q0"], qd_init=S["v0"],
                         mode_numbers=numbers[S["sel"]], breakpoints=S["pl"], info=info,
                         _basis=basis, _sel=S["sel"])


# -- the fused uniform fast path ------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Observation:
    """Observed signals on a uniform grid, time last.

    Attributes
    ----------
    y : ndarray, shape (n_obs, n_t)
        Observed quantity (m, m/s or m/s^2 per unit row weight).
    t0, dt : float
        First sample and step, s; sample j is at exactly ``t0 + j dt``.
    quantity : str
    info : dict
        As `ModalResponse.info`, plus ``nyquist_hz``.
    sensors : SensorSet or None
        The sensors when `observe` was given a `SensorSet` (then `signals`
        gives the named view).
    """

    y: np.ndarray
    t0: float
    dt: float
    quantity: str
    info: dict = field(default_factory=dict)
    sensors: object = field(default=None, repr=False)

    @property
    def signals(self):
        """The named view of `y` (`modalsuper.sensors.Signals`), for a SensorSet observation."""
        if self.sensors is None:
            raise InputError("this Observation was made with observation rows, not a SensorSet: "
                             "no sensor names to attach (pass a SensorSet to observe)")
        return self.sensors.signals(self.t, self.y)

    @property
    def n_t(self) -> int:
        """Number of samples."""
        return self.y.shape[1]

    @property
    def t(self) -> np.ndarray:
        """Sample times ``t0 + j dt`` (rounded to float64), s, shape (n_t,)."""
        return self.t0 + self.dt * np.arange(self.n_t)


def observe(basis, load, C, t0, dt, n_t, quantity="displacement", *, v0=None, u0=None,
            model=None, modes=None, q_init=None, qd_init=None, max_error=None,
            anchor_every=kern.ANCHOR_EVERY, chunk=None, projection="blas",
            rigid=True) -> Observation:
    """Observed response on a uniform grid, without forming the modal time series.

    Time is processed in chunks of `chunk` samples: for each, a numba kernel
    fills the (chunk, n_modes) block of the requested modal quantity by the
    exact one-step propagator (re-anchored on the closed form every
    `anchor_every` samples and inside the force window), and one GEMM with the
    modal observation rows ``C @ [phi0, phi]`` writes the (n_obs, chunk)
    output. Memory is O(n_modes * chunk), cost O(n_modes * n_t * (1 +
    n_obs)), independent of the mesh once the rows are projected.

    Parameters
    ----------
    basis : ModalBasis
    load : Load or None
    C : array_like or sparse, shape (n_obs, n_dofs), or SensorSet
        Observation rows (e.g. ``SensorSet.C``, 3 rows per sensor); a
        `modalsuper.sensors.SensorSet` is accepted as is.
    t0 : float
        First sample time, s.
    dt : float
        Step, s (> 0).
    n_t : int
        Number of samples.
    quantity : {"displacement", "velocity", "acceleration"}
    v0, u0, model, modes, q_init, qd_init, max_error
        As in `modal_response`.
    anchor_every : int, optional
        Re-anchoring interval, samples (1 .. 1024).
    chunk : int, optional
        Samples per GEMM block (a multiple of `anchor_every`; default
        `anchor_every`).
    projection : {"blas", "numba"}, optional
        ``"blas"``: one BLAS GEMM per chunk (fastest on an idle machine; under
        CPU contention a multi-threaded OpenBLAS can be many times slower, set
        ``OPENBLAS_NUM_THREADS=1``). ``"numba"``: a single-threaded numba
        loop (`_kernels.project_block`), deterministic, about 2x the BLAS
        single-thread time.
    rigid : bool, optional
        False: the H0 columns of the modal observation rows are zeroed, so
        ``y`` is the elastic part alone (the rigid-body motion removed
        exactly, not by filtering).

    Returns
    -------
    Observation
        ``y`` of shape (n_obs, n_t).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.modal.basis import ModalBasis
    >>> from modalsuper.response.modal import observe
    >>> basis = ModalBasis(omega=np.array([2.0]), phi=np.array([[0.0], [1.0]]),
    ...                    phi0=np.array([[1.0], [0.0]]), rigid_labels=("x",),
    ...                    mode_numbers=np.array([1]))
    >>> obs = observe(basis, None, np.eye(2), 0.0, 0.5, 4, "displacement",
    ...               q_init=[1.0, 1.0], qd_init=[0.1, 0.0])
    >>> np.allclose(obs.y[1], np.cos(2.0 * obs.t)), np.allclose(obs.y[0], 1 + 0.1 * obs.t)
    (True, True)
    """
    if quantity not in QUANTITIES:
        raise InputError(f"quantity must be one of {list(QUANTITIES)}, got {quantity!r}")
    t0 = float(t0)
    dt = float(dt)
    if not np.isfinite(t0):
        raise InputError(f"t0 must be finite, got {t0!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a finite step > 0 in s, got {dt!r}")
    if isinstance(n_t, bool) or int(n_t) != n_t or n_t < 1:
        raise InputError(f"n_t must be a positive integer, got {n_t!r}")
    n_t = int(n_t)
    if isinstance(anchor_every, bool) or int(anchor_every) != anchor_every or not (
            1 <= anchor_every <= kern.ANCHOR_EVERY):
        raise InputError(f"anchor_every must be an integer in 1..{kern.ANCHOR_EVERY}, "
                         f"got {anchor_every!r}")
    anchor_every = int(anchor_every)
    chunk = anchor_every if chunk is None else chunk
    if isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1 or chunk % anchor_every:
        raise InputError(f"chunk must be a positive multiple of anchor_every={anchor_every}, "
                         f"got {chunk!r}")
    chunk = int(chunk)
    if projection not in ("blas", "numba"):
        raise InputError(f'projection must be "blas" or "numba", got {projection!r}')
    S = _prepare(basis, load, u0=u0, v0=v0, q_init=q_init, qd_init=qd_init, model=model,
                 modes=modes, max_error=max_error)
    Cm = np.ascontiguousarray(_modal_rows(basis, S["sel"], C))
    if not rigid:
        Cm[:, :basis.phi0.shape[1]] = 0.0
    y = _observe_modal(S, Cm, t0, dt, n_t, QUANTITIES[quantity], anchor_every, chunk,
                       projection)
    info = S["info"]
    info["nyquist_hz"] = 0.5 / dt
    _check_periods(info, info["omega_max"], max(abs(t0), abs(t0 + dt * (n_t - 1))))
    y.setflags(write=False)
    return Observation(y=y, t0=t0, dt=dt, quantity=quantity, info=info,
                       sensors=C if hasattr(C, "signals") and hasattr(C, "C") else None)


def _observe_modal(S, Cm, t0, dt, n_t, code, anchor_every, chunk, projection="blas"):
    n_all = S["omega"].size
    CmT = np.ascontiguousarray(Cm.T)
    y = np.empty((Cm.shape[0], n_t))
    X = np.empty((min(chunk, n_t), n_all))
    sq = np.empty(n_all)
    sv = np.empty(n_all)
    for j0 in range(0, n_t, chunk):
        n = min(chunk, n_t - j0)
        Xb = X[:n]
        kern.uniform_block(S["omega"], S["q0"], S["v0"], S["p"], S["tb"], S["fb"], S["Qb"],
                           S["Vb"], t0, dt, j0, anchor_every, code, sq, sv, Xb)
        if projection == "blas":
            np.matmul(Cm, Xb.T, out=y[:, j0:j0 + n])
        else:
            kern.project_block(Xb, CmT, y, j0)
    return y
