"""The demo's free horse after the wall: its tumbling record and summary.

`modalsuper.workflows.demo.run_variant` calls these for the free variant with
the contact wall: the sensor signals of the `TumblingMotion` (inertial
velocities, the elastic part, a finely sampled detail), and the ``tumbling``,
``rotation`` and ``spectra_shares`` entries of ``summary.json`` (described in
`modalsuper.workflows.demo`), with the sentence that says which floating-frame
model the flights used and why.
"""

from __future__ import annotations

import numpy as np

from ..response.modal import modal_response
from ..sensors import Signals
from ..tolerances import FLOATING_OMEGA_RTOL
from .motion import frame_used

__all__ = []


def _com_velocity(motion, model, basis, t):
    """Centre-of-mass velocity (n_t, 3), m/s, at any times of a `TumblingMotion`.

    On a flight the floating frame's constant c'; during a contact the linear
    theory's H0 velocity of its segment, both turned into the inertial frame.
    """
    T6 = model.rigid_modes()
    MT6 = model.M @ T6
    P = np.linalg.lstsq(T6.T @ MT6, MT6.T @ basis.phi0, rcond=None)[0]  # phi0 q = T6 P q
    segs = motion.segments
    k = np.clip(np.searchsorted([s.t0 for s in segs], t, side="right") - 1, 0, len(segs) - 1)
    out = np.empty((t.size, 3))
    for j, seg in enumerate(segs):
        idx = np.flatnonzero(k == j)
        fly = t[idx] >= seg.t_floating
        out[idx[fly]] = seg.rotation @ seg.floating.com_velocity
        i_c = idx[~fly]
        if i_c.size:
            r = modal_response(basis, seg.contact.load, t[i_c] - seg.t0,
                               q_init=seg.contact.q_init, qd_init=seg.contact.qd_init,
                               derivatives=(1,))
            out[i_c] = (P @ np.asarray(r.qd)[:basis.n_rigid])[:3].T @ seg.rotation.T
    return out


def _tumbling_record(motion, model, basis, sset, fs, n_t, config):
    """The free horse's sensor record from a `TumblingMotion`.

    ``velocity``: the inertial velocities (``motion.at``), at ``t = i / fs`` up to
    the end of the motion; ``elastic``: the same minus the rigid-body velocity
    field at the sensor's current position, ``c' + Omega x (x - c)``; ``detail``:
    the velocities at 20 samples per period of the fastest mode up to four
    periods of the lowest after the last contact.
    """
    t = np.arange(n_t) / fs
    t = t[t <= motion.t_end]
    velocity = motion.at(sset, t, "velocity")
    x = np.asarray(sset.positions)[:, :, None] + motion.at(sset, t, "displacement").values
    c, _, W = motion.rigid(t)
    cd = _com_velocity(motion, model, basis, t)
    rigid = cd.T[None] + np.cross(W.T[None], x - c.T[None], axis=1)
    elastic = Signals(t=t, values=velocity.values - rigid, names=velocity.names,
                      positions=velocity.positions, quantity="velocity")
    t_last = motion.segments[-1].t_floating
    t_det = min(t_last + 4.0 / basis.freq[0], float(t[-1]))
    dt_det = 1.0 / (20.0 * basis.freq[-1])
    td = np.arange(int(t_det / dt_det) + 2) * dt_det
    detail = motion.at(sset, td[td <= motion.t_end], "velocity")
    return dict(t=t, velocity=velocity, elastic=elastic, detail=detail)


def _angle_deg(R):
    """Rotation angle of each R (n_t, 3, 3), degrees, in [0, 180]."""
    tr = np.trace(R, axis1=1, axis2=2)
    return np.degrees(np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0)))


