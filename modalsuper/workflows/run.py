"""Running a scene: each stage computes only what the outputs need.

- The modal basis comes from the cache (`modalsuper.modal.get_basis`).
- Observation rows exist only at the sensors; no nodal field is built.
- Modes are skipped when their estimated peak contribution to every sensor is
  below ``skip_rtol`` (default `tolerances.SKIP_RTOL`) of the largest mode's,
  or when they lie above ``f_cut``; they are counted in the results.
- The results say what the truncation left out
  (`modalsuper.response.truncation.truncation_report`).

The estimate behind the skip rule, for mode i with participation p_i, impulse
J of the force, initial modal velocity v_i and displacement q_i:
``a_i = ||C phi_i|| (|p_i| J + |v_i| + omega_i |q_i|) omega_i^k`` with
k = -1, 0, 1 for displacement, velocity, acceleration (the peak of a short
pulse's response and of the free response).

The body's motion (``[motion] frame``, `modalsuper.workflows.scene`): a free
body (all six rigid motions in H0, no ``[body.insert]``) moves in the floating
frame by default, "linear" keeps the linear theory throughout (a rigid
rotation as the infinitesimal field theta x r; the only choice for a
constrained body). In the floating frame a wall scene is a tumbling body
(`modalsuper.floating.tumbling_motion`: every return to the wall resolved as a
new contact up to the end of the record, each flight in the model ``frame``
asks for, "floating" deciding per flight; it uses every mode of the basis, no
skip rule or ``f_cut``), a force or pulse scene the linear response up to the
end of the load and the floating frame after it
(`modalsuper.workflows.motion.load_then_floating`, with the modes the skip rule
keeps). The sensors record inertial quantities, the finite rotation included.
"""

from __future__ import annotations

import datetime as _dt
import inspect
import json
import logging
import math
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._threads import blas_one_thread_call
from ..conventions import QUANTITY_CODES
from ..report.hdf5 import jsonable, write_contact, write_h5, write_rigid, write_signals
from ..response.truncation import absolute_impulse, effective_force, truncation_report
from .. import loads, tolerances as tol
from ..contact import RigidWall, solve_contact
from ..fem.constraints import RigidInsert
from ..fem.model import FEModel, Material
from ..geometry import io, shapes
from ..geometry.locate import locate_points
from ..geometry.structured import cells_in_box
from ..errors import InputError
from ..modal.budget import (available_memory, check_eigen_budget, estimate_eigen,
                            weyl_mode_count)
from ..modal.cache import get_basis
from ..report.output import MANIFEST, RunOutput, check_run_output
from ..response.modal import modal_response, observe
from ..sensors import Sensor, SensorSet
from ..floating.tumbling import tumbling_motion
from .motion import linear_rigid_record, load_end, load_then_floating, rigid_record
from .scene import SceneError

__all__ = ["run_scene", "RunResult", "write_results", "check_run", "check_body", "output_names",
           "build_body", "build_model", "build_load"]

log = logging.getLogger(__name__)

#: Bytes of one CSV row of a sensor (t, x, y, z at 17 significant digits), for the disk check.
_CSV_BYTES_PER_ROW = 100


@dataclass(frozen=True, eq=False)
class RunResult:
    """What `run_scene` produced.

    Attributes
    ----------
    signals : dict of str to Signals
        One `Signals` per quantity present among the sensors.
    modes_used : ndarray of int
        Elastic mode numbers (from 1) that entered the response.
    n_skipped_negligible, n_skipped_cutoff : int
        Modes left out by the skip rule and by ``f_cut``.
    truncation : dict
        ``load_participation_omitted`` (fraction), ``effective_mass_kept``
        (x..rz), ``f_max_kept_hz``, ``nyquist_hz``.
    timings_s : dict
    info : dict
        Solver and response information.
    contact : ContactResult or None
        The collision, for ``[load] kind = "wall"`` (the first one of a tumbling body).
    scene : Scene or None
        The scene that was run (its text goes into the run manifest).
    frame : str
        ``[motion] frame`` as resolved: "floating", "floating-coupled" or "linear".
    motion : LoadThenFloating, TumblingMotion or None
        The floating-frame motion the signals are views of (None for "linear").
    rigid : dict or None
        The ``/rigid`` record (`modalsuper.workflows.motion.rigid_record`); None
        for a constrained body.
    """

    signals: dict
    modes_used: np.ndarray
    n_skipped_negligible: int
    n_skipped_cutoff: int
    truncation: dict
    timings_s: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    contact: object = None
    scene: object = None
    frame: str = "linear"
    motion: object = None
    rigid: object = None


