"""Unilateral frictionless contact with a rigid wall, through the modal basis.

`solve_contact(basis, wall, model)` finds the contact force of a body moving
into a rigid plane (Signorini: gap ``g_i >= 0``, force ``lam_i >= 0``,
``lam_i g_i = 0`` at the candidate nodes), its episodes and balances. The
force is returned as a `ForceHistories` load, so the response at any time is
the existing closed form.

Method
------
The rigid modes (H0) and N elastic modes stay dynamic; the omitted modes
enter quasi-statically through the residual flexibility R
(`modalsuper.contact.flexibility`). The force is piecewise linear on a
uniform grid of step h anchored at the first touch; every dynamic mode is
propagated exactly over a step (the kernels' ``A0, A1, A2``, rigid modes as
their omega -> 0 limit), so the gap at grid time k + 1 is

    g_{k+1} = b_k + D lam_{k+1},   D = Wc diag(beta) Wc^T + R,

with ``beta = A2(h) / h``, Wc the dynamic modes at the contact directions
and ``b_k`` everything already known. Each step is one small LCP with the
constant SPD matrix D (`modalsuper.contact.lcp`). The a-priori stability
number, the spectral radius of ``D^-1 Wc diag(alpha) Wc^T`` with ``alpha =
A1(h) - A2(h) / h`` (the amplification of a persistent contact's force from
one step to the next), must be below `tolerances.CONTACT_STABILITY_LIMIT`;
the step is halved until it is (or, with an explicit ``wall.dt``, refused).
A rigid wall does no work: the energy after the contact (every mode, closed
form) is compared with the energy before, and a contact that did more than
`tolerances.CONTACT_WORK_TARGET` of it in work is solved again with the
default step halved (at most `tolerances.CONTACT_WORK_REFINE` times; a body
that brings fast vibration into the contact needs it).

A general start (a tumbling body's return) may begin slightly inside the
wall: the hand-over from the floating frame allows the linear theory's
``O(theta^2 r)`` difference. Such a penetration is kept, not pushed out (the
node's gap is counted from where it starts, with a note): pushing it out
released its elastic energy as work of the wall (3e-3 of the energy on one
return of the demo's free horse). The kept penetration follows its node out
of the wall, never back in; such a start is a touch at t = 0, and its segment
goes on (force-free if need be) until no candidate is left inside, so that
the flight after it does not start inside the wall (the full demo horse
otherwise returned 32 times in 9 ms, one step each, to max_contacts).

After the force has vanished for a while the body flies freely; the next
touch of any boundary node near the wall is found from the closed form (a
rigorous lower bound of every gap, rigid part exact and elastic part bounded
by the modal amplitudes, then sampling and bisection where the bound does
not exclude contact) over the requested record, and every further episode is
solved the same way. Boundary nodes outside the candidates that penetrate
during a contact widen the candidate set and the solve starts again.

Cost of repeated contacts (a tumbling body, `floating.tumbling`, calls this
up to 50 times with other normals and starts): the candidates of a general
start are the nodes whose own free motion may reach the wall (not every node
within the fastest node's reach: the horse's 956 became 67); the stability
number is that of an (n_rigid + N)-square matrix from one Cholesky factor of
D, not a dense generalised eigen-solve of the candidates' size; the
factorisation of K (`contact_flexibility`), the boundary nodes and the rigid
kinematics are kept in memory per model; dense algebra runs on one BLAS
thread. None of it changes a result beyond rounding.
"""

from __future__ import annotations

import logging
import time
import weakref

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from .. import tolerances as tol
from .._threads import one_blas_thread
from ..geometry.validate import boundary_nodes
from ..loads import ForceHistories
from ..validation import real_number
from ..response import _kernels as kern
from .flexibility import contact_flexibility, residual_flexibility
from . import _steps
from .result import ContactResult, Episode
from .wall import RigidWall, contact_time_estimate

__all__ = ["solve_contact", "ContactError"]

log = logging.getLogger(__name__)

#: Candidate sets are widened at most this many times.
MAX_WIDEN = 6
#: Steps with zero force after which a contact segment ends (and free flight begins).
LINGER_STEPS = 40
#: Gap samples held at once by the candidate search of a general start (`_reaching_nodes`).
_SAMPLE_BUDGET = 2_000_000
#: A segment that started inside the wall goes on (force-free) until its nodes are out, at most
#: this many times LINGER_STEPS.
LINGER_OUT = 25
from ..tolerances import ROTATION_LIMIT  # noqa: E402 (defined in tolerances.py)
from ..errors import InputError, InputTypeError, ModalsuperError


class ContactError(ModalsuperError, ValueError):
    """The contact problem cannot be solved as posed (the message says why)."""


