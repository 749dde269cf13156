"""The balance check: conservation after the pulse, and the change across it against the load.

`balance(model, basis, load, response)` checks, by the modal and the nodal
route (`modalsuper.conservation.quantities`), that after the pulse the energy
and the momenta are constant, that the energy changed by the work of the load
and the momenta by its impulse and the moment of the impulse
(`modalsuper.conservation.work`), and returns every number in a `Balance`.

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

import logging
import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from .. import tolerances as tol
from ..conventions import MOTIONS
from ..loads import ForceHistories, Load
from ..modal.basis import mode_positions
from ..response.modal import modal_response
from .quantities import modal_coordinates, momentum_coefficients, rigid_motions, total_energy
from .rounding import EPS, nodal_rounding, rounding_unit
from .work import Work, applied_impulse, applied_moment, applied_work, check_load
from ..errors import InputError

__all__ = ["Balance", "balance"]

log = logging.getLogger(__name__)


# -- the balance ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Balance:
    """Conservation after the pulse and the balance with the load, by two routes.

    Six-vectors are ``[x, y, z, rx, ry, rz]``: linear momentum (kg m/s) or
    impulse (N s), then angular momentum about the centre of mass (kg m^2/s)
    or moment of the impulse (N m s). Errors are dimensionless (see the
    scales below); each ``ok_*`` compares one, per route and time,
    with a tolerance that knows the arithmetic (``tolerances``, ``bound_parts``).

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
        Each route's error at each checked time against its tolerance: the
        base constant (``BALANCE_ENERGY_RTOL``, ``BALANCE_MOMENTUM_RTOL``,
        ``BALANCE_WORK_RTOL``, ``BALANCE_ROUTE_RTOL``) plus what float64 can
        deliver there (`modalsuper.conservation.rounding`): for the modal route
        a few ulps of a sum over the modes, for the nodal route the rounding
        bound measured on its fields at that time (it grows with the rigid
        drift at long times and with ``|K|`` on thin or sliver cells). A
        response wrong by 1e-6 fails through the modal route at any time.
    tolerances : dict
        The tolerances used (the largest over the checked times): ``energy``,
        ``momentum``, ``angular_momentum``, ``work``, ``routes``, and per route
        ``energy_modal``, ``energy_nodal``, ``work_modal``, ``work_nodal``.
    bound_parts : dict
        Their parts, relative to the scales: ``base``, ``modal`` (sum
        rounding, with ``n_terms`` modes), ``nodal_energy`` and its parts
        ``nodal_stiffness``, ``nodal_mass``, ``nodal_fields``,
        ``nodal_momentum``, ``phase`` (``eps omega_max t_max``, the phase
        uncertainty of a float time; reported, enters no tolerance), and the
        per-route drifts ``drift_modal``, ``drift_nodal``.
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
    tolerances: dict = None
    bound_parts: dict = None

    @property
    def ok(self) -> bool:
        """All checks pass."""
        return (self.ok_energy and self.ok_momentum and self.ok_angular_momentum
                and self.ok_work and self.ok_routes)

    def summary(self) -> str:
        """One line per check: value, the tolerance it was held to, pass or FAIL; then the
        parts of the tolerance (the base constant and the arithmetic bounds)."""
        tl = self.tolerances
        rows = [("energy drift", self.energy_drift, tl["energy"], self.ok_energy),
                ("momentum - impulse", self.momentum_error, tl["momentum"], self.ok_momentum),
                ("angular momentum - moment", self.angular_momentum_error,
                 tl["angular_momentum"], self.ok_angular_momentum),
                ("work - energy change", self.work_error, tl["work"], self.ok_work),
                ("modal vs nodal", self.route_error, tl["routes"], self.ok_routes)]
        out = [f"{name:27s} {val:.3e} (tol {lim:.1e}) {'ok' if good else 'FAIL'}"
               for name, val, lim, good in rows]
        bp = self.bound_parts
        out.append(
            f"tolerance = base {bp['base']:.0e} + arithmetic bound: modal route "
            f"{bp['modal']:.1e} ({bp['n_terms']} modes), nodal route up to "
            f"{bp['nodal_energy']:.1e} (|K| {bp['nodal_stiffness']:.1e}, |M| "
            f"{bp['nodal_mass']:.1e}, fields {bp['nodal_fields']:.1e}), nodal momenta "
            f"{bp['nodal_momentum']:.1e}; phase uncertainty eps omega_max t "
            f"{bp['phase']:.1e} (no energy depends on it)")
        if self.held:
            worst = np.abs(self.reaction).max(axis=1)
            out.append("reaction impulse (held " + ", ".join(self.held) + "): max |.| " + ", ".join(
                f"{m}={worst[MOTIONS.index(m)]:.4g}" for m in self.held))
        return "\n".join(out)