def build_body(spec):
    """The scene's body (``scene.body``); ``[body.insert]`` becomes the region ``insert``.

    The animal shapes mesh the insert as a region of their own (``insert=``);
    for a mesh file and the shapes without that parameter (bar, sphere) the
    region is the cells whose centroid lies in the box.
    """
    ins = spec["insert"]
    if "mesh" in spec:
        body = io.load_mesh(spec["mesh"], merge=spec.get("merge_nodes", False))
    else:
        build = getattr(shapes, spec["shape"])
        kw = dict(spec["params"])
        meshes_insert = "insert" in inspect.signature(build).parameters
        if ins is not None and meshes_insert:
            kw["insert"] = ins["box"]
        body = build(**kw)
        if meshes_insert:
            return body
    if ins is not None:
        idx = cells_in_box(body, *ins["box"])
        if idx.size == 0:
            raise SceneError(f"[body.insert] box {ins['box']} holds no cell of the body")
        body = body.with_regions(insert=idx)
    return body


def build_model(scene, body):
    """The scene's FE model on `body`: its material, and the rigid insert if it has one."""
    cons = None
    if scene.body["insert"] is not None:
        cons = RigidInsert("insert", free=scene.body["insert"]["free"])
    return FEModel.from_body(body, Material(**scene.material), constraint=cons)


def output_names(scene) -> list:
    """The files a run of `scene` writes: ``results.h5``, one ``<sensor>.csv`` each, ``run.json``."""
    return ["results.h5"] + [f"{s['name']}.csv" for s in scene.sensors] + [MANIFEST]


def _n_samples(scene) -> int:
    if "times" in scene.time:
        return len(scene.time["times"])
    return int(math.floor(scene.time["t_end"] * scene.time["fs"] * (1 + tol.UNIFORM_RTOL))) + 1


def check_run(scene, out_dir=None, *, available="auto") -> None:
    """Everything about a run that can be checked before the mesh exists.

    The scene itself is validated when it is built (`Scene.from_dict`); this
    adds what depends on the machine: the output folder (writable, no output
    name taken by a folder, no foreign ``run.json``; `check_run_output`), the
    memory of the signals (``n_sensors x 3 x n_t`` values) against the
    available memory and their file size against the free disk space.

    Parameters
    ----------
    scene : Scene
    out_dir : path-like, optional
        The output folder; not checked when None.
    available : float, None or "auto", optional
        Bytes of memory the run may use (``"auto"``: `available_memory` times
        `tolerances.BUDGET_MEMORY_FRACTION`; None: not checked).

    Raises
    ------
    InputError
    """
    n_t, n_s = _n_samples(scene), len(scene.sensors)
    need = 8.0 * n_t * (3 * n_s + 1)
    if isinstance(available, str) and available == "auto":
        avail, source = available_memory()
        avail = None if avail is None else avail * tol.BUDGET_MEMORY_FRACTION
    else:
        avail, source = available, "given"
    if avail is not None and need > avail:
        raise InputError(f"[time] {n_t} samples x {n_s} sensor(s) need {need / 2**30:.3g} GiB "
                         f"of signals, more than the {avail / 2**30:.3g} GiB available "
                         f"({source}); shorten t_end or lower fs")
    if out_dir is not None:
        out = check_run_output(out_dir, output_names(scene)[:-1])
        disk = 2.0 * need + n_t * n_s * _CSV_BYTES_PER_ROW  # HDF5 + CSV, estimated
        free = shutil.disk_usage(out).free
        if disk > free:
            raise InputError(f"--out {str(out)!r}: the results need about {disk / 2**30:.3g} GiB, "
                             f"the disk has {free / 2**30:.3g} GiB free")


