"""Writing the demo: its files, figures and motion, and the run that overlaps them with the work.

`write_demo` writes what `modalsuper.workflows.demo.run_demo` computed
(``summary.json`` as described in `modalsuper.workflows.demo`, results.h5,
the VTU files, the figures, the motion and the report) as one
`modalsuper.report.output.RunOutput` with its ``run.json`` manifest.
`run_and_write_demo` (what ``modalsuper demo`` runs) does both with the two
variants side by side: the constrained horse is computed and written (VTU,
motion, figures) by a forked worker process while this one computes the free
horse and writes its files, the free horse's figures drawn by one more worker
meanwhile; BLAS runs one thread per process (`benchmarks/bench_demo.py`
measures the stages).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .._threads import one_blas_thread
from ..report.hdf5 import jsonable, write_contact, write_h5, write_rigid, write_signals
from ..errors import InputError
from ..report.markdown import write_report
from ..report.motion import Wall
from ..report.output import RunOutput, atomic_write_text, check_run_output
from ..report.vtu import write_modes_vtu
from .animate import ModalMotion, SwitchedMotion, lowest_excited_mode, write_motion
from .demo import DEFAULT, T_MIN, VARIANTS, run_variant
from .demo_tumbling import _angle_deg, _com_velocity
from ._forked import ForkedCall
from .motion import rigid_record

__all__ = ["write_demo", "run_and_write_demo", "tumble_snapshots", "COMPLETE_MARKERS"]

log = logging.getLogger(__name__)

#: Workers for the figures started last (those of the last variant with `run_and_write_demo`,
#: all of them with `write_demo`), while this process writes the motion, VTU and HDF5 files.
_LAST_WORKERS = 1


#: The files that mark a complete demo output: removed when a new demo starts writing, and
#: written last (atomically, summary.json the very last), so an interrupted demo is recognisable.
COMPLETE_MARKERS = ("summary.json", "report.md", "report.html")


def _write_h5(runs, path):
    def fill(f):
        for v, r in runs.items():
            g = f.create_group(v)
            g.create_dataset("time", data=r.t)
            write_signals(g, r.velocity, "velocity")
            write_signals(g, r.velocity_elastic, "velocity_elastic")
            g.create_dataset("spectrum/freq", data=r.spec_freq)
            for i, name in enumerate(r.velocity.names):
                g.create_dataset(f"spectrum/{name}", data=r.spectrum[i])
            g.create_dataset("freq_hz", data=r.basis.freq)
            if r.contact is not None:
                write_contact(g, r.contact)
            if r.motion is not None:    # the tumbling body: /<variant>/rigid, as a scene run
                write_rigid(g, rigid_record(r.motion, r.t))
            s = r.summary
            g.attrs["n_rigid"] = s["n_rigid"]
            g.attrs["fs"] = s["record"]["fs"]
            g.attrs["t_spectrum_start"] = s["record"]["t_spectrum_start"]
            g.attrs["summary"] = json.dumps(s)

    return write_h5(path, fill)


def _flight_mask(motion, t):
    """True where the times `t` lie on a flight (not in a contact) of a `TumblingMotion`."""
    segs = motion.segments
    k = np.clip(np.searchsorted([s.t0 for s in segs], t, side="right") - 1, 0, len(segs) - 1)
    return t >= np.array([s.t_floating for s in segs])[k]


def _rigid_series(r, n=1500):
    """Arrays of the free horse's rigid-motion figures (`plot_rigid_motion`, `plot_rotation_angle`)."""
    m = r.motion
    last = m.contact_intervals[-1][1]
    t_show = min(m.t_end, last + max(2.0, 0.5 * last))
    t = np.linspace(0.0, t_show, n)
    fly = _flight_mask(m, t)
    h = np.full((3, n), np.nan)
    h[:, fly] = m.angular_momentum(t[fly]).T
    cd = _com_velocity(m, r.model, r.basis, t).T
    t_all = np.linspace(0.0, m.t_end, 3 * n)
    _, R, _ = m.rigid(t_all)
    return dict(t=t, com_velocity=cd, angular_momentum=h, t_angle=t_all,
                angle_deg=_angle_deg(R))