def _step_coefficients(omega, h):
    """Per mode: c, A0, -w^2 A0 and the force weights alpha/beta of q and v over h."""
    h = float(h)
    c, _, a0, a1, a2, _ = kern.trig_table(np.ascontiguousarray(omega, dtype=np.float64), h)
    return np.array([c, a0, -omega * omega * a0, a1 - a2 / h, a2 / h, a0 - a1 / h, a1 / h])


def _dof_rows(nodes, normal, n_dofs):
    rows = (3 * np.asarray(nodes)[:, None] + np.arange(3)).ravel()
    cols = np.repeat(np.arange(len(nodes)), 3)
    vals = np.tile(normal, len(nodes))
    return sp.csc_matrix((vals, (rows, cols)), shape=(n_dofs, len(nodes)))


def _normal_rows(Phi, nodes, normal):
    """``normal . Phi`` at each node's DOFs: (len(nodes), n_cols)."""
    nodes = np.asarray(nodes)
    return sum(normal[k] * Phi[3 * nodes + k] for k in range(3))


class _RowsOf:
    """``normal . Phi`` at nodes, taken from the rows already formed for the boundary nodes."""

    def __init__(self, nb, W_nb, Phi, normal, n_points):
        self.pos = np.full(n_points, -1, dtype=np.int64)
        self.pos[nb] = np.arange(nb.size)
        self.W_nb, self.Phi, self.normal = W_nb, Phi, normal

    def __call__(self, nodes):
        p = self.pos[np.asarray(nodes, dtype=np.int64)]
        if np.all(p >= 0):
            return self.W_nb[p]
        return _normal_rows(self.Phi, nodes, self.normal)


class _Rigid:
    """Rigid kinematics from H0 coordinates: centre-of-mass velocity, angular velocity, energies."""

    def __init__(self, model, phi0):
        MT6 = _memo(model, "M T6", lambda m: m.M @ m.rigid_modes())
        T6 = _memo(model, "T6", lambda m: m.rigid_modes())
        self.I6 = T6.T @ MT6
        self.G6 = MT6.T @ phi0
        self.m = model.total_mass
        # H0 coordinates -> (centre-of-mass translation, rotation): phi0 q = T6 (P q)
        self.P = np.linalg.lstsq(self.I6, self.G6, rcond=None)[0]

    def velocities(self, qd_r):
        c = self.P @ qd_r
        return c[:3], c[3:]

    def energies(self, qd_r):
        v, w = self.velocities(qd_r)
        return 0.5 * self.m * float(v @ v), 0.5 * float(w @ self.I6[3:, 3:] @ w)