def check_body(scene, body, *, available="auto"):
    """What can only be checked once the mesh exists, before assembly.

    The landmarks and node sets the scene names are the body's (for a mesh
    file; a built-in shape's were checked with the scene), every sensor and
    the load's point lie inside the body, and the eigen-solve fits the model
    and the machine (`modalsuper.modal.budget.check_eigen_budget`; checked
    first: it is arithmetic on the node count).

    Parameters
    ----------
    scene : Scene
    body : Body
        The scene's body (`run_scene` builds it).
    available : float, None or "auto", optional
        As in `check_eigen_budget`.

    Returns
    -------
    SensorSet
        The sensors, located (built once, reused by the run).

    Raises
    ------
    SceneError, InputError, modalsuper.geometry.locate.OutsideBodyError
    """
    where = (f"mesh {scene.body['mesh'].name!r}" if "mesh" in scene.body
             else f"shape {scene.body['shape']!r}")
    scene.check_names(landmarks=body.landmarks, node_sets=body.node_sets, what=where)
    n_free, n_rigid = 3 * body.n_points, 6
    ins = scene.body["insert"]
    if ins is not None and "insert" in body.regions:
        n_ins = np.unique(body.cells[body.regions["insert"]]).size
        n_free, n_rigid = n_free - 3 * n_ins + len(ins["free"]), len(ins["free"])
    if "n_modes" in scene.modes:
        k, what = int(scene.modes["n_modes"]), "[modes] n_modes"
        check_eigen_budget(estimate_eigen(body.n_points, k, n_free=n_free, n_rigid=n_rigid),
                           available=available, what=what)
    else:  # f_max: Weyl's count, an estimate: only for the memory, at least the search's 20
        m = scene.material
        vol = float(body.signed_volumes().sum())
        k = weyl_mode_count(vol, scene.modes["f_max"], m["E"], m["nu"], m["rho"])
        b = estimate_eigen(body.n_points, 1, n_free=n_free, n_rigid=n_rigid)
        k = int(min(max(k, 20), max(b.max_modes, 1)))
        check_eigen_budget(estimate_eigen(body.n_points, k, n_free=n_free, n_rigid=n_rigid),
                           available=available, limit_modes=False,
                           what=f"[modes] f_max={scene.modes['f_max']!r} Hz (about {k} modes)")
    sensors = [Sensor(s["name"], point=s.get("point"), landmark=s.get("landmark"),
                      quantity=s["quantity"]) for s in scene.sensors]
    sset = SensorSet.from_body(body, sensors)
    ld = scene.load
    if ld["kind"] == "force" and ("point" in ld or "landmark" in ld):
        x = ld["point"] if "point" in ld else body.landmarks[ld["landmark"]]
        locate_points(body, np.asarray(x, dtype=float)[None, :], names=["[load] point"])
    return sset


def _wall(spec):
    """The `RigidWall` of a ``[load] kind = "wall"`` table."""
    kw = {k: spec[k] for k in ("normal", "gap", "candidates", "dt", "n_modes_contact")
          if k in spec}
    return RigidWall(speed=spec["speed"], **kw)


def resolve_frame(scene, basis, model) -> str:
    """``[motion] frame`` of `scene` for this body: the scene's, or its default.

    The default is "floating" for a free body (all six rigid motions in H0 and
    no constraint), "linear" otherwise.

    Parameters
    ----------
    scene : Scene
    basis : ModalBasis
    model : FEModel

    Returns
    -------
    str
        One of `modalsuper.workflows.scene.MOTION_FRAMES`.

    Raises
    ------
    SceneError
        A floating frame asked for a body that is not free.
    """
    free = basis.n_rigid == 6 and model.constraint is None
    frame = scene.motion.get("frame", "floating" if free else "linear")
    if frame != "linear" and not free:
        raise SceneError(f"[motion] frame = {frame!r} needs a free body (six rigid motions in "
                         f"H0), but this one has n_rigid = {basis.n_rigid}"
                         f"{' and a constraint' if model.constraint is not None else ''}; "
                         "use frame = \"linear\"")
    return frame


