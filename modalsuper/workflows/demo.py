"""The paper's experiment on the built-in horse, end to end (``modalsuper demo``).

An elastic horse (E = 1 MPa, nu = 0.3, rho = 1000 kg/m^3, P2 tetrahedra)
moving toward -x at 0.1 m/s hits a rigid wall and bounces off. The wall is a
unilateral frictionless contact (`modalsuper.contact.solve_contact`: the force,
its duration and episodes are found by the solver, and the wall does no
work); ``wall = "pulse"`` (``--wall pulse``) replaces it by the prescribed
pulse of `WallImpact` for comparison. Six velocity sensors
(`sensors.paper_sensors`: left foreleg, left hindleg, nose, left ear, tail,
belly) record it; their spectra are matched to the modal frequencies, and
energy and momentum are checked against the impulse. Two variants:

- ``constrained``: a rigid block (`DEFAULT_INSERT_BOX`) in the torso, free
  along x only (the paper's Fig. 3 / Table 2; dim H0 = 1);
- ``free``: no block (dim H0 = 6). The horse bounces and tumbles. With the
  contact wall it is followed over the whole record by
  `modalsuper.floating.tumbling_motion`: each contact in the linear theory
  about the body's current orientation, each flight in the floating frame
  (centre of mass uniform, the finite Euler-Poinsot rotation, the elastic
  modes in the body frame; the decoupled closed form, its coupling estimates
  reported), every return of the hind end to the wall resolved (up to
  ``DemoConfig.max_contacts``). The sensors record the inertial velocities
  (``TumblingMotion.at``); the spectra are those of these signals after the
  last contact, identified against `rotating_line_spectrum` of the last
  flight (mode lines, rotation lines, sidebands). With ``wall = "pulse"`` the
  free horse keeps the linear theory (rigid motion removed exactly through the
  modal coordinates before the spectra). This is the case the paper could not
  analyse.

Sampling rule
-------------
Chosen from the modal frequencies of each variant (`sampling_plan`):

- ``fs = ceil(FS_FACTOR * f_top)`` with ``f_top`` the highest elastic mode
  kept (all modes of the basis enter the response), ``FS_FACTOR = 2.5``:
  every mode that carries energy is below the Nyquist frequency ``fs / 2 =
  1.25 f_top`` (checked with `spectra.check_aliasing`; modes beyond the
  basis are truncated, their share of the load is reported as
  ``truncation.load_participation_omitted``).
- ``T = clip(k / df_min, T_MIN, t_max)``: ``df_min`` the smallest gap
  between the first ``N_RESOLVE = 20`` elastic frequencies and ``k`` the
  Hann window's -6 dB main-lobe width in bins (2.0, `spectra.window_info`),
  so that this closest pair is separated, unless the cap ``t_max`` (600 s by
  default, 120 s with ``quick``) stops it; clusters that stay unresolved are
  listed (``record.unresolved`` and the per-sensor notes).

The record runs from t = 0 (the start of the pulse) for ``T`` seconds; the
spectra use the samples after the pulse (pure sinusoids there), with the
Hann window and the mean removed.

summary.json
------------
Written, with every other file of the demo, by
`modalsuper.workflows.demo_output` (`write_demo`, `run_and_write_demo`).

``mesh``
    ``n_nodes``, ``n_cells``, ``order`` (1 or 2), ``n_dofs`` (unconstrained
    displacement DOFs, ``3 n_nodes``) of the constrained variant's mesh (the
    free variant's, meshed without the insert region, is under
    ``variants.free.mesh``).
``material``
    ``E`` (Pa), ``nu`` (-), ``rho`` (kg/m^3).
``settings``
    ``h`` (m), ``order``, ``n_modes``, ``quick`` (bool), ``speed`` (m/s),
    ``restitution``, ``shape``, ``fs_factor``, ``n_resolve``, ``t_min`` and ``t_max`` (s),
    ``window``.
``variants.constrained``, ``variants.free``
    ``n_rigid``
        dim H0 (1 and 6).
    ``rigid_labels``
        The rigid motions (e.g. ``["x"]``).
    ``n_dofs``
        DOFs of the FE model (after the insert's master-slave reduction).
    ``mesh``
        As the top-level ``mesh``, for this variant.
    ``freq_hz``
        Elastic frequencies, Hz, ascending (mode 1 first).
    ``impact``
        ``model`` (``"contact"`` or ``"pulse"``), ``speed`` (m/s),
        ``duration`` (s, first touch to last separation, or the pulse),
        ``impulse`` (N s), ``mass`` (kg), ``rigid_energy_J`` and
        ``elastic_energy_J`` (after the contact). With the contact also
        ``episodes`` ([{t_start, t_end, duration, impulse, peak_force,
        com_velocity, angular_velocity}]), ``energy_before_J``,
        ``energy_after_J``, ``work_J``, ``max_penetration_m`` (grid and
        mid-step), ``rebound_velocity`` (3, m/s), ``stability``, ``dt`` (s),
        ``n_modes_contact``, ``n_candidates``, ``residual_size`` (m/N); with
        the pulse ``restitution`` and ``shape``.
    ``record``
        ``fs`` (Hz), ``t_end`` (s, record length), ``n_t`` (samples),
        ``t_spectrum_start`` (s, first sample used in the spectra),
        ``resolution_hz`` (Hann -6 dB width ``k / T_spectrum``),
        ``f_top_hz``, ``nyquist_hz``, ``df_min_hz`` (closest pair among the
        first ``n_resolve`` modes), ``pair`` (its two mode numbers),
        ``t_needed_s`` (``k / df_min``), ``capped`` (bool: T < t_needed),
        ``unresolved`` (list of clusters among the first ``n_resolve``
        modes closer than the resolution: mode numbers), ``aliased`` (list
        of modes above Nyquist with energy; empty by the rule).
    ``truncation``
        ``pulse_energy_below_f_max`` (share of the force history's spectral
        energy below the highest kept mode), ``static_compliance_kept``
        (share of the load's inertia-relief static compliance the kept modes
        carry), ``load_participation_omitted`` (fraction of ``F^T M^-1 F``
        that the modes of the basis do not carry), ``effective_mass_kept``
        (x..rz fractions carried by H0 plus the kept modes).
    ``conservation``
        ``energy_rel_drift`` (energy after the pulse, max variation /
        scale), ``momentum_rel_error`` (momentum change minus impulse in the
        free directions, / scale), ``angular_momentum_rel_error``,
        ``work_rel_error``, ``route_rel_error`` (modal vs nodal), ``ok``
        (all within `tolerances`), ``energy_J`` (after the pulse),
        ``energy_before_J`` (the approach, rigid kinetic energy), ``work_J``
        (work of the wall force over the pulse, modal route),
        ``held`` (directions held by the insert), ``reaction_max``
        ({direction: max |impulse of the reaction|}, N s or N m s).
    ``sensors``
        ``{name: {position (m, 3), peaks_hz, peak_amplitude (m/s),
        matched_modes (mode number or null per peak), predicted_modes,
        missed_modes, precision, recall (null when undefined), notes}}``.
    ``timings_s``
        Seconds per stage: ``body``, ``assemble``, ``modes`` (eigen-solve
        or cache read), ``contact``, ``response``, ``spectra``, ``conservation``,
        ``export`` and ``total`` (the free horse with the contact wall also
        ``tumbling``: `tumbling_motion`); ``cache_hit`` (bool) is kept in
        ``basis_cache_hit`` next to it, and ``model_cache_hit`` says whether
        K and M were read from the cache (`modalsuper.fem.cache.cached_model`)
        instead of assembled.
    ``tumbling`` (free variant with the contact wall only)
        ``n_contacts`` (the first included), ``contact_times`` ([[first touch,
        start of the flight], ...] s), ``t_end`` (s, end of the motion),
        ``record_cut`` (bool: the record ends at a return beyond
        ``max_contacts``), ``handover_max_m`` and ``energy_jump_max`` (the
        linearisation error at the hand-over of each contact to its flight),
        ``energy_approach_J``, ``energy_first_flight_J``,
        ``energy_last_flight_J``, ``energy_flight_rel_variation_max``,
        ``frame`` (``"floating-decoupled"``), ``coupling_max`` and
        ``frame_note`` (the coupling estimates, largest over the flights),
        ``flights`` ([{t_start, t_end, energy_J, energy_rel_variation,
        com_velocity, angular_momentum, handover_m, energy_jump, coupling}]),
        ``note``, ``notes`` (`TumblingMotion.note` / ``.notes``),
        ``max_contacts``.
    ``rotation`` (idem)
        After the last contact: ``regime``, ``period_s`` (of the body angular
        velocity), ``precession_per_period_rad``, ``omega_end`` (rad/s),
        ``angle_end_deg`` (angle of R at the end of the record, 0..180 deg),
        ``angular_momentum`` (N m s, inertial).
    ``spectra_shares`` (idem)
        ``spectrum`` (``"rotating_line_spectrum"``), ``t_start`` (s),
        ``sensors`` ({name: {n_peaks, count, energy (shares per kind: mode,
        rotation, sideband, unexplained), rotation_only ([{freq_hz, label,
        kind}]: the peaks only the rotation explains)}}), ``total`` (all
        sensors).
``timings_s``
    Seconds. ``run``: the wall time of `run_and_write_demo` up to the summary
    (the report, summary.json and the manifest's hashes and renames come
    after; the two variants run side by side, so it is less than the sum of
    the stages); ``total``:
    the variants' stages and this process's writing, summed; ``write`` (this
    process's writing of the report and files, the wait for the worker left
    out), ``write_vtu``, ``write_h5``, ``write_motion`` (the variants written
    here: the free horse's with `run_and_write_demo`, whose worker process
    writes the constrained horse's; its VTU is in that variant's
    ``export``, its motion's time in ``motion.constrained.timings_s``),
    ``write_figures`` (the drawing time of the
    figure processes, summed), ``write_figures_span`` (the wall time during
    which figures were being drawn, in whichever process: each variant's
    figure job from its first figure begun to its last written, and the union
    of the two; they are drawn beside the rest of the run), ``write_figures_wait`` (what this
    process waited for them at the end), ``variant_worker_wait`` (what it
    waited for the worker's variant after its own) and ``figure_workers``.
``figures``
    File names under ``figures/`` (empty when `modalsuper.report.plot` is not
    available; ``figures_note`` says why).
``motion``
    Per variant (`modalsuper.workflows.animate.write_motion`): ``strip``
    (``figures/<variant>_motion.png``), ``video`` (``<variant>_motion.mp4``,
    or ``.gif`` without an encoder), ``pvd`` (``<variant>_motion.pvd``, one
    VTU per frame in ``<variant>_motion/``), ``scale`` (the elastic
    exaggeration drawn; rigid motion true to scale), ``n_frames``, ``fps``,
    ``t_first``, ``t_last`` (s), ``n_periods``, ``mode`` (``number``, ``freq_hz``: the lowest
    excited mode, whose period sets the frames), ``timings_s``; ``note``
    when something was not written. ``timings_s.write_motion`` is its time.

results.h5
----------
::

    /<variant>/time                        (n_t,) s, from the start of the pulse
    /<variant>/velocity/<sensor>           (3, n_t) m/s, full velocity (rigid part included)
    /<variant>/velocity_elastic/<sensor>   (3, n_t) m/s, the rigid (H0) part removed exactly
                                           (tumbling free horse: minus c' + Omega x (x - c))
    /<variant>/spectrum/freq               (n_f,) Hz
    /<variant>/spectrum/<sensor>           (n_f,) m/s, sqrt(sum_c A_c^2) of the elastic part
                                           (tumbling free horse: of the full inertial velocity
                                           after the last contact)
    /<variant>/freq_hz                     (n_modes,) elastic frequencies
    /<variant>/contact/...                 the contact (`modalsuper.report.hdf5` layout)
    attrs of /<variant>: n_rigid, fs, t_spectrum_start, summary (JSON of the variant)

with ``<variant>`` in ``constrained``, ``free``; each sensor dataset has the
attribute ``position`` (3,) m.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..report.hdf5 import jsonable
from ..errors import InputError
from ..conservation import balance
from ..contact import RigidWall, solve_contact
from ..fem.constraints import MOTIONS, RigidInsert
from ..floating.response import FLOATING_FRAMES
from ..floating.tumbling import MAX_CONTACTS, tumbling_motion
from ..fem.cache import cached_model, model_cache_hit
from ..fem.model import Material
from ..geometry.shapes import DEFAULT_INSERT_BOX, horse
from ..loads import WallImpact
from ..modal.cache import get_basis
from ..response.modal import modal_response, observe
from ..response.truncation import truncation_report
from ..sensors import SensorSet, paper_sensors
from ..spectra import amplitude_spectrum, check_aliasing, identify, line_spectrum, window_info
from ..spectra.rotating import rotating_line_spectrum
from ..spectra.peaks import mode_clusters
from .demo_tumbling import _tumbling_record, _tumbling_summary

__all__ = ["DemoConfig", "DEFAULT", "QUICK", "sampling_plan", "run_variant", "run_demo",
           "VariantRun", "VARIANTS", "FS_FACTOR", "N_RESOLVE", "T_MIN"]

log = logging.getLogger(__name__)

#: fs >= FS_FACTOR x the highest kept mode frequency.
FS_FACTOR = 2.5
#: The record aims to resolve the closest pair among the first N_RESOLVE modes.
N_RESOLVE = 20
#: Shortest record, s (whatever the gaps).
T_MIN = 20.0
#: The two variants, in report order.
VARIANTS = ("constrained", "free")


@dataclass(frozen=True)
class DemoConfig:
    """Settings of the demo (`DEFAULT`, `QUICK`).

    Attributes
    ----------
    h : float
        Mesh size, m.
    order : int
        Element order.
    n_modes : int
        Elastic modes computed and used.
    t_max : float
        Cap of the record length, s.
    fs_factor, n_resolve : float, int
        The sampling rule (module docstring).
    E, nu, rho : float
        Material, Pa, -, kg/m^3.
    wall : {"contact", "pulse"}
        The collision: the rigid wall as a contact (`modalsuper.contact`, the
        force found by the solver; default), or the prescribed pulse
        (`WallImpact`, kept for comparison: it does work a rigid wall never does).
    speed : float
        Approach speed, m/s.
    restitution, shape : float, str
        The prescribed pulse's restitution and shape (``wall = "pulse"`` only).
    window : str
        Spectral window.
    quick : bool
    motion_frames, motion_fps : int, float
        Frames of the motion video and ParaView series, and the video's frame
        rate (`modalsuper.workflows.animate.write_motion`).
    max_contacts : int
        Most contacts of the free horse with the wall that `tumbling_motion`
        resolves (the first included); at the next return the record ends, with
        a note.
    frame : {"floating-decoupled", "floating", "floating-coupled"}
        The free horse's flights (`tumbling_motion`'s ``frame``). Default the
        decoupled closed form: on the ``--quick`` horse the coupled model's
        DOP853 integration (scipy's Python stepping) takes about four times as
        long (62 s against 16 s for the tumble, `benchmarks/RESULTS_floating.md`),
        while its estimates put the decoupled form's error above 1e-3 on most
        flights; ``"floating"`` lets each flight's estimate decide. The report
        states the model used and these estimates.
    """

    h: float = 0.15
    order: int = 2
    n_modes: int = 100
    t_max: float = 600.0
    fs_factor: float = FS_FACTOR
    n_resolve: int = N_RESOLVE
    E: float = 1.0e6
    nu: float = 0.3
    rho: float = 1000.0
    speed: float = 0.1
    restitution: float = 1.0
    shape: str = "half-sine"
    window: str = "hann"
    quick: bool = False
    wall: str = "contact"
    motion_frames: int = 40
    motion_fps: float = 10.0
    max_contacts: int = MAX_CONTACTS
    frame: str = "floating-decoupled"


DEFAULT = DemoConfig()
QUICK = replace(DEFAULT, n_modes=30, t_max=120.0, quick=True, motion_frames=24)


def sampling_plan(freq_hz, *, fs_factor=FS_FACTOR, n_resolve=N_RESOLVE, t_max=600.0,
                  t_min=T_MIN, window="hann", pulse=0.0) -> dict:
    """Sampling rate and record length from the modal frequencies.

    ``fs = ceil(fs_factor * max(freq_hz))`` and ``T = clip(k / df_min, t_min,
    t_max) + pulse``, ``df_min`` the smallest gap among the first `n_resolve`
    frequencies, ``k`` the window's -6 dB main-lobe width in bins.

    Parameters
    ----------
    freq_hz : array_like, shape (n_modes,)
        Elastic frequencies, Hz, ascending.
    fs_factor : float, optional
    n_resolve : int, optional
    t_max, t_min : float, optional
        Bounds of the analysed record length, s.
    window : str, optional
    pulse : float, optional
        Pulse duration, s: the record is this much longer (the spectra
        start after it).

    Returns
    -------
    dict
        ``fs``, ``t_end``, ``n_t``, ``t_spectrum``, ``k``, ``f_top_hz``,
        ``nyquist_hz``, ``df_min_hz``, ``pair``, ``t_needed_s``, ``capped``.

    Examples
    --------
    >>> from modalsuper.workflows.demo import sampling_plan
    >>> p = sampling_plan([1.0, 1.1, 2.0, 4.0], n_resolve=3, t_max=100.0)
    >>> p["fs"], round(p["t_needed_s"], 6), p["capped"]
    (10.0, 20.0, False)
    """

    f = np.sort(np.asarray(freq_hz, dtype=float))
    if f.size < 2 or not np.all(f > 0):
        raise InputError(f"freq_hz needs at least 2 positive frequencies, got {f!r}")
    f_top = float(f.max())
    fs = float(math.ceil(fs_factor * f_top))
    k = window_info(window, 1024).resolution_bins
    head = f[:max(2, int(n_resolve))]
    gaps = np.diff(head)
    j = int(np.argmin(gaps))
    df_min = float(gaps[j])
    t_needed = k / df_min if df_min > 0 else math.inf
    t_spec = float(min(max(t_needed, t_min), t_max))
    n_spec = int(math.ceil(t_spec * fs))
    n_pulse = int(math.ceil(pulse * fs))
    return dict(fs=fs, t_end=(n_pulse + n_spec - 1) / fs, n_t=n_pulse + n_spec,
                t_spectrum=n_spec / fs, i_spectrum=n_pulse, k=float(k), f_top_hz=f_top,
                nyquist_hz=0.5 * fs, df_min_hz=df_min, pair=[j + 1, j + 2],
                t_needed_s=float(t_needed), capped=bool(t_needed > t_max))


def _mesh_info(body):
    return dict(n_nodes=int(body.points.shape[0]), n_cells=int(body.cells.shape[0]),
                order=int(body.order), n_dofs=int(3 * body.points.shape[0]))


@dataclass(frozen=True, eq=False)
class VariantRun:
    """One variant of the demo: its summary and the objects behind it.

    Attributes
    ----------
    summary : dict
        The JSON-ready entry ``variants.<variant>`` of summary.json (module
        docstring); `to_dict` returns it.
    body, model, basis
        `Body`, `FEModel`, `ModalBasis`.
    table : list of dict
        The frequency table (`ModalBasis.table`).
    t : ndarray, shape (n_t,)
        Sample times, s.
    velocity, velocity_elastic : Signals
        The six sensors, full record, with and without the rigid part, m/s.
    spec_freq : ndarray, shape (n_f,)
        Hz.
    spectrum : ndarray, shape (n_sensors, n_f)
        ``sqrt(sum_c A_c^2)`` of the elastic part after the contact, m/s.
    balance : Balance
    i_spectrum : int
        First sample of the spectra.
    contact : ContactResult or None
        The collision (None with the prescribed pulse).
    velocity_detail : Signals or None
        The first seconds (the contact and four periods of the lowest mode)
        at 20 samples per period of the fastest mode, for the figures.
    load : ForceHistories or Load
        The force on the body (the contact's, or the prescribed pulse).
    v0 : ndarray, shape (n_dofs,)
        Nodal velocity at t = 0, m/s (the approach).
    motion : TumblingMotion or None
        The free horse against the contact wall (`tumbling_motion`: every
        contact and the floating-frame flights between them); its
        ``at(sensors, t, "velocity")`` gave `velocity`. None otherwise.
    """

    summary: dict
    body: object
    model: object
    basis: object
    table: list
    t: np.ndarray
    velocity: object
    velocity_elastic: object
    spec_freq: np.ndarray
    spectrum: np.ndarray
    balance: object
    i_spectrum: int
    contact: object = None
    velocity_detail: object = None
    load: object = None
    v0: object = None
    motion: object = None

    def to_dict(self) -> dict:
        """The JSON-ready summary of the variant."""
        return self.summary


def run_variant(variant, config=DEFAULT, *, cache=True, cache_dir=None,
                progress=None) -> VariantRun:
    """One variant of the experiment: body, modes, impact, signals, spectra, balance.

    Parameters
    ----------
    variant : {"constrained", "free"}
    config : DemoConfig, optional
    cache : bool, optional
        Use the modal-basis cache.
    cache_dir : path-like, optional
    progress : callable, optional
        Called with a message at each stage.

    Returns
    -------
    VariantRun
    """

    if variant not in VARIANTS:
        raise InputError(f"variant must be one of {list(VARIANTS)}, got {variant!r}")
    if config.wall not in ("contact", "pulse"):
        raise InputError(f'config.wall must be "contact" or "pulse", got {config.wall!r}')
    if config.frame not in FLOATING_FRAMES:
        raise InputError(f"DemoConfig.frame must be one of {list(FLOATING_FRAMES)}, got "
                         f"{config.frame!r}")
    say = progress or (lambda m: None)
    tm = {}
    t0 = time.perf_counter()
    insert = DEFAULT_INSERT_BOX if variant == "constrained" else None
    say(f"meshing the horse (h = {config.h}, P{config.order}; cached after the first run)")
    body = horse(h=config.h, order=config.order, insert=insert)
    tm["body"] = time.perf_counter() - t0
    say(f"[{variant}] body: {body!r}")

    t0 = time.perf_counter()
    cons = RigidInsert("insert", free=("x",)) if insert is not None else None
    material = Material(E=config.E, nu=config.nu, rho=config.rho)
    model = cached_model(body, material, constraint=cons, cache=cache, cache_dir=cache_dir)
    tm["assemble"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    basis = get_basis(model, n_modes=config.n_modes, cache=cache, cache_dir=cache_dir,
                      progress=say)
    tm["modes"] = time.perf_counter() - t0
    hit = bool(basis.info.get("cache_hit"))
    say(f"[{variant}] modes: {basis.n_modes} elastic ({basis.freq[0]:.4g}..{basis.freq[-1]:.4g}"
        f" Hz), dim H0 = {basis.n_rigid} {'(cache)' if hit else ''}")

    t0 = time.perf_counter()
    contact = None
    if config.wall == "contact":
        say(f"[{variant}] contact with the rigid wall (residual flexibility, LCP per step)")
        contact = solve_contact(basis, RigidWall(config.speed), model, t_end=config.t_max)
        load, v0 = contact.load, contact.v0
        pulse = float(load.t[-1])        # the force is zero from here on
        for note in contact.info["notes"]:
            log.warning("[%s] %s", variant, note)
    else:                        # "pulse" (checked at the start)
        wall = WallImpact(speed=config.speed, restitution=config.restitution, shape=config.shape)
        load, v0 = wall.build(model)
        pulse = float(load.history.duration)
    tm["contact"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan = sampling_plan(basis.freq, fs_factor=config.fs_factor, n_resolve=config.n_resolve,
                         t_max=config.t_max, window=config.window, pulse=pulse)
    fs, n_t = plan["fs"], plan["n_t"]
    sset = SensorSet.from_body(body, paper_sensors("velocity"))
    if variant == "free" and contact is not None:
        tm["response"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        say(f"[{variant}] following the tumble (contacts and floating-frame flights) "
            f"up to {plan['t_end']:.4g} s")
        motion = tumbling_motion(basis, model, RigidWall(config.speed), contact,
                                 t_end=plan["t_end"], max_contacts=config.max_contacts,
                                 frame=config.frame, cache=cache, cache_dir=cache_dir)
        for note in motion.notes:
            log.info("[%s] %s", variant, note)
        tm["tumbling"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        tr = _tumbling_record(motion, model, basis, sset, fs, plan["n_t"], config)
        tm["response"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        t, velocity, velocity_el, detail = tr["t"], tr["velocity"], tr["elastic"], tr["detail"]
        n_t = t.size
        i0 = max(plan["i_spectrum"], int(np.searchsorted(t, motion.segments[-1].t_floating)))
        post = velocity.samples(i0)
        fr_last = motion.segments[-1].decoupled   # its closed form predicts the lines
        zeros = np.zeros(basis.n_rigid)
        line = line_spectrum(basis, (np.concatenate([zeros, fr_last.q_start]),
                                     np.concatenate([zeros, fr_last.qd_start])), sset,
                             quantity="velocity")
        rotating = rotating_line_spectrum(fr_last, basis, sset, quantity="velocity")
        aliased, ident = _identify_logged(post, basis, line, rotating, fs, config.window)
        r_end = modal_response(basis, load, [float(contact.load.t[-1])], v0=v0, model=model,
                               derivatives=(0, 1))
    else:
        motion = None
        kw = dict(v0=v0, model=model, projection="numba")
        full = observe(basis, load, sset, 0.0, 1.0 / fs, n_t, "velocity", **kw)
        elas = observe(basis, load, sset, 0.0, 1.0 / fs, n_t, "velocity", rigid=False, **kw)
        t = full.t
        velocity, velocity_el = full.signals, elas.signals
        # the first seconds finely sampled for the figures (20 samples per period of the
        # fastest mode), straight from the closed form
        t_det = min(pulse + 4.0 / basis.freq[0], float(t[-1]))
        dt_det = 1.0 / (20.0 * basis.freq[-1])
        detail = observe(basis, load, sset, 0.0, dt_det, int(t_det / dt_det) + 2, "velocity",
                         **kw).signals
        tm["response"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        i0 = plan["i_spectrum"]
        while t[i0] < pulse:  # first sample at or after the end of the pulse
            i0 += 1
        post = velocity_el.samples(i0)
        r_end = modal_response(basis, load, [t[i0]], v0=v0, model=model, derivatives=(0, 1))
        line = line_spectrum(basis, r_end, sset, quantity="velocity")
        aliased, ident = _identify_logged(post, basis, line, line, fs, config.window)
    freq_s, A = amplitude_spectrum(post.values, fs, window=config.window, axis=-1)
    spectrum = np.sqrt((A**2).sum(axis=1))
    res_hz = next(iter(ident.values()))["resolution_hz"] if ident else float("nan")
    tm["spectra"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    t_bal = np.concatenate([[0.0], np.linspace(pulse, t[-1], 201)])
    r_bal = modal_response(basis, load, t_bal, v0=v0, model=model, derivatives=(0, 1))
    bal = balance(model, basis, load, r_bal)
    trunc = truncation_report(model, basis, load)
    tm["conservation"] = time.perf_counter() - t0

    worst = np.abs(bal.reaction).max(axis=1)
    sensors = {}
    for i, name in enumerate(sset.names):
        r = ident[name]
        sensors[name] = dict(
            position=np.asarray(velocity.positions[i]),
            peaks_hz=r["peaks_hz"], peak_amplitude=r["peak_amplitude"],
            matched_modes=r["matched_modes"], predicted_modes=r["predicted_modes"],
            missed_modes=r["missed_modes"], precision=r["precision"], recall=r["recall"],
            notes=r["notes"])
    summary = dict(
        n_rigid=int(basis.n_rigid), rigid_labels=list(basis.rigid_labels),
        n_dofs=int(model.n_dofs), mesh=_mesh_info(body), freq_hz=basis.freq,
        impact=_impact(config, contact, load, pulse, r_end, model),
        record=dict(fs=fs, t_end=float(t[-1]), n_t=int(n_t), t_spectrum_start=float(t[i0]),
                    t_spectrum=float(post.n_t / fs), resolution_hz=res_hz,
                    f_top_hz=plan["f_top_hz"], nyquist_hz=plan["nyquist_hz"],
                    df_min_hz=plan["df_min_hz"], pair=plan["pair"],
                    t_needed_s=plan["t_needed_s"], capped=plan["capped"],
                    unresolved=[list(m) for m, _ in mode_clusters(
                        basis.freq[:config.n_resolve], basis.mode_numbers[:config.n_resolve],
                        res_hz)],
                    aliased=[a.mode for a in aliased]),
        truncation={k: trunc[k] for k in ("pulse_energy_below_f_max", "static_compliance_kept",
                                          "effective_mass_kept",
                                          "load_participation_omitted")},
        conservation=dict(energy_rel_drift=bal.energy_drift,
                          momentum_rel_error=bal.momentum_error,
                          angular_momentum_rel_error=bal.angular_momentum_error,
                          work_rel_error=bal.work_error, route_rel_error=bal.route_error,
                          ok=bool(bal.ok), energy_J=float(bal.energy[0]),
                          energy_before_J=float(bal.energy_before),
                          work_J=float(bal.work.modal),
                          held=list(bal.held),
                          reaction_max={m: float(worst[MOTIONS.index(m)]) for m in bal.held}),
        sensors=sensors,
        timings_s=dict(tm, total=sum(tm.values())), basis_cache_hit=hit,
        model_cache_hit=model_cache_hit(model),
    )
    if motion is not None:
        summary["tumbling"], summary["rotation"], summary["spectra_shares"] = \
            _tumbling_summary(motion, model, config, ident, plan["t_end"])
        # the slowest rotation line against the resolution: below it a sideband f_k +- f_rot
        # sits on its mode's line and the peak takes the label of the stronger of the two
        f_rot = [abs(n * rotating.f_body + m * rotating.f_prec) for n, m in rotating.orders]
        f_min_rot = min((f for f in f_rot if f > 0), default=float("nan"))
        summary["rotation"].update(f_body_hz=rotating.f_body, f_prec_hz=rotating.f_prec,
                                   f_rot_min_hz=f_min_rot, resolution_hz=res_hz,
                                   sidebands_resolved=bool(f_min_rot > res_hz))
        say(f"[{variant}] {motion.note}")
    say(f"[{variant}] fs {fs:g} Hz, T {t[-1]:.4g} s ({n_t} samples); conservation: "
        f"energy drift {bal.energy_drift:.2e}, momentum error {bal.momentum_error:.2e}")
    return VariantRun(summary=jsonable(summary), body=body, model=model, basis=basis,
                      table=basis.table(model), t=t, velocity=velocity,
                      velocity_elastic=velocity_el, spec_freq=freq_s, spectrum=spectrum,
                      balance=bal, i_spectrum=i0, contact=contact, velocity_detail=detail,
                      load=load, v0=v0, motion=motion)


def _identify_logged(post, basis, line, against, fs, window):
    """`check_aliasing` of `line` and `identify` of `post` against `against`, warnings logged."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        aliased = check_aliasing(line, fs, warn=False)
        ident = identify(post, basis, against, window=window)
    for w in caught:
        log.warning("%s", w.message)
    return aliased, ident


def _impact(config, contact, load, pulse, r_end, model):
    """The ``impact`` entry of a variant's summary (module docstring)."""
    n_r = r_end.n_rigid
    qd, q, w = r_end.qd[:, 0], r_end.q[:, 0], r_end.omega_all
    rigid = 0.5 * float(qd[:n_r] @ qd[:n_r])
    elastic = 0.5 * float(qd[n_r:] @ qd[n_r:] + (w[n_r:] * q[n_r:]) @ (w[n_r:] * q[n_r:]))
    out = dict(speed=config.speed, mass=float(model.total_mass), rigid_energy_J=rigid,
               elastic_energy_J=elastic)
    if contact is None:
        return dict(out, model="pulse", restitution=config.restitution, shape=config.shape,
                    duration=pulse, impulse=float(load.history.impulse))
    d = contact.to_dict()
    first = contact.episodes[0].t_start if contact.episodes else 0.0
    return dict(out, **d, duration=contact.t_last_separation - first)


def run_demo(config=DEFAULT, *, cache=True, cache_dir=None, progress=None) -> dict:
    """Both variants (`run_variant`): ``{"constrained": ..., "free": ...}``."""
    return {v: run_variant(v, config, cache=cache, cache_dir=cache_dir, progress=progress)
            for v in VARIANTS}
