"""Spectra of sensor signals and their identification with the modes.

After the pulse every elastic mode is a sinusoid, so the elastic part of a
sensor signal has a *line spectrum* that the modal solution gives exactly
(`line_spectrum`): the amplitude of mode i at a sensor channel c is
``|c . phi_i| a_i``, with the modal amplitude ``a_i = sqrt(q_i^2 + (qd_i /
omega_i)^2)`` (displacement), ``omega_i a_i = sqrt(qd_i^2 + (omega_i q_i)^2)``
(velocity) or ``omega_i^2 a_i`` (acceleration), the same at every time after
the pulse. The FFT of a finite record sees each line through the window; the
pieces here are:

- `amplitude_spectrum`: one-sided amplitude spectrum in the units of x (a
  sinusoid of amplitude A peaks at A, less the window's scalloping loss);
  `window_info` gives the window's coherent gain, scalloping loss,
  resolution and side-lobe level.
- `elastic_signals`: the sensor signals with the rigid-body part (H0)
  removed exactly through the modal coordinates, not by filtering. This is
  what lets a free, tumbling body be analysed (the paper, Part II, Sect. 2,
  could not, and inserted a rigid block instead).
- `find_peaks_spectrum`, `match_peaks`, `precision_recall`: peaks, their
  modes, and how well the detected peaks agree with the predicted lines.
- `check_aliasing`: an `AliasWarning` when modes above the Nyquist frequency
  carry energy, with the folded frequencies where they show.
- `identify`: all of it per sensor.

Resolution
----------
Two lines closer than the window's -6 dB main-lobe width (``k / T``
Hz, T the record length, ``k = WindowInfo.resolution_bins``: 1.21 for the
rectangular window, 2.00 for Hann) merge into one peak (Harris 1978). Zero
padding interpolates the spectrum (smaller scalloping error, finer peak
positions) but does not improve this: separating two modes ``df`` Hz apart
needs a record ``T >= k / df``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np
import scipy.signal as sig

from .modal.basis import mode_positions
from .response.modal import ModalResponse, modal_rows, observe

__all__ = [
    "AliasWarning", "WindowInfo", "window_info", "amplitude_spectrum", "alias_frequency",
    "elastic_signals", "Peaks", "find_peaks_spectrum", "PeakMatch", "match_peaks",
    "LineSpectrum", "line_spectrum", "PrecisionRecall", "precision_recall", "AliasedMode",
    "check_aliasing", "identify", "DEFAULT_PROMINENCE", "DEFAULT_ALIAS_RTOL",
]

#: Default relative prominence of a spectral peak (fraction of the largest
#: amplitude in the searched band), `find_peaks_spectrum` and `identify`.
DEFAULT_PROMINENCE = 0.05

#: A mode above the Nyquist frequency whose line amplitude exceeds this
#: fraction of the channel's largest line raises an `AliasWarning`.
DEFAULT_ALIAS_RTOL = 1e-3

#: Dense-grid size (points) for the window's main-lobe and side-lobe
#: properties in `window_info`.
_WINDOW_GRID = 2**20


class AliasWarning(UserWarning):
    """Modes above the Nyquist frequency carry energy and fold into the spectrum."""


# -- windows --------------------------------------------------------------------------------
def _window(window, n):
    if isinstance(window, (str, tuple)):
        try:
            return sig.get_window(window, n, fftbins=True)
        except ValueError as exc:
            raise ValueError(f"window {window!r} is not a scipy.signal window: {exc}") from None
    w = np.asarray(window, dtype=np.float64)
    if w.shape != (n,) or not np.all(np.isfinite(w)):
        raise ValueError(f"window must be a scipy.signal window name or a finite array of "
                         f"length n={n}, got shape {w.shape}")
    if w.sum() <= 0:
        raise ValueError("window must have a positive sum (coherent gain)")
    return w


def _check_nfft(nfft, n):
    if nfft is None:
        return n
    if isinstance(nfft, bool) or int(nfft) != nfft or nfft < n:
        raise ValueError(f"nfft must be an integer >= the number of samples {n} "
                         f"(zero padding only), got {nfft!r}")
    return int(nfft)


@dataclass(frozen=True)
class WindowInfo:
    """What a window does to a line, for a record of n samples.

    Attributes
    ----------
    n, nfft : int
        Samples and FFT length.
    coherent_gain : float
        ``mean(w)``; `amplitude_spectrum` divides by it.
    enbw_bins : float
        Equivalent noise bandwidth, bins of ``fs / n``.
    scalloping_loss : float
        Worst-case relative amplitude deficit of a line between two FFT bins
        (half a bin ``fs / nfft`` off): ``1 - |W(pi / nfft)| / W(0)``. A line
        of amplitude A shows a peak in ``[A (1 - scalloping_loss), A]`` (plus
        leakage from other lines and from its negative-frequency image).
        Hann without padding: 0.151 (1.42 dB); rectangular: 0.364 (3.92 dB).
    resolution_bins : float
        Full -6 dB width of the main lobe, bins of ``fs / n``: two lines
        closer than ``resolution_bins * fs / n`` Hz are not separated.
    sidelobe_level : float
        Highest side lobe relative to the main lobe (Hann 0.0266, -31.5 dB;
        rectangular 0.217, -13.3 dB): a line weaker than that relative to
        a neighbour can hide in the neighbour's leakage.
    """

    n: int
    nfft: int
    coherent_gain: float
    enbw_bins: float
    scalloping_loss: float
    resolution_bins: float
    sidelobe_level: float

    def resolution_hz(self, fs) -> float:
        """The resolution ``resolution_bins * fs / n``, Hz (fs in Hz)."""
        return self.resolution_bins * float(fs) / self.n


def window_info(window="hann", n=1024, nfft=None) -> WindowInfo:
    """Coherent gain, scalloping loss, resolution and side-lobe level of a window.

    Computed from the window itself: the scalloping loss exactly (a DTFT sum
    at half a bin), the main-lobe width and side-lobe level on a dense grid
    (to ~1e-4 bin).

    Parameters
    ----------
    window : str, tuple or array_like, optional
        A `scipy.signal.get_window` name (periodic, as `amplitude_spectrum`
        uses it) or the window values, shape (n,).
    n : int, optional
        Record length, samples (>= 4).
    nfft : int, optional
        FFT length (>= n); default n.

    Returns
    -------
    WindowInfo

    Examples
    --------
    >>> from modalsuper.spectra import window_info
    >>> w = window_info("hann", 1000)
    >>> round(w.coherent_gain, 3), round(w.scalloping_loss, 3), round(w.resolution_bins, 2)
    (0.5, 0.151, 2.0)
    """
    if isinstance(n, bool) or int(n) != n or n < 4:
        raise ValueError(f"n must be an integer >= 4 (samples), got {n!r}")
    n = int(n)
    nfft = _check_nfft(nfft, n)
    w = _window(window, n)
    s = float(w.sum())
    j = np.arange(n)
    half = abs(complex(np.sum(w * np.exp(-1j * np.pi * j / nfft)))) / s
    # dense |W| in bins of 1/n, up to the first null and the side lobes beyond
    pad = max(64, _WINDOW_GRID // n)
    W = np.abs(np.fft.rfft(w, pad * n)) / s
    b = np.arange(W.size) / pad  # bins of fs / n
    k6 = int(np.flatnonzero(W <= 0.5)[0])
    rising = np.flatnonzero(np.diff(W[k6:]) > 0)  # the first null: W turns up after -6 dB
    null = k6 + rising[0] if rising.size else W.size - 1
    x6 = b[k6 - 1] + (W[k6 - 1] - 0.5) / (W[k6 - 1] - W[k6]) * (b[k6] - b[k6 - 1])
    side = float(W[null:].max()) if null < W.size - 1 else 0.0
    return WindowInfo(n=n, nfft=nfft, coherent_gain=s / n,
                      enbw_bins=float(n * np.sum(w * w) / s**2), scalloping_loss=1.0 - half,
                      resolution_bins=float(2 * x6), sidelobe_level=side)


# -- the amplitude spectrum -----------------------------------------------------------------
def amplitude_spectrum(x, fs, *, window="hann", nfft=None, detrend="constant", axis=-1):
    """One-sided amplitude spectrum, in the units of x.

    ``amplitude = c |rfft(detrend(x) * w, nfft)| / sum(w)`` with ``c = 2``
    except at 0 Hz and at the Nyquist bin (``c = 1``), so a sinusoid ``A
    cos(2 pi f t + theta)`` on a bin gives a peak A at f. Off the bins the peak
    is lower by up to the window's scalloping loss
    (`WindowInfo.scalloping_loss`: Hann 15.1 %, rectangular 36.3 % without
    padding; ``nfft = 2 n`` gives Hann 4.0 %), and every line leaks into its
    neighbours through the side lobes.

    With ``window="boxcar"``, ``detrend=False`` and no padding, Parseval
    holds exactly: ``mean(x**2) = A_0**2 + A_nyq**2 + sum(A_k**2) / 2``
    (the sum over the other bins; ``A_nyq`` only for even n).

    Parameters
    ----------
    x : array_like
        Real samples, time along `axis`, any units.
    fs : float
        Sampling frequency, Hz.
    window : str, tuple or array_like, optional
        A `scipy.signal.get_window` window (periodic) or its values (n,);
        default ``"hann"``.
    nfft : int, optional
        FFT length >= n (zero padding); default n.
    detrend : {"constant", "linear", False}, optional
        Remove the mean or a least-squares line before windowing (False:
        nothing).
    axis : int, optional
        Time axis of x.

    Returns
    -------
    freq : ndarray, shape (nfft // 2 + 1,)
        Frequencies, Hz.
    amplitude : ndarray
        Shape of x with `axis` of length ``nfft // 2 + 1``, in the units of x.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.spectra import amplitude_spectrum
    >>> fs = 1000.0
    >>> t = np.arange(1000) / fs
    >>> f, a = amplitude_spectrum(3.0 * np.sin(2 * np.pi * 50.0 * t), fs)
    >>> float(f[np.argmax(a)]), round(float(a.max()), 12)
    (50.0, 3.0)
    """
    x = np.asarray(x)
    if np.iscomplexobj(x):
        raise TypeError("x must be real (a one-sided spectrum of a complex signal is not "
                        "defined)")
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0:
        raise ValueError("x must have at least one dimension (time along axis)")
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be a positive sampling frequency in Hz, got {fs!r}")
    x = np.moveaxis(x, axis, -1)
    n = x.shape[-1]
    if n < 4:
        raise ValueError(f"x needs at least 4 samples along axis {axis}, got {n}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x must be finite")
    nfft = _check_nfft(nfft, n)
    if detrend == "constant":
        x = x - x.mean(axis=-1, keepdims=True)
    elif detrend == "linear":
        x = sig.detrend(x, axis=-1, type="linear")
    elif detrend is not False and detrend is not None:
        raise ValueError(f'detrend must be "constant", "linear" or False, got {detrend!r}')
    w = _window(window, n)
    amp = np.abs(np.fft.rfft(x * w, n=nfft, axis=-1)) * (2.0 / w.sum())
    amp[..., 0] *= 0.5
    if nfft % 2 == 0:
        amp[..., -1] *= 0.5
    return np.fft.rfftfreq(nfft, 1.0 / fs), np.moveaxis(amp, -1, axis)


def alias_frequency(freq, fs):
    """Where a frequency shows after sampling at `fs`: folded into [0, fs / 2].

    ``f_alias = |f - k fs|`` with k the integer nearest to ``f / fs``.

    Parameters
    ----------
    freq : float or array_like
        Frequencies, Hz (>= 0).
    fs : float
        Sampling frequency, Hz.

    Returns
    -------
    float or ndarray
        Hz, same shape as `freq`.

    Examples
    --------
    >>> from modalsuper.spectra import alias_frequency
    >>> [float(alias_frequency(f, 100.0)) for f in (30.0, 70.0, 130.0, 260.0)]
    [30.0, 30.0, 30.0, 40.0]
    """
    f = np.asarray(freq, dtype=np.float64)
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be a positive sampling frequency in Hz, got {fs!r}")
    out = np.abs(f - np.round(f / fs) * fs)
    return float(out) if out.ndim == 0 else out


# -- rigid-body removal ---------------------------------------------------------------------
def elastic_signals(basis, load, sensor_set, t0, dt, n_t, quantity=None, *, v0=None,
                    u0=None, model=None, modes=None, **observe_options):
    """Sensor signals with the rigid-body (H0) part removed exactly.

    The free body's motion is ``u = phi0 q0(t) + phi q(t)``; the rows
    ``C phi0`` are dropped (`modalsuper.response.modal.observe` with
    ``rigid=False``), so what remains is the elastic part, with no filter and
    no detrending. After the pulse it is a sum of sinusoids, one per mode:
    zero mean and no drift, up to the finite-record term ``|mean| <= sum_i
    A_i / (n_t |sin(omega_i dt / 2)|)`` (about ``2 A / (omega_min T)``).
    The rigid part of a free body is linear in time (translation and
    infinitesimal rotation about the centre of mass).

    Parameters
    ----------
    basis : ModalBasis
    load : Load or None
    sensor_set : SensorSet
        All its sensors must record one quantity.
    t0, dt : float
        First sample and step, s.
    n_t : int
        Number of samples.
    quantity : {"displacement", "velocity", "acceleration"}, optional
        Must be the sensors' quantity (default: theirs).
    v0, u0, model, modes
        As in `modalsuper.response.modal.observe`.
    **observe_options
        Further keywords of `observe` (``anchor_every``, ``chunk``,
        ``projection``, ``q_init``, ``qd_init``, ``max_error``).

    Returns
    -------
    Signals
        Times ``t0 + j dt`` (s), values (n_sensors, 3, n_t) in the sensors'
        unit.

    Raises
    ------
    ValueError
        `quantity` disagrees with the sensors', or the sensors mix quantities.
    """
    kinds = sorted(set(getattr(sensor_set, "quantities", ())))
    if len(kinds) != 1:
        raise ValueError(f"sensor_set must be a SensorSet of one quantity, got {kinds}")
    if quantity is None:
        quantity = kinds[0]
    if quantity != kinds[0]:
        raise ValueError(f"quantity {quantity!r} differs from the sensors' {kinds[0]!r}")
    if "rigid" in observe_options:
        raise TypeError("elastic_signals always removes the rigid part; use observe for "
                        "rigid=True")
    obs = observe(basis, load, sensor_set.C, t0, dt, n_t, quantity, v0=v0, u0=u0,
                  model=model, modes=modes, rigid=False, **observe_options)
    from .sensors import Signals

    return Signals.from_rows(obs.t, obs.y, sensor_set)


# -- peaks ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Peaks:
    """Peaks of an amplitude spectrum.

    Attributes
    ----------
    freq : ndarray, shape (n_peaks,)
        Hz, ascending (interpolated between bins when refined).
    amplitude : ndarray, shape (n_peaks,)
        In the units of the spectrum.
    index : ndarray of int, shape (n_peaks,)
        Bin of each peak.
    prominence : ndarray, shape (n_peaks,)
        `scipy.signal.find_peaks` prominence, units of the spectrum.
    """

    freq: np.ndarray
    amplitude: np.ndarray
    index: np.ndarray
    prominence: np.ndarray

    def __len__(self) -> int:
        return self.freq.size


def find_peaks_spectrum(freq, amp, *, prominence=DEFAULT_PROMINENCE, height=None,
                        f_min=None, f_max=None, distance_hz=None, refine=False,
                        max_peaks=None) -> Peaks:
    """Peaks of a one-sided amplitude spectrum (`scipy.signal.find_peaks`).

    Thresholds are relative to the largest amplitude in the band (the 0 Hz
    bin excluded: it is never a peak). On a zero-padded spectrum the side
    lobes of a strong line are local maxima: keep `prominence` above the
    window's `WindowInfo.sidelobe_level` there.

    Parameters
    ----------
    freq : array_like, shape (n_f,)
        Uniform frequencies, Hz, ascending.
    amp : array_like, shape (n_f,)
        Amplitudes (>= 0), any units.
    prominence : float, optional
        Minimum prominence, fraction of the largest amplitude (0 .. 1).
    height : float, optional
        Minimum height, fraction of the largest amplitude.
    f_min, f_max : float, optional
        Band searched, Hz (default: all of it).
    distance_hz : float, optional
        Minimum distance between peaks, Hz.
    refine : bool, optional
        Interpolate each peak by a parabola through the logarithms of its
        three bins (exact for a Gaussian lobe; for Hann without padding the
        frequency error is below 0.02 bin and the amplitude error between 0
        and +4 %, instead of half a bin and up to -15 %).
    max_peaks : int, optional
        Keep the most prominent ones.

    Returns
    -------
    Peaks

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.spectra import amplitude_spectrum, find_peaks_spectrum
    >>> t = np.arange(2000) / 1000.0
    >>> x = np.sin(2 * np.pi * 40 * t) + 0.5 * np.sin(2 * np.pi * 90 * t)
    >>> p = find_peaks_spectrum(*amplitude_spectrum(x, 1000.0))
    >>> p.freq.tolist(), np.round(p.amplitude, 6).tolist()
    ([40.0, 90.0], [1.0, 0.5])
    """
    freq = np.asarray(freq, dtype=np.float64)
    amp = np.asarray(amp, dtype=np.float64)
    if freq.ndim != 1 or amp.shape != freq.shape or freq.size < 3:
        raise ValueError(f"freq and amp must be 1-D of one length >= 3, got {freq.shape} "
                         f"and {amp.shape}")
    if not (np.all(np.isfinite(amp)) and np.all(amp >= 0)):
        raise ValueError("amp must be finite and >= 0")
    df = freq[1] - freq[0]
    if not df > 0:
        raise ValueError("freq must be ascending")
    for name, v in (("prominence", prominence), ("height", height)):
        if v is not None and not (np.isfinite(v) and 0 <= v <= 1):
            raise ValueError(f"{name} must be a fraction of the largest amplitude in [0, 1], "
                             f"got {v!r}")
    lo = freq[0] if f_min is None else float(f_min)
    hi = freq[-1] if f_max is None else float(f_max)
    band = (freq >= lo) & (freq <= hi) & (freq > 0)
    empty = Peaks(*(np.zeros(0) for _ in range(2)), np.zeros(0, dtype=np.int64), np.zeros(0))
    if not band.any():
        return empty
    ref = float(amp[band].max())
    if ref == 0:
        return empty
    kw = {"prominence": prominence * ref}
    if height is not None:
        kw["height"] = height * ref
    if distance_hz is not None:
        kw["distance"] = max(1.0, float(distance_hz) / df)
    idx, props = sig.find_peaks(amp, **kw)
    keep = band[idx]
    idx, prom = idx[keep], props["prominences"][keep]
    if max_peaks is not None and idx.size > max_peaks:
        top = np.sort(np.argsort(-prom, kind="stable")[:int(max_peaks)])
        idx, prom = idx[top], prom[top]
    f, a = freq[idx].copy(), amp[idx].copy()
    if refine and idx.size:
        tiny = np.finfo(float).tiny
        inner = (idx > 0) & (idx < amp.size - 1)
        k = idx[inner]
        la, lb, lc = (np.log(np.maximum(amp[k + d], tiny)) for d in (-1, 0, 1))
        den = la - 2 * lb + lc
        delta = np.where(den < 0, 0.5 * (la - lc) / np.where(den < 0, den, -1.0), 0.0)
        delta = np.clip(delta, -0.5, 0.5)
        f[inner] = freq[k] + delta * df
        a[inner] = np.exp(lb - 0.25 * (la - lc) * delta)
    return Peaks(freq=f, amplitude=a, index=idx, prominence=prom)


# -- matching -------------------------------------------------------------------------------
def _clusters(freq_hz, numbers, resolution_hz):
    """Groups (of >= 2 mode numbers) whose consecutive gaps are below the resolution."""
    order = np.argsort(freq_hz, kind="stable")
    f, m = np.asarray(freq_hz)[order], np.asarray(numbers)[order]
    groups, cur = [], [0]
    for k in range(1, f.size):
        if f[k] - f[k - 1] < resolution_hz:
            cur.append(k)
        else:
            groups.append(cur)
            cur = [k]
    if f.size:
        groups.append(cur)
    return [(tuple(int(v) for v in m[g]), f[g]) for g in groups if len(g) > 1]


def _cluster_note(modes, f, resolution_hz, duration):
    gap = float(np.min(np.diff(np.sort(f))))
    text = (f"modes {', '.join(map(str, modes))} ({', '.join(f'{v:.4g}' for v in f)} Hz) are "
            f"{gap:.3g} Hz apart, closer than the resolution {resolution_hz:.3g} Hz: they "
            "cannot be separated")
    if duration is not None:
        k = resolution_hz * duration
        text += (f"; the record is too short: T = {duration:.4g} s, needed T >= k / df = "
                 f"{k:.3g} / {gap:.3g} Hz = {k / gap:.4g} s")
    return text


@dataclass(frozen=True, eq=False)
class PeakMatch:
    """Peaks matched to modal frequencies.

    Attributes
    ----------
    peaks_hz : ndarray, shape (n_peaks,)
    modes : ndarray of int, shape (n_peaks,)
        Nearest elastic mode number (from 1) within the resolution; 0 when
        no mode is that close.
    modal_hz : ndarray, shape (n_peaks,)
        Its frequency, Hz (NaN when unmatched).
    candidates : tuple of tuple of int
        Per peak, every mode within the resolution (more than one: the peak
        may be any of them, they cannot be separated).
    clusters : tuple of tuple of int
        Groups of modes closer than the resolution to each other (each group
        touched by a peak).
    notes : tuple of str
    """

    peaks_hz: np.ndarray
    modes: np.ndarray
    modal_hz: np.ndarray
    candidates: tuple
    clusters: tuple
    notes: tuple

    @property
    def matched(self) -> np.ndarray:
        """Bool per peak: a mode lies within the resolution."""
        return self.modes > 0

    @property
    def resolved(self) -> np.ndarray:
        """Bool per peak: matched, and to a single mode."""
        return np.array([len(c) == 1 for c in self.candidates], dtype=bool)


def match_peaks(peaks_hz, modal_freq_hz, mode_numbers, resolution_hz, *,
                duration=None) -> PeakMatch:
    """Match each peak to the nearest modal frequency within the resolution.

    Parameters
    ----------
    peaks_hz : array_like, shape (n_peaks,)
        Detected peak frequencies, Hz.
    modal_freq_hz : array_like, shape (n_modes,)
        Modal frequencies, Hz (where each mode shows: fold modes above the
        Nyquist frequency with `alias_frequency` first).
    mode_numbers : array_like of int, shape (n_modes,)
        Their elastic mode numbers, from 1 (``ModalBasis.mode_numbers``).
    resolution_hz : float
        Frequency resolution of the spectrum, Hz (``WindowInfo.resolution_hz``):
        the matching tolerance, and the separation below which two modes
        cannot be told apart.
    duration : float, optional
        Record length T, s; when given the notes state the record length
        ``T * resolution_hz / df`` an unresolved pair ``df`` apart would need.

    Returns
    -------
    PeakMatch

    Examples
    --------
    >>> from modalsuper.spectra import match_peaks
    >>> m = match_peaks([10.02, 31.0], [10.0, 10.05, 20.0, 30.9], [1, 2, 3, 4], 0.2,
    ...                 duration=10.0)
    >>> m.modes.tolist(), m.candidates, m.clusters
    ([1, 4], ((1, 2), (4,)), ((1, 2),))
    >>> print(m.notes[0])  # doctest: +NORMALIZE_WHITESPACE
    modes 1, 2 (10, 10.05 Hz) are 0.05 Hz apart, closer than the resolution 0.2 Hz:
    they cannot be separated; the record is too short: T = 10 s, needed
    T >= k / df = 2 / 0.05 Hz = 40 s
    """
    p = np.atleast_1d(np.asarray(peaks_hz, dtype=np.float64))
    f = np.atleast_1d(np.asarray(modal_freq_hz, dtype=np.float64))
    m = np.atleast_1d(np.asarray(mode_numbers))
    if p.ndim != 1 or f.ndim != 1 or m.shape != f.shape:
        raise ValueError(f"peaks_hz and modal_freq_hz must be 1-D and mode_numbers match "
                         f"modal_freq_hz, got {p.shape}, {f.shape}, {m.shape}")
    if m.size and not np.issubdtype(m.dtype, np.integer):
        raise TypeError(f"mode_numbers must be integers (from 1), got dtype {m.dtype}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
        raise ValueError("peaks_hz and modal_freq_hz must be finite")
    resolution_hz = float(resolution_hz)
    if not (np.isfinite(resolution_hz) and resolution_hz > 0):
        raise ValueError(f"resolution_hz must be > 0 Hz, got {resolution_hz!r}")
    modes = np.zeros(p.size, dtype=np.int64)
    modal = np.full(p.size, np.nan)
    cands = []
    for k, pk in enumerate(p):
        d = np.abs(f - pk)
        near = np.flatnonzero(d <= resolution_hz)
        near = near[np.argsort(d[near], kind="stable")]
        cands.append(tuple(int(v) for v in m[near]))
        if near.size:
            modes[k], modal[k] = m[near[0]], f[near[0]]
    touched = {v for c in cands for v in c}
    clusters, notes = [], []
    for group, fg in _clusters(f, m, resolution_hz):
        if touched.intersection(group):
            clusters.append(group)
            notes.append(_cluster_note(group, fg, resolution_hz, duration))
    return PeakMatch(peaks_hz=p, modes=modes, modal_hz=modal, candidates=tuple(cands),
                     clusters=tuple(clusters), notes=tuple(notes))


class PrecisionRecall(NamedTuple):
    """Agreement of detected peaks with predicted lines.

    ``precision``: fraction of detected peaks within the resolution of a
    predicted line; ``recall``: fraction of predicted groups (lines closer
    than the resolution count as one) with a detected peak within the
    resolution. NaN when there is nothing to divide by. ``explained`` (per
    detected peak) and ``found`` (per predicted line) are the bool details.
    """

    precision: float
    recall: float
    explained: np.ndarray
    found: np.ndarray


def precision_recall(detected_hz, predicted_hz, resolution_hz) -> PrecisionRecall:
    """Precision and recall of detected peaks against predicted lines.

    Parameters
    ----------
    detected_hz : array_like, shape (n_det,)
        Detected peak frequencies, Hz.
    predicted_hz : array_like, shape (n_pred,)
        Frequencies where lines are predicted (e.g. `LineSpectrum.predicted`),
        Hz.
    resolution_hz : float
        Matching tolerance and separation below which predicted lines count
        as one group, Hz.

    Returns
    -------
    PrecisionRecall

    Examples
    --------
    >>> from modalsuper.spectra import precision_recall
    >>> pr = precision_recall([10.0, 20.1, 55.0], [10.0, 10.1, 20.0, 40.0], 0.5)
    >>> round(pr.precision, 3), round(pr.recall, 3)  # 10 and 10.1 are one group
    (0.667, 0.667)
    """
    d = np.atleast_1d(np.asarray(detected_hz, dtype=np.float64))
    q = np.atleast_1d(np.asarray(predicted_hz, dtype=np.float64))
    resolution_hz = float(resolution_hz)
    if not (np.isfinite(resolution_hz) and resolution_hz > 0):
        raise ValueError(f"resolution_hz must be > 0 Hz, got {resolution_hz!r}")
    if d.ndim != 1 or q.ndim != 1:
        raise ValueError("detected_hz and predicted_hz must be 1-D")
    close = np.abs(d[:, None] - q[None, :]) <= resolution_hz
    explained = close.any(axis=1)
    found = close.any(axis=0)
    # groups of predicted lines closer than the resolution count once
    order = np.argsort(q, kind="stable")
    group = np.zeros(q.size, dtype=np.int64)
    if q.size:
        group[order] = np.concatenate([[0], np.cumsum(np.diff(q[order]) >= resolution_hz)])
    n_groups = int(group.max()) + 1 if q.size else 0
    hit = np.zeros(n_groups, dtype=bool)
    np.logical_or.at(hit, group, found)
    found = hit[group] if q.size else found
    precision = float(explained.mean()) if d.size else float("nan")
    recall = float(hit.mean()) if n_groups else float("nan")
    return PrecisionRecall(precision, recall, explained, found)


# -- the line spectrum the modal solution predicts ------------------------------------------
_UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s^2"}


@dataclass(frozen=True, eq=False)
class LineSpectrum:
    """Amplitude of each mode's sinusoid at each observation channel after the pulse.

    Parameters
    ----------
    freq : array_like, shape (n_modes,)
        Modal frequencies, Hz.
    amplitude : array_like, shape (n_obs, n_modes)
        Line amplitudes (>= 0), in `units`.
    mode_numbers : array_like of int, shape (n_modes,)
        Elastic mode numbers, from 1.
    quantity : {"displacement", "velocity", "acceleration"}
    sensors : tuple of str, optional
        Sensor names when the rows are three components per sensor
        (``SensorSet.C`` layout: row ``3 i + c``).
    """

    freq: np.ndarray
    amplitude: np.ndarray
    mode_numbers: np.ndarray
    quantity: str
    sensors: Optional[tuple] = None

    def __post_init__(self):
        f = np.array(self.freq, dtype=np.float64)
        a = np.array(self.amplitude, dtype=np.float64)
        m = np.array(self.mode_numbers)
        if a.ndim == 1:
            a = a[None]
        if f.ndim != 1 or a.ndim != 2 or a.shape[1] != f.size or m.shape != f.shape:
            raise ValueError(f"LineSpectrum: freq (n_modes,), amplitude (n_obs, n_modes) and "
                             f"mode_numbers (n_modes,) disagree: {f.shape}, {a.shape}, {m.shape}")
        if not (np.all(np.isfinite(a)) and np.all(a >= 0) and np.all(np.isfinite(f))):
            raise ValueError("LineSpectrum: amplitude must be finite and >= 0, freq finite")
        if self.quantity not in _UNITS:
            raise ValueError(f"quantity must be one of {list(_UNITS)}, got {self.quantity!r}")
        if self.sensors is not None:
            s = tuple(self.sensors)
            if 3 * len(s) != a.shape[0]:
                raise ValueError(f"{len(s)} sensors need 3 rows each, amplitude has "
                                 f"{a.shape[0]}")
            object.__setattr__(self, "sensors", s)
        for key, val in (("freq", f), ("amplitude", a), ("mode_numbers", m)):
            val.setflags(write=False)
            object.__setattr__(self, key, val)

    @property
    def units(self) -> str:
        """SI unit of the amplitudes."""
        return _UNITS[self.quantity]

    def per_sensor(self) -> np.ndarray:
        """Amplitude of each mode's 3-vector line at each sensor, (n_sensors, n_modes).

        The Euclidean norm over the three components: the peak that the
        combined spectrum ``sqrt(sum_c A_c(f)^2)`` of a sensor shows.
        """
        a = self.amplitude
        if a.shape[0] % 3:
            raise ValueError(f"per_sensor needs 3 rows per sensor, amplitude has {a.shape[0]}")
        return np.sqrt((a.reshape(-1, 3, a.shape[1]) ** 2).sum(axis=1))

    def predicted(self, rel_threshold=DEFAULT_PROMINENCE, *, per_sensor=False) -> np.ndarray:
        """Which modes each row (or sensor) should show.

        Parameters
        ----------
        rel_threshold : float, optional
            A mode is predicted where its line is at least this fraction of
            the row's largest line.
        per_sensor : bool, optional
            Use `per_sensor` amplitudes.

        Returns
        -------
        ndarray of bool, shape (n_obs or n_sensors, n_modes)
        """
        a = self.per_sensor() if per_sensor else self.amplitude
        top = a.max(axis=1, keepdims=True)
        return (a >= rel_threshold * top) & (top > 0)


def line_spectrum(basis, response_or_coords, sensor_rows, t_after=None, *,
                  quantity="velocity") -> LineSpectrum:
    """The exact line spectrum the modal solution predicts after the pulse.

    Once the force has stopped, mode i moves as ``q_i(t) = a_i cos(omega_i t
    - theta_i)`` with ``a_i = sqrt(q_i^2 + (qd_i / omega_i)^2)`` at any time
    after the pulse, so channel c shows a line at ``freq_i`` of amplitude
    ``|c . phi_i| a_i`` (displacement), ``|c . phi_i| sqrt(qd_i^2 + (omega_i
    q_i)^2)`` (velocity) or ``|c . phi_i| omega_i sqrt(qd_i^2 + (omega_i
    q_i)^2)`` (acceleration).

    Parameters
    ----------
    basis : ModalBasis
    response_or_coords : ModalResponse or (q, qd)
        A `modalsuper.response.modal.ModalResponse` with ``q`` and ``qd`` (its
        first sample at or after `t_after` is used; its modes are the
        response's), or modal coordinates ``(q, qd)`` at one time after the
        pulse for all modes of the basis: shape (n_modes,) or (n_rigid +
        n_modes,) (rigid rows first, ignored).
    sensor_rows : SensorSet or array_like or sparse, shape (n_obs, n_dofs)
        Observation rows (a SensorSet gives 3 rows per sensor and names them).
    t_after : float, optional
        A time after the pulse, s (default: the end of the response's load,
        or its first sample). Ignored for ``(q, qd)``.
    quantity : {"displacement", "velocity", "acceleration"}, optional

    Returns
    -------
    LineSpectrum
        Amplitudes (n_obs, n_modes) in m, m/s or m/s^2.

    Raises
    ------
    ValueError
        `t_after` is before the end of the load, or no sample is at or after it.
    """
    if quantity not in _UNITS:
        raise ValueError(f"quantity must be one of {list(_UNITS)}, got {quantity!r}")
    n_rigid = basis.phi0.shape[1]
    if isinstance(response_or_coords, ModalResponse):
        r = response_or_coords
        if r.q is None or r.qd is None:
            raise ValueError("the response needs q and qd (derivatives including 0 and 1)")
        end = float(r.breakpoints.t[-1]) if r.breakpoints is not None else float(r.t.min())
        t_after = end if t_after is None else float(t_after)
        if t_after < end:
            raise ValueError(f"t_after={t_after!r} s is before the end of the load at {end!r} s;"
                             " the modes are pure sinusoids only after it")
        later = np.flatnonzero(r.t >= t_after)
        if not later.size:
            raise ValueError(f"the response has no sample at or after t_after={t_after!r} s")
        j = later[np.argmin(r.t[later])]
        q, qd = r.q[n_rigid:, j], r.qd[n_rigid:, j]
        numbers = r.mode_numbers
        sel = mode_positions(basis, numbers)
    else:
        try:
            q, qd = (np.asarray(v, dtype=np.float64) for v in response_or_coords)
        except (TypeError, ValueError):
            raise TypeError("response_or_coords must be a ModalResponse or a pair (q, qd)") \
                from None
        n = basis.omega.size
        if q.shape != qd.shape or q.shape not in ((n,), (n + n_rigid,)):
            raise ValueError(f"q and qd must have shape ({n},) or ({n + n_rigid},), got "
                             f"{q.shape} and {qd.shape}")
        q, qd = q[-n:], qd[-n:]
        sel = mode_positions(basis, None)
        numbers = np.asarray(basis.mode_numbers)[sel]
    omega = np.asarray(basis.omega, dtype=np.float64)[sel]
    rows = modal_rows(basis, sel, sensor_rows)[:, n_rigid:]
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.sqrt(q**2 + np.where(omega > 0, qd / omega, 0.0) ** 2)
    a = a * omega ** {"displacement": 0, "velocity": 1, "acceleration": 2}[quantity]
    names = getattr(sensor_rows, "names", None)
    return LineSpectrum(freq=omega / (2 * np.pi), amplitude=np.abs(rows) * a,
                        mode_numbers=numbers, quantity=quantity,
                        sensors=tuple(names) if names is not None else None)


# -- aliasing -------------------------------------------------------------------------------
class AliasedMode(NamedTuple):
    """A mode above the Nyquist frequency that carries energy."""

    mode: int
    freq_hz: float
    alias_hz: float
    rel_amplitude: float


def check_aliasing(line, fs, *, rel_threshold=DEFAULT_ALIAS_RTOL, warn=True) -> list:
    """Modes above the Nyquist frequency that carry energy, and where they show.

    Parameters
    ----------
    line : LineSpectrum
    fs : float
        Sampling frequency, Hz.
    rel_threshold : float, optional
        A mode counts when its line, at some channel, is at least this
        fraction of that channel's largest line.
    warn : bool, optional
        Issue an `AliasWarning` naming the modes and folded frequencies.

    Returns
    -------
    list of AliasedMode
        Sorted by mode number.

    Examples
    --------
    >>> import warnings
    >>> from modalsuper.spectra import LineSpectrum, check_aliasing
    >>> line = LineSpectrum([30.0, 130.0], [[1.0, 0.2]], [1, 2], "velocity")
    >>> check_aliasing(line, 200.0, warn=False)
    [AliasedMode(mode=2, freq_hz=130.0, alias_hz=70.0, rel_amplitude=0.2)]
    """
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be a positive sampling frequency in Hz, got {fs!r}")
    a = line.amplitude
    top = a.max(axis=1, keepdims=True)
    rel = np.where(top > 0, a / np.where(top > 0, top, 1.0), 0.0).max(axis=0)
    out = [AliasedMode(int(m), float(f), float(alias_frequency(f, fs)), float(r))
           for m, f, r in zip(line.mode_numbers, line.freq, rel)
           if f > 0.5 * fs and r >= rel_threshold]
    if out and warn:
        listed = ", ".join(f"mode {x.mode} ({x.freq_hz:.4g} Hz -> {x.alias_hz:.4g} Hz, "
                           f"{x.rel_amplitude:.2g})" for x in out[:8])
        more = f" and {len(out) - 8} more" if len(out) > 8 else ""
        warnings.warn(f"{len(out)} modes above the Nyquist frequency {0.5 * fs:.4g} Hz carry "
                      f"energy and fold into the spectrum: {listed}{more}; sample faster or "
                      "low-pass filter before sampling", AliasWarning, stacklevel=2)
    return out


# -- identification -------------------------------------------------------------------------
def _fs_of(t):
    d = np.diff(t)
    if t.size < 4 or not (np.all(d > 0) and np.ptp(d) <= 1e-9 * d.mean()):
        raise ValueError("signals must be uniformly sampled (>= 4 samples, ascending)")
    return 1.0 / float(d.mean())


def identify(signals, basis, line, *, window="hann", nfft=None, detrend="constant",
             prominence=DEFAULT_PROMINENCE, rel_threshold=None, f_min=None, f_max=None,
             refine=True, alias_threshold=DEFAULT_ALIAS_RTOL) -> dict:
    """Detect each sensor's spectral peaks, match them to modes, compare with the lines.

    Per sensor the spectrum is ``sqrt(sum_c A_c(f)^2)`` over its three
    components (`amplitude_spectrum` of each); its peaks
    (`find_peaks_spectrum`) are matched (`match_peaks`) to the modes of
    `line` at the frequencies where they show (modes above the Nyquist
    frequency at their folded frequency, with an `AliasWarning`); predicted
    modes are those whose per-sensor line is at least ``max(rel_threshold,
    sidelobe_level)`` of the sensor's largest line, ``rel_threshold``
    defaulting to ``prominence / (1 - scalloping_loss)`` (the weakest line
    certain to reach the peak prominence), within the band. With zero padding
    the prominence is raised to just above the window's side-lobe level.

    Parameters
    ----------
    signals : Signals
        Uniformly sampled (e.g. `elastic_signals`).
    basis : ModalBasis
        The modes (used for their count and numbering; `line` carries the
        frequencies).
    line : LineSpectrum
        Per-sensor rows (three per sensor, the sensors of `signals`).
    window, nfft, detrend
        As in `amplitude_spectrum`.
    prominence : float, optional
        Relative peak prominence (`find_peaks_spectrum`).
    rel_threshold : float, optional
        Relative line amplitude above which a mode is predicted.
    f_min, f_max : float, optional
        Band, Hz (default 0 to the Nyquist frequency).
    refine : bool, optional
        Interpolate peak frequencies (`find_peaks_spectrum`).
    alias_threshold : float, optional
        `check_aliasing` threshold.

    Returns
    -------
    dict
        Sensor name -> dict with ``peaks_hz`` (ndarray), ``peak_amplitude``
        (ndarray, units of the signals), ``matched_modes`` (list: mode number
        or None per peak), ``candidates`` (tuple of mode numbers within the
        resolution per peak), ``predicted_modes`` (list of int),
        ``predicted_hz`` (where they show), ``missed_modes``, ``precision``,
        ``recall`` (floats, NaN when undefined), ``resolution_hz`` and
        ``notes`` (list of str: unresolvable clusters with the record length
        they need, aliased matches, unexplained peaks).
    """
    if line.sensors is not None and tuple(line.sensors) != tuple(signals.names):
        raise ValueError(f"line is for sensors {list(line.sensors)}, signals for "
                         f"{list(signals.names)}")
    if line.amplitude.shape[0] != 3 * signals.n_sensors:
        raise ValueError(f"line has {line.amplitude.shape[0]} rows, signals need "
                         f"3 x {signals.n_sensors}")
    if line.quantity != signals.quantity:
        raise ValueError(f"line is for {line.quantity}, signals record {signals.quantity}")
    if not np.all(np.isin(line.mode_numbers, basis.mode_numbers)):
        raise ValueError("line has modes that are not in the basis")
    fs = _fs_of(signals.t)
    n = signals.n_t
    T = n / fs
    wi = window_info(window, n, nfft)
    res = wi.resolution_hz(fs)
    aliased = {x.mode: x for x in check_aliasing(line, fs, rel_threshold=alias_threshold)}
    f_show = np.where(line.freq > 0.5 * fs, alias_frequency(line.freq, fs), line.freq)
    lo = 0.0 if f_min is None else float(f_min)
    hi = 0.5 * fs if f_max is None else float(f_max)
    thr = prominence / (1.0 - wi.scalloping_loss) if rel_threshold is None else rel_threshold
    thr = max(float(thr), wi.sidelobe_level)
    if wi.nfft > n:  # zero padding draws the side lobes as local maxima
        prominence = max(prominence, 1.05 * wi.sidelobe_level)
    amp_line = line.per_sensor()
    freq, A = amplitude_spectrum(signals.values, fs, window=window, nfft=nfft,
                                 detrend=detrend, axis=-1)
    A = np.sqrt((A**2).sum(axis=1))  # (n_sensors, n_f)
    numbers = np.asarray(line.mode_numbers)
    out = {}
    for i, name in enumerate(signals.names):
        pk = find_peaks_spectrum(freq, A[i], prominence=prominence, f_min=f_min, f_max=hi,
                                 refine=refine)
        match = match_peaks(pk.freq, f_show, numbers, res, duration=T)
        top = amp_line[i].max()
        pred = (amp_line[i] >= thr * top) & (top > 0) & (f_show >= lo) & (f_show <= hi) \
            & (f_show > 0)
        pr = precision_recall(pk.freq, f_show[pred], res)
        notes = list(match.notes)
        for group, fg in _clusters(f_show[pred], numbers[pred], res):
            note = _cluster_note(group, fg, res, T)
            if note not in notes:
                notes.append(note)
        for k, mk in enumerate(match.modes):
            if mk in aliased:
                x = aliased[int(mk)]
                notes.append(f"peak at {pk.freq[k]:.4g} Hz is mode {x.mode} "
                             f"({x.freq_hz:.4g} Hz) aliased")
        unexplained = pk.freq[~pr.explained]
        if unexplained.size:
            notes.append("peaks not explained by a predicted line: "
                         + ", ".join(f"{v:.4g}" for v in unexplained) + " Hz")
        out[name] = dict(
            peaks_hz=pk.freq, peak_amplitude=pk.amplitude,
            matched_modes=[int(v) if v > 0 else None for v in match.modes],
            candidates=match.candidates,
            predicted_modes=[int(v) for v in numbers[pred]],
            predicted_hz=f_show[pred],
            missed_modes=[int(v) for v in numbers[pred][~pr.found]],
            precision=pr.precision, recall=pr.recall, resolution_hz=res, notes=notes)
    return out
