"""When does a tumbling body come back to the wall?

After a contact the free body leaves the wall, but a rotating body can swing a
far part of itself back: the horse that pitches away at 0.16 rad/s while its
centre of mass recedes at a few cm/s brings its hind end round. `wall_return`
finds the first time, after the body has lifted off, at which a boundary node
of the floating-frame motion (`FloatingResponse`) reaches the wall plane
again, so that a record never lets the body pass through the wall.

The search is conservative advancement, which cannot step over a touch: with
``V`` a bound on the normal speed of every boundary node,

    V = |c'| + Omega_max (r_max + U_max) + U'_max,

(Omega_max = |L| / I_min, r_max the largest distance of a boundary node from
the centre of mass, U_max and U'_max bounds of the elastic displacement and
velocity of a boundary node from the modal amplitudes
``a_k = sqrt(q_k^2 + (q'_k / omega_k)^2)``), the smallest gap g(t) over the
boundary nodes can fall by at most ``V dt`` in a step dt, so stepping by
``dt = g(t) / V`` never passes a zero of g. The gap is the exact one of the
decoupled floating frame: ``x_i(t) = c(t) + R(t) (X_i - X_c + u_e,i(t))``. A
touch is a gap below ``RETURN_GAP_RTOL`` times the body's size; it is then
located by bisection to the same tolerance.

A coupled flight (`coupled.CoupledResponse`, the FFRF model integrated by
DOP853) has no closed form to bound: its gaps are those of the integrated
state (R, c, q and q' in the body frame), and the bounds come from the
integrated solution itself, window by window ahead of the search
(`CoupledRigidMotion.envelope`: |Omega|, |Omega'| and the modal amplitudes
sampled at every step and between, times `RETURN_BOUND_SAFETY`); each window is
a quarter of the time already searched, at least `_WINDOW_PERIODS` periods of
the fastest kept mode, so the integration runs at most a quarter past the return.

The search starts once the smallest gap exceeds ``RETURN_GAP_RTOL * size``
after t_start (the lift-off; the contact solver resolves the re-contacts of
the contact itself, within its own horizon, before the floating frame starts).

>>> import numpy as np
>>> from modalsuper.fem.model import FEModel, Material
>>> from modalsuper.geometry.structured import box_mesh
>>> from modalsuper.modal.basis import ModalBasis
>>> from modalsuper.contact import RigidWall
>>> from modalsuper.floating import floating_response
>>> model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2),
...                           Material(E=1e7, nu=0.3, rho=1000.0))
>>> basis = ModalBasis.compute(model, n_modes=4)
>>> # 0.1 m from the wall (normal +x), receding at 0.05 m/s, spinning at 1 rad/s about z:
>>> # the long side swings round and reaches the wall at 0.2 + 0.05 t = 0.1 cos t + 0.5 sin t
>>> v0 = model.rigid_modes() @ [0.05, 0.0, 0.0, 0.0, 0.0, 1.0]
>>> fr = floating_response(basis, model, v0=v0)
>>> back = wall_return(fr, RigidWall(0.1, gap=0.1), t_end=10.0)
>>> round(back.time, 6)
0.230349
>>> bool(abs(back.min_gap) <= 2 * back.tolerance)  # touching, to the tolerance
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..contact.wall import RigidWall
from ..errors import InputError, InputTypeError
from ..geometry.validate import boundary_nodes
from ..tolerances import RETURN_GAP_RTOL, RETURN_MAX_STEPS
from ..validation import real_number
from .coupled import CoupledResponse
from .response import FloatingResponse

__all__ = ["WallReturn", "wall_return"]

#: The bounds of a coupled flight's gaps: the sampled maxima of its rotation rates and modal
#: amplitudes (`CoupledRigidMotion.envelope`) times this factor. They change on the slow
#: scales of the rotation and of the coupling, the samples are a step of the fastest mode
#: apart: the factor covers what a sample can miss many times over.
RETURN_BOUND_SAFETY = 1.5

#: The first bound window of a coupled flight, in periods of its fastest kept mode (the
#: integration's own time scale: a flight that returns at once integrates little past it).
_WINDOW_PERIODS = 2.0


@dataclass(frozen=True)
class WallReturn:
    """The outcome of `wall_return`.

    Attributes
    ----------
    time : float or None
        First time after the lift-off at which a boundary node reaches the wall
        plane, s; None when none does before `t_end`.
    node : int or None
        That node (index into the body's points).
    t_lift_off : float
        Time from which the search ran (the smallest gap first above the touch
        tolerance after t_start), s.
    t_end : float
        End of the search, s.
    min_gap : float
        Smallest gap over the search, m (0 to the tolerance at a return; far from
        the wall, where the search needs only a bound, the gap of the rigid motion).
    tolerance : float
        The touch tolerance, m (`tolerances.RETURN_GAP_RTOL` times the body's size).
    n_evaluations : int
        Gap evaluations the search took.
    """

    time: Optional[float]
    node: Optional[int]
    t_lift_off: float
    t_end: float
    min_gap: float
    tolerance: float
    n_evaluations: int

    @property
    def note(self) -> str:
        """One line for reports: when the body comes back, or that it does not."""
        if self.time is None:
            return (f"no boundary node returns to the wall between t = {self.t_lift_off:.6g} s "
                    f"and t = {self.t_end:.6g} s (smallest gap {self.min_gap:.3g} m)")
        return (f"node {self.node} returns to the wall at t = {self.time:.6g} s (the floating "
                f"frame's rotation brings it back); the record ends there")

    def to_dict(self) -> dict:
        """Plain-Python fields and the note, for JSON and HDF5 attributes."""
        return dict(time=self.time, node=self.node, t_lift_off=self.t_lift_off, t_end=self.t_end,
                    min_gap=self.min_gap, tolerance=self.tolerance,
                    n_evaluations=self.n_evaluations, note=self.note)


class _Gaps:
    """Gaps and their rates of the boundary nodes at a time, and bounds of their derivatives."""

    def __init__(self, fr, wall, nodes, d):
        body = fr.model.body
        self.fr, self.n, self.d = fr, np.asarray(wall.normal), d
        self.r = body.points[nodes] - fr.reference_com
        phi = np.asarray(fr.basis.phi)
        self.Phi = np.stack([phi[3 * nodes + c] for c in range(3)], axis=1)  # (n_b, 3, N)
        w = self.w = fr.omega
        amp = np.sqrt(fr.q_start**2 + np.divide(fr.qd_start, w, out=np.zeros_like(w),
                                                where=w > 0) ** 2)
        node_norm = np.linalg.norm(self.Phi, axis=1)  # (n_b, N)
        U, Ud, Udd = node_norm @ amp, node_norm @ (w * amp), node_norm @ (w * w * amp)
        rot = fr.rotation
        L = float(np.linalg.norm(rot.angular_momentum))
        i_min = float(rot.principal_moments.min())
        om = min(L / i_min, np.sqrt(2.0 * rot.energy / i_min)) if L > 0 else 0.0
        rho = float(np.max(np.linalg.norm(self.r, axis=1) + U))
        #: |d g_i / dt| <= V and |d^2 g_i / dt^2| <= A for every node and time
        self.V = float(np.linalg.norm(fr.com_velocity)) + om * rho + float(Ud.max())
        self.A = (om * L / i_min) * rho + om * om * rho + 2.0 * om * float(Ud.max()) \
            + float(Udd.max())
        #: the rigid part of the gaps, g_r = n . (c + R r): |g_r''| <= A_rigid; and the bound
        #: |g_i - g_r,i| <= U_i of the elastic part (free vibration: constant amplitudes)
        r_max = float(np.linalg.norm(self.r, axis=1).max())
        self.A_rigid = (om * L / i_min + om * om) * r_max
        self.U = U
        self.count = 0

    #: the bounds hold up to this time (the closed form: everywhere)
    valid_until = np.inf

    def refresh(self, t):
        """Bounds from time t on (the decoupled ones hold everywhere)."""

    def rigid(self, t):
        """(g_r, g_r') of every boundary node at time t: the gaps without the vibration."""
        fr = self.fr
        R, Om = fr.rotation.at([t - fr.t_start])
        Rr = self.r @ R[0].T
        g = (Rr + fr.com([t])[0]) @ self.n - self.d
        return g, (np.cross(Om[0], Rr) + fr.com_velocity) @ self.n

    def __call__(self, t, live=slice(None)):
        """(g, g') of the boundary nodes `live` (default all) at time t, m and m/s."""
        fr, w = self.fr, self.w
        tau = t - fr.t_start
        c, s = np.cos(w * tau), np.sin(w * tau)
        q = fr.q_start * c + np.divide(fr.qd_start * s, w, out=fr.qd_start * tau, where=w > 0)
        qd = fr.qd_start * c - fr.q_start * w * s
        R, Om = fr.rotation.at([tau])
        u, ud = self._elastic(q, qd, live)
        Ry = (self.r[live] + u) @ R[0].T
        g = (Ry + fr.com([t])[0]) @ self.n - self.d
        gd = (np.cross(Om[0], Ry) + ud @ R[0].T + fr.com_velocity) @ self.n
        self.count += 1
        return g, gd

    def _elastic(self, q, qd, live):
        """Body-frame elastic displacement and velocity of the nodes `live`, (n, 3) each.

        One matrix product of the (3 n, N) rows with [q q']: a stacked (3, N) @ (N,)
        product per node was most of a return search's time."""
        P = self.Phi if isinstance(live, slice) else self.Phi[live]
        uv = P.reshape(-1, P.shape[-1]) @ np.column_stack([q, qd])
        uv = uv.reshape(P.shape[0], 3, 2)
        return uv[..., 0], uv[..., 1]

    def lowest(self, t):
        g, _ = self(t)
        i = int(np.argmin(g))
        return float(g[i]), i


class _CoupledGaps(_Gaps):
    """`_Gaps` of a coupled flight: the integrated state, bounds per window (module docstring)."""

    def __init__(self, fr, wall, nodes, d, t_end):
        body = fr.model.body
        self.fr, self.n, self.d, self.t_end = fr, np.asarray(wall.normal), d, float(t_end)
        self.r = body.points[nodes] - fr.reference_com
        phi = np.asarray(fr.basis.phi)
        self.Phi = np.stack([phi[3 * nodes + c] for c in range(3)], axis=1)  # (n_b, 3, N)
        self.w = fr.omega
        self._node_norm = np.linalg.norm(self.Phi, axis=1)  # (n_b, N)
        self._r_norm = np.linalg.norm(self.r, axis=1)
        w_max = float(self.w.max()) if np.any(self.w > 0) else 1.0
        self._window = _WINDOW_PERIODS * 2.0 * np.pi / w_max
        self.count = 0
        self.valid_until = -np.inf
        self.refresh(fr.t_start)

    def refresh(self, t):
        """Bounds over ``[t, t + window]`` from the integrated solution."""
        fr, k = self.fr, RETURN_BOUND_SAFETY
        b = min(t + max(self._window, 0.25 * (t - fr.t_start)), self.t_end)
        env = fr.rotation.envelope(t - fr.t_start, max(b, t) - fr.t_start)
        om, al = k * env["omega"], k * env["alpha"]
        amp, rate = k * env["amplitude"], k * env["amplitude_rate"]
        U = self._node_norm @ amp
        Ud = float((self._node_norm @ (self.w * amp)).max())
        Udd = float((self._node_norm @ (self.w**2 * rate)).max())
        rho = float(np.max(self._r_norm + U))
        self.V = float(np.linalg.norm(fr.com_velocity)) + om * rho + Ud
        self.A = al * rho + om * om * rho + 2.0 * om * Ud + Udd
        self.A_rigid = (al + om * om) * float(self._r_norm.max())
        self.U = U
        self.valid_until = b

    def _state(self, t):
        fr = self.fr
        R, Om, q, qd = fr.rotation.kinematics([t - fr.t_start])
        return R[0], Om[0], q[0], qd[0], fr.com([t])[0]

    def rigid(self, t):
        R, Om, _, _, c = self._state(t)
        Rr = self.r @ R.T
        return (Rr + c) @ self.n - self.d, (np.cross(Om, Rr) + self.fr.com_velocity) @ self.n

    def __call__(self, t, live=slice(None)):
        R, Om, q, qd, c = self._state(t)
        u, ud = self._elastic(q, qd, live)
        Ry = (self.r[live] + u) @ R.T
        g = (Ry + c) @ self.n - self.d
        gd = (np.cross(Om, Ry) + ud @ R.T + self.fr.com_velocity) @ self.n
        self.count += 1
        return g, gd


def _safe_step(g, gd, level, A):
    """Largest dt over which no gap can fall to `level`: g + g' dt - A dt^2 / 2 > level."""
    h = np.maximum(g - level, 0.0)
    if A > 0:
        return float(np.min((gd + np.sqrt(gd * gd + 2.0 * A * h)) / A))
    closing = gd < 0
    return float(np.min(h[closing] / -gd[closing])) if np.any(closing) else np.inf


def _first_below(gaps, a, b, level, dt, i_b):
    """Bisect [a, b] (smallest gap above `level` at a, at or below at b) to width `dt`."""
    while b - a > dt:
        m = 0.5 * (a + b)
        gm, im = gaps.lowest(m)
        if gm <= level:
            b, i_b = m, im
        else:
            a = m
    return float(b), i_b


def wall_return(fr, wall, *, t_end, boundary=None, offset=None,
                allowance=0.0) -> WallReturn:
    """The first time after lift-off at which the floating body reaches the wall again.

    Parameters
    ----------
    fr : FloatingResponse
        The motion after the contact (e.g. ``floating_response(basis, model,
        contact.load, v0=contact.v0)``), decoupled or coupled (`CoupledResponse`).
    wall : RigidWall
        The wall of the contact (its plane is placed as in `solve_contact`).
    t_end : float
        End of the search (the record's end), s, > ``fr.t_start``.
    boundary : array_like of int, optional
        The boundary nodes (default: found from the body's cells).
    offset : float, optional
        The wall plane ``normal . x = offset``, m (default
        ``wall.plane_offset(body)``, as `solve_contact`; `ContactResult.offset`).
    allowance : float, optional
        Before the lift-off, a penetration up to this depth (m, plus the touch
        tolerance) is not a return: the floating frame starts from the linear
        state at the end of a contact, whose positions differ from it by
        ``O(theta^2 r)`` (`floating.tumbling` passes that difference).

    Returns
    -------
    WallReturn

    Raises
    ------
    TypeError
        `fr` not a FloatingResponse or `wall` not a RigidWall.
    ValueError
        `t_end` not finite or not after t_start; the search needs more than
        `tolerances.RETURN_MAX_STEPS` gap evaluations.
    """
    if not isinstance(fr, FloatingResponse):
        raise InputTypeError(f"fr must be a FloatingResponse, got {type(fr).__name__}")
    if not isinstance(wall, RigidWall):
        raise InputTypeError(f"wall must be a RigidWall, got {type(wall).__name__}")
    t_end = real_number("t_end", t_end, unit="s")
    if not t_end > fr.t_start:
        raise InputError(f"t_end must be after the start of the floating frame "
                         f"(t_start = {fr.t_start!r} s), got {t_end!r} s")
    body = fr.model.body
    nb = boundary_nodes(body.cells) if boundary is None else np.asarray(boundary, dtype=np.int64)
    d = wall.plane_offset(body, nb) if offset is None else real_number("offset", offset, unit="m")
    gaps = (_CoupledGaps(fr, wall, nb, d, t_end) if isinstance(fr, CoupledResponse)
            else _Gaps(fr, wall, nb, d))
    size = float(np.ptp(body.points, axis=0).max())
    tol = RETURN_GAP_RTOL * size
    allowance = real_number("allowance", allowance, nonneg=True, unit="m")
    V, A = max(gaps.V, 1e-300), gaps.A
    t_prev = fr.t_start

    # Before the lift-off (every gap above tol) only a penetration beyond -tol is a return;
    # after it a gap at tol is. Each step is safe by second-order bounds: for the nodes whose
    # rigid gap minus their vibration amplitude (a lower bound of the gap) stays clear, by the
    # rigid part's |g_r''| <= A_rigid; for the nodes near the wall ("live"), exactly, by
    # |g''| <= A.
    t, t_lift, g_min = fr.t_start, None, np.inf
    margin = 4.0 * float(gaps.U.max()) + tol
    while gaps.count <= RETURN_MAX_STEPS:
        if t >= gaps.valid_until and t < t_end:  # a coupled flight's next window of bounds
            gaps.refresh(t)
            V, A = max(gaps.V, 1e-300), gaps.A
            margin = 4.0 * float(gaps.U.max()) + tol
        level = tol if t_lift is not None else -tol - allowance
        if t_lift is None:
            g, gd = gaps(t)
            i = int(np.argmin(g))
            if g[i] <= level:
                b, i_b = ((t, i) if t == t_prev else
                          _first_below(gaps, t_prev, t, level, tol / V, i))
                return WallReturn(b, int(nb[i_b]), fr.t_start, t_end, float(g[i]), tol,
                                  gaps.count)
            if g[i] > tol:
                t_lift, g_min = t, float(g[i])
                continue
            step = _safe_step(g, gd, level, A)
        else:
            gr, gdr = gaps.rigid(t)
            lb = gr - gaps.U
            live = np.flatnonzero(lb <= level + margin)
            step = np.inf
            g_min = min(g_min, float(gr.min()))
            if live.size:
                g, gd = gaps(t, live)
                i = int(np.argmin(g))
                g_min = min(g_min, float(g[i]))
                if g[i] <= level:
                    b, i_b = _first_below(gaps, t_prev, t, level, tol / V, int(live[i]))
                    return WallReturn(b, int(nb[i_b]), t_lift, t_end, g_min, tol, gaps.count)
                step = _safe_step(g, gd, level, A)
            clear = np.ones(lb.size, dtype=bool)
            clear[live] = False
            if clear.any():
                step = min(step, _safe_step(lb[clear], gdr[clear], level, gaps.A_rigid))
        if t >= t_end:
            return WallReturn(None, None, t_end if t_lift is None else t_lift, t_end,
                              g_min, tol, gaps.count)
        step = min(max(step, tol / V), max(gaps.valid_until - t, 0.0))
        t_prev, t = t, min(t + step, t_end)
    raise InputError(f"wall_return needed more than {RETURN_MAX_STEPS} gap evaluations up to "
                     f"t = {t:.6g} s of t_end = {t_end:.6g} s (smallest gap {g_min:.3g} m, "
                     f"speed bound {V:.3g} m/s): shorten t_end")
