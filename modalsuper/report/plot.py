"""Figures of the paper: sensor signals, spectra, frequency tables, conservation.

Each function draws one figure of the kind in the paper (Part II, Figs. 4–5
and 8–25) and returns a `matplotlib.figure.Figure`:

- `plot_signals`: the three velocity components of one sensor against time,
  x green, y red, z blue, as in the paper's Figs. 8, 11, 14, ...
- `plot_spectrum`: an amplitude spectrum (one or three components) with the
  detected peaks marked and labelled with their matched elastic modes
  (Figs. 9–10, 12–13, ...); `f_max` gives the zoomed low-frequency view.
- `plot_frequency_table`: the first n elastic frequencies against mode
  number, the paper's Table 2 as a figure.
- `plot_conservation`: energy, linear and angular momentum against time in
  stacked panels, the pulse interval shaded.
- `plot_rigid_motion`, `plot_rotation_angle`: a tumbling body's centre-of-mass
  velocity and angular momentum (constant on each flight, jumping at each
  contact; the paper's Figs. 4-5) and its rotation angle, the contacts shaded.
- `save_figure`: PNG or SVG by suffix; `save_figures`: many figures at once,
  reusing one figure per kind (``fig=``) where the builder supports it.

matplotlib is optional (extra ``plot``) and is imported only inside these
functions: importing this module does not import it. Figures are built as
`matplotlib.figure.Figure` objects with an Agg canvas, not through
`matplotlib.pyplot`, so no global figure state or display is involved.
Pass ``ax=`` to draw into an existing axes instead (a sequence of axes for
`plot_conservation`). `plot_signal_overview` and `plot_spectrum_overview` take
``fig=``, a figure they returned before, and draw into it again (its axes and
ticks are reused: building them is a good part of a figure's cost).

Speed: a demo writes some thirty figures, so the costs that do not show on
one figure add up. Figures skip pyplot and any layout engine (fixed margins),
titles sit at a fixed height (matplotlib otherwise searches for overlapping
tick labels at every draw), long records are drawn as a min/max envelope of
about two bins per pixel column, the envelope's bands are split into a few
polygons (Agg draws a single large polygon through its slow marker path), and
PNGs are written with zlib level `PNG_COMPRESS_LEVEL` and text without hinting.

Examples
--------
>>> import numpy as np
>>> from modalsuper.sensors import Signals
>>> from modalsuper.report.plot import plot_signals, plot_spectrum
>>> t = np.linspace(0.0, 0.1, 201)
>>> v = np.stack([np.sin(2 * np.pi * 50 * t), 0.5 * t, 0 * t])[None]
>>> sig = Signals(t, v, ("nose",), np.zeros((1, 3)), "velocity")
>>> fig = plot_signals(sig, "nose")
>>> [line.get_label() for line in fig.axes[0].get_lines()]
['x', 'y', 'z']
>>> fig = plot_spectrum([0.0, 10.0, 20.0], [0.0, 1.0, 0.0], peaks_hz=[10.0],
...                     matched_modes=[4])
>>> [txt.get_text() for txt in fig.axes[0].texts]
['mode 4']
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np

from ..sensors import Signals
from ..errors import InputError, InputKeyError, InputTypeError
from ._figures import (COMPONENT_COLORS, _array, _bands, _check_ax, _components, _figure,
                       _new_axes, _reused, _time, _title)
from .plot_rigid import plot_contact, plot_rigid_motion, plot_rotation_angle
from ._figures import PNG_COMPRESS_LEVEL, save_figure, save_figures

__all__ = [
    "COMPONENT_COLORS",
    "plot_signals",
    "plot_signal_overview",
    "envelope",
    "plot_spectrum",
    "plot_frequency_table",
    "plot_conservation",
    "plot_contact",
    "plot_rigid_motion",
    "plot_rotation_angle",
    "plot_spectrum_overview",
    "group_labels",
    "save_figure",
    "save_figures",
    "PNG_COMPRESS_LEVEL",
]


# -- signals ----------------------------------------------------------------------
def plot_signals(signals: Signals, name: str, *, ax=None):
    """The three components of one sensor's signal against time.

    Parameters
    ----------
    signals : Signals
        Recorded signals, ``values`` of shape (n_sensors, 3, n_t) in
        ``signals.units``, ``t`` in s.
    name : str
        The sensor to draw (one of ``signals.names``).
    ax : matplotlib.axes.Axes, optional
        Draw here; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Three lines labelled ``"x"``, ``"y"``, ``"z"`` coloured green, red,
        blue (the paper's Figs. 8, 11, 14, ...); x axis time (s), y axis
        ``signals.quantity`` in ``signals.units``.

    Raises
    ------
    TypeError
        `signals` is not a `Signals`, or `ax` is not an Axes.
    KeyError
        `name` is not a sensor of `signals` (the message lists the names).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.sensors import Signals
    >>> from modalsuper.report.plot import plot_signals
    >>> s = Signals(np.arange(3.0), np.zeros((1, 3, 3)), ("tail",), np.zeros((1, 3)),
    ...             "velocity")
    >>> plot_signals(s, "tail").axes[0].get_ylabel()
    'velocity (m/s)'
    """
    if not isinstance(signals, Signals):
        raise InputTypeError(f"signals must be a modalsuper.sensors.Signals, "
                        f"got {type(signals).__name__}")
    if name not in signals.names:
        raise InputKeyError(f"name: no sensor {name!r}; sensors: {list(signals.names)}")
    fig, ax = _new_axes(ax, (7.0, 3.5))
    _components(ax, signals.t, signals[name])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{signals.quantity} ({signals.units})")
    _title(ax, f"sensor {name}: {signals.quantity}")
    ax.legend(loc="upper right", title="component")
    ax.grid(True, alpha=0.3)
    return fig


def envelope(t, y, n_bins):
    """Min/max envelope of `y` over `n_bins` equal time bins (for drawing long records).

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Ascending times, s.
    y : array_like, shape (..., n_t)
    n_bins : int

    Returns
    -------
    tb : ndarray, shape (n,)
        Bin centres, s (n <= n_bins; every sample is in one bin).
    lo, hi : ndarray, shape (..., n)
        Smallest and largest value in each bin.

    Examples
    --------
    >>> import numpy as np
    >>> tb, lo, hi = envelope(np.arange(6.0), np.array([0.0, 2, -1, 3, 1, 1]), 3)
    >>> tb.tolist(), lo.tolist(), hi.tolist()
    ([0.5, 2.5, 4.5], [0.0, -1.0, 1.0], [2.0, 3.0, 1.0])
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = t.size
    n_bins = max(1, min(int(n_bins), n))
    edges = np.linspace(0, n, n_bins + 1).astype(int)
    edges = np.unique(edges)
    lo = np.minimum.reduceat(y, edges[:-1], axis=-1)
    hi = np.maximum.reduceat(y, edges[:-1], axis=-1)
    tb = 0.5 * (t[edges[:-1]] + t[edges[1:] - 1])
    return tb, lo, hi


def plot_signal_overview(signals: Signals, name: str, *, t_detail, shade=(), n_bins=1500,
                         detail=None, fig=None):
    """One sensor: the first `t_detail` seconds in full, the whole record as an envelope.

    Parameters
    ----------
    signals : Signals
    name : str
        The sensor.
    t_detail : float
        End of the detailed window, s (e.g. the contact and a few periods of
        the lowest excited mode).
    shade : sequence of (float, float), optional
        Intervals to shade in both panels (the contact episodes), s.
    n_bins : int, optional
        Bins of the min/max envelope of the whole record.
    detail : Signals, optional
        The same sensors sampled finer over the detailed window (the closed
        form evaluates any times); default `signals` itself.
    fig : matplotlib.figure.Figure, optional
        A figure an earlier call returned: it is emptied and drawn again
        (same picture as a new figure, without building its axes and ticks
        again; for writing many sensors). Default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: the detail (lines x green, y red, z blue) and the record's
        min/max envelope per component (filled bands, one PolyCollection per
        component).

    Raises
    ------
    TypeError
        `signals` is not a `Signals`, or `fig` is not a figure of this
        function.
    KeyError
        `name` is not a sensor of `signals`.
    ValueError
        `t_detail` is not after the first sample.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.sensors import Signals
    >>> t = np.linspace(0.0, 100.0, 10001)
    >>> s = Signals(t, np.sin(t)[None, None, :].repeat(3, 1), ("tail",), np.zeros((1, 3)),
    ...             "velocity")
    >>> fig = plot_signal_overview(s, "tail", t_detail=10.0, shade=[(0.0, 0.5)])
    >>> [ax.get_xlabel() for ax in fig.axes]
    ['time (s), first 10 s', 'time (s), whole record (min/max envelope)']
    """
    if not isinstance(signals, Signals):
        raise InputTypeError(f"signals must be a modalsuper.sensors.Signals, "
                        f"got {type(signals).__name__}")
    if name not in signals.names:
        raise InputKeyError(f"name: no sensor {name!r}; sensors: {list(signals.names)}")
    t_detail = float(t_detail)
    if not t_detail > signals.t[0]:
        raise InputError(f"t_detail must be after the first sample {signals.t[0]!r} s, "
                         f"got {t_detail!r}")
    kind = "plot_signal_overview"
    fig, (a1, a2) = _figure((7.5, 5.0), 2, kind) if fig is None else _reused(fig, kind, 2)
    y = signals[name]
    d = signals if detail is None else detail
    k = int(np.searchsorted(d.t, t_detail, side="right"))
    _components(a1, d.t[:k], d[name][:, :k])
    tb, lo, hi = envelope(signals.t, y, n_bins)
    _bands(a2, tb, lo, hi)
    for ax in (a1, a2):
        for t0, t1 in shade:
            ax.axvspan(t0, t1, color="0.85", zorder=0)
        ax.set_ylabel(f"{signals.quantity} ({signals.units})")
        ax.grid(True, alpha=0.3)
    a1.set_xlim(signals.t[0], t_detail)
    a2.set_xlim(signals.t[0], signals.t[-1])   # the record, without the autoscale's margins
    a1.set_xlabel(f"time (s), first {t_detail:.3g} s")
    a2.set_xlabel("time (s), whole record (min/max envelope)")
    _title(a1, f"sensor {name}: {signals.quantity}" + (" (contact shaded)" if shade else ""))
    a1.legend(loc="upper right", title="component", fontsize="small")
    return fig


# -- spectra ----------------------------------------------------------------------
def _mode_label(m, name):
    if m is None:
        return "?"
    if isinstance(m, (Integral, np.integer)) or (isinstance(m, Real) and float(m).is_integer()):
        k = int(m)
        if k < 0:
            raise InputError(f"{name} must hold mode numbers >= 1, or 0/None for unmatched, "
                             f"got {m!r}")
        return "?" if k == 0 else f"mode {k}"
    raise InputError(f"{name} must hold integer mode numbers or None, got {m!r}")


def group_labels(peaks_hz, matched_modes, min_gap_hz):
    """One label per cluster of peaks closer than `min_gap_hz`: ``"modes 14-21"``.

    Parameters
    ----------
    peaks_hz : array_like, shape (n,)
        Peak frequencies, Hz, ascending.
    matched_modes : sequence, length n
        Mode number per peak, 0 or None when unmatched.
    min_gap_hz : float
        Peaks closer than this (to their neighbour) share one label, Hz.

    Returns
    -------
    list of (float, list of int, str)
        Per cluster: the frequency of its first peak, the indices of its
        peaks, and the label (``"mode 7"``, ``"modes 14-21"``, ``"modes 3, 5"``,
        with ``"+?"`` when some of its peaks are unmatched, ``"?"`` when all are).

    Examples
    --------
    >>> [lab for _, _, lab in group_labels([1.0, 3.0, 3.05, 3.1, 5.0], [7, 14, 15, None, 0], 0.1)]
    ['mode 7', 'modes 14-15 +?', '?']
    """
    f = np.asarray(peaks_hz, dtype=np.float64)
    modes = [None if (m is None or int(m) <= 0) else int(m) for m in matched_modes]
    out, start = [], 0
    for k in range(1, f.size + 1):
        if k == f.size or f[k] - f[k - 1] >= min_gap_hz:
            idx = list(range(start, k))
            ms = sorted({modes[i] for i in idx if modes[i] is not None})
            unknown = any(modes[i] is None for i in idx)
            if not ms:
                lab = "?"
            elif len(ms) == 1:
                lab = f"mode {ms[0]}"
            elif ms == list(range(ms[0], ms[-1] + 1)):
                lab = f"modes {ms[0]}-{ms[-1]}"
            else:
                lab = "modes " + ", ".join(map(str, ms))
            if unknown and ms:
                lab += " +?"
            out.append((float(f[start]), idx, lab))
            start = k
    return out


def plot_spectrum(freq, amp, *, peaks_hz=(), matched_modes=(), f_max=None, title=None,
                  units="m/s", ax=None, label_gap=None):
    """An amplitude spectrum with its peaks marked and labelled with their modes.

    Parameters
    ----------
    freq : array_like, shape (n_f,)
        Frequencies, Hz (e.g. from `modalsuper.spectra.amplitude_spectrum`).
    amp : array_like, shape (n_f,) or (3, n_f)
        Amplitude, in the signal's units; three rows are the x, y, z
        components, drawn green, red, blue, one row is drawn black.
    peaks_hz : array_like, shape (n_peaks,), optional
        Detected peak frequencies, Hz; each is marked on the curve (at the
        largest component there).
    matched_modes : sequence, length n_peaks, optional
        The elastic mode number (from 1) matched to each peak, as
        `modalsuper.spectra.PeakMatch.modes`; 0 or None for an unmatched peak.
        Each peak is labelled ``"mode k"``, or ``"?"`` when unmatched. Empty
        (default): the peaks are marked without labels.
    f_max : float, optional
        Show 0 to `f_max` Hz only (the paper's zoomed low-frequency view);
        the amplitude axis is scaled to what is shown and peaks above `f_max`
        are neither marked nor labelled. Default: the whole spectrum.
    title : str, optional
        Axes title.
    units : str, optional
        Unit of `amp` for the axis label; default ``"m/s"`` (velocity
        sensors).
    ax : matplotlib.axes.Axes, optional
        Draw here; default a new figure.
    label_gap : float, optional
        Fraction of the shown frequency range: peaks closer than that share
        one label (`group_labels`), so labels do not overlap. Default: one
        label per peak.

    Returns
    -------
    matplotlib.figure.Figure
        The spectrum line(s), one marker line of the shown peaks (gid
        ``"peaks"``), hollow grey markers over the unmatched ones (gid
        ``"unmatched"``), and one text per labelled peak (or cluster), in
        the order of `peaks_hz`.

    Raises
    ------
    ValueError
        Shapes disagree, values are not finite, `matched_modes` is not empty
        and not as long as `peaks_hz`, a mode number is negative or not an
        integer, or `f_max` is not positive.

    Examples
    --------
    >>> from modalsuper.report.plot import plot_spectrum
    >>> fig = plot_spectrum([0.0, 1.0, 2.0, 3.0], [0.0, 2.0, 0.0, 1.0],
    ...                     peaks_hz=[1.0, 3.0], matched_modes=[7, 0])
    >>> [txt.get_text() for txt in fig.axes[0].texts]
    ['mode 7', '?']
    """
    freq = _array(freq, "freq", (1,), "(n_f,) in Hz")
    amp = _array(amp, "amp", (1, 2), "(n_f,) or (3, n_f)")
    if amp.shape[-1] != freq.size or (amp.ndim == 2 and amp.shape[0] != 3):
        raise InputError(f"amp must have shape (n_f,) or (3, n_f) with n_f = {freq.size}, "
                         f"got {amp.shape}")
    if freq.size < 2 or np.any(np.diff(freq) <= 0):
        raise InputError("freq must hold at least 2 strictly increasing frequencies (Hz)")
    peaks = _array(peaks_hz, "peaks_hz", (1,), "(n_peaks,) in Hz")
    modes = list(matched_modes) if matched_modes is not None else []
    if modes and len(modes) != peaks.size:
        raise InputError(f"matched_modes must be empty or have one entry per peak "
                         f"({peaks.size}), got {len(modes)}")
    labels = [_mode_label(m, "matched_modes") for m in modes]
    if f_max is not None:
        if not isinstance(f_max, Real) or not np.isfinite(f_max) or f_max <= 0:
            raise InputError(f"f_max must be a positive frequency in Hz or None, got {f_max!r}")
        f_max = float(f_max)

    fig, ax = _new_axes(ax, (7.0, 3.5))
    amp3 = amp[None] if amp.ndim == 1 else amp
    if amp.ndim == 1:
        ax.plot(freq, amp, color="black", linewidth=1.0, label="amplitude")
    else:
        _components(ax, freq, amp)
    env = amp3.max(axis=0)

    shown = np.ones(peaks.size, dtype=bool) if f_max is None else peaks <= f_max
    if peaks.size:
        pa = np.interp(peaks, freq, env)
        ax.plot(peaks[shown], pa[shown], linestyle="none", marker="v", color="black",
                markersize=5, gid="peaks", label="peaks")
        unm = shown & np.array([lab == "?" for lab in labels] if labels else
                               [False] * peaks.size)
        if unm.any():
            ax.plot(peaks[unm], pa[unm], linestyle="none", marker="v", markersize=6,
                    markerfacecolor="white", markeredgecolor="0.45", gid="unmatched",
                    label="unmatched peaks")
        if labels and label_gap is not None:
            span = (f_max if f_max is not None else freq[-1]) - max(freq[0], 0.0)
            sel = np.flatnonzero(shown)
            for f0, idx, lab in group_labels(peaks[sel], [modes[i] for i in sel],
                                             float(label_gap) * span):
                top = float(pa[sel][idx].max())
                ax.annotate(lab, (f0, top), xytext=(0, 6), textcoords="offset points",
                            ha="center", va="bottom", fontsize=7, rotation=90,
                            color="black" if lab != "?" else "0.4")
        else:
            for f, a, lab, keep in zip(peaks, pa, labels, shown):
                if keep:
                    ax.annotate(lab, (f, a), xytext=(0, 6), textcoords="offset points",
                                ha="center", va="bottom", fontsize=7, rotation=90,
                                color="black" if lab != "?" else "0.4")
    if f_max is not None:
        ax.set_xlim(0.0, f_max)
        vis = freq <= f_max
        top = env[vis].max() if np.any(vis) else env.max()
        ax.set_ylim(0.0, 1.3 * top if top > 0 else 1.0)
    else:
        ax.set_xlim(max(freq[0], 0.0), freq[-1])
        top = env.max()
        ax.set_ylim(0.0, 1.3 * top if top > 0 else 1.0)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"amplitude ({units})")
    if title is not None:
        _title(ax, str(title))
    ax.legend(loc="upper right")
    ax.grid(True, alpha=0.3)
    return fig


