"""Peaks of an amplitude spectrum, their modes, and how well they agree with the lines.

- `find_peaks_spectrum`: the peaks of a one-sided amplitude spectrum
  (`Peaks`), optionally refined between bins.
- `match_peaks`: each peak matched to the nearest modal frequency within the
  resolution, with the modes it cannot be told from (`PeakMatch`).
- `precision_recall`: the fraction of detected peaks on a predicted line and
  of predicted lines with a peak (`PrecisionRecall`).
- `mode_clusters`, `cluster_note`: modes closer than the resolution, and the
  record length that would separate them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["DEFAULT_PROMINENCE", "Peaks", "find_peaks_spectrum", "PeakMatch", "match_peaks",
           "PrecisionRecall", "precision_recall", "mode_clusters", "cluster_note"]

from ..tolerances import DEFAULT_PROMINENCE  # noqa: E402 (defined in tolerances.py)
from ..errors import InputError, InputTypeError
from ._peak_finding import find_peaks as _find_peaks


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
        Prominence as `scipy.signal.find_peaks` defines it, units of the spectrum.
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
    """Peaks of a one-sided amplitude spectrum (by `scipy.signal.find_peaks`'s rules).

    The peaks are found by `modalsuper.spectra._peak_finding.find_peaks`,
    which gives what ``scipy.signal.find_peaks`` gives without importing
    scipy.signal (0.6 s).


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
        raise InputError(f"freq and amp must be 1-D of one length >= 3, got {freq.shape} "
                         f"and {amp.shape}")
    if not (np.all(np.isfinite(amp)) and np.all(amp >= 0)):
        raise InputError(f"amp must be finite and >= 0, got min {float(np.min(amp))!r}")
    df = freq[1] - freq[0]
    if not df > 0:
        raise InputError(f"freq must be ascending, got freq[0] = {float(freq[0])!r}, "
                         f"freq[1] = {float(freq[1])!r}")
    for name, v in (("prominence", prominence), ("height", height)):
        if v is not None and not (np.isfinite(v) and 0 <= v <= 1):
            raise InputError(f"{name} must be a fraction of the largest amplitude in [0, 1], "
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
    idx, prom = _find_peaks(amp, **kw)       # scipy.signal.find_peaks's rules
    keep = band[idx]
    idx, prom = idx[keep], prom[keep]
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
def mode_clusters(freq_hz, numbers, resolution_hz):
    """Groups of modes whose consecutive frequency gaps are below the resolution.

    The modes are sorted by frequency and split wherever two neighbours are at
    least `resolution_hz` apart; groups of one mode are dropped.

    Parameters
    ----------
    freq_hz : array_like, shape (n_modes,)
        Frequencies, Hz, in any order.
    numbers : array_like of int, shape (n_modes,)
        Their mode numbers.
    resolution_hz : float
        Separation below which two lines cannot be told apart, Hz.

    Returns
    -------
    list of (tuple of int, ndarray)
        Per group of two or more modes: their numbers and their frequencies,
        Hz, both in ascending frequency.

    Examples
    --------
    >>> from modalsuper.spectra.peaks import mode_clusters
    >>> [(m, f.tolist()) for m, f in mode_clusters([30.0, 10.0, 10.1, 20.0], [4, 1, 2, 3], 0.5)]
    [((1, 2), [10.0, 10.1])]
    """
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


def cluster_note(modes, f, resolution_hz, duration):
    """A sentence saying that a cluster of modes cannot be separated, and why.

    Parameters
    ----------
    modes : tuple of int
        The cluster's mode numbers (`mode_clusters`).
    f : array_like
        Their frequencies, Hz.
    resolution_hz : float
        The spectrum's resolution, Hz.
    duration : float or None
        Record length T, s; when given the sentence adds the record length
        ``T * resolution_hz / df`` the closest pair (``df`` apart) would need.

    Returns
    -------
    str
    """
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
        raise InputError(f"peaks_hz and modal_freq_hz must be 1-D and mode_numbers match "
                         f"modal_freq_hz, got {p.shape}, {f.shape}, {m.shape}")
    if m.size and not np.issubdtype(m.dtype, np.integer):
        raise InputTypeError(f"mode_numbers must be integers (from 1), got dtype {m.dtype}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
        raise InputError(f"peaks_hz and modal_freq_hz must be finite, got "
                         f"{int(np.sum(~np.isfinite(p)))} and {int(np.sum(~np.isfinite(f)))} "
                         "NaN or infinite values")
    resolution_hz = float(resolution_hz)
    if not (np.isfinite(resolution_hz) and resolution_hz > 0):
        raise InputError(f"resolution_hz must be > 0 Hz, got {resolution_hz!r}")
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
    for group, fg in mode_clusters(f, m, resolution_hz):
        if touched.intersection(group):
            clusters.append(group)
            notes.append(cluster_note(group, fg, resolution_hz, duration))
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
        raise InputError(f"resolution_hz must be > 0 Hz, got {resolution_hz!r}")
    if d.ndim != 1 or q.ndim != 1:
        raise InputError(f"detected_hz and predicted_hz must be 1-D, got shapes {d.shape} and "
                         f"{q.shape}")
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