def _figure_tasks(runs, plot):
    """(file name, builder, args, kwargs) of every demo figure."""
    tasks = []
    for v, r in runs.items():
        s = r.summary
        tasks.append((f"{v}_frequencies.png", plot.plot_frequency_table, (r.basis.freq,),
                      dict(n=100)))
        shade = [(e["t_start"], e["t_end"]) for e in s["impact"].get("episodes", [])] or \
            [(0.0, s["impact"]["duration"])]
        if r.motion is not None:      # every contact of the tumble
            shade = [tuple(c) for c in r.motion.contact_intervals]
        # the contact and four periods of the lowest elastic mode
        t_detail = min(shade[-1][1] + 4.0 / r.basis.freq[0], float(r.t[-1]))
        f_zoom = min(1.5 * r.basis.freq[min(9, r.basis.n_modes - 1)], s["record"]["nyquist_hz"])
        for i, sn in enumerate(r.velocity.names):
            tasks.append((f"{v}_{sn}_signal.png", plot.plot_signal_overview, (r.velocity, sn),
                          dict(t_detail=t_detail, shade=shade, detail=r.velocity_detail)))
            se = s["sensors"][sn]
            tasks.append((f"{v}_{sn}_spectrum.png", plot.plot_spectrum_overview,
                          (r.spec_freq, r.spectrum[i]),
                          dict(peaks_hz=se["peaks_hz"], matched_modes=se["matched_modes"],
                               f_max=s["record"]["nyquist_hz"], f_zoom=f_zoom,
                               title=f"{v}: {sn}")))
        b = r.balance
        keep = np.ones(b.t.size, dtype=bool)
        if r.motion is not None:   # the linear theory of the first contact holds up to the return
            keep = b.t <= r.motion.segments[0].t_end
        tasks.append((f"{v}_conservation.png", plot.plot_conservation,
                      (b.t[keep], b.energy[keep], b.momentum[:3, keep], b.momentum[3:, keep]),
                      dict(pulse=(b.t_start, b.t_end))))
        if r.motion is not None:
            rs = _rigid_series(r)
            contacts = [tuple(c) for c in r.motion.contact_intervals]
            tasks.append((f"{v}_rigid_motion.png", plot.plot_rigid_motion,
                          (rs["t"], rs["com_velocity"], rs["angular_momentum"]),
                          dict(contacts=contacts, title=f"{v}: centre of mass and angular "
                               f"momentum ({len(contacts)} contacts)")))
            tasks.append((f"{v}_rotation.png", plot.plot_rotation_angle,
                          (rs["t_angle"], rs["angle_deg"]),
                          dict(contacts=contacts, title=f"{v}: rotation angle of the body")))
        c = r.contact
        if c is not None:
            eh = c.energy_history
            tasks.append((f"{v}_contact.png", plot.plot_contact,
                          (c.t, c.total_force, eh["t"],
                           {k: eh[k] for k in ("rigid_translation", "rigid_rotation",
                                               "elastic")}),
                          dict(title=f"{v}: contact with the wall")))
    return tasks


def _start_figures(runs, fig_dir, workers=None):
    """Start the figures (`modalsuper.report.figure_pool`): (FigureJob or None, note).

    They are drawn by forked worker processes while the caller writes the
    motion, the VTU and the HDF5 file (`benchmarks/bench_demo.py` measures the
    stages), reusing one figure per kind in each worker (`save_figures`).
    """
    try:
        import matplotlib  # noqa: F401 - missing: one note, not a failure per figure
        from ..report import plot
        from ..report.figure_pool import start_figures
        return start_figures(_figure_tasks(runs, plot), fig_dir, workers=workers), None
    except Exception as exc:  # noqa: BLE001 - optional: the run goes on without figures
        return None, f"modalsuper.report.plot is not available ({type(exc).__name__}: {exc})"