def _columns(basis, pos):
    """``[phi0, phi[:, pos]]`` as a function applying it to coefficient arrays."""
    r = basis.phi0.shape[1]
    full = pos.size == basis.omega.size and np.array_equal(pos, np.arange(pos.size))
    phi = basis.phi if full else basis.phi[:, pos]

    def apply(c):
        return basis.phi0 @ c[:r] + phi @ c[r:]
    return apply



def _free_projector(model, scales):
    """Projector onto the free directions in scaled momentum space, and the labels."""
    if model.constraint is None:
        return np.eye(6), MOTIONS, ()
    C = model.constraint.rigid_coefficients(model.center_of_mass)  # (6, n_free)
    Q, _ = np.linalg.qr(scales[:, None] * C)
    P = Q @ Q.T
    held = tuple(m for k, m in enumerate(MOTIONS)
                 if np.linalg.norm(P[:, k] - np.eye(6)[:, k]) > tol.FREE_DIRECTION_RTOL)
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
    load : Load or ForceHistories
        The applied load (its F must be the one of the response). A
        `ForceHistories` (e.g. the contact force of
        `modalsuper.contact.solve_contact`) is checked the same way over its
        breakpoints ``load.t[0] .. load.t[-1]``, with its nodal impulse
        vector; its participations are not compared with ``response.p``
        (see below).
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
    check_load(model, load)
    q, qd = modal_coordinates(response)
    if basis.phi0.shape[1] != response.n_rigid or basis.phi.shape[0] != model.n_dofs:
        raise InputError(f"basis and response disagree: basis has {basis.phi0.shape[1]} rigid "
                         f"modes over {basis.phi.shape[0]} DOFs, the response "
                         f"{response.n_rigid} rigid rows, the model {model.n_dofs} DOFs")
    if int(n_nodal) != n_nodal or n_nodal < 1:
        raise InputError(f"n_nodal must be a positive integer, got {n_nodal!r}")
    numbers = np.asarray(response.mode_numbers)
    pos = mode_positions(basis, numbers)
    fields = _columns(basis, pos)
    multi = isinstance(load, ForceHistories)
    if multi:
        # No participation check: for a ForceHistories the response's p is all ones
        # (each mode carries its own history phi_i^T F f), and the modal histories
        # the response used are not stored in it, so there is nothing to compare
        # phi^T F with. A response computed for another load shows up instead in
        # the energy/work and momentum/impulse balances below.
        if response.p.shape != (basis.phi0.shape[1] + pos.size,) or np.any(response.p != 1.0):
            raise InputError("the response was not computed for a ForceHistories (its "
                             "participations response.p are not all ones)")
        t_start, t_end = float(load.t[0]), float(load.t[-1])
        end_load = load
    else:
        nz = np.flatnonzero(load.F)
        p = np.concatenate([basis.phi0[nz].T @ load.F[nz],
                            basis.phi[nz][:, pos].T @ load.F[nz]])
        p_scale = max(float(np.abs(p).max(initial=0.0)),
                      float(np.abs(response.p).max(initial=0.0)))
        if np.abs(p - response.p).max(initial=0.0) > tol.PARTICIPATION_RTOL * p_scale:
            raise InputError("load.F does not match the response: its participations phi^T F "
                             "differ from response.p (the response was computed for another "
                             "spatial load, or with another basis)")
        pl = load.history.piecewise_linear(max_error=max_error)
        t_start, t_end = float(pl.t[0]), float(pl.t[-1])
        end_load = Load(load.F, pl)
    after = np.flatnonzero(response.t >= t_end)
    if after.size == 0:
        raise InputError(f"the response has no time at or after the end of the pulse "
                         f"t_end={t_end!r} s (its times span {response.t.min()!r}.."
                         f"{response.t.max()!r} s): nothing to check after the pulse")
    after = after[np.argsort(response.t[after], kind="stable")]

    # the state at the end of the pulse, from the closed form
    end = modal_response(basis, end_load, [t_end], q_init=response.q_init,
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
    R, MR = rigid_motions(model)
    momentum_nodal = MR.T @ V
    work = applied_work(basis, load, response, max_error=max_error, points=work_points)

    # scales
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

    # tolerances: the base constants plus what the arithmetic can deliver
    # (modalsuper.conservation.rounding): the modal route to a few ulps of sums over the
    # modes, the nodal route to the rounding measured on its own fields
    n_terms = int(Q.shape[0])
    g_modal = rounding_unit(n_terms)
    rb = nodal_rounding(model, basis.phi0, basis.phi[:, pos] if pos.size else
                        basis.phi[:, :0], Cq, Cv)
    bE = rb["energy"] / e_scale                               # (n_n,), relative
    bP = rb["momentum"] / scales[:, None]                     # (6, n_n), relative
    bP_change = bP[:, 1:] + bP[:, [0]]

    def lin(x):
        return np.linalg.norm(x[:3], axis=0)

    def ang(x):
        return np.linalg.norm(x[3:], axis=0)

    tl_mom_modal = tol.BALANCE_MOMENTUM_RTOL + g_modal
    err_p_modal = lin(residual) / s_p
    err_p_nodal = lin(residual_n) / s_p
    err_l_modal = ang(residual) / s_l
    err_l_nodal = ang(residual_n) / s_l
    bPl = np.sqrt(3) * np.column_stack([bP_change[:3].max(axis=0), bP_change[3:].max(axis=0)])
    tl_p_nodal = tol.BALANCE_MOMENTUM_RTOL + g_modal + bPl[:, 0]
    tl_l_nodal = tol.BALANCE_MOMENTUM_RTOL + g_modal + bPl[:, 1]
    ok_momentum = bool(np.all(err_p_modal <= tl_mom_modal) and np.all(err_p_nodal <= tl_p_nodal))
    ok_angular = bool(np.all(err_l_modal <= tl_mom_modal) and np.all(err_l_nodal <= tl_l_nodal))
    momentum_error = float(max(err_p_modal.max(), err_p_nodal.max()))
    angular_error = float(max(err_l_modal.max(), err_l_nodal.max()))

    drift_m = np.abs(energy - energy[0]) / e_scale
    drift_n = np.abs(energy_nodal[1:] - energy_nodal[1]) / e_scale
    tl_e_modal = tol.BALANCE_ENERGY_RTOL + 2 * g_modal
    tl_e_nodal = tol.BALANCE_ENERGY_RTOL + 2 * g_modal + bE[1:] + bE[1]
    ok_energy = bool(np.all(drift_m <= tl_e_modal) and np.all(drift_n <= tl_e_nodal))
    drift = float(max(drift_m.max(), drift_n.max()))

    work_m = abs(energy_before + work.modal - energy[0]) / e_scale
    work_n = abs(energy_nodal[0] + work.nodal - energy_nodal[1]) / e_scale
    tl_w_modal = tol.BALANCE_WORK_RTOL + 2 * g_modal
    tl_w_nodal = tol.BALANCE_WORK_RTOL + 2 * g_modal + bE[0] + bE[1]
    ok_work = bool(work_m <= tl_w_modal and work_n <= tl_w_nodal)
    work_error = float(max(work_m, work_n))

    common = np.concatenate([[0], sub])
    E_modal_common = np.concatenate([[energy_before], energy[common]])
    P_modal_common = np.column_stack([momentum_before, momentum[:, common]])
    route_E = np.abs(E_modal_common - energy_nodal) / e_scale
    route_P = np.abs((P_modal_common - momentum_nodal) / scales[:, None])
    route_W = abs(work.modal - work.nodal) / e_scale
    tl_r_E = tol.BALANCE_ROUTE_RTOL + g_modal + bE
    tl_r_P = tol.BALANCE_ROUTE_RTOL + g_modal + bP
    tl_r_W = tol.BALANCE_ROUTE_RTOL + 2 * g_modal
    ok_routes = bool(np.all(route_E <= tl_r_E) and np.all(route_P <= tl_r_P)
                     and route_W <= tl_r_W)
    route = float(max(route_E.max(), route_P.max(), route_W))

    tolerances = {
        "energy": float(max(tl_e_modal, tl_e_nodal.max())),
        "momentum": float(tl_p_nodal.max()),
        "angular_momentum": float(tl_l_nodal.max()),
        "work": float(max(tl_w_modal, tl_w_nodal)),
        "routes": float(max(tl_r_E.max(), tl_r_P.max(), tl_r_W)),
        "energy_modal": float(tl_e_modal), "energy_nodal": float(tl_e_nodal.max()),
        "work_modal": float(tl_w_modal), "work_nodal": float(tl_w_nodal),
    }
    omega_max = float(np.abs(response.omega_all).max(initial=0.0))
    bound_parts = {
        "base": tol.BALANCE_ENERGY_RTOL, "n_terms": n_terms, "modal": float(2 * g_modal),
        "nodal_energy": float(bE.max()),
        "nodal_stiffness": float((rb["stiffness"] / e_scale).max()),
        "nodal_mass": float((rb["mass"] / e_scale).max()),
        "nodal_fields": float((rb["fields"] / e_scale).max()),
        "nodal_momentum": float(bP.max()),
        "phase": EPS * omega_max * float(np.abs(t).max()),
        "drift_modal": float(drift_m.max()), "drift_nodal": float(drift_n.max()),
    }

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
        ok_energy=ok_energy, ok_momentum=ok_momentum, ok_angular_momentum=ok_angular,
        ok_work=ok_work, ok_routes=ok_routes, tolerances=tolerances, bound_parts=bound_parts,
    )
    log.info("conservation balance:\n%s", out.summary())
    return out
