"""Explicit central difference with a penalty rigid wall: the independent check of the modal contact.

`integrate_penalty_wall(model, wall, t_end)` steps the full finite-element
system of a free body (or of a body with a rigid insert, in its reduced
coordinates ``u = T q``) that flies at ``-speed * normal`` into a rigid plane,

    M_L u'' + K u = f_c(u),    u(0) = 0,  u'(0) = -speed * normal,

with the HRZ-lumped diagonal mass M_L (`lumped_mass`), no modal
decomposition and no factorisation: the kind of run LS-DYNA makes. It is the
baseline the modal contact solver is compared with; the two share nothing
but the `FEModel`.

The wall
--------
The plane is ``normal . x = d`` with ``d = min_i normal . x_i - gap`` (the
nearest node starts `gap` metres away). The gap of node i is ``g_i =
normal . (x_i + u_i) - d``; every node with ``g_i < 0`` feels the penalty
force ``-k_i g_i`` along ``+normal`` (frictionless, small deformation, gaps
from the undeformed geometry). All nodes are checked at every step (one
sparse product of three entries per node, cheap next to ``K u``).

Penalty stiffness
-----------------
``k_i = alpha * m_i * omega_K^2``, with m_i the lumped mass of node i,
omega_K the largest circular frequency of ``(K, M_L)`` (`estimate_omega_max`,
power iterations; ``2 / omega_K`` is the stable step of the body without the
wall) and alpha the dimensionless `PenaltyWall.stiffness` (default
`DEFAULT_STIFFNESS`). This is LS-DYNA's mass-based "soft constraint"
(SOFT = 1: ``k = SOFSCL m / dt^2``) written with the body's own stable step;
it was chosen over the segment-based ``f K_bulk A^2 / V`` because it makes
the price of the penalty exact and mesh-independent: by Weyl's inequality
(the springs add ``k_i / m_i`` on the diagonal of ``M_L^-1 K``; in reduced
coordinates the Rayleigh quotient of ``T^T K_p T`` over ``T^T M_L T`` is
bounded by its nodal maximum)

    omega_max^2  <=  omega_K^2 + max_i k_i / m_i  =  (1 + alpha) omega_K^2.

Every node on its wall spring alone rings at ``omega_p = sqrt(alpha)
omega_K``. On the P2 rods of the tests the springs of the end face sum to
9-15 ``alpha E A / h_x`` (h_x the element length; LS-DYNA's default ``0.1
K_bulk A^2 / V`` is about ``0.03 E A / h`` for nu = 0). A stiffer wall
(larger alpha) converges to the rigid wall (per tenfold alpha the
penetration falls 3.5-5 fold, the springs' extra contact time about tenfold)
at the price of ``sqrt(alpha)`` more steps.

The step
--------
``dt = min(safety * 2 / omega_max, resolution / omega_p)`` by default,
rounded down so that a whole number of steps ends on `t_end`. The second
bound is the one that usually acts: a node that hits its spring between two
steps gains or loses energy, and the error grows fast once ``omega_p dt``
passes about 0.5 (P2 rod 20 x 2 x 2, alpha = 1: energy after / before - 1
is 6e-3 at ``omega_p dt = 1``, 2e-4 at 0.4, 2e-5 at 0.125, about ``dt^2``;
on 20 x 1 x 1 it is 0.11 at 0.9 of the bare stability limit). LS-DYNA's default SOFSCL = 0.1 is
``omega_p dt = 0.32``. A given dt must be at most
``CD_SAFETY`` times the stability limit (`StabilityError` otherwise).

The scheme
----------
Central difference in the velocity form (step-time velocities), explicit::

    q_n+1 = q_n + dt v_n + dt^2 / 2 a_n,
    a_n+1 = M_r^-1 (W^T lambda(q_n+1) - K_r q_n+1),   lambda_i = k_i max(-g_i, 0),
    v_n+1 = v_n + dt / 2 (a_n + a_n+1),

with ``g = g0 + W q`` (W: the normal component of each node's
displacement, ``N T``). For a free body M_r = M_L is diagonal; with a rigid
insert ``T^T M_L T`` is diagonal except the small dense block of the
insert's free motions, inverted once. The loop is one numba kernel
(`modalsuper.response._penalty_kernel`): two sparse products per step (K
and the gap operator), no Python in between.

``mass="consistent"`` runs the same scheme with the consistent M (one
factorisation, one solve per step, same springs k_i; the stability limit
by power iterations on ``(K + W^T diag(k) W, M)``, every spring active, an
upper bound for any set of active springs). It is not what LS-DYNA runs,
but it integrates the semi-discrete system the modal basis is built on:
on a P2 rod one element across, the HRZ-lumped mass leaves 4 % of the speed
in transverse vibration after the impact (alpha = 1: rebound 0.958 v
against 0.996 v with the consistent mass on the same 40 x 1 x 1 mesh; 0.974
v on 20 x 2 x 2), which no refinement of alpha or dt removes
(`benchmarks/bench_penalty_wall.py`). With the consistent mass the springs
ring faster than omega_p (the consistent mass of a surface node is
smaller): keep ``resolution <= 0.4`` there (at the bare stability limit and
alpha >= 10 the energy grows by 3-15 %).

Outputs
-------
The total contact force (N, along +normal) at every saved step; the contact
episodes (maximal runs of steps with a penetrating node), each with its first
contact and separation (the zero crossings of the smallest gap, linearly
interpolated between the steps), impulse (the trapezoidal sum of the force
samples, exactly the momentum change of the scheme) and peak force; the
energies (kinetic ``1/2 v^T M v``, strain ``1/2 q^T K q``, penalty ``1/2
sum k_i g_i^2``) at the saved steps; energy before (``1/2 m speed^2``) and
after (at t_end); the centre-of-mass velocity at t_end; the largest
penetration; optional observed displacements and velocities (rows C).
A stiff penalty wall chatters: the nodes of a flat face bounce on their
springs, the total force oscillates about its mean and a flat contact shows
many short episodes near its end. Peak forces are then meaningless; use the
impulse, the first contact and last separation, and the rebound.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Optional, Tuple

import numpy as np
import scipy.sparse as sp

from ..linalg import factorize_spd
from ..tolerances import REPRESENT_RTOL
from . import _penalty_kernel as _k
from .direct import (CD_SAFETY, POWER_ITERATIONS, StabilityError, estimate_omega_max,
                     observation_rows)
from ..errors import InputError, InputTypeError, ModalsuperWarning

try:  # the lumped mass is moving to the fem stage
    from ..fem import lumped_mass
except ImportError:  # pragma: no cover - until it has moved
    from .direct import lumped_mass

__all__ = ["PenaltyWall", "ContactEpisode", "PenaltyWallResult", "integrate_penalty_wall",
           "DEFAULT_STIFFNESS", "DEFAULT_SAFETY", "DEFAULT_RESOLUTION", "MAX_STEPS"]

#: Default penalty factor alpha: ``k_i = alpha m_i omega_K^2`` (module docstring).
DEFAULT_STIFFNESS = 1.0

#: Default step: at most this fraction of the stability limit with the penalty included.
DEFAULT_SAFETY = 0.9

#: Default step: at most RESOLUTION / omega_p, omega_p = sqrt(max k_i / m_i) the
#: frequency of a node on its wall spring (module docstring).
DEFAULT_RESOLUTION = 0.4

#: `integrate_penalty_wall` refuses runs of more steps than this by default.
MAX_STEPS = 5_000_000

#: The dense block of a reduced lumped mass (the rigid insert's free motions)
#: may have at most this many rows.
_MAX_MASS_BLOCK = 64


# -- validation ---------------------------------------------------------------------------
def _real(name, value, *, allow_zero=False, unit=""):
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise InputTypeError(f"{name} must be a real number{' in ' + unit if unit else ''}, "
                        f"got {value!r}")
    v = float(value)
    ok = np.isfinite(v) and (v > 0 or (allow_zero and v == 0))
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be finite and {bound}{' ' + unit if unit else ''}, "
                         f"got {value!r}")
    return v


def _int(name, value, lo=1):
    if isinstance(value, bool) or not isinstance(value, (Integral, np.integer)) or value < lo:
        raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


# -- the wall ------------------------------------------------------------------------------
@dataclass(frozen=True)
class PenaltyWall:
    """A rigid plane met by a body in uniform flight, enforced by penalty springs.

    Parameters
    ----------
    speed : float
        Approach speed, m/s (> 0): the body starts with the uniform velocity
        ``-speed * normal``.
    normal : array_like, shape (3,), optional
        The wall's normal, pointing from the wall into the body; normalised
        on construction.
    gap : float, optional
        Distance of the nearest node from the wall at t = 0, m (>= 0).
    stiffness : float, optional
        Penalty factor alpha (dimensionless, > 0): ``k_i = alpha m_i
        omega_K^2`` (module docstring); None: `DEFAULT_STIFFNESS`. The stable
        step shrinks by ``sqrt(1 + alpha)``.

    Examples
    --------
    >>> from modalsuper.response.penalty_wall import PenaltyWall
    >>> w = PenaltyWall(2.0, normal=(-3, 0, 4))
    >>> w.normal, w.stiffness
    ((-0.6, 0.0, 0.8), 1.0)
    """

    speed: float
    normal: Tuple[float, float, float] = (1.0, 0.0, 0.0)
    gap: float = 0.0
    stiffness: Optional[float] = None

    def __post_init__(self):
        object.__setattr__(self, "speed", _real("speed", self.speed, unit="m/s"))
        n = np.asarray(self.normal, dtype=np.float64) if not isinstance(self.normal, str) \
            else np.zeros(0)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or not np.linalg.norm(n) > 0:
            raise InputError(f"normal must be 3 finite numbers, not all zero, got "
                             f"{self.normal!r}")
        n = n / np.linalg.norm(n)
        object.__setattr__(self, "normal", tuple(float(c) for c in n))
        object.__setattr__(self, "gap", _real("gap", self.gap, allow_zero=True, unit="m"))
        s = DEFAULT_STIFFNESS if self.stiffness is None else self.stiffness
        object.__setattr__(self, "stiffness", _real("stiffness", s))


# -- the result ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ContactEpisode:
    """One contact episode: a maximal run of steps with a penetrating node.

    Attributes
    ----------
    t_start : float
        First contact, s (the smallest gap's zero crossing, interpolated).
    t_end : float
        Separation, s; NaN when the body is still in contact at t_end.
    impulse : float
        Impulse of the wall on the body along +normal, N s.
    peak_force : float
        Largest total contact force of the episode, N.
    """

    t_start: float
    t_end: float
    impulse: float
    peak_force: float

    @property
    def duration(self) -> float:
        """``t_end - t_start``, s."""
        return self.t_end - self.t_start


@dataclass(frozen=True, eq=False)
class PenaltyWallResult:
    """Output of `integrate_penalty_wall`, time on the last axis.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Saved times ``k dt``, k = 0, save_every, 2 save_every, ... <= n_steps, s.
    force : ndarray, shape (n_t,)
        Total contact force of the wall on the body, along +normal, N.
    kinetic, strain, penalty : ndarray, shape (n_t,)
        Kinetic ``1/2 v^T M v``, strain ``1/2 u^T K u`` and penalty-spring
        ``1/2 sum k_i g_i^2`` energy (lumped mass), J.
    min_gap : ndarray, shape (n_t,)
        Smallest nodal gap, m (negative: penetration).
    episodes : tuple of ContactEpisode
    energy_before : float
        ``1/2 m speed^2``, J (m the total mass).
    energy_after : float
        Kinetic + strain + penalty energy at the last step, J.
    velocity_after : ndarray, shape (3,)
        Centre-of-mass velocity at the last step, m/s: the linear momentum of
        the mass matrix of the run over the total mass (``total mass *
        normal . (velocity_after - v0)`` equals the impulse to rounding).
    max_penetration : float
        Largest ``-g_i`` over all steps and nodes (0 if none), m.
    displacement, velocity : ndarray, shape (n_obs, n_t), or None
        The observation rows C applied to the nodal u (m) and v (m/s); None
        without `observe`.
    u_end, v_end : ndarray, shape (n_dofs,)
        Nodal displacement (m) and velocity (m/s) at the last step.
    dt : float
        Step, s.
    n_steps : int
    wall : PenaltyWall
    info : dict
        ``omega_K`` (rad/s, the body's estimate), ``omega_bound`` (rad/s,
        with the penalty), ``dt_limit`` (s, ``2 / omega_bound``),
        ``penalty_factor``, ``k_min``, ``k_max`` (N/m, the nodal springs),
        ``plane`` (d, m), ``mass`` (kg), ``n_q``, ``setup_s``, ``step_s``.
    """

    t: np.ndarray
    force: np.ndarray
    kinetic: np.ndarray
    strain: np.ndarray
    penalty: np.ndarray
    min_gap: np.ndarray
    episodes: Tuple[ContactEpisode, ...]
    energy_before: float
    energy_after: float
    velocity_after: np.ndarray
    max_penetration: float
    displacement: Optional[np.ndarray]
    velocity: Optional[np.ndarray]
    u_end: np.ndarray
    v_end: np.ndarray
    dt: float
    n_steps: int
    wall: PenaltyWall
    info: dict = field(default_factory=dict)

    @property
    def energy(self) -> np.ndarray:
        """Total energy at the saved times, J, shape (n_t,)."""
        return self.kinetic + self.strain + self.penalty

    @property
    def first_contact(self) -> float:
        """Start of the first episode, s (NaN without contact)."""
        return self.episodes[0].t_start if self.episodes else np.nan

    @property
    def last_separation(self) -> float:
        """End of the last episode, s (NaN without contact or still in contact)."""
        return self.episodes[-1].t_end if self.episodes else np.nan

    @property
    def contact_time(self) -> float:
        """``last_separation - first_contact``, s."""
        return self.last_separation - self.first_contact

    @property
    def impulse(self) -> float:
        """Total impulse of the wall along +normal, N s."""
        return float(sum(e.impulse for e in self.episodes))

    @property
    def rebound_speed(self) -> float:
        """Centre-of-mass speed away from the wall at the last step, ``normal . v_cm``, m/s."""
        return float(np.dot(self.wall.normal, self.velocity_after))

    @property
    def energy_ratio(self) -> float:
        """``energy_after / energy_before``."""
        return self.energy_after / self.energy_before

    @property
    def episodes_array(self) -> np.ndarray:
        """The episodes as rows ``(t_start, t_end, impulse, peak_force)``, shape (n_episodes, 4)."""
        return np.array([[e.t_start, e.t_end, e.impulse, e.peak_force] for e in self.episodes],
                        dtype=np.float64).reshape(-1, 4)


# -- pieces of the setup ---------------------------------------------------------------------
def _split_mass(M_r):
    """Diagonal part and the closed dense block of a reduced lumped mass."""
    M_r = sp.csr_matrix(M_r)
    d = M_r.diagonal().copy()
    off = (M_r - sp.diags(d)).tocoo()
    off = off.row[off.data != 0]
    blk = np.unique(off).astype(np.int64)
    if blk.size > _MAX_MASS_BLOCK:
        raise NotImplementedError(
            f"the reduced lumped mass has a coupled block of {blk.size} rows (at most "
            f"{_MAX_MASS_BLOCK} supported: the rigid insert's free motions)")
    B = M_r[blk][:, blk].toarray() if blk.size else np.zeros((0, 0))
    Binv = np.linalg.inv(B) if blk.size else np.zeros((0, 0))
    md = d.copy()
    md[blk] = 0.0
    minv = np.zeros_like(d)
    nz = md > 0
    minv[nz] = 1.0 / md[nz]
    if np.any(md[np.setdiff1d(np.arange(d.size), blk)] <= 0):
        raise InputError("the reduced lumped mass has non-positive diagonal entries")
    return md, minv, blk, np.ascontiguousarray(B), np.ascontiguousarray(Binv)


def _csr(A):
    """CSR arrays for the kernel: int32 indices (less memory traffic), float64 data."""
    A = sp.csr_matrix(A, dtype=np.float64)
    if not A.has_sorted_indices:  # a copy: csr_matrix may share the caller's arrays
        A = A.copy()
        A.sort_indices()
    it = np.int32 if max(A.nnz, A.shape[1]) < 2 ** 31 - 1 else np.int64
    return (np.ascontiguousarray(A.indptr, dtype=it), np.ascontiguousarray(A.indices, dtype=it),
            np.ascontiguousarray(A.data))


def _initial_velocity(model, wall):
    v = np.tile(-wall.speed * np.asarray(wall.normal), model.body.n_points)
    if model.T is None:
        return v
    q = model.constraint.restrict(model.body, v, model.T)
    res = float(np.abs(model.T @ q - v).max())
    if res > REPRESENT_RTOL * wall.speed:
        raise InputError(
            f"wall.normal={wall.normal} asks for a translation the rigid insert does not allow "
            f"(free motions {model.constraint.free}); use a normal along the insert's free "
            "translations")
    return q


def _episodes(f, g, dt):
    """Maximal runs of steps with a penetrating node (g < 0)."""
    on = g < 0.0
    n = on.size
    if not on.any():
        return ()
    d = np.diff(np.concatenate([[False], on, [False]]).astype(np.int8))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1  # inclusive
    w = np.ones(n)
    w[0] = w[-1] = 0.5
    out = []
    for s, e in zip(starts, ends):
        if s == 0:
            t0 = 0.0
        else:
            t0 = dt * (s - 1 + g[s - 1] / (g[s - 1] - g[s]))
        if e == n - 1:
            t1 = np.nan
        else:
            t1 = dt * (e + (-g[e]) / (g[e + 1] - g[e]))
        out.append(ContactEpisode(t_start=float(t0), t_end=float(t1),
                                  impulse=float(dt * np.dot(w[s:e + 1], f[s:e + 1])),
                                  peak_force=float(f[s:e + 1].max())))
    return tuple(out)


def _power(A, M, solve, n_iter, seed=0):
    """sqrt of the last Rayleigh quotient of power iterations on ``M^-1 A``, rad/s."""
    x = np.random.default_rng(seed).standard_normal(A.shape[0])
    lam = 0.0
    for _ in range(n_iter):
        x = solve(A @ x)
        nrm = float(np.sqrt(x @ (M @ x)))
        if nrm == 0.0:
            return 0.0
        x /= nrm
        lam = float(x @ (A @ x))
    return float(np.sqrt(max(lam, 0.0)))


def _run_consistent(q, v, dt, n_steps, save_every, K, W, g0, kpen, M, solve, C, f_step, g_step,
                    kin, strain, pen, y_u, y_v):
    """The same scheme as `_penalty_kernel.cd_penalty` with a factorised (consistent) mass."""
    WT = sp.csr_matrix(W.T)

    def accel(q):
        Ku = K @ q
        g = g0 + W @ q
        d = np.maximum(-g, 0.0)
        lam = kpen * d
        return solve(WT @ lam - Ku), Ku, float(lam.sum()), float(g.min()), 0.5 * float(lam @ d)

    a, Ku, f, gmin, ep = accel(q)
    h2, hh = 0.5 * dt * dt, 0.5 * dt
    for k in range(n_steps + 1):
        if k > 0:
            q += dt * v + h2 * a
            a_new, Ku, f, gmin, ep = accel(q)
            v += hh * (a + a_new)
            a = a_new
        f_step[k], g_step[k] = f, gmin
        if k % save_every == 0:
            s = k // save_every
            kin[s] = 0.5 * float(v @ (M @ v))
            strain[s] = 0.5 * float(q @ Ku)
            pen[s] = ep
            if C is not None:
                y_u[:, s] = C @ q
                y_v[:, s] = C @ v


# -- the integrator ------------------------------------------------------------------------------
def integrate_penalty_wall(model, wall, t_end, *, dt=None, safety=DEFAULT_SAFETY,
                           resolution=DEFAULT_RESOLUTION, save_every=1, observe=None,
                           mass="lumped", power_iterations=POWER_ITERATIONS, max_steps=MAX_STEPS,
                           backend=None) -> PenaltyWallResult:
    """A free body hits a rigid plane: central difference, lumped mass, penalty springs.

    Parameters
    ----------
    model : FEModel
        Free, or with a rigid insert (reduced coordinates ``u = T q``; the
        approach velocity must be one of the insert's free translations).
    wall : PenaltyWall
        Speed, normal, initial gap and penalty factor.
    t_end : float
        Length of the record, s (> 0); the last step lands on it.
    dt : float, optional
        Step, s (> 0), at most ``CD_SAFETY`` times the stability limit with
        the penalty included; rounded down to ``t_end / ceil(t_end / dt)``.
        Default: ``min(safety * dt_limit, resolution / omega_p)``.
    safety : float, optional
        In (0, 1]: the default step's largest fraction of the stability limit.
    resolution : float, optional
        The default step's largest ``omega_p dt`` (> 0), omega_p =
        ``sqrt(stiffness) omega_K`` the frequency of a node on its wall
        spring: the contact's energy error grows fast beyond about 0.5.
    save_every : int, optional
        Save the force, energies, gap and observations every this many
        steps (>= 1).
    observe : array_like or sparse, shape (n_obs, n_dofs), or SensorSet, optional
        Observation rows of nodal displacement and velocity.
    mass : {"lumped", "consistent"}, optional
        "lumped" (default): HRZ-lumped diagonal mass, explicit, the numba
        kernel. "consistent": the consistent M, one factorisation and one
        solve per step, the stability limit by power iterations with every
        wall spring active (the same springs k_i as "lumped").
    power_iterations : int, optional
        Iterations of the omega estimates (>= 1).
    max_steps : int, optional
        Refuse runs longer than this many steps (>= 1).
    backend : str, optional
        `modalsuper.linalg.factorize_spd` backend for ``mass="consistent"``.

    Returns
    -------
    PenaltyWallResult

    Raises
    ------
    StabilityError
        `dt` beyond ``CD_SAFETY`` times the stability limit.

    Examples
    --------
    A Saint-Venant rod (nu = 0, 10 kg) end-on at 1 m/s: the analytic contact
    time is 2 L / c0 = 0.0632 s, the impulse 2 m v = 20 N s, the rebound
    1 m/s. This coarse lumped mesh keeps 8 % of the energy in vibration:

    >>> from modalsuper.fem import FEModel, Material
    >>> from modalsuper.geometry import box_mesh
    >>> from modalsuper.response.penalty_wall import PenaltyWall, integrate_penalty_wall
    >>> model = FEModel.from_body(box_mesh(1.0, 0.1, 0.1, n=(10, 1, 1), order=2),
    ...                           Material(E=1e6, nu=0.0, rho=1000.0))
    >>> r = integrate_penalty_wall(model, PenaltyWall(speed=1.0), t_end=0.08)
    >>> round(r.contact_time, 4), round(r.impulse, 1), round(r.rebound_speed, 2)
    (0.0659, 19.6, 0.96)
    >>> round(r.energy_ratio, 3)  # a rigid wall does no work
    1.001
    """
    t0 = time.perf_counter()
    if not hasattr(model, "reduced") or not hasattr(model, "K"):
        raise InputTypeError(f"model must be an FEModel, got {type(model).__name__}")
    if not isinstance(wall, PenaltyWall):
        raise InputTypeError(f"wall must be a PenaltyWall, got {type(wall).__name__}")
    t_end = _real("t_end", t_end, unit="s")
    if dt is not None:
        dt = _real("dt", dt, unit="s")
    safety = _real("safety", safety)
    if safety > 1.0:
        raise InputError(f"safety must be in (0, 1], got {safety!r}")
    resolution = _real("resolution", resolution)
    save_every = _int("save_every", save_every)
    if mass not in ("lumped", "consistent"):
        raise InputError(f"mass must be 'lumped' or 'consistent', got {mass!r}")
    power_iterations = _int("power_iterations", power_iterations)
    max_steps = _int("max_steps", max_steps)
    Cq = observation_rows(model, observe, "observe")
    v = np.array(_initial_velocity(model, wall), dtype=np.float64)

    T = model.T
    n_nodes = model.body.n_points
    m_nodal = lumped_mass(model)
    m_node = m_nodal[0::3]
    total = float(m_node.sum())
    K_r = sp.csr_matrix(model.reduced()[0], dtype=np.float64)
    nrm = np.asarray(wall.normal)
    proj = np.asarray(model.body.points, dtype=np.float64) @ nrm
    plane = float(proj.min() - wall.gap)
    g0 = proj - plane
    N = sp.csr_matrix((np.tile(nrm, n_nodes), (np.repeat(np.arange(n_nodes), 3),
                                               np.arange(3 * n_nodes))),
                      shape=(n_nodes, 3 * n_nodes))
    W = N if T is None else sp.csr_matrix(N @ T)
    W.eliminate_zeros()
    W.sort_indices()

    omega_K = estimate_omega_max(model, mass="lumped", n_iter=power_iterations)
    kpen = wall.stiffness * m_node * omega_K ** 2
    omega_p = float(np.sqrt(wall.stiffness) * omega_K)
    if mass == "lumped":
        M_L = sp.diags(m_nodal).tocsr()
        M_r = M_L if T is None else sp.csr_matrix(T.T @ (M_L @ T))
        md, minv, blk, B, Binv = _split_mass(0.5 * (M_r + M_r.T))
        omega_bound = float(np.sqrt(omega_K ** 2 + omega_p ** 2))  # Weyl, given omega_K
        solver = "diagonal" if blk.size == 0 else f"diagonal + {blk.size}x{blk.size} block"
    else:
        M_r = sp.csr_matrix(model.reduced()[1])
        factor = factorize_spd(M_r, backend=backend)
        Kw = (K_r + W.T @ sp.diags(kpen) @ W).tocsr()
        omega_bound = _power(Kw, M_r, factor.solve, power_iterations)  # every spring active
        solver = f"consistent, {getattr(factor, 'backend', '?')}"
    dt_limit = 2.0 / omega_bound
    if dt is None:
        dt = min(safety * dt_limit, resolution / omega_p)
    elif dt > CD_SAFETY * dt_limit:
        raise StabilityError(
            f"dt={dt!r} s exceeds the stability limit with the penalty wall, 2 / omega_max = "
            f"{dt_limit:.6g} s (omega_max ~ {omega_bound:.6g} rad/s with stiffness="
            f"{wall.stiffness:g}, {mass} mass), times CD_SAFETY={CD_SAFETY} = "
            f"{CD_SAFETY * dt_limit:.6g} s; use a smaller dt or a smaller stiffness")
    n_steps = max(1, int(np.ceil(t_end / dt * (1.0 - 1e-12))))
    if n_steps > max_steps:
        raise InputError(f"t_end={t_end!r} s needs {n_steps} steps of {dt:.4g} s, more than "
                         f"max_steps={max_steps}; shorten t_end, lower the stiffness or raise "
                         "max_steps")
    dt = t_end / n_steps

    q = np.zeros(model.n_q)
    n_save = n_steps // save_every + 1
    n_obs = 0 if Cq is None else Cq.shape[0]
    f_step, g_step = np.empty(n_steps + 1), np.empty(n_steps + 1)
    kin, strain, pen = np.empty(n_save), np.empty(n_save), np.empty(n_save)
    y_u, y_v = np.empty((n_obs, n_save)), np.empty((n_obs, n_save))
    if mass == "lumped":
        K3, W3 = _csr(K_r), _csr(W)
        C3 = _csr(sp.csr_matrix((0, model.n_q)) if Cq is None else Cq)
    t1 = time.perf_counter()
    if mass == "lumped":
        _k.cd_penalty(q, v, float(dt), n_steps, save_every, *K3, *W3, g0, kpen, minv, md, blk,
                      B, Binv, *C3, f_step, g_step, kin, strain, pen, y_u, y_v)
    else:
        _run_consistent(q, v, float(dt), n_steps, save_every, K_r, W, g0, kpen, M_r,
                        factor.solve, Cq, f_step, g_step, kin, strain, pen, y_u, y_v)
    t2 = time.perf_counter()

    episodes = _episodes(f_step, g_step, dt)
    if episodes and not np.isfinite(episodes[-1].t_end):
        warnings.warn(f"the body is still in contact with the wall at t_end={t_end!r} s; "
                      "lengthen t_end for the separation and the energy after", ModalsuperWarning,
                      stacklevel=2)
    u_end = q.copy() if T is None else np.asarray(T @ q)
    v_end = v.copy() if T is None else np.asarray(T @ v)
    p_end = m_nodal * v_end if mass == "lumped" else model.M @ v_end  # the run's momentum
    v_cm = np.asarray(p_end).reshape(-1, 3).sum(axis=0) / total
    if n_steps % save_every == 0:
        e_after = kin[-1] + strain[-1] + pen[-1]
    else:  # the last step was not saved
        d = np.maximum(-(g0 + W @ q), 0.0)
        e_after = (0.5 * float(v @ (M_r @ v)) + 0.5 * float(q @ (K_r @ q))
                   + 0.5 * float(kpen @ d ** 2))
    idx = np.arange(n_save) * save_every
    out = dict(t=idx * dt, force=f_step[idx], kinetic=kin, strain=strain, penalty=pen,
               min_gap=g_step[idx], u_end=u_end, v_end=v_end, velocity_after=v_cm,
               displacement=y_u if Cq is not None else None,
               velocity=y_v if Cq is not None else None)
    for arr in out.values():
        if arr is not None:
            arr.setflags(write=False)
    info = dict(mass=mass, solver=solver, omega_K=float(omega_K), omega_p=omega_p,
                omega_bound=omega_bound, dt_limit=dt_limit, omega_p_dt=omega_p * dt,
                penalty_factor=wall.stiffness, k_min=float(kpen.min()), k_max=float(kpen.max()),
                plane=plane, mass_kg=total, n_q=int(model.n_q), setup_s=t1 - t0, step_s=t2 - t1)
    return PenaltyWallResult(episodes=episodes, energy_before=0.5 * total * wall.speed ** 2,
                             energy_after=float(e_after),
                             max_penetration=float(max(0.0, -g_step.min())), dt=float(dt),
                             n_steps=n_steps, wall=wall, info=info, **out)