def _collect_figures(jobs):
    """(files, note, seconds, workers, span) of started figure jobs [(FigureJob or None,
    note), ...]: span, s, the wall time during which a job was drawing (the union of the
    jobs' spans, each from its first figure begun to its last written)."""
    files, parts, seconds, workers, spans = [], [], 0.0, 0, []
    for job, note in jobs:
        if job is None:
            if note and note not in parts:
                parts.append(note)
            continue
        written, errors = job.wait()
        files += written
        parts += job.notes
        seconds += job.seconds or 0.0
        workers = max(workers, job.workers)
        if getattr(job, "span", None) is not None:
            spans.append(job.span)
        if errors:
            parts.append("modalsuper.report.plot failed on " + "; ".join(errors)
                         + "; figures incomplete")
    span, end = 0.0, -np.inf          # the union of the jobs' spans: time spent drawing
    for a, b in sorted(spans):
        span += max(0.0, b - max(a, end))
        end = max(end, b)
    return files, ("; ".join(parts) or None), seconds, workers, span


def tumble_snapshots(intervals, period, t_end):
    """Snapshot times of a tumbling body's strip: the first contact, the flight, the returns.

    Half a period before the first touch, the touch, the separation, the middle
    of the first flight, the first return, the end of the last contact and a
    period after it (clipped to `t_end`); without the flight and the returns
    when there is one contact only.

    Parameters
    ----------
    intervals : sequence of (float, float)
        The contacts (`TumblingMotion.contact_intervals`), s.
    period : float
        Period of the lowest excited mode, s.
    t_end : float
        End of the record, s.

    Returns
    -------
    ndarray
        Increasing times, s (at most 7).

    Examples
    --------
    >>> tumble_snapshots([(0.0, 0.5), (4.0, 4.1), (6.0, 6.8)], 1.0, 10.0).tolist()
    [-0.5, 0.0, 0.5, 2.25, 4.0, 6.8, 7.8]
    """
    iv = [(float(a), float(b)) for a, b in intervals]
    if not iv or period <= 0:
        raise InputError(f"intervals must not be empty and period > 0, got {intervals!r}, "
                         f"{period!r}")
    (t0, t1), last = iv[0], iv[-1][1]
    t = [t0 - 0.5 * period, t0, t1]
    if len(iv) > 1:
        t += [0.5 * (t1 + iv[1][0]), iv[1][0], last]
    t.append(min(last + period, t_end))
    return np.unique(np.array(t))


def _motion(r, variant, out, config, pictures):
    """The motion of one variant (`write_motion`): its summary entry."""
    if r.load is None:
        return dict(note="no load kept in the run (VariantRun.load is None)")
    eps = r.summary["impact"].get("episodes") or []
    span = (eps[0]["t_start"], eps[-1]["t_end"]) if eps else \
        (0.0, float(r.summary["impact"]["duration"]))
    if r.contact is not None:
        wall = Wall(np.asarray(r.contact.wall.normal), r.contact.wall.plane_offset(r.body))
    else:   # the prescribed pulse pushes the nose (-x side) as the wall would
        wall = Wall(np.array([1.0, 0.0, 0.0]), float(r.body.points[:, 0].min()))
    number, freq = lowest_excited_mode(r.basis, r.load, span[1], v0=r.v0, model=r.model)
    linear = ModalMotion(r.basis, r.load, v0=r.v0, model=r.model)
    n_periods = 3.0
    strip_at = None
    if r.motion is not None:
        # the approach (t < 0) in the linear theory (a uniform translation), then the tumble;
        # the frames run to two periods after the last contact
        motion = SwitchedMotion(linear, r.motion, 0.0)
        last = r.motion.contact_intervals[-1][1]
        n_periods = max(3.0, (min(last + 2.0 / freq, r.motion.t_end) - span[1]) * freq)
        n = len(r.motion.segments)
        note = (f"floating frame: finite rotation, {n} contact{'s' if n != 1 else ''}, "
                "each return resolved")
        strip_at = tumble_snapshots(r.motion.contact_intervals, 1.0 / freq, r.motion.t_end)
    else:
        motion = linear
        note = ("linear theory: rigid rotation linearised" if r.basis.n_rigid > 3 else
                "the rigid block moves along x only")
    info = write_motion(motion, r.body, out, variant, t_contact=span, period=1.0 / freq,
                        n_periods=n_periods, n_frames=config.motion_frames,
                        fps=config.motion_fps, wall=wall,
                        title=f"{variant} horse", notes=(note, f"{config.wall} wall"),
                        strip_dir=out / "figures", pictures=pictures, strip_at=strip_at)
    info["mode"] = dict(number=number, freq_hz=freq)
    return info