# -- frequency table --------------------------------------------------------------
def plot_frequency_table(freq_hz, *, n=100, ax=None):
    """The first `n` elastic frequencies against mode number (the paper's Table 2).

    Parameters
    ----------
    freq_hz : array_like, shape (n_modes,)
        Elastic natural frequencies, Hz, ascending (rigid modes excluded).
    n : int, optional
        How many to show (default 100, as in Table 2); fewer if `freq_hz`
        is shorter.
    ax : matplotlib.axes.Axes, optional
        Draw here; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        One marker line: mode number 1..n on x, frequency (Hz) on y.

    Raises
    ------
    ValueError
        `freq_hz` is empty, not 1-D or not finite, or `n` is not a positive
        integer.

    Examples
    --------
    >>> from modalsuper.report.plot import plot_frequency_table
    >>> fig = plot_frequency_table([1.5, 2.0, 4.0], n=2)
    >>> fig.axes[0].get_lines()[0].get_xdata().tolist()
    [1, 2]
    """
    f = _array(freq_hz, "freq_hz", (1,), "(n_modes,) in Hz")
    if f.size == 0:
        raise InputError("freq_hz must not be empty")
    if isinstance(n, bool) or not isinstance(n, (Integral, np.integer)) or n < 1:
        raise InputError(f"n must be a positive integer, got {n!r}")
    k = min(int(n), f.size)
    fig, ax = _new_axes(ax, (7.0, 3.5))
    modes = np.arange(1, k + 1)
    ax.plot(modes, f[:k], linestyle="-", linewidth=0.5, marker="o", markersize=3,
            color="black")
    ax.set_xlabel("elastic mode number")
    ax.set_ylabel("frequency (Hz)")
    _title(ax, f"first {k} elastic frequencies")
    ax.set_xlim(0, k + 1)
    ax.grid(True, alpha=0.3)
    return fig