def build_load(spec, model, basis, t_end):
    """(load, v0, contact) of ``scene.load``: the load, the initial velocity and the
    ContactResult (or None); the contact is searched for re-contacts up to `t_end` (s)."""

    if spec["kind"] == "wall":
        contact = solve_contact(basis, _wall(spec), model, t_end=t_end)
        return contact.load, contact.v0, contact
    if spec["kind"] == "pulse":
        kw = {k: spec[k] for k in ("restitution", "duration", "shape", "patch") if k in spec}
        return (*loads.WallImpact(speed=spec["speed"], **kw).build(model), None)
    body = model.body
    if "point" in spec:
        spatial = loads.PointForce(spec["point"])
    elif "landmark" in spec:
        if spec["landmark"] not in body.landmarks:

            raise SceneError(f"[load] landmark {spec['landmark']!r} is not a landmark of the "
                             f"body; known: {sorted(body.landmarks)}")
        spatial = loads.PointForce(body.landmarks[spec["landmark"]])
    else:
        spatial = loads.NodeSetForce(spec["node_set"])
    if "history" in spec:
        h = np.asarray(spec["history"], dtype=float)
        hist = loads.Tabulated(h[:, 0], h[:, 1])
    else:
        hist = loads.history(spec.get("shape", "half-sine"), spec.get("start", 0.0),
                             spec["duration"], impulse=spec.get("impulse"), peak=spec.get("peak"))
    return loads.Load.build(body, spatial, spec["direction"], hist), None, None


