"""Direct time integration of the full FE system: the baseline and an independent check.

`integrate(model, load, dt, n_steps, method=...)` steps the semi-discrete
equations of motion

    M u'' + K u = F g(t),    u(0) = u0,  u'(0) = v0,

of an `FEModel` on the uniform grid ``t_k = k dt`` (k = 0 .. n_steps), with
no modal decomposition at all. For a constrained model (rigid insert,
``u = T q``) the reduced system ``T^T M T q'' + T^T K T q = T^T F g`` is
integrated and the results are expanded with T. The closed form of
`modalsuper.response.modal` with *all* modes of a dense eigen-solve
(`semi_discrete_basis`) is the exact solution of the same semi-discrete
system, so the two must agree up to the integrator's error, O(dt^2).

Methods
-------
One implicit family, the generalised-alpha scheme of Chung & Hulbert (1993)
with parameters (alpha_m, alpha_f, beta, gamma), and one explicit scheme:

``"newmark"``
    Average acceleration: beta = 1/4, gamma = 1/2, alpha_m = alpha_f = 0.
    Unconditionally stable, no numerical damping, period error
    ``(omega dt)^2 / 12``.
``"hht"``
    Hilber-Hughes-Taylor: alpha_m = 0, alpha_f = (1 - rho_inf) / (1 +
    rho_inf) (Hilber's alpha = -alpha_f, in [-1/3, 0]), gamma = 1/2 +
    alpha_f, beta = (1 + alpha_f)^2 / 4; rho_inf in [1/2, 1], default 0.9.
``"generalized-alpha"``
    alpha_m = (2 rho_inf - 1) / (rho_inf + 1), alpha_f = rho_inf / (rho_inf
    + 1), gamma = 1/2 - alpha_m + alpha_f, beta = (1 - alpha_m +
    alpha_f)^2 / 4; rho_inf in [0, 1], default 0.8.
``"central-difference"``
    Explicit, beta = 0, gamma = 1/2 (the velocity form, velocities at the
    step times); lumped mass by default; stable for dt <= 2 / omega_max.

rho_inf is the spectral radius for ``omega dt -> infinity`` (1: no
numerical damping; HHT and generalised-alpha with rho_inf = 1 give Newmark's
u and v, to rounding). All four are second order in dt (tested: log-log
slopes 1.97..2.00 once ``omega_max dt <= 0.4``).

Every method is written in the acceleration form: with the predictors
``u~ = u_n + dt v_n + dt^2 (1/2 - beta) a_n`` and ``v~ = v_n + dt (1 - gamma)
a_n``,

    S a_n+1 = (1 - alpha_f) f_n+1 + alpha_f f_n - alpha_m M a_n
              - K ((1 - alpha_f) u~ + alpha_f u_n),
    S = (1 - alpha_m) M + (1 - alpha_f) beta dt^2 K,

then ``u_n+1 = u~ + beta dt^2 a_n+1``, ``v_n+1 = v~ + gamma dt a_n+1``.
S is ``(1 - alpha_f) beta dt^2`` times the usual effective matrix
``M / (beta' dt^2) + K``: symmetric positive definite even though K is
singular for a free body, because M is. It is factorised once
(`modalsuper.linalg.factorize_spd`) and the factor reused for every step;
the acceleration form avoids the cancellation of ``(u_n+1 - u_n) / (beta
dt^2)`` when the rigid displacement grows large. The initial acceleration
``a_0 = M^-1 (f_0 - K u_0)`` needs one more factorisation (of M), skipped
when its right-hand side is zero. For central difference S is M itself:
diagonal when lumped (no factorisation at all).

Force sampling
--------------
The force is ``F g(t_k)`` at the step times (and the alpha-weighted
combination of two step values, never g between steps). By default g is the
piecewise-linear interpolant `history.piecewise_linear()` -- exactly the
function the closed form of `modalsuper.response.modal` is exact for -- so that a
comparison measures the integrator alone; ``exact_history=True`` samples the
smooth shape ``history.value`` instead (they differ by at most
``tolerances.PL_MAX_ERROR`` of the peak). A history with a jump (a
rectangle) makes every scheme first order unless the jump falls on a step.

Lumped mass
-----------
`lumped_mass` (`modalsuper.fem.mass`): row sums for P1, HRZ lumping for P2,
positive and keeping every cell's mass. With a rigid insert the reduced
lumped mass ``T^T M_L T`` is diagonal except for the small dense block of the
insert's free motions (factorised, cheap).

Central difference integrates the *lumped* semi-discrete system: it
converges at second order to the closed form of the lumped system
(`semi_discrete_basis(model, mass="lumped")`), not to the consistent one
(``mass="consistent"`` gives central difference on the consistent M, one
factorisation of M).

Stability of central difference
-------------------------------
Stable for ``dt <= 2 / omega_max`` with omega_max the largest frequency of
``(K, M)``. `estimate_omega_max` runs power iterations on ``M^-1 K``; the
Rayleigh quotient bounds omega_max from below, so the check raises
`StabilityError` when ``dt > safety * 2 / omega_est`` (default safety
`CD_SAFETY`), the margin covering the estimate's shortfall (measured at
most 0.3 % after `POWER_ITERATIONS` iterations on P1 and P2 box meshes of
243 to 975 DOFs).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Optional

import numpy as np
import scipy.sparse as sp

from ..linalg import factorize_spd
from ..loads import Load
from ..fem.mass import lumped_mass
from ..modal.basis import ModalBasis, m_orthonormalize

__all__ = ["integrate", "DirectResult", "StabilityError", "METHODS", "QUANTITIES",
           "method_parameters", "lumped_mass", "estimate_omega_max", "semi_discrete_basis",
           "CD_SAFETY", "POWER_ITERATIONS", "terminal_progress"]

log = logging.getLogger(__name__)

#: Names accepted by ``integrate(method=...)``.
METHODS = ("newmark", "hht", "generalized-alpha", "central-difference")

#: Aliases of the method names.
_ALIASES = {"generalised-alpha": "generalized-alpha", "genalpha": "generalized-alpha",
            "hht-alpha": "hht", "cd": "central-difference", "central_difference":
            "central-difference", "generalized_alpha": "generalized-alpha"}

#: Quantities the observation rows can record.
from ..conventions import QUANTITIES  # noqa: E402  (re-exported)

from ..tolerances import CD_SAFETY  # noqa: E402 (defined in tolerances.py)

#: Power iterations of `estimate_omega_max` by default.
POWER_ITERATIONS = 60

from ..tolerances import REPRESENT_RTOL  # noqa: E402 (defined in tolerances.py)
from ..errors import InputError, InputTypeError, ModalsuperError


class StabilityError(ModalsuperError, ValueError):
    """The time step exceeds the stability limit of the explicit scheme."""


# -- validation helpers ---------------------------------------------------------------
def _positive_real(name, value, unit=""):
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise InputTypeError(f"{name} must be a real number{unit and ' in ' + unit}, got {value!r}")
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise InputError(f"{name} must be finite and > 0{unit and ' ' + unit}, got {value!r}")
    return v


def _positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, (Integral, np.integer)) or value < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _method_name(method):
    if not isinstance(method, str):
        raise InputTypeError(f"method must be a string, one of {METHODS}, got {method!r}")
    m = _ALIASES.get(method.lower(), method.lower())
    if m not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    return m


def method_parameters(method, rho_inf=None) -> dict:
    """The generalised-alpha parameters of a method.

    Parameters
    ----------
    method : str
        One of `METHODS`.
    rho_inf : float, optional
        Spectral radius at infinite ``omega dt``: in [1/2, 1] for "hht"
        (default 0.9, Hilber's alpha = -0.0526), in [0, 1] for
        "generalized-alpha" (default 0.8); a TypeError for "newmark" and
        "central-difference", which have none.

    Returns
    -------
    dict
        ``method, alpha_m, alpha_f, beta, gamma, rho_inf`` (rho_inf 1 for
        Newmark, None for central difference).

    Examples
    --------
    >>> from modalsuper.response.direct import method_parameters
    >>> p = method_parameters("generalized-alpha", rho_inf=1.0)
    >>> p["alpha_m"], p["alpha_f"], p["beta"], p["gamma"]
    (0.5, 0.5, 0.25, 0.5)
    """
    m = _method_name(method)
    if m in ("newmark", "central-difference"):
        if rho_inf is not None:
            raise InputTypeError(f"rho_inf applies to 'hht' and 'generalized-alpha', not {m!r}")
        if m == "newmark":
            return dict(method=m, alpha_m=0.0, alpha_f=0.0, beta=0.25, gamma=0.5, rho_inf=1.0)
        return dict(method=m, alpha_m=0.0, alpha_f=0.0, beta=0.0, gamma=0.5, rho_inf=None)
    lo = 0.5 if m == "hht" else 0.0
    if rho_inf is None:
        rho_inf = 0.9 if m == "hht" else 0.8
    if isinstance(rho_inf, bool) or not isinstance(rho_inf, (Real, np.floating, np.integer)):
        raise InputTypeError(f"rho_inf must be a real number in [{lo}, 1], got {rho_inf!r}")
    r = float(rho_inf)
    if not lo <= r <= 1.0:
        raise InputError(f"rho_inf must be in [{lo}, 1] for {m!r}, got {rho_inf!r}")
    if m == "hht":
        af = (1.0 - r) / (1.0 + r)
        return dict(method=m, alpha_m=0.0, alpha_f=af, beta=0.25 * (1.0 + af) ** 2,
                    gamma=0.5 + af, rho_inf=r)
    am, af = (2.0 * r - 1.0) / (r + 1.0), r / (r + 1.0)
    return dict(method=m, alpha_m=am, alpha_f=af, beta=0.25 * (1.0 - am + af) ** 2,
                gamma=0.5 - am + af, rho_inf=r)


def _mass_matrix(model, mass):
    """Nodal mass (sparse) and reduced mass of the chosen kind."""
    if mass == "consistent":
        M = model.M
        M_r = model.reduced()[1]
    else:
        M = sp.diags(lumped_mass(model)).tocsr()
        if model.T is None:
            M_r = M
        else:
            T = model.T
            M_r = (T.T @ (M @ T)).tocsr()
            M_r = 0.5 * (M_r + M_r.T)
            M_r.eliminate_zeros()
    return M, sp.csr_matrix(M_r)


class _DiagSolve:
    backend = "diagonal"

    def __init__(self, d):
        self.inv = 1.0 / d

    def solve(self, b):
        return self.inv * b


def _mass_solver(M_r, backend):
    d = M_r.diagonal()
    if (M_r - sp.diags(d)).count_nonzero() == 0:
        return _DiagSolve(d)
    return factorize_spd(M_r, backend=backend)


# -- stability --------------------------------------------------------------------------
def estimate_omega_max(model, *, mass="lumped", n_iter=POWER_ITERATIONS, seed=0,
                       backend=None) -> float:
    """Largest circular frequency of ``(K, M)``, by power iterations on ``M^-1 K``.

    Parameters
    ----------
    model : FEModel
        Free or constrained (the reduced system).
    mass : {"lumped", "consistent"}, optional
    n_iter : int, optional
        Power iterations (>= 1).
    seed : int, optional
        Seed of the random start vector.
    backend : str, optional
        `factorize_spd` backend for a non-diagonal mass.

    Returns
    -------
    float
        ``sqrt`` of the last Rayleigh quotient, rad/s: a lower bound of the
        true omega_max (within 0.3 % after the default iterations on the
        box meshes of the tests).
    """
    if mass not in ("lumped", "consistent"):
        raise InputError(f"mass must be 'lumped' or 'consistent', got {mass!r}")
    n_iter = _positive_int("n_iter", n_iter)
    K_r = model.reduced()[0]
    _, M_r = _mass_matrix(model, mass)
    return _power(K_r, M_r, _mass_solver(M_r, backend), n_iter, seed)


def _power(K, M, Msolve, n_iter, seed):
    x = np.random.default_rng(seed).standard_normal(K.shape[0])
    lam = 0.0
    for _ in range(n_iter):
        x = Msolve.solve(K @ x)
        Mx = M @ x
        nrm = float(np.sqrt(x @ Mx))
        if nrm == 0.0:
            return 0.0
        x /= nrm
        lam = float(x @ (K @ x))
    return float(np.sqrt(max(lam, 0.0)))


# -- the result ------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DirectResult:
    """Output of `integrate`, time on the last axis.

    Attributes
    ----------
    t : ndarray, shape (n_out,)
        Output times ``k dt`` for ``k = 0, output_every, 2 output_every ...``
        up to n_steps, s.
    y : ndarray, shape (n_obs, n_out), or None
        The observed `quantity` through the rows C (m, m/s or m/s^2 per unit
        row weight); None when no C was given.
    quantity : str
    steps : ndarray of int, shape (k,)
        Step indices of the saved full fields (``t = steps * dt``).
    u, v, a : ndarray, shape (n_dofs, k)
        Nodal displacement (m), velocity (m/s) and acceleration (m/s^2) at
        `steps` (expanded with T for a constrained model). For the
        generalised-alpha family ``a`` is the algorithmic acceleration
        (second-order accurate only for Newmark and central difference).
    dt : float
        Step, s.
    n_steps : int
    info : dict
        ``method, alpha_m, alpha_f, beta, gamma, rho_inf, mass, backend``,
        timings ``factorize_s`` (effective matrix and, when needed, M for
        a_0), ``step_s`` (the time loop), and for central difference
        ``omega_max_est`` (rad/s) and ``dt_limit`` (s, ``2 / omega_est``).
    """

    t: np.ndarray
    y: Optional[np.ndarray]
    quantity: str
    steps: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    dt: float
    n_steps: int
    info: dict = field(default_factory=dict)

    @property
    def n_t(self) -> int:
        """Number of output times."""
        return self.t.size


# -- input handling --------------------------------------------------------------------
def _history_samples(load, t, exact_history, max_error):
    if load is None:
        return np.zeros(t.size)
    h = load.history
    if exact_history:
        g = np.asarray(h.value(t), dtype=np.float64)
        start = float(h.start)
    else:
        pl = h.piecewise_linear(max_error=max_error)
        g = np.asarray(pl.value(t), dtype=np.float64)
        start = float(pl.t[0])
    if start < 0:
        raise InputError(f"the load starts at t={start!r} s < 0; the initial conditions are at "
                         "t = 0, so the force must vanish before 0 (shift the load)")
    return np.ascontiguousarray(np.broadcast_to(g, t.shape), dtype=np.float64)


def _initial_q(model, name, x):
    """Reduced coordinates of a nodal (or reduced) initial field."""
    n_q, n_dofs = model.n_q, model.n_dofs
    if x is None:
        return np.zeros(n_q)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or x.size not in (n_dofs, n_q) or not np.all(np.isfinite(x)):
        shapes = f"({n_dofs},)" if n_q == n_dofs else f"({n_dofs},) nodal or ({n_q},) reduced"
        raise InputError(f"{name} must be a finite 1-D field of shape {shapes}, got "
                         f"{x.shape}")
    if model.T is None:
        return x.copy()
    if x.size == n_q and n_q != n_dofs:
        return x.copy()
    q = model.constraint.restrict(model.body, x, model.T)
    scale = float(np.abs(x).max())
    res = float(np.abs(model.T @ q - x).max())
    if res > REPRESENT_RTOL * max(scale, np.finfo(float).tiny):
        raise InputError(
            f"{name} is not a motion the rigid insert allows: max |T q - {name}| = {res:.3g} "
            f"(of max |{name}| = {scale:.3g}); the insert nodes must move rigidly with "
            f"its free motions {model.constraint.free}")
    return q


def observation_rows(model, C, name="C"):
    """Observation rows over the model's coordinates (``C T`` with an insert), checked.

    Parameters
    ----------
    model : FEModel
    C : array_like, sparse or SensorSet, shape (n_obs, n_dofs), or None
    name : str, optional
        The parameter's name in the error message.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n_obs, n_q), or None
    """
    if C is None:
        return None
    C = getattr(C, "C", C)  # a SensorSet
    n_dofs = model.n_dofs
    if sp.issparse(C):
        C = sp.csr_matrix(C, dtype=np.float64)
        ok = np.all(np.isfinite(C.data))
    else:
        try:
            C = np.asarray(C, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be a matrix of shape (n_obs, {n_dofs}), got "
                             f"{C!r}") from None
        if C.ndim == 1:
            C = C[None]
        ok = bool(np.all(np.isfinite(C)))
        C = sp.csr_matrix(C) if C.ndim == 2 else C
    if C.ndim != 2 or C.shape[1] != n_dofs or C.shape[0] < 1 or not ok:
        raise InputError(f"{name} must be finite rows of shape (n_obs, {n_dofs}) (or a "
                         f"SensorSet), got shape {C.shape}")
    return C if model.T is None else sp.csr_matrix(C @ model.T)


def _save_indices(save_steps, n_steps):
    if save_steps is None:
        return np.zeros(0, dtype=np.int64)
    s = np.atleast_1d(np.asarray(save_steps))
    if s.size == 0:
        return np.zeros(0, dtype=np.int64)
    if s.ndim != 1 or not np.issubdtype(s.dtype, np.integer):
        raise InputTypeError(f"save_steps must be a sequence of step indices (ints), got "
                        f"{save_steps!r}")
    bad = (s < -(n_steps + 1)) | (s > n_steps)
    if bad.any():
        raise InputError(f"save_steps must be in -{n_steps + 1}..{n_steps} (n_steps="
                         f"{n_steps}), got {s[bad][:3].tolist()}")
    return np.unique(np.where(s < 0, s + n_steps + 1, s)).astype(np.int64)


# -- the integrator ---------------------------------------------------------------------
def terminal_progress(stream=None):
    """A ``progress(message)`` that redraws one line on a terminal (the package's one
    progress signature: a callable taking a message string).

    Silent when `stream` (default ``sys.stderr``) is not a terminal, so that
    logs and non-interactive runs stay clean. A message ending in ``"done"``
    ends the line.
    """
    import sys
    import time

    stream = sys.stderr if stream is None else stream
    if not stream.isatty():
        return lambda message: None
    t0 = time.perf_counter()

    def show(message):
        end = "\n" if str(message).endswith("done") else ""
        stream.write(f"\r  {message} ({time.perf_counter() - t0:6.1f} s){end}")
        stream.flush()
    return show


def integrate(model, load, dt, n_steps, *, method="newmark", rho_inf=None, u0=None, v0=None,
              C=None, quantity="velocity", output_every=1, save_steps=None, mass=None,
              exact_history=False, max_error=None, check_stability=True, safety=CD_SAFETY,
              power_iterations=POWER_ITERATIONS, backend=None, progress=None,
              progress_every=None) -> DirectResult:
    """Integrate ``M u'' + K u = F g(t)`` in time on the full FE system.

    Parameters
    ----------
    model : FEModel
        Free or with a rigid insert (the reduced system is integrated).
    load : Load or None
        ``F`` of shape (n_dofs,); g sampled at the step times (module
        docstring). None: free vibration from u0, v0.
    dt : float
        Time step, s (> 0).
    n_steps : int
        Number of steps (>= 1); the last time is ``n_steps * dt``.
    method : str, optional
        One of `METHODS` (module docstring).
    rho_inf : float, optional
        For "hht" (in [1/2, 1], default 0.9) and "generalized-alpha" (in
        [0, 1], default 0.8).
    u0, v0 : array_like, shape (n_dofs,), optional
        Initial displacement (m) and velocity (m/s) at t = 0; zero by
        default. For a constrained model they must be motions that the
        insert allows (``T q``), or be given as reduced coordinates (n_q,).
    C : array_like or sparse, shape (n_obs, n_dofs), or SensorSet, optional
        Observation rows (e.g. ``SensorSet.C``).
    quantity : {"displacement", "velocity", "acceleration"}, optional
        What the rows observe.
    output_every : int, optional
        Record the rows every this many steps (>= 1).
    save_steps : sequence of int, optional
        Step indices (0 .. n_steps, negative from the end) at which the full
        nodal u, v, a are returned.
    mass : {"consistent", "lumped"}, optional
        Default: "lumped" for central difference, "consistent" otherwise.
    exact_history : bool, optional
        Sample the smooth history instead of its piecewise-linear
        interpolant (the function the closed form integrates).
    max_error : float, optional
        Interpolant tolerance, as in `modalsuper.response.modal.modal_response`.
    check_stability : bool, optional
        Central difference: estimate omega_max and raise `StabilityError`
        beyond the limit (set False only to watch an unstable run grow).
    safety : float, optional
        In (0, 1]: the largest allowed step is ``safety * 2 / omega_est``.
    power_iterations : int, optional
        Iterations of the omega_max estimate.
    backend : str, optional
        `factorize_spd` backend.
    progress : callable or True, optional
        ``progress(message)`` every `progress_every` steps (default about
        1 % of the run) and after the last step, with the message
        ``"direct integration: step k/n_steps (p %)"`` (``"... done"`` at the
        end); True draws it on a terminal (`terminal_progress`; silent
        otherwise).
    progress_every : int, optional

    Returns
    -------
    DirectResult

    Raises
    ------
    StabilityError
        Central difference with ``dt > safety * 2 / omega_est``.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.response.direct import integrate
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import Haversine, Load, PointForce
    >>> model = FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=(4, 1, 1)),
    ...                           Material(E=1e6, nu=0.3, rho=1000.0))
    >>> load = Load.build(model.body, PointForce((0.0, 0.1, 0.1)), (1, 0, 0),
    ...                   Haversine(0.0, 0.01, impulse=1.0))
    >>> r = integrate(model, load, 1e-3, 50, save_steps=[-1])
    >>> p = model.M @ r.v[:, 0]  # linear momentum after the pulse: the impulse
    >>> round(float(p[0::3].sum()), 6)
    1.0
    """
    dt = _positive_real("dt", dt, "s")
    n_steps = _positive_int("n_steps", n_steps)
    output_every = _positive_int("output_every", output_every)
    par = method_parameters(method, rho_inf)
    m = par["method"]
    explicit = m == "central-difference"
    if mass is None:
        mass = "lumped" if explicit else "consistent"
    if mass not in ("lumped", "consistent"):
        raise InputError(f"mass must be 'lumped' or 'consistent', got {mass!r}")
    if quantity not in QUANTITIES:
        raise InputError(f"quantity must be one of {QUANTITIES}, got {quantity!r}")
    if isinstance(safety, bool) or not isinstance(safety, (Real, np.floating, np.integer)):
        raise InputTypeError(f"safety must be a real number in (0, 1], got {safety!r}")
    safety = float(safety)
    if not 0.0 < safety <= 1.0:
        raise InputError(f"safety must be in (0, 1], got {safety!r}")
    power_iterations = _positive_int("power_iterations", power_iterations)
    if progress is True:
        progress = terminal_progress()
    if progress is not None and not callable(progress):
        raise InputTypeError(f"progress must be callable(message) or True, got {progress!r}")
    if progress_every is None:
        progress_every = max(1, n_steps // 100)
    progress_every = _positive_int("progress_every", progress_every)
    if not hasattr(model, "reduced") or not hasattr(model, "K"):
        raise InputTypeError(f"model must be an FEModel, got {type(model).__name__}")
    if load is not None:
        if not isinstance(load, Load):
            raise InputTypeError(f"load must be a Load or None, got {type(load).__name__}")
        if load.F.size != model.n_dofs:
            raise InputError(f"load.F has {load.F.size} entries, the model {model.n_dofs} DOFs")
    q0 = _initial_q(model, "u0", u0)
    qd0 = _initial_q(model, "v0", v0)
    Cq = observation_rows(model, C)
    saves = _save_indices(save_steps, n_steps)
    steps = np.arange(n_steps + 1, dtype=np.float64)
    t_all = steps * dt
    g = _history_samples(load, t_all, exact_history, max_error)
    T = model.T
    Fq = np.zeros(model.n_q) if load is None else (
        np.array(load.F) if T is None else np.asarray(T.T @ load.F))

    K_r = model.reduced()[0]
    _, M_r = _mass_matrix(model, mass)
    info = dict(par, mass=mass, n_q=int(model.n_q))
    t0 = time.perf_counter()
    am, af, beta, gamma = par["alpha_m"], par["alpha_f"], par["beta"], par["gamma"]
    if explicit:
        Msolve = _mass_solver(M_r, backend)
        S_solve = Msolve
        w = _power(K_r, M_r, Msolve, power_iterations, 0)  # cheap: always reported
        info["omega_max_est"] = w
        info["dt_limit"] = 2.0 / w if w > 0 else np.inf
        if check_stability and dt > safety * info["dt_limit"]:
            raise StabilityError(
                f"dt={dt!r} s exceeds the central-difference stability limit: 2 / "
                f"omega_max = {info['dt_limit']:.6g} s (omega_max ~ {w:.6g} rad/s by "
                f"{power_iterations} power iterations, {mass} mass), times safety="
                f"{safety} = {safety * info['dt_limit']:.6g} s; use a smaller dt or an "
                "implicit method")
    else:
        S = ((1.0 - am) * M_r + ((1.0 - af) * beta * dt * dt) * K_r).tocsc()
        S_solve = factorize_spd(S, backend=backend)
        Msolve = None
    info["backend"] = getattr(S_solve, "backend", "?")
    # initial acceleration from the equation of motion
    r0 = Fq * g[0] - K_r @ q0
    if np.any(r0 != 0.0):
        if Msolve is None:
            Msolve = _mass_solver(M_r, backend)
        a = Msolve.solve(r0)
    else:
        a = np.zeros(model.n_q)
    info["factorize_s"] = time.perf_counter() - t0

    n_out = n_steps // output_every + 1
    y = None if Cq is None else np.empty((Cq.shape[0], n_out))
    keep = {int(k): i for i, k in enumerate(saves)}
    U = np.empty((model.n_q, saves.size))
    V = np.empty_like(U)
    A = np.empty_like(U)
    which = QUANTITIES.index(quantity)

    u, v = q0.copy(), qd0.copy()

    def record(k, u, v, a):
        if y is not None and k % output_every == 0:
            y[:, k // output_every] = Cq @ (u, v, a)[which]
        j = keep.get(k)
        if j is not None:
            U[:, j], V[:, j], A[:, j] = u, v, a

    t1 = time.perf_counter()
    record(0, u, v, a)
    c_u, c_v, c_a = dt, dt * dt * (0.5 - beta), dt * (1.0 - gamma)
    b2, g1 = beta * dt * dt, gamma * dt
    Fq_nz = np.any(Fq != 0.0)
    for k in range(1, n_steps + 1):
        ut = u + c_u * v + c_v * a
        vt = v + c_a * a
        if af == 0.0:
            rhs = -(K_r @ ut)
            gk = g[k]
        else:
            rhs = -(K_r @ ((1.0 - af) * ut + af * u))
            gk = (1.0 - af) * g[k] + af * g[k - 1]
        if Fq_nz and gk != 0.0:
            rhs += gk * Fq
        if am != 0.0:
            rhs -= am * (M_r @ a)
        a = S_solve.solve(rhs)
        u = ut + b2 * a
        v = vt + g1 * a
        record(k, u, v, a)
        if progress is not None and (k % progress_every == 0 or k == n_steps):
            progress(f"direct integration: step {k}/{n_steps} ({100 * k / n_steps:5.1f} %)"
                     + (", done" if k == n_steps else ""))
    info["step_s"] = time.perf_counter() - t1

    if T is not None:
        U, V, A = (np.asarray(T @ X) for X in (U, V, A))
    out_t = t_all[::output_every][:n_out]
    for arr in (out_t, U, V, A) + ((y,) if y is not None else ()):
        arr.setflags(write=False)
    return DirectResult(t=out_t, y=y, quantity=quantity, steps=saves, u=U, v=V, a=A, dt=dt,
                        n_steps=n_steps, info=info)


# -- the semi-discrete reference ------------------------------------------------------------
def semi_discrete_basis(model, *, mass="consistent"):
    """Every mode of the model by a dense eigen-solve: the exact semi-discrete reference.

    With all modes, `modalsuper.response.modal.modal_response` is the exact
    solution of the semi-discrete system that `integrate` steps (up to
    rounding, and the piecewise-linear force). Dense LAPACK: for small
    models only (a few thousand reduced DOFs; memory ``8 n_q^2`` bytes per
    matrix).

    Parameters
    ----------
    model : FEModel
    mass : {"consistent", "lumped"}, optional
        The mass matrix of the system ("lumped": `lumped_mass`, the system
        central difference integrates by default).

    Returns
    -------
    basis : ModalBasis
        H0 built from geometry (`modalsuper.modal.basis.rigid_basis` motions),
        all ``n_q - n_rigid`` elastic modes, M-orthonormal for the chosen
        nodal mass.
    M : scipy.sparse matrix, shape (n_dofs, n_dofs)
        That nodal mass matrix (pass an object with ``.M = M`` as `model` to
        `modal_response` to project nodal initial conditions with it).
    """
    if mass not in ("lumped", "consistent"):
        raise InputError(f"mass must be 'lumped' or 'consistent', got {mass!r}")
    M, M_r = _mass_matrix(model, mass)
    R, labels = model.rigid_modes_free()
    Rq = R if model.T is None else model.constraint.restrict(model.body, R, model.T)
    basis = ModalBasis.dense(model, model.reduced()[0], M_r, m_orthonormalize(Rq, M_r),
                             tuple(labels),
                             info={"solver": f"dense eigh (LAPACK), {mass} mass", "mass": mass})
    return basis, M