def write_demo(runs, out_dir, config=DEFAULT, *, figures=True, progress=None) -> dict:
    """Write summary.json, results.h5, body.vtu, body_free.vtu, figures, the motion and the report.

    The motion of each variant (`modalsuper.workflows.animate.write_motion`):
    ``figures/<variant>_motion.png``, ``<variant>_motion.mp4`` and
    ``<variant>_motion.pvd`` with ``<variant>_motion/`` (the strip and the
    video only with `figures`).

    As a scene run (`modalsuper.report.output.RunOutput`): every file is
    written into a hidden staging folder and renamed into place when all are
    complete; the files of an earlier demo in `out_dir` that this one does not
    write are removed (only those its ``run.json`` lists, unchanged); the
    manifest ``run.json`` (files, sizes, SHA-256, the settings, the package
    version) comes last. An interrupted demo leaves no ``run.json``, no
    ``summary.json`` and no report.

    Parameters
    ----------
    runs : dict
        From `run_demo`.
    out_dir : path-like
    config : DemoConfig
    figures : bool, optional
    progress : callable, optional

    Returns
    -------
    dict
        The summary (as written to summary.json).
    """

    say = progress or (lambda m: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # an earlier demo's summary and report mark a complete output: gone until this one is complete
    for name in COMPLETE_MARKERS:
        (out / name).unlink(missing_ok=True)
    settings = json.dumps(jsonable(asdict(config)), indent=1, sort_keys=True)
    with RunOutput(out, scene_text=settings, info=dict(command="modalsuper demo")) as run_out:
        with run_out.tree() as stage:
            summary = _write_files(runs, stage, config, figures)
    _said(say, out, summary, figures, run_out)
    return summary


#: The mode-shape file of each variant.
_VTU_NAMES = {"constrained": "body.vtu", "free": "body_free.vtu"}


class _Drawn:
    """Figures a variant worker has drawn, with a `FigureJob`'s interface for `_collect_figures`."""

    def __init__(self, written, errors, notes, seconds, workers, span=None):
        self._result = (written, errors)
        self.notes, self.seconds, self.workers, self.span = notes, seconds, workers, span

    def wait(self):
        return self._result


def _write_variant(r, v, out, config, figures):
    """The files of variant `v` that need its objects: its VTU and its motion (summary entry).

    The VTU's time is the variant's ``export`` stage (added to its total)."""
    ts = time.perf_counter()
    write_modes_vtu(r.body, r.basis, out / _VTU_NAMES[v])
    tv = r.summary["timings_s"]
    tv["export"] = time.perf_counter() - ts
    tv["total"] = tv["total"] + tv["export"]
    try:
        return _motion(r, v, out, config, pictures=figures)
    except ImportError as exc:  # matplotlib or imageio missing: the series alone
        log.warning("[%s] motion pictures not written (%s)", v, exc)
        return dict(_motion(r, v, out, config, pictures=False),
                    note=f"no strip or video: {exc}")


def _variant_worker(v, config, out, cache, cache_dir, figures, progress):
    """Variant `v` computed and written (VTU, motion, figures): (run, motion entry, figures).

    What `run_and_write_demo` runs in a forked process beside the other variant;
    the figures are drawn here after the motion, one after the other (this
    process is the worker)."""
    r = run_variant(v, config, cache=cache, cache_dir=cache_dir, progress=progress)
    job, note = _start_figures({v: r}, out / "figures", workers=0) if figures else \
        (None, "disabled")
    motion = _write_variant(r, v, out, config, figures)
    if job is None:
        return r, motion, (None, note)
    written, errors = job.wait()
    return r, motion, (_Drawn(written, errors, job.notes, job.seconds, 1, job.span), note)


def _write_own_and_wait(runs, out, config, figures, own, pending, jobs):
    """`_write_files`' middle: this process's variants' VTU and motion, the worker's variants
    (into `runs` and `jobs`), results.h5: (motion, t_vtu, t_motion, t1, t2, t3)."""
    motion = {}
    t_vtu = t_motion = 0.0
    for v in own:
        ts = time.perf_counter()
        motion[v] = _write_variant(runs[v], v, out, config, figures)
        t_vtu += runs[v].summary["timings_s"]["export"]
        t_motion += time.perf_counter() - ts - runs[v].summary["timings_s"]["export"]
    for job, _ in jobs.values():   # this process's figures left unclaimed, then the worker
        if hasattr(job, "help"):
            job.help()
    t1 = time.perf_counter()
    for v, call in pending.items():
        runs[v], motion[v], job = call.wait()
        if figures:
            jobs[v] = job
    t2 = time.perf_counter()
    _write_h5(runs, out / "results.h5")
    return motion, t_vtu, t_motion, t1, t2, time.perf_counter()


def _write_files(runs, out, config, figures, pending=None, t_start=None):
    """Every file of `write_demo` into the folder `out` (the run's staging tree): the summary.

    `pending`: variant -> `ForkedCall` of `_variant_worker` for the variants
    computed and written by a worker process; they are waited for after this
    process has written its own variants' VTU and motion, before the HDF5
    file (which holds every variant). `t_start`: the `time.perf_counter` at
    which the run began (``timings_s.run``, the wall time up to the summary).
    """
    t0 = time.perf_counter()
    pending = dict(pending or {})
    own = [v for v in VARIANTS if v not in pending]
    # this process's variants' figures are drawn by a worker while it writes the rest
    jobs = {}
    if figures and own:
        jobs[own[0]] = _start_figures({v: runs[v] for v in own}, out / "figures",
                                      workers=_LAST_WORKERS)
    elif not figures:
        jobs[own[0] if own else VARIANTS[0]] = (None, "disabled")
    try:
        motion, t_vtu, t_motion, t1, t2, t3 = _write_own_and_wait(runs, out, config, figures,
                                                                  own, pending, jobs)
        # in variant order, each job's files in task order: the report's order
        fig_files, fig_note, fig_seconds, fig_workers, fig_span = _collect_figures(
            [jobs[v] for v in VARIANTS if v in jobs])
    except BaseException:    # no figure worker goes on drawing into a folder that goes
        for job, _ in jobs.values():
            if hasattr(job, "cancel"):
                job.cancel()
        raise
    t4 = time.perf_counter()
    c = runs["constrained"]
    summary = dict(
        mesh=c.summary["mesh"],
        material=dict(E=config.E, nu=config.nu, rho=config.rho),
        settings=dict(h=config.h, order=config.order, n_modes=config.n_modes,
                      quick=config.quick, speed=config.speed, restitution=config.restitution,
                      shape=config.shape, fs_factor=config.fs_factor,
                      n_resolve=config.n_resolve, t_min=T_MIN, t_max=config.t_max,
                      wall=config.wall,
                      window=config.window),
        variants={v: runs[v].summary for v in VARIANTS},
        figures=fig_files, figures_note=fig_note, motion={v: motion[v] for v in VARIANTS},
        timings_s={},
    )
    tables = {v: runs[v].table for v in VARIANTS}
    # the writes of this process; the worker's variants' VTU is in their export stage, and
    # their motion and figures were written by the worker (write_motion, write_figures: the
    # drawing time of every figure process, summed; write_figures_wait: what was left of it
    # after this process's own writing; variant_worker_wait: the wait for the worker)
    summary["timings_s"].update(write=time.perf_counter() - t0 - (t2 - t1), write_vtu=t_vtu,
                                write_h5=t3 - t2, write_motion=t_motion,
                                write_figures=fig_seconds, write_figures_span=fig_span,
                                write_figures_wait=t4 - t3,
                                figure_workers=fig_workers, variant_worker_wait=t2 - t1)
    # the variants' totals include their VTU export (write_vtu): count it once
    summary["timings_s"]["total"] = (sum(runs[v].summary["timings_s"]["total"]
                                         for v in VARIANTS) + summary["timings_s"]["write"]
                                     - summary["timings_s"]["write_vtu"])
    if t_start is not None:
        summary["timings_s"]["run"] = time.perf_counter() - t_start
    summary = jsonable(summary)
    write_report(summary, tables, out)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))
    return summary