@blas_one_thread_call
def run_scene(scene, *, cache=True, cache_dir=None, progress=None) -> RunResult:
    """Run a `Scene`: body, FE model, modes (cached), load, sensor signals.

    Parameters
    ----------
    scene : Scene
    cache : bool, optional
        Use the modal-basis cache.
    cache_dir : str or path-like, optional
    progress : callable, optional
        Called with a message at each stage.

    Returns
    -------
    RunResult or None
        None only on the MPI ranks other than 0 of a ``[modes] solver = "slepc"`` run
        under ``mpiexec`` (rank 0 holds the basis and runs the rest).

    Notes
    -----
    Runs with BLAS at one thread (`modalsuper._threads.one_blas_thread`: its
    products are small, and a second OpenBLAS thread made them slower).
    """

    say = progress or (lambda m: None)
    timings = {}
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")
    check_run(scene)
    t0 = time.perf_counter()
    say(f"building the body ({scene.body.get('shape') or scene.body.get('mesh')}; meshing "
        "takes seconds unless cached)")
    body = build_body(scene.body)
    timings["body"] = time.perf_counter() - t0
    say(f"body: {body!r}")
    t0 = time.perf_counter()
    sset_all = check_body(scene, body)      # sensors located, names and sizes checked
    timings["check"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    model = build_model(scene, body)
    timings["assemble"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    basis = get_basis(model, n_modes=scene.modes.get("n_modes"), f_max=scene.modes.get("f_max"),
                      cache=cache, cache_dir=cache_dir, progress=say,
                      solver=scene.modes.get("solver", "serial"))
    if basis is None:  # [modes] solver = "slepc" under mpiexec, a rank other than 0: it is done
        return None
    timings["modes"] = time.perf_counter() - t0

    frame = resolve_frame(scene, basis, model)
    floating = frame != "linear"
    t0 = time.perf_counter()
    t_rec = float(np.max(scene.time["times"])) if "times" in scene.time else scene.time["t_end"]
    motion = None
    if floating and scene.load["kind"] == "wall":
        say("the tumbling body: contact, flights in the floating frame, every return to the wall")
        motion = tumbling_motion(basis, model, _wall(scene.load), t_end=t_rec, frame=frame,
                                 cache=cache, cache_dir=cache_dir)
        contact = motion.segments[0].contact
        load, v0 = contact.load, contact.v0
    else:
        load, v0, contact = build_load(scene.load, model, basis, t_rec)
    timings["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sensors = list(sset_all.sensors)
    # mode selection: frequency cut-off, then the negligible-contribution rule
    keep = np.ones(basis.n_modes, dtype=bool)
    f_cut = scene.modes.get("f_cut")
    if f_cut is not None:
        keep &= basis.freq <= f_cut
    n_cut = int((~keep).sum())
    rows = np.asarray(sset_all.C @ basis.phi)  # (3 n_s, n_modes)
    p = basis.phi.T @ effective_force(load) if load is not None else np.zeros(basis.n_modes)
    J = absolute_impulse(load)
    vq = np.zeros(basis.n_modes) if v0 is None else basis.phi.T @ (model.M @ v0)
    w = np.where(basis.omega > 0, basis.omega, 1.0)
    k = {"displacement": -1, "velocity": 0, "acceleration": 1}
    est = np.zeros(basis.n_modes)
    for i, s in enumerate(sensors):
        r = np.linalg.norm(rows[3 * i:3 * i + 3], axis=0)
        est = np.maximum(est, r * (np.abs(p) * J + np.abs(vq)) * w ** k[s.quantity])
    skip_rtol = scene.modes.get("skip_rtol", tol.SKIP_RTOL)
    big = est[keep].max() if keep.any() else 0.0
    negligible = keep & (est <= skip_rtol * big)
    keep &= ~negligible
    if motion is not None:  # the tumbling body: contacts and flights share the whole basis
        if not keep.all():
            log.warning("[modes] f_cut and skip_rtol do not apply to a tumbling body (%d modes "
                        "kept of %d): its contacts and flights use every mode of the basis",
                        int(keep.sum()), basis.n_modes)
        keep[:], negligible[:], n_cut = True, False, 0
    modes_used = basis.mode_numbers[keep]
    timings["plan"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if "times" in scene.time:
        t = np.asarray(scene.time["times"], dtype=np.float64)
    else:
        fs = scene.time["fs"]
        t = 0.0 + (1.0 / fs) * np.arange(_n_samples(scene))
    if floating and motion is None:
        # the floating frame uses the modes the plan keeps (a selection of the basis)
        used = replace(basis, omega=basis.omega[keep], phi=basis.phi[:, keep],
                       mode_numbers=basis.mode_numbers[keep])
        motion = load_then_floating(used, model, load, v0=v0, frame=frame,
                                    t_coupling=_coupling_times(load, t))
    signals = {}
    info = {}
    for quantity in dict.fromkeys(s.quantity for s in sensors):
        group = [s for s in sensors if s.quantity == quantity]
        sset = SensorSet.from_body(body, group)
        if motion is not None:
            signals[quantity] = motion.at(sset, t, quantity)
            info = {"frame": frame, "omega_max": float(basis.omega[keep].max(initial=0.0)),
                    **({"nyquist_hz": 0.5 * scene.time["fs"]} if "fs" in scene.time else {})}
        elif "times" in scene.time:
            r = modal_response(basis, load, t, v0=v0, model=model, modes=modes_used,
                               derivatives=(QUANTITY_CODES[quantity],))
            signals[quantity], info = r.signals(sset, quantity), r.info
        else:
            obs = observe(basis, load, sset, 0.0, 1.0 / fs, t.size, quantity, v0=v0, model=model,
                          modes=modes_used, projection="numba")
            signals[quantity], info = obs.signals, obs.info
    timings["response"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rigid = None
    if motion is not None:
        rigid = rigid_record(motion, t)
    elif basis.n_rigid == 6 and model.constraint is None:
        rigid = linear_rigid_record(basis, model, load, t, v0=v0)
    timings["rigid"] = time.perf_counter() - t0
    if rigid is not None:
        log.info("%s", rigid["note"])

    truncation = truncation_report(model, basis, load, keep,
                                   nyquist_hz=info.get("nyquist_hz"))
    f_kept = truncation["f_max_kept_hz"]
    if np.isfinite(truncation["nyquist_hz"]) and f_kept > truncation["nyquist_hz"]:
        log.warning("kept modes reach %.4g Hz, above the Nyquist frequency %.4g Hz: they alias",
                    f_kept, truncation["nyquist_hz"])
    run_info = {"solver": basis.info.get("solver"), "cache_hit": bool(basis.info.get("cache_hit")),
                "n_dofs": int(model.n_dofs), "n_rigid": int(basis.n_rigid),
                "n_modes_basis": int(basis.n_modes), "response": jsonable(info),
                "started_utc": started, "frame": frame}
    if rigid is not None:
        run_info["motion"] = {"frame_used": rigid["frame"], "note": rigid["note"]}
    return RunResult(signals=signals, modes_used=np.asarray(modes_used),
                     n_skipped_negligible=int(negligible.sum()), n_skipped_cutoff=n_cut,
                     truncation=truncation, timings_s=timings, info=run_info,
                     contact=contact, scene=scene, frame=frame, motion=motion, rigid=rigid)


def _coupling_times(load, t):
    """The record's times after the end of the load (where the floating frame holds), or None."""
    end = load_end(load)
    after = np.unique(np.concatenate([[end], t[t >= end]]))
    return after if after.size > 1 else None


def write_results(result: RunResult, out_dir) -> Path:
    """Write ``results.h5``, one CSV per sensor (``<name>.csv``: t,x,y,z) and ``run.json``.

    The files are written through a `modalsuper.report.output.RunOutput`:
    each to a temporary name in the output folder, all renamed into place
    once complete, then the files of an earlier run into the same folder that
    this run did not write are removed (only those its ``run.json`` lists,
    unchanged), and ``run.json`` is written last: the file names, sizes and
    SHA-256, the scene's text, the package version, start and end time (UTC).
    An interrupted write leaves no ``run.json`` and no partial file.

    HDF5 layout::

        /time                    (n_t,) s (one time base for all sensors)
        /signals/<name>          (3, n_t); attrs quantity, units, position (3,)
        /modes/used              elastic mode numbers (from 1)
        attrs: n_skipped_negligible, n_skipped_cutoff, truncation (JSON),
               timings_s (JSON), info (JSON)
        /contact/time            (K,) s, the contact grid (``[load] kind = "wall"``)
        /contact/force           (K,) N, total normal force
        /contact/episodes        (n_episodes, 3): t_start (s), t_end (s), impulse (N s)
        /contact attrs: energy_before, energy_after, work (J), max_penetration (m),
               rebound_velocity (3,) m/s, stability, dt (s), n_modes_contact
        /rigid/com               (3, n_t) m, centre of mass (free bodies)
        /rigid/rotation          (3, 3, n_t): R(t) maps reference vectors relative to the
                                 centre of mass to current ones (finite in the floating
                                 frame; exp([theta]x) of the H0 rotation for "linear")
        /rigid/omega             (3, n_t) rad/s, angular velocity, inertial frame
        /rigid attrs: angular_momentum (3,) N m s about the centre of mass after the last
               load or contact, coupling (JSON: Omega/omega_1, its square, the vibration's
               angular momentum share, the estimated angular-velocity error), frame (the
               model used: "floating-decoupled", "floating-coupled" or "linear"), note
               (the motion's note, with each return to the wall)
        attrs frame: [motion] frame as resolved. A constrained body
               ([body.insert]) has no /rigid group.

    Parameters
    ----------
    result : RunResult
    out_dir : path-like
        The output folder (created if missing).

    Returns
    -------
    Path
        The HDF5 file.
    """
    out = Path(out_dir)

    def fill(f):
        first = next(iter(result.signals.values()))
        f.create_dataset("time", data=first.t)
        for sig in result.signals.values():
            write_signals(f, sig, "signals")
        f.create_dataset("modes/used", data=result.modes_used)
        f.attrs["n_skipped_negligible"] = result.n_skipped_negligible
        f.attrs["n_skipped_cutoff"] = result.n_skipped_cutoff
        f.attrs["truncation"] = json.dumps(jsonable(result.truncation))
        f.attrs["timings_s"] = json.dumps(result.timings_s)
        f.attrs["info"] = json.dumps(result.info)
        f.attrs["frame"] = result.frame
        if result.contact is not None:
            write_contact(f, result.contact)
        if result.rigid is not None:
            write_rigid(f, result.rigid)

    scene_text = getattr(result.scene, "source", "") or ""
    with RunOutput(out, scene_text=scene_text, started=result.info.get("started_utc"),
                   info={"run": jsonable(result.info), "modes_used": int(result.modes_used.size),
                         "timings_s": result.timings_s}) as files:
        with files.file("results.h5") as tmp:
            write_h5(tmp, fill)
        with files.folder() as tmp:
            for sig in result.signals.values():
                sig.to_csv(tmp)
    return out / "results.h5"
