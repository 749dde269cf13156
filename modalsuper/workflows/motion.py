"""The motion a scene records: the linear theory during the load, the floating frame after it.

(Not the animation: that is `modalsuper.report.motion`.)

`load_then_floating(basis, model, load, v0=..., frame=...)` is the motion of a
free body under a force or a prescribed pulse (``[load] kind = "force"`` or
``"pulse"``): up to the end of the load (its last breakpoint, ``t_start``) the
linear modal response (the rotation during a short load is small), after it
the floating frame (`modalsuper.floating.floating_response`: the centre of mass
in uniform motion, the finite torque-free rotation R(t), the elastic modes in
the body frame). `LoadThenFloating.at` gives inertial displacements, velocities
or accelerations of sensors at any times, piecewise; `LoadThenFloating.rigid`
the centre of mass, R(t) and the inertial angular velocity. A wall scene uses
`modalsuper.floating.tumbling_motion` instead (the same ``at`` and ``rigid``;
its flights in the model ``frame`` asks for, decided per flight for "floating");
`rigid_record` turns either (or the linear theory, `linear_rigid`) into the
arrays and attributes of ``/rigid`` in ``results.h5``.

``frame = "floating"`` asks `floating_response` for its automatic choice (the
decoupled closed form unless its estimated angular-velocity error exceeds
`tolerances.FLOATING_OMEGA_RTOL`, then the coupled FFRF model), with one
exception: a body that does not rotate (`floating.coupled.spin_ratio`: the rigid
rotation's speed at the node farthest from the centre of mass at most
`tolerances.FLOATING_SPIN_RTOL` of the fastest node's speed, e.g. an axial pulse
through the centre of mass) keeps the
decoupled form, which is then the linear theory's rigid motion to rounding; the
switch's estimate is relative to a vanishing angular momentum there and means
nothing. The note says which model was used and why.

>>> import numpy as np
>>> from modalsuper.fem.model import FEModel, Material
>>> from modalsuper.geometry.structured import box_mesh
>>> from modalsuper.modal.basis import ModalBasis
>>> from modalsuper.loads import HalfSine, Load, PointForce
>>> body = box_mesh(1.0, 0.2, 0.1, n=(2, 1, 1), order=2)
>>> model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
>>> basis = ModalBasis.compute(model, n_modes=4)
>>> load = Load.build(body, PointForce([1.0, 0.2, 0.05]), [0.0, -1.0, 0.0],
...                   HalfSine(0.0, 1e-3, impulse=1.0))  # a corner kicked sideways
>>> m = load_then_floating(basis, model, load, frame="floating-decoupled", t_coupling=[1e-3, 1.0])
>>> com, R, W = m.rigid([0.0, 2.0])
>>> bool(np.allclose(R[1] @ R[1].T, np.eye(3)))   # a finite rotation, not theta x r
True
>>> J_zz = 20.0 * (1.0**2 + 0.2**2) / 12   # kg m^2, the box of 20 kg about its centre
>>> round(float(W[1, 2] / (-0.5 / J_zz)), 12)  # spin about z: moment of the impulse / J_zz
1.0
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import tolerances as tol
from ..conventions import QUANTITY_CODES
from ..errors import InputError
from ..loads import ForceHistories
from ..floating.response import FloatingResponse, floating_response, rotation_from_vector
from ..floating.tumbling import TumblingMotion
from ..response.modal import check_times, modal_response
from ..sensors import SensorSet, Signals

__all__ = ["LoadThenFloating", "load_then_floating", "linear_rigid", "rigid_record",
           "linear_rigid_record", "frame_used", "load_end"]


def _h0_projection(basis, model):
    """P with ``phi0 q = T6 (P q)`` (H0 coordinates to the centre of mass's translation and
    rotation) and ``T6^T M T6``."""
    T6 = model.rigid_modes()
    MT6 = model.M @ T6
    return np.linalg.lstsq(T6.T @ MT6, MT6.T @ basis.phi0, rcond=None)[0], T6.T @ MT6


def _check_free(basis, model):
    if basis.n_rigid != 6 or getattr(model, "constraint", None) is not None:
        raise InputError(f"the rigid motion needs a free body (six rigid motions, no "
                         f"constraint); this basis has n_rigid = {basis.n_rigid}"
                         f"{' and the model a constraint' if model.constraint is not None else ''}")


def linear_rigid(basis, model, load, t, *, v0=None):
    """Centre of mass, orientation and angular velocity of a free body in the linear theory.

    From the H0 coordinates of the modal response: the centre-of-mass
    displacement and velocity, the linearised rotation theta (orientation
    ``exp([theta]x)``, Rodrigues) and the angular velocity theta'.

    Parameters
    ----------
    basis : ModalBasis
        Of a free body (n_rigid = 6).
    model : FEModel
    load : Load, ForceHistories or None
    t : array_like, shape (n_t,)
        Times, s.
    v0 : array_like, shape (n_dofs,), optional
        Initial nodal velocity, m/s.

    Returns
    -------
    com : ndarray, shape (n_t, 3)
        m.
    rotation : ndarray, shape (n_t, 3, 3)
    omega : ndarray, shape (n_t, 3)
        rad/s.
    """
    _check_free(basis, model)
    t = check_times(t)
    P, _ = _h0_projection(basis, model)
    r = modal_response(basis, load, t, v0=v0, model=model if v0 is not None else None,
                       modes=np.zeros(0, dtype=int), derivatives=(0, 1))
    n_r = basis.n_rigid
    disp, vel = P @ np.asarray(r.q)[:n_r], P @ np.asarray(r.qd)[:n_r]
    com = np.asarray(model.center_of_mass, dtype=np.float64) + disp[:3].T
    R = np.array([rotation_from_vector(th) for th in disp[3:].T]).reshape(t.size, 3, 3)
    return com, R, np.ascontiguousarray(vel[3:].T)


@dataclass(frozen=True, eq=False)
class LoadThenFloating:
    """The linear modal response up to ``floating.t_start``, the floating frame after it.

    Build with `load_then_floating`.

    Attributes
    ----------
    floating : FloatingResponse
        The motion after the load (a `CoupledResponse` when the coupled model is used).
    reason : str
        Why this floating-frame model (empty: the one asked for).
    """

    floating: FloatingResponse
    reason: str = ""
    _basis: object = field(default=None, repr=False)
    _model: object = field(default=None, repr=False)
    _load: object = field(default=None, repr=False)
    _v0: object = field(default=None, repr=False)

    @property
    def t_start(self) -> float:
        """End of the load, where the floating frame takes over, s."""
        return self.floating.t_start

    def at(self, sensors, t, quantity=None) -> Signals:
        """Inertial displacement, velocity or acceleration at the sensors, piecewise in time.

        Parameters
        ----------
        sensors : SensorSet
        t : array_like, shape (n_t,)
            Times, s (any order).
        quantity : {"displacement", "velocity", "acceleration"}, optional
            Default: the sensors' quantity (one for all).

        Returns
        -------
        Signals
        """
        if not isinstance(sensors, SensorSet):
            raise InputError(f"sensors must be a SensorSet, got {type(sensors).__name__}")
        kinds = sorted(set(sensors.quantities))
        if quantity is None:
            if len(kinds) != 1:
                raise InputError(f"the SensorSet mixes quantities {kinds}: give quantity=")
            quantity = kinds[0]
        t = check_times(t)
        out = np.empty((len(sensors.names), 3, t.size))
        lin = t < self.t_start
        if lin.any():
            r = modal_response(self._basis, self._load, t[lin], v0=self._v0,
                               model=self._model if self._v0 is not None else None,
                               derivatives=(QUANTITY_CODES[quantity],))
            out[:, :, lin] = r.project(sensors, quantity).reshape(-1, 3, int(lin.sum()))
        if (~lin).any():
            out[:, :, ~lin] = self.floating.at(sensors, t[~lin], quantity).values
        return Signals(t=t, values=out, names=sensors.names, positions=sensors.positions,
                       quantity=quantity)

    def rigid(self, t):
        """Centre of mass (n_t, 3) m, orientation (n_t, 3, 3) and inertial angular velocity
        (n_t, 3) rad/s at any times: the linear theory before ``t_start``, the floating frame
        after."""
        t = check_times(t)
        c, R, W = np.empty((t.size, 3)), np.empty((t.size, 3, 3)), np.empty((t.size, 3))
        lin = t < self.t_start
        if lin.any():
            c[lin], R[lin], W[lin] = linear_rigid(self._basis, self._model, self._load, t[lin],
                                                  v0=self._v0)
        if (~lin).any():
            c[~lin] = self.floating.com(t[~lin])
            R[~lin], W[~lin] = self.floating.orientation(t[~lin])
        return c, R, W

    @property
    def note(self) -> str:
        """One line: the floating-frame model, its estimates, and why it was chosen."""
        return self.floating.note + (f"; {self.reason}" if self.reason else "")


def load_then_floating(basis, model, load=None, *, v0=None, frame="floating",
                       t_coupling=None) -> LoadThenFloating:
    """The motion of a free body: linear during `load`, the floating frame after it.

    Parameters
    ----------
    basis : ModalBasis
        Of a free body (all six rigid motions in H0).
    model : FEModel
    load : Load or ForceHistories, optional
    v0 : array_like, shape (n_dofs,), optional
        Initial nodal velocity, m/s (e.g. the approach of a prescribed wall pulse).
    frame : {"floating", "floating-coupled", "floating-decoupled"}, optional
        As `floating_response`'s, except that ``"floating"`` keeps the decoupled
        form for a body that does not rotate (module docstring).
    t_coupling : array_like, optional
        Times (>= the end of the load) over which the coupling estimates are
        sampled, s (e.g. the record's); default `floating_response`'s.

    Returns
    -------
    LoadThenFloating
    """
    from ..floating.coupled import CoupledResponse, spin_ratio

    _check_free(basis, model)
    reason = ""
    fr = floating_response(basis, model, load, v0=v0, frame=frame, t_coupling=t_coupling)
    if frame == "floating" and isinstance(fr, CoupledResponse):
        ratio = spin_ratio(fr)
        if ratio <= tol.FLOATING_SPIN_RTOL:
            fr = fr.decoupled
            reason = (f"the body does not rotate (spin {ratio:.2g} of the fastest node's speed "
                      f"<= FLOATING_SPIN_RTOL = {tol.FLOATING_SPIN_RTOL:g}): the decoupled "
                      "form, the linear theory's rigid motion to rounding")
    return LoadThenFloating(floating=fr, reason=reason, _basis=basis, _model=model, _load=load,
                            _v0=v0)


def load_end(load) -> float:
    """The load's last breakpoint, s (0 without a load): where the floating frame takes over.

    >>> load_end(None)
    0.0
    """
    if load is None:
        return 0.0
    if isinstance(load, ForceHistories):
        return float(load.t[-1]) if load.t.size else 0.0
    return float(load.history.piecewise_linear().t[-1])


def frame_used(motion) -> str:
    """The floating-frame model of a motion: ``"floating-coupled"`` or ``"floating-decoupled"``.

    Parameters
    ----------
    motion : LoadThenFloating or TumblingMotion
        For a tumbling body, its last flight's model (the one the ``/rigid``
        record's angular momentum and coupling estimates are of; each flight's is
        `TumblingMotion.frames`).
    """
    from ..floating.coupled import CoupledResponse

    if isinstance(motion, TumblingMotion):
        return motion.segments[-1].frame
    if isinstance(motion, LoadThenFloating) and isinstance(motion.floating, CoupledResponse):
        return "floating-coupled"
    return "floating-decoupled"


def _columns(com, R, W):
    """(n_t, ...) arrays to the file layout: time last."""
    return (np.ascontiguousarray(com.T), np.ascontiguousarray(np.moveaxis(R, 0, -1)),
            np.ascontiguousarray(W.T))


def rigid_record(motion, t) -> dict:
    """The ``/rigid`` record of a floating-frame motion at the times `t`.

    Parameters
    ----------
    motion : LoadThenFloating or TumblingMotion
    t : array_like, shape (n_t,)
        The record's times, s.

    Returns
    -------
    dict
        ``com`` (3, n_t) m, ``rotation`` (3, 3, n_t) (reference vectors relative
        to the centre of mass to current ones), ``omega`` (3, n_t) rad/s
        inertial, ``angular_momentum`` (3,) N m s about the centre of mass after
        the last load or contact (the floating frame's: the rigid part for the
        decoupled model, the total for the coupled one), ``coupling`` (dict, the
        estimates of the last flight), ``frame`` (the model used; for a tumbling
        body its last flight's, with every flight's in the note) and ``note``.
    """
    if not isinstance(motion, (TumblingMotion, LoadThenFloating)):
        raise InputError(f"motion must be a LoadThenFloating or a TumblingMotion, got "
                         f"{type(motion).__name__}")
    com, R, W = _columns(*motion.rigid(t))
    frame = frame_used(motion)
    if isinstance(motion, TumblingMotion):
        from ..floating.coupled import CoupledResponse, decoupling_error

        seg = motion.segments[-1]
        fr = seg.floating
        h = fr.angular_momentum([fr.t_start])[0] @ seg.rotation.T
        coupling = dict(fr.coupling)
        if "angular_velocity_error" not in coupling:
            dec = fr.decoupled if isinstance(fr, CoupledResponse) else fr
            coupling["angular_velocity_error"] = decoupling_error(dec)["angular_velocity"]
        err = coupling["angular_velocity_error"]
        frames = motion.frames
        n_c = frames.count("floating-coupled")
        note = (f"{motion.note}; flights: {n_c} coupled, {len(frames) - n_c} decoupled; last "
                f"flight from t = {seg.t_floating:.6g} s (times below in its segment's clock, "
                f"which starts at t = {seg.t0:.6g} s): {fr.note}")
        if frame == "floating-decoupled" and err > tol.FLOATING_OMEGA_RTOL:
            note += (f"; its estimated angular-velocity error {err:.3g} exceeds "
                     f"FLOATING_OMEGA_RTOL = {tol.FLOATING_OMEGA_RTOL:g} ([motion] frame = "
                     "\"floating\" would use the coupled model)")
    elif isinstance(motion, LoadThenFloating):
        fr = motion.floating
        h = fr.angular_momentum([fr.t_start])[0]
        coupling, note = dict(fr.coupling), motion.note
    else:
        raise InputError(f"motion must be a LoadThenFloating or a TumblingMotion, got "
                         f"{type(motion).__name__}")
    return dict(com=com, rotation=R, omega=W, angular_momentum=np.asarray(h, dtype=np.float64),
                coupling=coupling, frame=frame, note=note)


def linear_rigid_record(basis, model, load, t, *, v0=None) -> dict:
    """The ``/rigid`` record of the linear theory (``[motion] frame = "linear"``), free bodies only.

    As `rigid_record`, from `linear_rigid`; ``angular_momentum`` is ``J theta'``
    after the load (J about the reference centre of mass), ``coupling`` empty,
    ``frame`` ``"linear"``.

    Parameters
    ----------
    basis : ModalBasis
        Of a free body (n_rigid = 6).
    model : FEModel
    load : Load, ForceHistories or None
    t : array_like, shape (n_t,)
        The record's times, s.
    v0 : array_like, shape (n_dofs,), optional
        Initial nodal velocity, m/s.

    Returns
    -------
    dict
    """
    com, R, W = _columns(*linear_rigid(basis, model, load, t, v0=v0))
    _, I6 = _h0_projection(basis, model)
    _, _, w_end = linear_rigid(basis, model, load, [load_end(load)], v0=v0)
    J = 0.5 * (I6[3:, 3:] + I6[3:, 3:].T)
    note = ("linear theory: rigid rotations as infinitesimal (theta x r), the orientation "
            "exp([theta]x) reported from the H0 coordinates")
    return dict(com=com, rotation=R, omega=W, angular_momentum=J @ w_end[0], coupling={},
                frame="linear", note=note)
