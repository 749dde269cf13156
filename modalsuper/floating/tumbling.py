"""The tumbling body: contact, floating-frame flight, and every return to the wall, chained.

A free body that leaves the wall rotating may come back to it: the demo's
free horse leaves with most of the approach energy in pitch and its centre of
mass still drifting toward the wall, and its hind end swings round into the
wall a few seconds later. `tumbling_motion` follows it through any number of
such contacts, with no time stepping outside the contacts:

1. the contact (`solve_contact`, linear theory: the rotation during a contact
   is small), then the force-free flight in the floating frame
   (`floating_response`: c(t) uniform, R(t) the Euler–Poinsot rotation, the
   elastic modes in the body frame, all in closed form);
2. `wall_return` finds the first time a boundary node reaches the wall again;
3. there the state is carried into a frame aligned with the body's current
   orientation R_1 (the world seen rotated by R_1^T: wall normal R_1^T n, the
   rigid velocities rotated, the elastic coordinates as they are) and the new
   contact is solved there, linearised about R_1, from that general start
   (`solve_contact(q_init=, qd_init=, offset=)`); then 1 again.

Each flight uses the model ``frame`` asks for, as `floating_response` has
them: the decoupled closed form (default), the coupled FFRF model
(`modalsuper.floating.coupled`: rotation and modes with every coupling term,
integrated by DOP853; the return search then bounds the gaps from the
integrated solution) or, for ``frame="floating"``, whichever the switch picks
for that flight, with the reason in the notes.

Each segment k maps its local positions to the inertial frame by
``x = R_w,k x_local + b_w,k``; `TumblingMotion.at` evaluates any points at any
times in the inertial frame, piecewise (the linear modal response during each
contact, the floating frame between contacts). Momentum and angular momentum
about the centre of mass are constant on each flight and jump by the wall's
impulse at each contact; the energy is constant throughout (a rigid,
frictionless wall does no work), to the contact solver's accuracy.

>>> import numpy as np
>>> from modalsuper.fem.model import FEModel, Material
>>> from modalsuper.geometry.structured import box_mesh
>>> from modalsuper.modal.basis import ModalBasis
>>> from modalsuper.contact import RigidWall
>>> model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2),
...                           Material(E=1e5, nu=0.3, rho=1000.0))
>>> basis = ModalBasis.compute(model, n_modes=12)
>>> # a wall at an angle: a corner hits, the box spins away and its far end comes back
>>> wall = RigidWall(0.1, normal=(1.0, 0.3, 0.0), gap=0.01)
>>> motion = tumbling_motion(basis, model, wall, t_end=12.0)
>>> len(motion.segments) >= 3
True
>>> seg = motion.segments[-1]
>>> e = motion.energy(np.linspace(seg.t_floating, seg.t_end, 50))
>>> bool(np.ptp(e) <= 1e-12 * e[0])   # constant on the flight
True
>>> bool(abs(e[0] / motion.segments[0].contact.energy_before - 1) < 1e-3)  # and across contacts
True
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..contact.result import ContactResult
from ..contact.solver import solve_contact
from ..contact.wall import RigidWall, contact_time_estimate
from ..errors import InputError, InputTypeError
from ..geometry.validate import boundary_nodes
from ..response.modal import check_times, modal_response
from ..sensors import SensorSet, Signals
from ..tolerances import (CONTACT_WORK_RTOL, COUPLED_RTOL_MAX, COUPLED_RTOL_MIN,
                          FLOATING_OMEGA_RTOL, FLOATING_SPIN_RTOL, HANDOVER_RTOL)
from ..validation import real_number
from .coupled import CoupledResponse, spin_ratio
from .recontact import WallReturn, wall_return
from .response import (FLOATING_FRAMES, FLOATING_QUANTITIES, FloatingResponse,
                       floating_response, observation_points, rotation_from_vector)

__all__ = ["TumblingSegment", "TumblingMotion", "tumbling_motion"]

log = logging.getLogger(__name__)

#: Most contacts `tumbling_motion` resolves by default.
MAX_CONTACTS = 50

#: `solve_contact`'s t_end for the contacts of a tumbling body, in contact-time
#: estimates: long enough for the touch at the start (the node is within the touch
#: tolerance of the wall), shorter than the episode, so that no linear re-contact
#: is searched for after it.
_ONE_EPISODE = 1e-2


@dataclass(frozen=True, eq=False)
class TumblingSegment:
    """One contact and the flight after it, in the segment's own frame.

    Attributes
    ----------
    t0 : float
        Inertial time of the segment's local clock zero, s.
    rotation, shift : ndarray, shapes (3, 3) and (3,)
        ``x = rotation @ x_local + shift`` maps the segment's local positions
        (m) to the inertial frame.
    contact : ContactResult
        The contact, in local time and coordinates.
    floating : FloatingResponse
        The flight after it (local; starts at ``floating.t_start``): a
        `coupled.CoupledResponse` when the flight uses the coupled FFRF model.
    t_floating : float
        Inertial time the flight starts, s.
    t_end : float
        Inertial time the segment ends (the next return, or the record's end), s.
        The flight is the half-open interval ``[t_floating, t_end)``: `t_end` is the
        next segment's ``t0`` (e.g. ``np.linspace(t_floating, t_end, n, endpoint=False)``).
    wall_return : WallReturn
        The search for the next return (local times).
    frame_reason : str
        Which floating-frame model the flight uses and why (``frame="floating"``:
        the switch's estimate; empty when the model was asked for).
    handover : float
        Largest distance between a boundary node's position in the floating frame
        and in the linear theory of the contact at the start of the flight, m:
        the linearisation error of the rotation during the contact (``~ theta^2 r / 2``).
    energy_jump : float
        Energy of the flight at its start relative to the contact's energy after
        (linear theory), minus 1: the same linearisation error (``~ theta^2``
        for a rotation about a principal axis).
    """

    t0: float
    rotation: np.ndarray
    shift: np.ndarray
    contact: ContactResult
    floating: FloatingResponse
    t_floating: float
    t_end: float
    wall_return: WallReturn
    handover: float = 0.0
    energy_jump: float = 0.0
    frame_reason: str = ""

    @property
    def frame(self) -> str:
        """The flight's model: ``"floating-coupled"`` or ``"floating-decoupled"``."""
        return ("floating-coupled" if isinstance(self.floating, CoupledResponse)
                else "floating-decoupled")

    @property
    def decoupled(self) -> FloatingResponse:
        """The flight's decoupled closed form: the flight itself, or the one a coupled flight
        starts from (same initial state; its `TorqueFreeRotation` gives the regime, the period
        and the rotation lines of `spectra.rotating`)."""
        return self.floating.decoupled if isinstance(self.floating, CoupledResponse) \
            else self.floating


@dataclass(frozen=True, eq=False)
class TumblingMotion:
    """Contacts and flights of a free body, evaluable at any time (module docstring).

    Attributes
    ----------
    segments : tuple of TumblingSegment
    t_end : float
        End of the record, s.
    notes : tuple of str
        What happened: each return, a limit reached.
    """

    segments: tuple
    t_end: float
    notes: tuple = ()
    _model: object = field(default=None, repr=False)
    _basis: object = field(default=None, repr=False)

    # -- piecewise evaluation ---------------------------------------------------------
    def _pieces(self, t):
        """For each segment: the indices of `t` in it, split into contact and flight."""
        starts = np.array([s.t0 for s in self.segments])
        k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)
        for j, seg in enumerate(self.segments):
            idx = np.flatnonzero(k == j)
            if idx.size:
                fly = t[idx] >= seg.t_floating
                yield seg, idx[~fly], idx[fly]

    def _times(self, t):
        t = check_times(t)
        if t.size and (t.min() < 0.0 or t.max() > self.t_end * (1 + 1e-12)):
            raise InputError(f"t must lie in the record [0, {self.t_end!r}] s, got "
                             f"[{float(t.min())!r}, {float(t.max())!r}] s")
        return t

    def at(self, points, t, quantity=None):
        """Inertial displacement, velocity or acceleration of material points.

        Parameters
        ----------
        points : array_like, shape (n_p, 3), or SensorSet
            Reference positions X, m, or sensors.
        t : array_like, shape (n_t,)
            Times in the record, s.
        quantity : {"displacement", "velocity", "acceleration"}, optional
            Default: the sensors' quantity, or "displacement".

        Returns
        -------
        ndarray, shape (n_p, 3, n_t), or Signals (for a SensorSet)
        """
        X, C, quantity = observation_points(points, self._model.body, quantity)
        t = self._times(t)
        order = FLOATING_QUANTITIES.index(quantity)
        n_p = X.shape[0]
        out = np.empty((n_p, 3, t.size))
        rows = None
        for seg, i_c, i_f in self._pieces(t):
            local = np.empty((n_p, 3, i_c.size + i_f.size))
            if i_c.size:
                if rows is None:
                    rows = np.asarray(C @ self._basis.all_modes).reshape(n_p, 3, -1)
                r = modal_response(self._basis, seg.contact.load, t[i_c] - seg.t0,
                                   q_init=seg.contact.q_init, qd_init=seg.contact.qd_init,
                                   derivatives=(order,))
                local[:, :, :i_c.size] = np.einsum("pcn,nt->pct", rows,
                                                   np.asarray((r.q, r.qd, r.qdd)[order]))
            if i_f.size:
                tau = _local(seg, t[i_f])
                local[:, :, i_c.size:] = seg.floating.at(X, tau, quantity) \
                    if not isinstance(points, SensorSet) else \
                    seg.floating.at(points, tau, quantity).values
            idx = np.concatenate([i_c, i_f])
            g = np.einsum("ij,pjt->pit", seg.rotation, local)
            if order == 0:  # x = Rw (X + u_local) + b  =>  u = Rw (X + u_local) + b - X
                g += (X @ seg.rotation.T + seg.shift - X)[:, :, None]
            out[:, :, idx] = g
        if isinstance(points, SensorSet):
            return Signals(t=t, values=out, names=points.names, positions=points.positions,
                           quantity=quantity)
        return out

    def fields(self, t):
        """Every node at times t, without locating points (for motion frames).

        Returns
        -------
        displacement, velocity, elastic : ndarray, each (n_nodes, 3, n_t)
            Inertial displacement ``x - X`` (m) and velocity (m/s), and the
            elastic part of the displacement as seen in the inertial frame (m;
            ``R_w,k Phi q`` in a contact, ``R u_e`` on a flight). Closed form at
            each time (the phases in plain double precision: frames, not records).
        """
        t = self._times(t)
        basis, body = self._basis, self._model.body
        X = np.asarray(body.points, dtype=np.float64)
        n = X.shape[0]
        u, v, el = (np.empty((n, 3, t.size)) for _ in range(3))
        n_r = basis.phi0.shape[1]
        Phi_all = basis.all_modes
        for seg, i_c, i_f in self._pieces(t):
            if i_c.size:
                r = modal_response(basis, seg.contact.load, t[i_c] - seg.t0,
                                   q_init=seg.contact.q_init, qd_init=seg.contact.qd_init,
                                   derivatives=(0, 1))
                q, qd = np.asarray(r.q), np.asarray(r.qd)
                ul = (Phi_all @ q).reshape(n, 3, -1)
                u[:, :, i_c] = (np.einsum("ij,pjt->pit", seg.rotation, X[:, :, None] + ul)
                                + seg.shift[None, :, None] - X[:, :, None])
                v[:, :, i_c] = np.einsum("ij,pjt->pit", seg.rotation,
                                         (Phi_all @ qd).reshape(n, 3, -1))
                el[:, :, i_c] = np.einsum("ij,pjt->pit", seg.rotation,
                                          (basis.phi @ q[n_r:]).reshape(n, 3, -1))
            if i_f.size:
                fr = seg.floating
                tau = _local(seg, t[i_f])
                if isinstance(fr, CoupledResponse):
                    Rl, Wl, q, qd = fr.rotation.kinematics(tau - fr.t_start)
                    q, qd = q.T, qd.T
                else:
                    q, qd = _elastic_state_many(fr, tau)
                    Rl, Wl = fr.rotation.at(tau - fr.t_start)
                ue = (basis.phi @ q).reshape(n, 3, -1)
                ued = (basis.phi @ qd).reshape(n, 3, -1)
                Rg = np.einsum("ij,tjk->tik", seg.rotation, Rl)
                Wg = Wl @ seg.rotation.T
                cg = fr.com(tau) @ seg.rotation.T + seg.shift
                y = (X - fr.reference_com)[:, :, None] + ue
                Ry = np.einsum("tij,pjt->pit", Rg, y)
                u[:, :, i_f] = cg.T[None] + Ry - X[:, :, None]
                vg = fr.com_velocity @ seg.rotation.T
                v[:, :, i_f] = (vg[None, :, None] + np.cross(Wg.T[None], Ry, axis=1)
                                + np.einsum("tij,pjt->pit", Rg, ued))
                el[:, :, i_f] = np.einsum("tij,pjt->pit", Rg, ue)
        return u, v, el

    def _flight(self, t, what):
        t = self._times(t)
        out = []
        for seg, i_c, i_f in self._pieces(t):
            if i_c.size:
                raise InputError(f"{what} is given on the flights only (between contacts); "
                                 f"t = {float(t[i_c[0]])!r} s lies in a contact "
                                 f"[{seg.t0!r}, {seg.t_floating!r}] s")
            out.append((seg, i_f, _local(seg, t[i_f])))
        return t, out

    def com(self, t):
        """Centre of mass on the flights, (n_t, 3), m."""
        t, parts = self._flight(t, "com")
        c = np.empty((t.size, 3))
        for seg, i, tau in parts:
            c[i] = seg.floating.com(tau) @ seg.rotation.T + seg.shift
        return c

    def orientation(self, t):
        """R(t) (n_t, 3, 3) (reference to current, about the centre of mass) and the
        inertial angular velocity (n_t, 3), rad/s, on the flights."""
        t, parts = self._flight(t, "orientation")
        R, W = np.empty((t.size, 3, 3)), np.empty((t.size, 3))
        for seg, i, tau in parts:
            Rl, Wl = seg.floating.rotation.at(tau - seg.floating.t_start)
            R[i] = np.einsum("ij,tjk->tik", seg.rotation, Rl)
            W[i] = Wl @ seg.rotation.T
        return R, W

    def rigid(self, t):
        """Centre of mass, orientation and angular velocity at any times of the record.

        On the flights exact (the floating frame); during a contact from the
        linear theory of its segment (the H0 coordinates: centre-of-mass
        displacement, rotation ``exp([theta]x)``, angular velocity), composed
        with the segment's frame.

        Returns
        -------
        com : ndarray, shape (n_t, 3)
            m.
        rotation : ndarray, shape (n_t, 3, 3)
            Reference-to-current rotation about the centre of mass.
        omega : ndarray, shape (n_t, 3)
            Inertial angular velocity, rad/s.
        """
        t = self._times(t)
        c, R, W = np.empty((t.size, 3)), np.empty((t.size, 3, 3)), np.empty((t.size, 3))
        model, basis = self._model, self._basis
        T6 = model.rigid_modes()
        MT6 = model.M @ T6
        P = np.linalg.lstsq(T6.T @ MT6, MT6.T @ basis.phi0, rcond=None)[0]  # phi0 q = T6 P q
        Xc = np.asarray(model.center_of_mass, dtype=np.float64)
        for seg, i_c, i_f in self._pieces(t):
            if i_c.size:
                r = modal_response(basis, seg.contact.load, t[i_c] - seg.t0,
                                   q_init=seg.contact.q_init, qd_init=seg.contact.qd_init,
                                   derivatives=(0, 1))
                n_r = basis.phi0.shape[1]
                disp = P @ np.asarray(r.q)[:n_r]
                vel = P @ np.asarray(r.qd)[:n_r]
                c[i_c] = (Xc + disp[:3].T) @ seg.rotation.T + seg.shift
                R[i_c] = np.einsum("ij,tjk->tik", seg.rotation,
                                   np.array([rotation_from_vector(th) for th in disp[3:].T]))
                W[i_c] = vel[3:].T @ seg.rotation.T
            if i_f.size:
                tau = _local(seg, t[i_f])
                c[i_f] = seg.floating.com(tau) @ seg.rotation.T + seg.shift
                Rl, Wl = seg.floating.rotation.at(tau - seg.floating.t_start)
                R[i_f] = np.einsum("ij,tjk->tik", seg.rotation, Rl)
                W[i_f] = Wl @ seg.rotation.T
        return c, R, W

    def momentum(self, t):
        """Linear momentum on the flights, (n_t, 3), N s."""
        t, parts = self._flight(t, "momentum")
        p = np.empty((t.size, 3))
        for seg, i, tau in parts:
            p[i] = seg.floating.momentum(tau) @ seg.rotation.T
        return p

    def angular_momentum(self, t):
        """Angular momentum about the centre of mass on the flights, (n_t, 3), N m s."""
        t, parts = self._flight(t, "angular_momentum")
        h = np.empty((t.size, 3))
        for seg, i, tau in parts:
            h[i] = seg.floating.angular_momentum(tau) @ seg.rotation.T
        return h

    def energy(self, t):
        """Total energy (rigid kinetic plus elastic) on the flights, (n_t,), J."""
        t, parts = self._flight(t, "energy")
        e = np.empty(t.size)
        for seg, i, tau in parts:
            e[i] = seg.floating.energy(tau)
        return e

    @property
    def contact_intervals(self):
        """``[(t_touch_start, t_flight_start), ...]`` of every segment, s."""
        return [(s.t0 + (s.contact.episodes[0].t_start if s.contact.episodes else 0.0),
                 s.t_floating) for s in self.segments]

    @property
    def frames(self) -> tuple:
        """Each flight's model (`TumblingSegment.frame`), in order."""
        return tuple(s.frame for s in self.segments)

    @property
    def note(self):
        """One line: the contacts and how the record ends."""
        n = len(self.segments)
        return (f"tumbling: {n} contact{'s' if n != 1 else ''} with the wall up to "
                f"t = {self.t_end:.6g} s" + ("; " + "; ".join(self.notes) if self.notes else ""))


def _local(seg, t):
    """Local flight times of inertial times t (>= seg.t_floating; rounding of t0 + t_start)."""
    return np.maximum(t - seg.t0, seg.floating.t_start)


def _elastic_state(fr, tau):
    """Elastic (q, q') of the decoupled floating response at local time tau (exact)."""
    w, dt = fr.omega, tau - fr.t_start
    c, s = np.cos(w * dt), np.sin(w * dt)
    q = fr.q_start * c + np.divide(fr.qd_start * s, w, out=fr.qd_start * dt, where=w > 0)
    return q, fr.qd_start * c - fr.q_start * w * s


def _flight_state(fr, tau):
    """R (3, 3), inertial Omega (3,), elastic q and q' (body frame) of a flight at local time tau.

    The closed form on a decoupled flight; the integrated state on a coupled one.
    """
    if isinstance(fr, CoupledResponse):
        R, W, q, qd = fr.rotation.kinematics([tau - fr.t_start])
        return R[0], W[0], q[0], qd[0]
    R, W = fr.rotation.at([tau - fr.t_start])
    q, qd = _elastic_state(fr, tau)
    return R[0], W[0], q, qd


def _build_flight(basis, model, contact, frame, omega_rtol, rtol):
    """The flight after `contact` in the model `frame` asks for, and why that model."""
    fr = floating_response(basis, model, contact.load, q_init=contact.q_init,
                           qd_init=contact.qd_init, frame=frame, omega_rtol=omega_rtol,
                           rtol=rtol)
    if frame != "floating":
        return fr, ""
    coupled = isinstance(fr, CoupledResponse)
    ratio = spin_ratio(fr)
    if coupled and ratio <= FLOATING_SPIN_RTOL:
        # the estimate is relative to a vanishing angular velocity: the decoupled form is the
        # linear theory's rigid motion to rounding (as `workflows.motion.load_then_floating`)
        return fr.decoupled, (f"decoupled: the body does not rotate (spin {ratio:.2g} of the "
                              f"fastest node's speed <= FLOATING_SPIN_RTOL = "
                              f"{FLOATING_SPIN_RTOL:g})")
    if coupled:
        return fr, f"coupled FFRF model, {fr.reason}"
    err = fr.coupling["angular_velocity_error"]
    limit = FLOATING_OMEGA_RTOL if omega_rtol is None else omega_rtol
    return fr, (f"decoupled: its estimated angular-velocity error {err:.3g} <= omega_rtol = "
                f"{limit:g}")


def _handover(fr, contact, basis, model, nb):
    """Node positions at the start of the flight: floating frame minus linear theory, (n_b, 3)."""
    r = modal_response(basis, contact.load, [fr.t_start], q_init=contact.q_init,
                       qd_init=contact.qd_init, derivatives=(0,))
    Phi_all = basis.all_modes
    X = model.body.points[nb]
    lin = X + (Phi_all @ np.asarray(r.q)[:, 0]).reshape(-1, 3)[nb]
    R0, _ = fr.rotation.at([0.0])
    y = X - fr.reference_com + (basis.phi @ fr.q_start).reshape(-1, 3)[nb]
    return fr.com_start + y @ R0[0].T - lin


def _elastic_state_many(fr, tau):
    """Elastic (q, q') (n, n_t) of the decoupled floating response at local times tau."""
    w = fr.omega[:, None]
    dt = (np.asarray(tau) - fr.t_start)[None, :]
    c, s = np.cos(w * dt), np.sin(w * dt)
    q0, qd0 = fr.q_start[:, None], fr.qd_start[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        sw = np.where(w > 0, s / np.where(w > 0, w, 1.0), dt)
    return q0 * c + qd0 * sw, qd0 * c - q0 * w * s


def _modal_rigid(basis, model, v, omega):
    """H0 modal velocity of the rigid field (v, omega about the centre of mass)."""
    field_ = model.rigid_modes() @ np.concatenate([v, omega])
    return basis.phi0.T @ (model.M @ field_)


def tumbling_motion(basis, model, wall, contact=None, *, t_end, q_init=None, qd_init=None,
                    max_contacts=MAX_CONTACTS, frame="floating-decoupled", omega_rtol=None,
                    rtol=1e-10, cache=True, cache_dir=None) -> TumblingMotion:
    """Contacts and floating-frame flights of a free body hitting a wall, up to `t_end`.

    Parameters
    ----------
    basis : ModalBasis
        Of a free body (all six rigid motions in H0).
    model : FEModel
    wall : RigidWall
    contact : ContactResult, optional
        The first contact, if already solved (``solve_contact(basis, wall, model)``).
    t_end : float
        End of the record, s.
    q_init, qd_init : array_like, optional
        A general start for the first contact (see `solve_contact`); `q_init`
        defaults to zero when only `qd_init` is given.
    max_contacts : int, optional
        Most contacts resolved; the record ends at the next return with a note.
    frame : {"floating-decoupled", "floating", "floating-coupled"}, optional
        The model of every flight, as `floating_response`'s: the decoupled
        closed form (default), the coupled FFRF model
        (`modalsuper.floating.coupled`, DOP853), or ``"floating"``: decided per
        flight, the coupled model when `coupled.decoupling_error` estimates the
        decoupled form's angular-velocity error above `omega_rtol` (a flight that
        does not rotate, `coupled.spin_ratio` at most
        `tolerances.FLOATING_SPIN_RTOL`, keeps the decoupled form); each flight's
        choice and reason go into `TumblingSegment.frame_reason` and the notes.
    omega_rtol : float, optional
        The switch's tolerance for ``frame="floating"``; default
        `tolerances.FLOATING_OMEGA_RTOL` (1e-3).
    rtol : float, optional
        DOP853 relative tolerance of the coupled flights.
    cache, cache_dir
        Passed to `solve_contact` (the contact flexibility).

    Returns
    -------
    TumblingMotion

    Raises
    ------
    TypeError
        `wall` or `contact` of the wrong type.
    ValueError
        `t_end` not after the first contact, a bad `max_contacts`, a body that is not
        free, an unknown `frame`, `omega_rtol` not a positive number, `rtol` outside
        the DOP853 range.
    """
    if not isinstance(wall, RigidWall):
        raise InputTypeError(f"wall must be a RigidWall, got {type(wall).__name__}")
    if contact is not None and not isinstance(contact, ContactResult):
        raise InputTypeError(f"contact must be a ContactResult or None, got "
                             f"{type(contact).__name__}")
    t_end = real_number("t_end", t_end, positive=True, unit="s")
    if isinstance(max_contacts, bool) or int(max_contacts) != max_contacts or max_contacts < 1:
        raise InputError(f"max_contacts must be an integer >= 1, got {max_contacts!r}")
    if not isinstance(frame, str) or frame not in FLOATING_FRAMES:
        raise InputError(f"frame must be one of {list(FLOATING_FRAMES)}, got {frame!r}")
    if omega_rtol is not None and (isinstance(omega_rtol, bool) or not isinstance(
            omega_rtol, (int, float, np.floating)) or not np.isfinite(omega_rtol)
            or omega_rtol <= 0):
        raise InputError(f"omega_rtol must be a positive relative tolerance (e.g. 1e-3) or "
                         f"None, got {omega_rtol!r}")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float, np.floating)) or not (
            COUPLED_RTOL_MIN <= rtol <= COUPLED_RTOL_MAX):
        raise InputError(f"rtol must lie in [{COUPLED_RTOL_MIN:g}, {COUPLED_RTOL_MAX:g}] "
                         f"(DOP853's useful range), got rtol = {rtol!r}")
    kw = dict(cache=cache, cache_dir=cache_dir)
    if qd_init is not None and q_init is None:
        q_init = np.zeros(np.shape(qd_init))
    if contact is None:
        contact = solve_contact(basis, wall, model, q_init=q_init, qd_init=qd_init, **kw)
    n = np.asarray(wall.normal)
    d = float(contact.offset)
    Xc = np.asarray(model.center_of_mass, dtype=np.float64)
    nb = boundary_nodes(model.body.cells)
    size = float(np.ptp(model.body.points, axis=0).max())
    Rw, bw, t0 = np.eye(3), np.zeros(3), 0.0
    segments, notes = [], []
    while True:
        fr, why = _build_flight(basis, model, contact, frame, omega_rtol, rtol)
        if why:
            notes.append(f"flight {len(segments) + 1}: {why}")
            log.info("%s", notes[-1])
        t_fly = t0 + fr.t_start
        if t_fly >= t_end:
            notes.append(f"the record ends during contact {len(segments) + 1}")
            back = WallReturn(None, None, t_end - t0, t_end - t0, np.nan, 0.0, 0)
            segments.append(TumblingSegment(t0, Rw, bw, contact, fr, t_fly, t_end, back,
                                            frame_reason=why))
            break
        local_wall = RigidWall(wall.speed, normal=Rw.T @ n, gap=0.0, dt=wall.dt,
                               n_modes_contact=wall.n_modes_contact)
        jump = _handover(fr, contact, basis, model, nb)
        handover = float(np.linalg.norm(jump, axis=1).max())
        back = wall_return(fr, local_wall, t_end=t_end - t0, boundary=nb,
                           offset=d - float(n @ bw),
                           allowance=float(np.abs(jump @ local_wall.normal).max()))
        t1 = t_end if back.time is None else t0 + back.time
        work = contact.work / contact.energy_before if contact.energy_before > 0 else 0.0
        if abs(work) > CONTACT_WORK_RTOL:
            notes.append(f"contact {len(segments) + 1} (t = {t0:.6g} s) did {work:.2g} of the "
                         "energy in work: the rigid wall does none (the contact keeps fewer "
                         "modes than the flight, or its step could not be refined enough: "
                         "contact.info notes say which)")
            log.warning("%s", notes[-1])
        e_jump = float(fr.energy([fr.t_start])[0] / contact.energy_after - 1.0)
        if max(handover / size, abs(e_jump)) > HANDOVER_RTOL:
            notes.append(f"contact {len(segments) + 1} rotates the body by "
                         f"{np.linalg.norm(fr.theta_start):.3g} rad: its linear theory is off by "
                         f"{handover:.3g} m in position and {e_jump:.2g} in energy at the "
                         "hand-over to the floating frame")
            log.warning("%s", notes[-1])
        segments.append(TumblingSegment(t0, Rw, bw, contact, fr, t_fly, t1, back, handover,
                                        e_jump, why))
        if back.time is None:
            break
        if len(segments) >= max_contacts:
            notes.append(f"node {back.node} returns to the wall at t = {t1:.6g} s, beyond "
                         f"max_contacts = {max_contacts}: the record ends there")
            segments[-1] = TumblingSegment(t0, Rw, bw, contact, fr, t_fly, t1, back, handover,
                                           e_jump, why)
            t_end = t1
            break
        # the state at the return, carried into a frame aligned with the current orientation
        tau = back.time
        Rl, Wl, q_e, qd_e = _flight_state(fr, tau)
        cl = fr.com([tau])[0]
        Rw_new = Rw @ Rl
        bw_new = Rw @ cl + bw - Rw_new @ Xc
        qd_r = _modal_rigid(basis, model, Rl.T @ fr.com_velocity, Rl.T @ Wl)
        q_new = np.concatenate([np.zeros(basis.phi0.shape[1]), q_e])
        qd_new = np.concatenate([qd_r, qd_e])
        n_new = Rw_new.T @ n
        d_new = d - float(n @ bw_new)
        nodes_v = (basis.all_modes @ qd_new).reshape(-1, 3)[nb] @ n_new
        # the speed sets the contact's reach (candidates, band): the fastest normal motion
        speed = max(float(np.abs(nodes_v).max()), 1e-3 * wall.speed)
        wall_k = RigidWall(speed, normal=n_new, gap=0.0, dt=wall.dt,
                           n_modes_contact=wall.n_modes_contact)
        notes.append(f"node {back.node} returns to the wall at t = {t1:.6g} s (rotation "
                     f"{np.degrees(np.arccos(np.clip((np.trace(Rw_new) - 1) / 2, -1, 1))):.1f} "
                     "deg from the reference): contact resolved about that orientation")
        log.info("%s", notes[-1])
        # one episode per contact (t_end: no linear re-contact search after it): each later
        # touch is found in the floating frame and linearised about its own orientation
        contact = solve_contact(basis, wall_k, model, q_init=q_new, qd_init=qd_new,
                                offset=d_new, t_end=_ONE_EPISODE * contact_time_estimate(model, n_new),
                                **kw)
        Rw, bw, t0 = Rw_new, bw_new, t1
    return TumblingMotion(segments=tuple(segments), t_end=float(t_end), notes=tuple(notes),
                          _model=model, _basis=basis)