# -- conservation -----------------------------------------------------------------
def plot_conservation(t, energy, momentum, angular_momentum=None, *, pulse=None, ax=None):
    """Energy, linear and angular momentum against time, in stacked panels.

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Times, s.
    energy : array_like, shape (n_t,)
        Total energy, J.
    momentum : array_like, shape (3, n_t)
        Linear momentum, kg m/s (x, y, z drawn green, red, blue).
    angular_momentum : array_like, shape (3, n_t), optional
        Angular momentum, kg m²/s; a third panel when given.
    pulse : (float, float), optional
        The pulse interval (t0, t1), s, with t0 <= t1, shaded in every panel
        (gid ``"pulse"``).
    ax : sequence of matplotlib.axes.Axes, optional
        One axes per panel (2, or 3 with `angular_momentum`); default a new
        figure with stacked panels sharing the time axis.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        Shapes disagree with `t`, values are not finite, `pulse` is not an
        ordered pair of times, or `ax` has the wrong length.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.report.plot import plot_conservation
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> fig = plot_conservation(t, np.ones(11), np.zeros((3, 11)), pulse=(0.0, 0.1))
    >>> len(fig.axes)
    2
    """
    t = _time(t)
    n_t = t.size
    e = _array(energy, "energy", (1,), f"(n_t,) = ({n_t},) in J")
    if e.shape != (n_t,):
        raise InputError(f"energy must have shape (n_t,) = ({n_t},), got {e.shape}")
    panels = [("momentum", momentum, "linear momentum (kg m/s)")]
    if angular_momentum is not None:
        panels.append(("angular_momentum", angular_momentum, "angular momentum (kg m²/s)"))
    data = []
    for name, x, label in panels:
        a = _array(x, name, (2,), f"(3, n_t) = (3, {n_t})")
        if a.shape != (3, n_t):
            raise InputError(f"{name} must have shape (3, n_t) = (3, {n_t}), got {a.shape}")
        data.append((a, label))
    if pulse is not None:
        try:
            t0, t1 = (float(v) for v in pulse)
        except (TypeError, ValueError):
            raise InputError(f"pulse must be a pair (t0, t1) in seconds, got {pulse!r}") from None
        if not (np.isfinite(t0) and np.isfinite(t1) and t0 <= t1):
            raise InputError(f"pulse must be finite times with t0 <= t1, got {pulse!r}")
    n_panels = 1 + len(data)

    if ax is None:
        fig, axes = _figure((7.0, 2.2 * n_panels + 0.4), n_panels)
        for a in axes[1:]:
            a.sharex(axes[0])
    else:
        axes = [ax] if not isinstance(ax, (list, tuple, np.ndarray)) else list(np.ravel(ax))
        if len(axes) != n_panels:
            raise InputError(f"ax must hold {n_panels} axes (energy, momentum"
                             f"{', angular momentum' if n_panels == 3 else ''}), got {len(axes)}")
        for i, a in enumerate(axes):
            _check_ax(a, f"ax[{i}]")
        fig = axes[0].figure

    axes[0].plot(t, e, color="black", linewidth=1.0, label="energy")
    axes[0].set_ylabel("energy (J)")
    axes[0].ticklabel_format(axis="y", useOffset=False)
    for a, (x, label) in zip(axes[1:], data):
        _components(a, t, x)
        a.set_ylabel(label)
        a.legend(loc="best", ncols=3, fontsize=8)
    for a in axes:
        if pulse is not None:
            a.axvspan(t0, t1, color="0.85", zorder=0, gid="pulse",
                      label="pulse" if a is axes[0] else None)
        a.grid(True, alpha=0.3)
    if pulse is not None:
        axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    return fig