def solve_contact(basis, wall, model, *, t_end=None, backend=None, max_steps=400_000,
                  cache=True, cache_dir=None, q_init=None, qd_init=None, offset=None):
    """Collision of `model` with a rigid wall, solved through `basis`.

    Parameters
    ----------
    basis : ModalBasis
        The model's modes (H0 and elastic, M-orthonormal).
    wall : RigidWall
    model : FEModel
        Supplies M (initial conditions, rigid kinematics), K (residual
        flexibility) and the geometry.
    t_end : float, optional
        End of the record, s: further contacts (re-contact after a
        separation) are searched for and resolved up to this time. Default:
        until no boundary node can return (the rigorous bound), at most 100
        contact-time estimates.
    backend : str, optional
        Sparse Cholesky backend for the residual flexibility.
    max_steps : int, optional
        Limit on contact steps over all episodes (1 to 2**62).
    cache : bool, optional
        Keep the inertia-relief flexibility at the candidates on disk
        (`contact_flexibility`), so that a second solve on the same body and
        wall does no factorisation.
    cache_dir : str or path-like, optional
        Cache root (default `modalsuper.cache.cache_dir`).
    q_init, qd_init : array_like, shape (n_rigid + n,), optional
        A general start: the modal displacement and velocity at t = 0 (H0 then
        elastic coordinates, as `modal_response`), e.g. a tumbling body seen in
        a frame aligned with its current orientation (`floating.tumbling`).
        Default: at rest in the reference configuration, moving at
        ``-wall.speed * wall.normal`` (then `wall.speed` only scales the
        tolerances). Give both or neither.
    offset : float, optional
        The plane ``normal . x = offset`` of the wall, m (default
        `RigidWall.plane_offset`: `wall.gap` from the nearest boundary node of
        the reference configuration). With a general start the automatic
        candidates are the boundary nodes within reach of the plane at t = 0;
        a node that starts inside the wall keeps that penetration (its gap is
        counted from there, and ``info["notes"]`` says so).

    Returns
    -------
    ContactResult

    Raises
    ------
    ContactError
        The approach velocity is not a free motion of the model, the step
        cannot be made stable, or the solve does not end within `max_steps`.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.fem import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.modal import ModalBasis
    >>> from modalsuper.contact import RigidWall, solve_contact
    >>> model = FEModel.from_body(box_mesh(1.0, 0.1, 0.1, n=(8, 1, 1), order=2),
    ...                           Material(E=1e6, nu=0.0, rho=1000.0))
    >>> basis = ModalBasis.compute(model, n_modes=20)
    >>> res = solve_contact(basis, RigidWall(0.1), model)
    >>> len(res.episodes), abs(res.energy_after / res.energy_before - 1) < 5e-3
    (1, True)
    """
    if not isinstance(wall, RigidWall):
        raise InputTypeError(f"wall must be a RigidWall, got {type(wall).__name__}")
    n_dofs = model.n_dofs
    if basis.phi.shape[0] != n_dofs:
        raise InputError(f"basis has {basis.phi.shape[0]} DOFs, the model {n_dofs}")
    if t_end is not None:
        t_end = float(t_end)
        if not (np.isfinite(t_end) and t_end > 0):
            raise InputError(f"t_end must be a finite time > 0 in s, got {t_end!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or \
            not 1 <= max_steps <= 2**62:
        raise InputError(f"max_steps must be an integer from 1 to 2**62, got {max_steps!r}")
    max_steps = int(max_steps)
    with one_blas_thread():   # blocks of a few hundred: threads cost more than they give
        return _solve_contact(basis, wall, model, t_end, backend, max_steps, cache, cache_dir,
                              q_init, qd_init, offset)


def _solve_contact(basis, wall, model, t_end, backend, max_steps, cache, cache_dir, q_init,
                   qd_init, offset):
    n_dofs = model.n_dofs
    timings = {}
    t0 = time.perf_counter()
    normal = np.asarray(wall.normal)
    t_est = contact_time_estimate(model, normal)
    reach = 3.0 * wall.speed * t_est
    horizon = t_end if t_end is not None else 100.0 * t_est
    Phi = basis.all_modes
    n_r = basis.phi0.shape[1]
    omega_all = np.concatenate([np.zeros(n_r), basis.omega])
    body = model.body
    nb = _boundary(body)
    if (q_init is None) != (qd_init is None):
        raise InputError("solve_contact: give both q_init and qd_init (a general start) or "
                         "neither (the approach at -wall.speed * wall.normal)")
    if qd_init is None:
        v0 = wall.initial_velocity(n_dofs)
        Mv = model.M @ v0
        qd_init = Phi.T @ Mv
        r = v0 - basis.phi0 @ qd_init[:n_r]
        rel = float(np.sqrt(max(r @ (model.M @ r), 0.0) / max(v0 @ Mv, 1e-300)))
        if rel > tol.H0_RESIDUAL_RTOL:
            raise ContactError(f"the approach velocity -speed * normal = "
                               f"{(-wall.speed * normal)!r} m/s is not a free rigid motion of "
                               f"this model (relative residual {rel:.2e} outside H0 = "
                               f"{basis.rigid_labels}); choose a normal along a free motion")
        qd_init[n_r:] = 0.0  # the elastic modes are M-orthogonal to H0
        q_init = np.zeros_like(qd_init)
    else:
        q_init, qd_init = (_modal_state(name, x, Phi.shape[1])
                           for name, x in (("q_init", q_init), ("qd_init", qd_init)))
        v0 = Phi @ qd_init
    energy_before = 0.5 * float(qd_init @ qd_init + (omega_all * q_init) @ (omega_all * q_init))
    rigid = _Rigid(model, basis.phi0)
    d = wall.plane_offset(body, nb) if offset is None else real_number("offset", offset,
                                                                          unit="m")
    W_nb = _normal_rows(Phi, nb, normal)
    rows = _RowsOf(nb, W_nb, Phi, normal, body.n_points)
    g_nb = body.points[nb] @ normal - d + W_nb @ q_init
    band = nb[g_nb <= max(wall.gap, g_nb.min()) + 20.0 * reach]
    # a general start may begin inside the wall (a tumbling body's hand-over from the floating
    # frame allows the O(theta^2 r) difference of the linear theory): that penetration is kept,
    # not pushed out, since pushing it out releases its elastic energy as work of the wall
    lift = np.zeros(body.n_points)
    lift[nb] = np.maximum(-g_nb, 0.0)
    notes = []
    if lift.any():
        notes.append(f"the start is {lift.max():.3g} m inside the wall at {np.count_nonzero(lift)} "
                     "boundary nodes: their gaps are counted from there (kept, not pushed out)")
    if offset is None or not (isinstance(wall.candidates, str) and wall.candidates == "auto"):
        nodes = wall.candidate_nodes(model, reach, nb)
    else:
        nodes = _reaching_nodes(nb, g_nb + lift[nb], W_nb, q_init, qd_init, omega_all, n_r,
                                3.0 * t_est)
    timings["setup"] = time.perf_counter() - t0
    flex = dict(backend=backend, cache=cache, cache_dir=cache_dir)
    step_scale = 1.0
    for refine in range(tol.CONTACT_WORK_REFINE + 1):
        for widen in range(MAX_WIDEN + 1):
            out = _solve(basis, wall, model, nodes, band, Phi, omega_all, n_r, q_init, qd_init, d,
                         lift, t_est, horizon, rigid, flex, max_steps, timings, notes, step_scale,
                         rows)
            extra = out.pop("penetrating")
            if extra.size == 0:
                break
            if widen == MAX_WIDEN:
                raise ContactError(f"boundary nodes outside the candidates still penetrate the "
                                   f"wall after {MAX_WIDEN} widenings (e.g. nodes "
                                   f"{extra[:5].tolist()})")
            log.info("widening the contact candidates by %d nodes", extra.size)
            nodes = np.union1d(nodes, extra)
        t1 = time.perf_counter()
        B = _dof_rows(nodes, normal, n_dofs)
        load = ForceHistories(B, out["t"], out["force"])
        energy_after = _energy_after(basis, load, out, q_init, qd_init, omega_all)
        timings["energy"] = timings.get("energy", 0.0) + time.perf_counter() - t1
        work = energy_after - energy_before
        if wall.dt is not None or abs(work) <= tol.CONTACT_WORK_TARGET * energy_before:
            break
        if refine == tol.CONTACT_WORK_REFINE:
            notes.append(f"the contact does {work / energy_before:.2g} of the energy in work "
                         f"with the step h = {out['h']:.3g} s, after {refine} halvings")
            break
        log.info("contact work %.2g of the energy with h = %.3g s: halving the step",
                 work / energy_before, out["h"])
        step_scale /= 2.0
    timings["total"] = time.perf_counter() - t0
    info = dict(timings_s=timings, n_widen=widen, n_refine=refine, t_estimate=t_est, notes=notes,
                n_steps=int(out["t"].size), residual_backend=out["backend"])
    return ContactResult(
        wall=wall, nodes=nodes, t=out["t"], force=out["force"], load=load, v0=v0,
        q_init=q_init, qd_init=qd_init, offset=d,
        episodes=tuple(out["episodes"]), energy_before=energy_before,
        energy_after=energy_after, work=work,
        max_penetration=out["pen"], max_penetration_mid=out["pen_mid"],
        stability=out["rho"], dt=out["h"], n_modes_contact=out["N"],
        residual_size=out["r_size"], residual_flexibility=out["R"], energy_history=out["energy"], info=info)


def _reaching_nodes(nb, g, W, q, v, omega, n_r, T):
    """Boundary nodes whose free motion from (q, v) may reach the wall within T.

    First a bound: a node's gap over [0, T] is at least its rigid part at the
    start plus ``min(s, 0) T`` (s its rigid normal speed) minus twice its
    vibration amplitude ``sum |W_ij| sqrt(q_j^2 + (v_j / omega_j)^2)``. The
    nodes it does not exclude are sampled (free motion, 20 samples per period
    of the fastest mode) and kept where the gap may dip to the wall between
    samples (their speed bound times half the sample spacing). For the
    approach from rest (every node at the same speed) this is the uniform reach
    ``speed * T``; for a tumbling body it leaves out the parts that move along
    the wall or away from it. A node the contact itself brings to the wall
    widens the set (`solve_contact`).
    """
    el = omega > 0
    amp = np.hypot(q[el], v[el] / omega[el])
    e = np.abs(W[:, el]) @ amp
    s = W[:, :n_r] @ v[:n_r]
    level = max(float(g.min()), 0.0)
    lb = g - W[:, el] @ q[el] + np.minimum(s, 0.0) * T - 2.0 * e
    maybe = np.flatnonzero(lb <= level)
    f_top = float(omega.max()) / (2 * np.pi) if el.any() else 0.0
    n_s = int(np.ceil(20.0 * f_top * T)) + 2 if f_top > 0 else 2
    ts = np.linspace(0.0, T, n_s)
    Wm, g0m = W[maybe], g[maybe] - W[maybe] @ q
    speed = np.abs(s[maybe]) + np.abs(Wm[:, el]) @ (amp * omega[el])
    mid = np.full(maybe.size, np.inf)
    chunk = max(16, int(_SAMPLE_BUDGET // max(maybe.size, omega.size, 1)))   # bounded memory
    for a in range(0, n_s - 1, chunk):
        gs = _gaps(q, v, omega, ts[a:a + chunk + 1], Wm, g0m)
        mid = np.minimum(mid, 0.5 * (gs[:, 1:] + gs[:, :-1]).min(axis=1))
    dip = mid - 0.5 * speed * (ts[1] - ts[0])
    keep = np.zeros(nb.size, dtype=bool)
    keep[maybe[dip <= level]] = True
    keep[np.argmin(g)] = True
    return nb[keep]


#: What a body or model keeps for its next contact (`_memo`): by object id, dropped with it.
_MEMO = {}


def _memo(obj, what, compute):
    """``compute(obj)``, memoised in memory per object (a tumbling body meets the wall again
    and again: its boundary nodes and rigid kinematics do not change)."""
    key = (id(obj), what)
    hit = _MEMO.get(key)
    if hit is not None and hit[0]() is obj:
        return hit[1]
    value = compute(obj)
    _MEMO[key] = (weakref.ref(obj), value)
    weakref.finalize(obj, _MEMO.pop, key, None)
    return value


def _boundary(body):
    """`boundary_nodes` of `body` (read-only), memoised."""
    def compute(b):
        nb = boundary_nodes(b.cells)
        nb.setflags(write=False)
        return nb
    return _memo(body, "boundary", compute)


def _energy_after(basis, load, out, q_init, qd_init, omega_all):
    """Total energy after the last separation: every mode of the basis driven by the force, J."""
    from ..response.modal import modal_response
    t_sep = out["episodes"][-1].t_end if out["episodes"] else 0.0
    resp = modal_response(basis, load, [t_sep + 0.0], q_init=q_init, qd_init=qd_init,
                          derivatives=(0, 1))
    q, v = resp.q[:, 0], resp.qd[:, 0]
    return 0.5 * float(v @ v + (omega_all * q) @ (omega_all * q))


def _choose_step(wall, Gc, Wc, omega_all, n_r, t_est, step_scale=1.0):
    """Step h, dynamic elastic modes N, residual R, D, the step coefficients, the stability
    number and the largest eigenvalue of R.

    The stability number, the spectral radius of ``D^-1 Wd diag(alpha) Wd^T``,
    is that of the small matrix ``diag(alpha) Wd^T D^-1 Wd`` (the same non-zero
    eigenvalues; n_rigid + N instead of the candidates), from one Cholesky
    factorisation of D, which also proves D positive definite.
    """
    h = wall.dt if wall.dt is not None else step_scale * t_est / tol.CONTACT_STEPS_PER_ESTIMATE
    omega_el = omega_all[n_r:]
    residuals = {}
    for _ in range(12):
        if wall.n_modes_contact is not None:
            N = min(wall.n_modes_contact, omega_el.size)
        else:
            N = int(np.count_nonzero(omega_el * h <= tol.CONTACT_OMEGA_H_MAX))
        if N not in residuals:
            residuals[N] = residual_flexibility(Gc, Wc[:, n_r:n_r + N], omega_el[:N],
                                                return_max=True)
        R, r_max = residuals[N]
        dyn = np.arange(n_r + N)
        C = _step_coefficients(omega_all[dyn], h)
        Wd = Wc[:, dyn]
        D = (Wd * C[4]) @ Wd.T + R
        D = 0.5 * (D + D.T)
        try:
            cf = sla.cho_factor(D, lower=True, check_finite=False)
        except sla.LinAlgError as exc:
            raise ContactError(f"the contact matrix D is not positive definite ({exc}); "
                               "the candidates may include nodes the modes cannot move") from None
        S = Wd.T @ sla.cho_solve(cf, Wd, check_finite=False)
        ev = np.linalg.eigvals(C[3][:, None] * S) if S.size else np.zeros(1)
        rho = float(np.abs(ev).max())
        if rho <= tol.CONTACT_STABILITY_LIMIT:
            return h, N, R, D, C, rho, r_max
        if wall.dt is not None:
            raise ContactError(f"the contact step dt={wall.dt!r} s is unstable: stability number "
                               f"{rho:.3g} > {tol.CONTACT_STABILITY_LIMIT} (N = {N} dynamic "
                               f"modes); use dt <= {wall.dt / 2:.3g} s or leave dt unset")
        h /= 2.0
    raise ContactError(f"no stable contact step down to h = {h:.3g} s (stability number "
                       f"{rho:.3g}); the residual flexibility may be missing modes")


def _modal_state(name, x, n):
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise InputError(f"{name} must be {n} finite modal coordinates (H0 then elastic), got "
                         f"shape {x.shape}")
    return x.copy()


def _solve(basis, wall, model, nodes, band, Phi, omega_all, n_r, q_init, qd_init, d, lift, t_est,
           horizon, rigid, flex, max_steps, timings, notes, step_scale=1.0, rows=None):
    normal = np.asarray(wall.normal)
    t0 = time.perf_counter()
    # the flexibility of the normal rounded to 2^-40 (4.5e-13 at most): a tumbling body's
    # normals differ in their last bits whenever the flights' arithmetic changes, and the
    # on-disk flexibilities are keyed by the directions
    B = _dof_rows(nodes, np.round(normal * 2.0**40) / 2.0**40, model.n_dofs)
    Gc = contact_flexibility(model, B, **flex)
    timings["residual_flexibility"] = timings.get("residual_flexibility", 0.0) + \
        time.perf_counter() - t0
    t1 = time.perf_counter()
    if rows is None:
        rows = _RowsOf(np.zeros(0, dtype=np.int64), np.zeros((0, Phi.shape[1])), Phi, normal,
                       model.body.n_points)
    Wc = rows(nodes)
    lift = lift.copy()                   # the kept penetration, per node (m): shrinks here
    g0c = model.body.points[nodes] @ normal - d
    lift_c = lift[nodes].copy()
    h, N, R, D, C, rho, r_max = _choose_step(wall, Gc, Wc, omega_all, n_r, t_est, step_scale)
    n_dyn = n_r + N
    Wd = Wc[:, :n_dyn]
    Wn = Wc[:, n_dyn:]                   # quasi-static modes: their free motion is known
    other = np.setdiff1d(band, nodes)
    Wo = rows(other)
    W_band = rows(band)
    g0o = model.body.points[other] @ normal - d + lift[other]
    # mid-step weights of f_k and f_{k+1}: q(h/2) = c q + A0 v + f_k (A1 - A2/h) + f_{k+1} A2/h
    mid_c, _, mid_a0, a1, a2, _ = kern.trig_table(
        np.ascontiguousarray(omega_all[:n_dyn], dtype=np.float64), 0.5 * h)
    mid_fk, mid_fk1 = a1 - a2 / h, a2 / h
    steps = _steps.Steps(C, D, Wd, Wn, g0c, omega_all[n_dyn:])   # the compiled stepping's inputs
    timings["contact_setup"] = timings.get("contact_setup", 0.0) + time.perf_counter() - t1
    t2 = time.perf_counter()
    with one_blas_thread():   # blocks of a few hundred: threads cost more than they give
        q = q_init.copy()
        v = qd_init.copy()
        t = 0.0
        T_all, F_all, episodes, E_hist = [], [], [], []
        pen = pen_mid = 0.0
        pen_scale = wall.speed * t_est
        penetrating = np.zeros(0, dtype=np.int64)
        n_steps = 0
        first = True
        while True:
            if first and lift_c.any():   # a start inside the wall is a touch at t = 0
                t_touch = 0.0
            else:
                lift[nodes] = lift_c
                t_touch = _next_touch(q, v, t, horizon, model.body.points, band, normal,
                                      d - lift[band], W_band, omega_all,
                                      slack=tol.PENETRATION_RTOL * pen_scale)
            first = False
            if t_touch is None:
                break
            theta = float(np.linalg.norm(_rotation_angle(q[:n_r] + (t_touch - t) * v[:n_r], rigid)))
            if theta > ROTATION_LIMIT:
                notes.append(f"the linearised body returns to the wall at t = {t_touch:.4g} s, when "
                             f"its linearised rigid rotation is {theta:.3g} rad > {ROTATION_LIMIT} "
                             "rad: beyond the linear theory, that contact is not resolved")
                break
            q, v = _free(q, v, omega_all, t_touch - t)
            t = t_touch
            # one contact segment on a grid anchored at the touch
            qd_, vd_ = q[:n_dyn].copy(), v[:n_dyn].copy()
            qn0, vn0 = q[n_dyn:].copy(), v[n_dyn:].copy()
            moving_qs = bool(np.any(qn0) or np.any(vn0))   # free motion of the quasi-static modes
            lifted = bool(lift_c.any())
            Q, V, Lm, FK, LIFTS, zero_run, taken, pen = _steps.run_segment(
                steps, qd_, vd_, qn0, vn0, lift_c, lifted, moving_qs, max_steps - n_steps, pen, h,
                LINGER_STEPS, LINGER_OUT)
            n_steps += taken
            if taken and n_steps > max_steps:
                raise ContactError(f"the contact did not end within max_steps={max_steps} steps "
                                   f"of {h:.3g} s")
            k = Q.shape[0] - 1
            if lift_c.any():
                notes.append(f"{np.count_nonzero(lift_c)} candidates are still up to "
                             f"{lift_c.max():.3g} m inside the wall they started in, "
                             f"{zero_run} steps after the force vanished")
            # the checks of the segment, in one pass: mid-step gaps (force linear over each
            # step), other boundary nodes near the wall, the energy split
            seg_t = t + h * np.arange(k + 1)
            QM = mid_c * Q[:-1] + mid_a0 * V[:-1] + mid_fk * FK[:-1] + mid_fk1 * FK[1:]
            GM = g0c + QM @ Wd.T + 0.5 * (Lm[:-1] + Lm[1:]) @ R
            if lifted:
                GM += LIFTS[:-1]
            if moving_qs:
                QN = np.array([_free(qn0, vn0, omega_all[n_dyn:], tau)[0] for tau in seg_t - t])
                GM += 0.5 * (QN[:-1] + QN[1:]) @ Wn.T   # (the mid-step free motion, to O(h^2))
            pen_mid = max(pen_mid, float(-GM.min()))
            if other.size:
                GO = g0o + Q @ Wo[:, :n_dyn].T
                if moving_qs:
                    GO += QN @ Wo[:, n_dyn:].T
                bad = (GO < -tol.PENETRATION_RTOL * pen_scale).any(axis=0)
                if bad.any():
                    penetrating = np.union1d(penetrating, other[bad])
                    break
            E_hist.extend(_energies_batch(seg_t, Q, V, omega_all[:n_dyn], Lm, R, rigid, n_r))
            ts, fs = seg_t, Lm
            # back to the full state: the quasi-static modes by their free motion plus the
            # (small) response to the segment's force, exactly
            t_seg_end = ts[-1]
            seg_f = np.ascontiguousarray(fs.T)
            qn_end, vn_end = _forced_quasi_static(qn0, vn0, omega_all[n_dyn:], Wn, seg_t, seg_f)
            q = np.concatenate([Q[-1], qn_end])
            v = np.concatenate([V[-1], vn_end])
            t = t_seg_end
            T_all.append(seg_t)
            F_all.append(seg_f)
            episodes.extend(_episodes(seg_t, seg_f, v[:n_r], rigid, h))
    timings["stepping"] = timings.get("stepping", 0.0) + time.perf_counter() - t2
    if T_all:
        tt = np.concatenate(T_all)
        ff = np.concatenate(F_all, axis=1)
    else:
        tt, ff = np.array([0.0, h]), np.zeros((nodes.size, 2))
    energy = {k: np.array([e[i] for e in E_hist]) for i, k in
              enumerate(("t", "rigid_translation", "rigid_rotation", "elastic"))} if E_hist else {}
    return dict(t=tt, force=ff, episodes=episodes, pen=pen, pen_mid=pen_mid, rho=rho, h=h, N=N,
                r_size=r_max, R=R, energy=energy,
                penetrating=penetrating, backend=flex["backend"])


def _free(q, v, omega, tau):
    """Free motion of modes over tau (exact; omega = 0 included)."""
    tau = float(tau)
    wt = omega * tau
    c = np.cos(wt)
    with np.errstate(invalid="ignore", divide="ignore"):
        a0 = np.where(omega > 0, np.sin(wt) / np.where(omega > 0, omega, 1.0), tau)
    return c * q + a0 * v, -omega * omega * a0 * q + c * v


def _forced_quasi_static(q0, v0, omega, Wn, t, f):
    """State at t[-1] of modes driven by ``Wn^T f`` (piecewise linear), from (q0, v0) at t[0]."""
    if omega.size == 0:
        return q0, v0
    fb = np.ascontiguousarray(Wn.T @ f)
    tb = np.ascontiguousarray(t - t[0])
    Qb = np.zeros((omega.size, tb.size))
    Vb = np.zeros((omega.size, tb.size))
    kern.breakpoint_states(np.ascontiguousarray(omega), tb, fb, Qb, Vb)
    qf, vf = _free(q0, v0, omega, tb[-1])
    return qf + Qb[:, -1], vf + Vb[:, -1]


def _energies_batch(t, Q, V, omega, L, R, rigid, n_r):
    """(t, rigid translation, rigid rotation, elastic) rows for states Q, V (n, n_dyn)."""
    C = V[:, :n_r] @ rigid.P.T                       # (n, 6): v_com, angular velocity
    tr = 0.5 * rigid.m * np.einsum("ij,ij->i", C[:, :3], C[:, :3])
    J = rigid.I6[3:, 3:]
    rot = 0.5 * np.einsum("ij,jk,ik->i", C[:, 3:], J, C[:, 3:])
    Qw = Q[:, n_r:] * omega[n_r:]
    el = 0.5 * (np.einsum("ij,ij->i", V[:, n_r:], V[:, n_r:]) + np.einsum("ij,ij->i", Qw, Qw)
                + np.einsum("ij,ij->i", L @ R, L))
    return list(zip(t, tr, rot, el))


def _rotation_angle(q_r, rigid):
    return (rigid.P @ q_r)[3:]


def _episodes(t, f, qd_r_after, rigid, h):
    """Maximal runs of positive total force on a segment's grid."""
    total = f.sum(axis=0)
    pos = total > 0
    out = []
    k = 0
    K = t.size
    while k < K:
        if not pos[k]:
            k += 1
            continue
        j = k
        while j + 1 < K and pos[j + 1]:
            j += 1
        a, b = max(k - 1, 0), min(j + 1, K - 1)   # the force ramps from/to zero at a and b
        seg = slice(a, b + 1)
        y = total[seg]   # the trapezoid rule as np.trapezoid computes it (numpy >= 2 only)
        J = float(np.add.reduce(np.diff(t[seg]) * (y[1:] + y[:-1]) / 2.0))
        out.append([float(t[a]), float(t[b]), J, float(total[seg].max())])
        k = j + 1
    vc, w = rigid.velocities(qd_r_after)
    # velocities are known at the segment end; episodes within one segment share them
    return [Episode(a, b, J, pk, vc.copy(), w.copy()) for a, b, J, pk in out]


def _next_touch(q, v, t, horizon, points, band, normal, d, W, omega, *, slack):
    """First time in (t, horizon] at which a boundary node of `band` reaches the wall, or None.

    Free motion from (q, v) at t. A node is excluded on an interval when the
    lower bound of its gap (rigid part exact, elastic part minus the sum of
    |normal . phi_j| times the modal amplitude) is positive there; elsewhere
    the gaps are sampled at 1/20 of the fastest period and bisected.
    """
    if t >= horizon:
        return None
    g0 = points[band] @ normal - d + slack   # (d: scalar or per node of band); detection: a touch is a gap below -slack
    el = omega > 0
    amp = np.zeros(omega.size)
    amp[el] = np.hypot(q[el], v[el] / omega[el])
    e = np.abs(W[:, el]) @ amp[el]
    r0 = g0 + W[:, ~el] @ q[~el]
    s = W[:, ~el] @ v[~el]
    lb0 = r0 - e
    # the interval [t_on, t_off] (relative to t) where the lower bound r0 + s tau - e <= 0
    t_on = np.full(band.size, np.inf)
    t_off = np.full(band.size, np.inf)
    low = lb0 <= 0
    t_on[low] = 0.0
    m = ~low & (s < 0)
    t_on[m] = lb0[m] / -s[m]
    m = low & (s > 0)
    t_off[m] = -lb0[m] / s[m]
    t_first = t + float(t_on.min())
    if not np.isfinite(t_first) or t_first > horizon:
        return None
    f_top = float(omega.max()) / (2 * np.pi) if omega.size else 0.0
    dts = 1.0 / (20.0 * f_top) if f_top > 0 else (horizon - t) / 1000.0
    speed = np.abs(s) + np.abs(W[:, el]) @ (amp[el] * omega[el])
    ta = max(t_first, t)
    chunk = 2048
    while ta < horizon:
        tb_ = min(ta + chunk * dts, horizon)
        ts = np.linspace(ta, tb_, max(int(round((tb_ - ta) / dts)), 1) + 1)
        live = np.flatnonzero((t + t_on <= tb_) & (t + t_off >= ta))
        if not live.size and not np.any(t + t_on > tb_):
            return None          # no node can come back: the bound excludes every one
        if live.size:
            gq = _gaps(q, v, omega, ts - t, W[live], g0[live])
            neg = np.flatnonzero((gq < 0).any(axis=0))
            # certified clear: the gap cannot dip below zero between samples
            dip = 0.5 * (gq[:, 1:] + gq[:, :-1]) - 0.5 * speed[live, None] * np.diff(ts)
            unsure = np.flatnonzero((dip <= 0).any(axis=0))
            first = None
            if neg.size:
                first = int(neg[0])
            if unsure.size and (first is None or unsure[0] < first - 1):
                # refine the first unsure interval finely
                for j in unsure:
                    if first is not None and j >= first - 1:
                        break
                    sub = np.linspace(ts[j], ts[j + 1], 17)
                    gs = _gaps(q, v, omega, sub - t, W[live], g0[live])
                    if (gs < 0).any():
                        kk = int(np.flatnonzero((gs < 0).any(axis=0))[0])
                        return _bisect(q, v, omega, t, sub[kk - 1], sub[kk], W[live],
                                       g0[live] - slack)
            if first is not None:
                if first == 0:
                    hi = ts[0] if ts[0] > t else ts[0] + dts
                    return _bisect(q, v, omega, t, t, hi, W[live], g0[live] - slack)
                return _bisect(q, v, omega, t, ts[first - 1], ts[first], W[live],
                               g0[live] - slack)
        ta = tb_
    return None


def _gaps(q, v, omega, tau, W, g0):
    wt = np.outer(omega, tau)
    c = np.cos(wt)
    with np.errstate(invalid="ignore", divide="ignore"):
        a0 = np.where(omega[:, None] > 0, np.sin(wt) / np.where(omega > 0, omega, 1.0)[:, None],
                      tau[None, :])
    Q = c * q[:, None] + a0 * v[:, None]
    return g0[:, None] + W @ Q


def _bisect(q, v, omega, t, a, b, W, g0):
    """The first zero of min gap in [a, b] (gap >= 0 at a, < 0 at b), to rounding."""
    for _ in range(80):
        mid = 0.5 * (a + b)
        if mid <= a or mid >= b:
            break
        if _gaps(q, v, omega, np.array([mid - t]), W, g0).min() < 0:
            b = mid
        else:
            a = mid
    return float(a)
