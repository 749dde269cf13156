"""The motion of a body at frame times, from the closed form (no time stepping).

A *motion* is any object with ``fields(t) -> (displacement, velocity,
elastic)``: the inertial nodal displacement (m) and velocity (m/s) of every
node at the times ``t`` (s), and the elastic part of the displacement (m; the
rigid motion taken away), each of shape ``(n_points, 3, n_t)``, time last.
Three are here, and a new response (e.g. the coupled tumbling free body) plugs
in by offering the same method:

- `ModalMotion`: the linear modal response (`modal_response`) of a load and
  initial conditions, rigid modes included (linearised rotations);
- `FloatingMotion`: a `FloatingResponse` (the finite torque-free rotation of a
  free body after its last load, elastic modes in the body frame);
- `SwitchedMotion`: one motion before a time, another after it (the contact in
  the linear theory, then the floating frame).

`frame_times` spreads the frames over the approach, the contact (denser) and
a few periods of the lowest excited mode (`lowest_excited_mode`) after it;
`write_motion` evaluates the motion at those times and writes the strip
(PNG), the video (MP4 or GIF) and the ParaView series (`modalsuper.report.motion`);
`animate_scene` does it all for a scene file (``modalsuper animate``).

>>> import numpy as np
>>> t = frame_times(20, (0.0, 0.5), 1.0, n_periods=2.0, approach=0.5)
>>> t.size, float(t[0]), float(t[-1])
(20, -0.5, 2.5)
>>> bool(np.all(np.diff(t) > 0))
True
>>> int(((t >= 0) & (t <= 0.5)).sum())   # the contact is sampled densest
7
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._threads import blas_one_thread_call
from ..errors import InputError, InputFileError, InputTypeError
from ..report.motion import MotionFrames, Wall, nice_scale, write_series, write_strip, write_video
from ..response.modal import check_times, modal_response
from ..tolerances import MOTION_EXCITED_RTOL

__all__ = ["ModalMotion", "FloatingMotion", "SwitchedMotion", "frame_times", "strip_times",
           "lowest_excited_mode", "motion_frames", "write_motion", "animate_scene",
           "check_animate_source"]

log = logging.getLogger(__name__)

#: Shares of the frames: the approach and the contact (the rest: after it).
APPROACH_SHARE = 0.15
CONTACT_SHARE = 0.35


def _check_motion(motion):
    if not callable(getattr(motion, "fields", None)):
        raise InputTypeError(f"motion must have a method fields(t) -> (displacement, velocity, "
                             f"elastic) (e.g. ModalMotion), got {type(motion).__name__}")


@dataclass(frozen=True, eq=False)
class ModalMotion:
    """The linear modal response of a load and initial conditions, at any times.

    Parameters
    ----------
    basis : ModalBasis
    load : Load, ForceHistories or None
        E.g. ``solve_contact(...).load``.
    v0, u0 : ndarray, shape (n_dofs,), optional
        Nodal initial conditions at t = 0 (need `model`).
    model : FEModel, optional

    Notes
    -----
    The rigid part is ``phi0 q_rigid`` (for a free body: linearised rotations);
    negative times evaluate the free motion before t = 0 (the approach).
    """

    basis: object
    load: object = None
    v0: object = None
    u0: object = None
    model: object = None

    def fields(self, t):
        """Displacement, velocity and elastic displacement at times `t`.

        Parameters
        ----------
        t : array_like, shape (n_t,)
            s.

        Returns
        -------
        tuple of ndarray, each shape (n_points, 3, n_t)
            m, m/s, m.
        """
        b = self.basis
        r = modal_response(b, self.load, t, v0=self.v0, u0=self.u0, model=self.model,
                           derivatives=(0, 1))
        nr, n_t = r.n_rigid, r.n_t
        shape = (b.phi.shape[0] // 3, 3, n_t)
        elastic = (b.phi @ r.q[nr:]).reshape(shape)
        u = elastic + (b.phi0 @ r.q[:nr]).reshape(shape)
        v = (b.phi0 @ r.qd[:nr] + b.phi @ r.qd[nr:]).reshape(shape)
        return u, v, elastic


@dataclass(frozen=True, eq=False)
class FloatingMotion:
    """A `FloatingResponse` at every node: x = c(t) + R(t) (X - X_c + u_e).

    Parameters
    ----------
    response : FloatingResponse
    basis : ModalBasis
        The basis the response was built from (its elastic modes give u_e).
    body : Body
        The body of the basis (its points are X).

    Notes
    -----
    The same kinematics as `FloatingResponse.at`, for all nodes at once
    without locating them: displacement ``c - X_c + R (X - X_c + u_e) -
    (X - X_c)``, velocity ``c' + Omega x R (X - X_c + u_e) + R u_e'``, elastic
    part ``R u_e``. Times must be ``>= response.t_start``.
    """

    response: object
    basis: object
    body: object

    def fields(self, t):
        """As `ModalMotion.fields`, for times ``t >= response.t_start``."""
        fr, b = self.response, self.basis
        t = check_times(t)
        c = fr.com(t)                       # checks t >= t_start
        tau = t - fr.t_start
        R, Om = fr.rotation.at(tau)         # (n_t, 3, 3), (n_t, 3)
        nr = b.phi0.shape[1]
        zeros = np.zeros(nr)
        r = modal_response(b, None, tau, q_init=np.concatenate([zeros, fr.q_start]),
                           qd_init=np.concatenate([zeros, fr.qd_start]), derivatives=(0, 1))
        n = b.phi.shape[0] // 3
        ue = (b.phi @ r.q[nr:]).reshape(n, 3, t.size)
        ued = (b.phi @ r.qd[nr:]).reshape(n, 3, t.size)
        X = np.asarray(self.body.points, dtype=np.float64) - fr.reference_com
        RY = np.einsum("tij,pjt->pit", R, X[:, :, None] + ue)
        elastic = np.einsum("tij,pjt->pit", R, ue)
        u = (c - fr.reference_com).T[None] + RY - X[:, :, None]
        w = np.broadcast_to(Om.T[None], RY.shape)
        v = (fr.com_velocity[None, :, None] + np.cross(w, RY, axis=1)
             + np.einsum("tij,pjt->pit", R, ued))
        return u, v, elastic


@dataclass(frozen=True, eq=False)
class SwitchedMotion:
    """`before` for ``t < t_switch``, `after` from `t_switch` on.

    E.g. the linear response through the contact, then the floating frame
    from the last separation.
    """

    before: object
    after: object
    t_switch: float

    def fields(self, t):
        """As `ModalMotion.fields`; each time goes to the motion that holds there."""
        _check_motion(self.before)
        _check_motion(self.after)
        t = check_times(t)
        early = t < self.t_switch
        parts = [(np.flatnonzero(m), mo.fields(t[m])) for m, mo in
                 ((early, self.before), (~early, self.after)) if m.any()]
        out = []
        for k in range(3):
            a = np.empty(parts[0][1][k].shape[:2] + (t.size,))
            for idx, f in parts:
                a[:, :, idx] = f[k]
            out.append(a)
        return tuple(out)


def _positive(name, x, unit, *, zero=False):
    if isinstance(x, bool) or not isinstance(x, (int, float, np.floating, np.integer)) or \
            not math.isfinite(x) or x < 0 or (x == 0 and not zero):
        raise InputError(f"{name} must be a finite number {'>=' if zero else '>'} 0 {unit}, "
                         f"got {x!r}")
    return float(x)


def frame_times(n_frames, t_contact, period, *, n_periods=3.0, approach=None) -> np.ndarray:
    """Frame times over the approach, the contact (densest) and a few periods after it.

    About `APPROACH_SHARE` of the frames fall on the approach (from
    ``t_contact[0] - approach`` up to the first touch), `CONTACT_SHARE` on the
    contact (first touch to last separation, both included) and the rest on
    ``n_periods`` periods after it.

    Parameters
    ----------
    n_frames : int
        At least 4.
    t_contact : (float, float)
        First touch and last separation (or the start and end of the load), s.
    period : float
        Period of the lowest excited mode, s (`lowest_excited_mode`).
    n_periods : float, optional
        Periods shown after the contact.
    approach : float, optional
        Duration of the approach shown, s (default half a period; 0: none).

    Returns
    -------
    ndarray, shape (n_frames,)
        Increasing times, s.
    """
    if isinstance(n_frames, bool) or int(n_frames) != n_frames or n_frames < 4:
        raise InputError(f"n_frames must be an integer >= 4, got {n_frames!r}")
    n_frames = int(n_frames)
    t0, t1 = (float(x) for x in t_contact)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0):
        raise InputError(f"t_contact must be (first touch, last separation) in s with "
                         f"t_start <= t_end, got {t_contact!r}")
    period = _positive("period", period, "s")
    n_periods = _positive("n_periods", n_periods, "")
    approach = 0.5 * period if approach is None else _positive("approach", approach, "s",
                                                                zero=True)
    n_ap = int(round(APPROACH_SHARE * n_frames)) if approach > 0 else 0
    n_c = max(2, int(round(CONTACT_SHARE * n_frames))) if t1 > t0 else 1
    n_af = n_frames - n_ap - n_c
    parts = [np.linspace(t0 - approach, t0, n_ap + 1)[:-1],
             np.linspace(t0, t1, n_c),
             np.linspace(t1, t1 + n_periods * period, n_af + 1)[1:]]
    return np.concatenate(parts)


def strip_times(t_contact, period, *, approach=None) -> np.ndarray:
    """Six snapshot times: approaching, touching, mid contact, leaving, and after.

    Parameters
    ----------
    t_contact : (float, float)
        First touch and last separation, s.
    period : float
        Period of the lowest excited mode, s.
    approach : float, optional
        How long before the touch the first snapshot is, s (default half a period).

    Returns
    -------
    ndarray, shape (6,) or (5,)
        ``t0 - approach, t0, (t0 + t1) / 2, t1, t1 + period / 2, t1 + period``
        (without the first when `approach` is 0).
    """
    t0, t1 = (float(x) for x in t_contact)
    period = _positive("period", period, "s")
    approach = 0.5 * period if approach is None else _positive("approach", approach, "s",
                                                                zero=True)
    t = [t0 - approach] if approach > 0 else []
    return np.array(t + [t0, 0.5 * (t0 + t1), t1, t1 + 0.5 * period, t1 + period])


#: Most snapshots of a motion strip (`write_motion`'s ``strip_at``).
MAX_STRIP = 10


def _strip_at(t):
    try:
        a = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"strip_at must be an array of times in s, got {t!r}") from None
    if a.ndim != 1 or not 1 <= a.size <= MAX_STRIP or not np.all(np.isfinite(a)) \
            or np.any(np.diff(a) <= 0):
        raise InputError(f"strip_at must be 1 to {MAX_STRIP} finite, increasing times in s, "
                         f"got {t!r}")
    return a


def lowest_excited_mode(basis, load, t, *, v0=None, model=None):
    """The lowest elastic mode the load excites: its number and frequency.

    A mode is excited when its energy ``(q'^2 + omega^2 q^2) / 2`` at time `t`
    (after the load) is at least `MOTION_EXCITED_RTOL` of the largest modal
    energy.

    Parameters
    ----------
    basis : ModalBasis
    load : Load, ForceHistories or None
    t : float
        A time after the load, s.
    v0, model
        As in `modal_response`.

    Returns
    -------
    (int, float)
        Mode number and frequency (Hz); the lowest mode of the basis when
        nothing is excited.
    """
    r = modal_response(basis, load, [float(t)], v0=v0, model=model, derivatives=(0, 1))
    nr = r.n_rigid
    w = r.omega_all[nr:]
    e = 0.5 * (r.qd[nr:, 0] ** 2 + (w * r.q[nr:, 0]) ** 2)
    if e.size == 0:
        raise InputError("the basis has no elastic mode: no period to show")
    hot = np.flatnonzero(e >= MOTION_EXCITED_RTOL * e.max()) if e.max() > 0 else np.array([0])
    k = int(hot[np.argmin(w[hot])])
    return int(r.mode_numbers[k]), float(w[k] / (2 * np.pi))


def motion_frames(motion, t, body, *, wall=None, title="", notes=()) -> MotionFrames:
    """Evaluate `motion` at the times `t`: a `MotionFrames` for the writers.

    Parameters
    ----------
    motion : object with ``fields(t)``
        `ModalMotion`, `FloatingMotion`, `SwitchedMotion` or any other.
    t : array_like, shape (n_t,)
        Frame times, s.
    body : Body
    wall : Wall, optional
    title : str, optional
    notes : sequence of str, optional

    Returns
    -------
    MotionFrames
    """
    _check_motion(motion)
    t = check_times(t)
    u, v, e = motion.fields(t)
    return MotionFrames(t=t, body=body, displacement=u, velocity=v, elastic=e, wall=wall,
                        title=title, notes=tuple(notes))


def write_motion(motion, body, out_dir, name, *, t_contact, period, n_frames=40, fps=10.0,
                 scale=None, approach=None, n_periods=3.0, wall=None, title="", notes=(),
                 strip_dir=None, pictures=True, strip_at=None) -> dict:
    """Strip (PNG), video (MP4 or GIF) and ParaView series of a motion.

    Parameters
    ----------
    motion : object with ``fields(t)``
    body : Body
    out_dir : path-like
        Gets ``<name>_motion.mp4`` (or ``.gif``), ``<name>_motion.pvd`` and the
        folder ``<name>_motion/`` of VTU files.
    name : str
    t_contact : (float, float)
        First touch and last separation (or the load's start and end), s.
    period : float
        Period of the lowest excited mode, s.
    n_frames : int, optional
    fps : float, optional
    scale : float, optional
        Elastic exaggeration (default `nice_scale` of the video frames; the
        strip uses the same).
    approach, n_periods : float, optional
        As in `frame_times`.
    wall : Wall, optional
    title : str, optional
    notes : sequence of str, optional
    strip_dir : path-like, optional
        Folder of ``<name>_motion.png`` (default `out_dir`).
    pictures : bool, optional
        False: the ParaView series only (no matplotlib, no encoder needed).
    strip_at : array_like, optional
        The strip's snapshot times, s: increasing, finite, 1 to `MAX_STRIP`
        of them (default `strip_times`: approach, touch, mid contact,
        separation and after; a tumbling body's caller passes its returns).

    Returns
    -------
    dict
        ``strip``, ``video`` (None without `pictures`), ``pvd`` (paths relative
        to `out_dir`), ``scale``, ``strip_times`` (s; empty without `pictures`),
        ``n_frames``, ``fps``, ``t_first``, ``t_last`` (s), ``n_periods``, ``timings_s``
        (``fields``, ``strip``, ``video``, ``series``).
    """
    out = Path(out_dir)
    strip_dir = out if strip_dir is None else Path(strip_dir)
    if not isinstance(name, str) or not name or "/" in name:
        raise InputError(f"name must be a non-empty file-name stem, got {name!r}")
    tm = {}
    t0 = time.perf_counter()
    t = frame_times(n_frames, t_contact, period, n_periods=n_periods, approach=approach)
    if not pictures:
        t_snap = np.zeros(0)
    elif strip_at is None:
        t_snap = strip_times(t_contact, period, approach=approach)
    else:
        t_snap = _strip_at(strip_at)
    _check_motion(motion)
    fields = motion.fields(np.concatenate([t, t_snap]))     # one evaluation for both
    kw = dict(body=body, wall=wall, title=title, notes=tuple(notes))
    video_frames = MotionFrames(t=t, displacement=fields[0][:, :, :t.size],
                                velocity=fields[1][:, :, :t.size],
                                elastic=fields[2][:, :, :t.size], **kw)
    snaps = MotionFrames(t=t_snap, displacement=fields[0][:, :, t.size:],
                         velocity=fields[1][:, :, t.size:], elastic=fields[2][:, :, t.size:],
                         **kw) if pictures else None
    scale = nice_scale(video_frames) if scale is None else scale
    tm["fields"] = time.perf_counter() - t0
    strip = video = None
    if pictures:
        t0 = time.perf_counter()
        strip = write_strip(snaps, strip_dir / f"{name}_motion.png", scale=scale)
        tm["strip"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        video = write_video(video_frames, out / f"{name}_motion.mp4", fps=fps, scale=scale)
        tm["video"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pvd = write_series(video_frames, out / f"{name}_motion.pvd")
    tm["series"] = time.perf_counter() - t0

    def rel(p):
        return None if p is None else Path(p).resolve().relative_to(out.resolve()).as_posix()

    return dict(strip=rel(strip), video=rel(video), pvd=rel(pvd), scale=float(scale),
                strip_times=[float(x) for x in t_snap],
                n_frames=int(t.size), fps=float(fps), t_first=float(t[0]), t_last=float(t[-1]),
                n_periods=float(n_periods), timings_s=tm)


def check_animate_source(path) -> Path:
    """The scene file (or built-in scene name) `modalsuper animate` works from.

    A results file (HDF5) is refused: ``results.h5`` holds the sensor signals,
    the modes used and the contact force history, but not the scene (mesh,
    material, constraint), the modal basis, the load's spatial distribution
    or the initial velocity, so the nodal field cannot be rebuilt from it.

    Raises
    ------
    InputFileError
        A results file, or a file that is not a scene.
    FileNotFoundError
        Neither a file nor a built-in scene.
    """
    from .scene import resolve_scene

    p = Path(str(path))
    if p.is_file():
        with open(p, "rb") as f:
            head = f.read(8)
        if head == b"\x89HDF\r\n\x1a\n":
            raise InputFileError(
                f"{str(p)!r} is a results file: it holds the sensor signals and the contact "
                "force, not the mesh, the modal basis, the load's spatial distribution or "
                "the initial velocity that the motion needs; animate the scene file that "
                "produced it instead")
    return resolve_scene(path)


@blas_one_thread_call
def animate_scene(scene, out_dir, *, name=None, n_frames=40, fps=10.0, scale=None, cache=True,
                  cache_dir=None, progress=None) -> dict:
    """Run a scene's body, modes and load, and write its motion (`write_motion`).

    Parameters
    ----------
    scene : Scene
    out_dir : path-like
    name : str, optional
        File stem (default ``"scene"``).
    n_frames, fps, scale
        As in `write_motion`.
    cache, cache_dir
        The modal-basis cache (`get_basis`).
    progress : callable, optional

    Returns
    -------
    dict
        As `write_motion`, plus ``mode`` (number and Hz of the lowest excited
        mode) and ``timings_s`` with ``body``, ``modes`` and ``load``.

    Notes
    -----
    Runs with BLAS at one thread (`modalsuper._threads.one_blas_thread`: its
    products are small, and a second OpenBLAS thread made them slower).
    """
    from ..modal.cache import get_basis
    from ..loads import ForceHistories
    from . import run as run_stages

    say = progress or (lambda m: None)
    tm = {}
    t0 = time.perf_counter()
    run_stages.check_run(scene)
    body = run_stages.build_body(scene.body)
    run_stages.check_body(scene, body)
    model = run_stages.build_model(scene, body)
    tm["body"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    basis = get_basis(model, n_modes=scene.modes.get("n_modes"), f_max=scene.modes.get("f_max"),
                      cache=cache, cache_dir=cache_dir, progress=say)
    tm["modes"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    t_rec = float(np.max(scene.time["times"])) if "times" in scene.time else scene.time["t_end"]
    load, v0, contact = run_stages.build_load(scene.load, model, basis, t_rec)
    tm["load"] = time.perf_counter() - t0
    wall, approach = None, 0.0
    if contact is not None:
        first = contact.episodes[0].t_start if contact.episodes else 0.0
        span = (first, contact.t_last_separation)
        wall = Wall(np.asarray(contact.wall.normal), contact.wall.plane_offset(body))
        approach = None
    elif isinstance(load, ForceHistories):
        span = (float(load.t[0]), float(load.t[-1]))
    else:
        pl = load.history.piecewise_linear()
        span = (float(pl.t[0]), float(pl.t[-1]))
    number, freq = lowest_excited_mode(basis, load, span[1], v0=v0, model=model)
    say(f"lowest excited mode {number} ({freq:.4g} Hz); {n_frames} frames")
    stem = name or "scene"
    info = write_motion(ModalMotion(basis, load, v0=v0, model=model), body, out_dir, stem,
                        t_contact=span, period=1.0 / freq, n_frames=n_frames, fps=fps,
                        scale=scale, approach=approach, wall=wall, title=stem,
                        notes=("linear modal response (rigid rotations linearised)",))
    info["mode"] = dict(number=number, freq_hz=freq)
    info["timings_s"] = dict(tm, **info["timings_s"])
    return info