def run_and_write_demo(config=DEFAULT, out_dir="demo-out", *, cache=True, cache_dir=None,
                       figures=True, progress=None):
    """`run_demo` and `write_demo` in one, the two variants computed side by side.

    The output is that of `write_demo` (same files, manifest last). The
    constrained horse is computed in a forked worker process
    (`modalsuper.workflows._forked.ForkedCall`), which also writes its VTU,
    its motion and its figures into the run's staging folder, while this
    process computes the free horse (the longer of the two: the tumble) and
    writes its files, its figures drawn by one more worker meanwhile. Where
    ``fork`` is not available the constrained horse is computed after the
    free one, in this process. BLAS runs one thread per process
    (`modalsuper._threads.one_blas_thread`: the products are small, and the
    two processes share the cores). ``summary.json`` ``timings_s`` holds the
    stages of each process: ``total`` sums them (more than the wall time),
    ``run`` is the wall time from the start of this function to the summary
    (the report, summary.json and the manifest come after it).

    Parameters
    ----------
    config : DemoConfig, optional
    out_dir : path-like, optional
    cache, cache_dir
        As `run_demo`.
    figures : bool, optional
    progress : callable, optional

    Returns
    -------
    runs : dict
        As `run_demo` returns it (the constrained horse's `VariantRun` came
        back pickled from the worker).
    summary : dict
        As `write_demo` returns it.

    Raises
    ------
    InputError
        `out_dir` cannot take the output (`check_run_output`), before any work.
    """
    t0 = time.perf_counter()
    say = progress or (lambda m: None)
    out = check_run_output(out_dir)
    for name in COMPLETE_MARKERS:
        (out / name).unlink(missing_ok=True)
    settings = json.dumps(jsonable(asdict(config)), indent=1, sort_keys=True)
    runs = {}
    first, last = VARIANTS[0], VARIANTS[-1]
    with RunOutput(out, scene_text=settings, info=dict(command="modalsuper demo")) as run_out, \
            one_blas_thread():     # small products, and two processes on the cores
        with run_out.tree() as stage:
            worker = ForkedCall(_variant_worker, first, config, stage, cache, cache_dir,
                                figures, progress)
            try:
                runs[last] = run_variant(last, config, cache=cache, cache_dir=cache_dir,
                                         progress=progress)
                summary = _write_files(runs, stage, config, figures, pending={first: worker},
                                       t_start=t0)
            except BaseException:       # no worker goes on writing into a folder that goes
                worker.cancel()
                raise
    _said(say, out, summary, figures, run_out)
    return {v: runs[v] for v in VARIANTS}, summary


def _said(say, out, summary, figures, run_out):
    stale = f", {len(run_out.removed)} stale files removed" if run_out.removed else ""
    say(f"wrote {out}/summary.json, results.h5, body.vtu, body_free.vtu, report.md, "
        f"report.html{', figures/' if summary['figures'] else ''}, <variant>_motion.pvd"
        f"{', <variant>_motion.mp4' if figures else ''} and run.json (the manifest: "
        f"{len(run_out.files)} files{stale})")