def _tumbling_summary(motion, model, config, ident, t_record):
    """The ``tumbling``, ``rotation`` and ``spectra_shares`` entries of the free variant."""
    mass = float(model.total_mass)
    e_approach = 0.5 * mass * config.speed ** 2
    flights = []
    for k, seg in enumerate(motion.segments):
        last = k == len(motion.segments) - 1
        if seg.t_floating >= seg.t_end:
            continue            # the record ends during this contact
        tf = np.linspace(seg.t_floating, seg.t_end, 9 if last else 10)
        tf = tf if last else tf[:-1]            # seg.t_end is the next contact's start
        e = motion.energy(tf)
        c = seg.floating.coupling
        flights.append(dict(
            t_start=float(seg.t_floating), t_end=float(seg.t_end), energy_J=float(e[0]),
            energy_rel_variation=float(np.ptp(e) / abs(e[0])),
            com_velocity=motion.momentum(tf[:1])[0] / mass,
            angular_momentum=motion.angular_momentum(tf[:1])[0],
            handover_m=float(seg.handover), energy_jump=float(seg.energy_jump),
            coupling={key: c.get(key) for key in ("omega_ratio", "omega_ratio_squared",
                                                  "vibration_angular_momentum",
                                                  "theta_start")}))
    worst = {key: max((f["coupling"][key] or 0.0) for f in flights) for key in
             ("omega_ratio", "omega_ratio_squared", "vibration_angular_momentum")}
    tumbling = dict(
        n_contacts=len(motion.segments), contact_times=motion.contact_intervals,
        t_end=float(motion.t_end), record_cut=bool(motion.t_end < t_record - 1e-9),
        handover_max_m=max(float(s.handover) for s in motion.segments),
        energy_jump_max=max(abs(float(s.energy_jump)) for s in motion.segments),
        energy_approach_J=e_approach,
        energy_first_flight_J=flights[0]["energy_J"] if flights else None,
        energy_last_flight_J=flights[-1]["energy_J"] if flights else None,
        energy_flight_rel_variation_max=max(f["energy_rel_variation"] for f in flights)
        if flights else None,
        frame=frame_used(motion), frames=list(motion.frames), frame_asked=config.frame,
        coupling_max=worst, frame_note=_frame_note(motion, config.frame, worst),
        flights=flights, note=motion.note, notes=list(motion.notes),
        max_contacts=int(config.max_contacts))
    seg = motion.segments[-1]
    rot = seg.decoupled.rotation
    _, R, W = motion.rigid([motion.t_end])
    rotation = dict(regime=rot.regime, period_s=float(rot.period),
                    precession_per_period_rad=float(rot.precession_per_period),
                    omega_end=np.linalg.norm(W[0]), angle_end_deg=float(_angle_deg(R)[0]),
                    angular_momentum=(seg.rotation @ np.asarray(rot.angular_momentum)
                                      if seg.frame == "floating-decoupled" else  # the total:
                                      seg.floating.angular_momentum([seg.floating.t_start])[0]
                                      @ seg.rotation.T))
    per = {}
    for name, r in ident.items():
        per[name] = dict(r.shares, rotation_only=[
            dict(freq_hz=float(p), label=lb.text, kind=lb.kind)
            for p, lb in zip(r.peaks_hz, r.labels) if lb.kind in ("rotation", "sideband")])
    shares = dict(spectrum="rotating_line_spectrum", t_start=float(seg.t_floating),
                  sensors=per, total=ident.shares())
    return tumbling, rotation, shares


def _frame_note(motion, asked, worst):
    """Which floating-frame model the flights used, and why (the report's sentence)."""
    n_c = sum(f == "floating-coupled" for f in motion.frames)
    n = len(motion.frames)
    est = (f"the largest coupling estimates over the flights are Omega/omega_1 = "
           f"{worst['omega_ratio']:.3g}, (Omega/omega_1)^2 = {worst['omega_ratio_squared']:.3g} "
           f"and a vibration angular momentum of "
           f"{100 * worst['vibration_angular_momentum']:.3g} % of |L|")
    if asked == "floating-decoupled":
        return ("decoupled closed form on every flight (c(t) uniform, R(t) the Euler-Poinsot "
                "rotation, the elastic modes in the body frame), as asked (DemoConfig.frame, the "
                "demo's default for speed: the coupled model's integration takes about four "
                "times as long here); " + est + ": where these exceed about 1e-3 the coupled "
                "model differs (modalsuper demo --frame floating lets each flight's estimate "
                "decide)")
    why = ("each flight's estimated angular-velocity error of the decoupled form against "
           f"{FLOATING_OMEGA_RTOL:g} decided" if asked == "floating" else "as asked")
    return (f"coupled floating-frame model (DOP853) on {n_c} of {n} flights, the decoupled closed "
            f"form on the others ({why}); " + est)