# -- saving -----------------------------------------------------------------------
def plot_spectrum_overview(freq, amp, *, peaks_hz=(), matched_modes=(), f_max=None,
                           f_zoom=None, title=None, units="m/s", label_gap=0.025, fig=None):
    """Full and zoomed low-frequency spectrum, one label per cluster of peaks.

    Parameters
    ----------
    freq, amp, peaks_hz, matched_modes, units
        As in `plot_spectrum`.
    f_max : float, optional
        End of the full view, Hz (e.g. the Nyquist frequency).
    f_zoom : float, optional
        End of the zoomed view, Hz (the paper's Figs. 10, 13, 16); default a
        quarter of the full view.
    title : str, optional
    label_gap : float, optional
        Peaks closer than this fraction of each panel's range share a label.
    fig : matplotlib.figure.Figure, optional
        A figure an earlier call returned: emptied and drawn again (as
        `plot_signal_overview`). Default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels, each as `plot_spectrum` draws it.

    Raises
    ------
    TypeError
        `fig` is not a figure of this function.
    ValueError
        As `plot_spectrum`.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.linspace(0.0, 10.0, 1001)
    >>> a = np.exp(-((f - 1.0) / 0.02) ** 2) + np.exp(-((f - 1.05) / 0.02) ** 2)
    >>> fig = plot_spectrum_overview(f, a, peaks_hz=[1.0, 1.05], matched_modes=[3, 4])
    >>> [t.get_text() for t in fig.axes[0].texts]
    ['modes 3-4']
    """
    freq = np.asarray(freq, dtype=np.float64)
    f_full = float(freq[-1]) if f_max is None else float(f_max)
    f_zoom = 0.25 * f_full if f_zoom is None else float(f_zoom)
    kind = "plot_spectrum_overview"
    fig, (a1, a2) = _figure((7.5, 6.0), 2, kind) if fig is None else _reused(fig, kind, 2)
    for ax, fm, sub_title in ((a1, f_full, title), (a2, f_zoom, "low frequencies")):
        plot_spectrum(freq, amp, peaks_hz=peaks_hz, matched_modes=matched_modes, f_max=fm,
                      title=sub_title, units=units, ax=ax, label_gap=label_gap)
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, 1.25 * hi)            # room for the rotated labels
    a2.get_legend().remove()                  # one legend, above
    return fig
