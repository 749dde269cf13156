"""Identification: each sensor's spectral peaks matched to the modes and compared with the lines.

`identify(signals, basis, line)` takes uniformly sampled sensor signals (e.g.
`modalsuper.spectra.signal.elastic_signals`) and the line spectrum the modal
solution predicts for them (`modalsuper.spectra.lines.line_spectrum`), and
reports per sensor the detected peaks, the mode each one is, the modes that
were predicted but not found, precision and recall, and notes on what the
record cannot resolve.

Every peak also gets a `PeakLabel`: ``mode`` (mode k), ``rotation`` (the
rotation line ``n f_body + s f_prec``), ``sideband`` (``f_k + n f_body + s
f_prec``) or ``unexplained``; `SensorIdentification.shares` gives the share
of each kind in the number of peaks and in their spectral energy (the sum of
the squared peak amplitudes), `Identification.shares` the same over all
sensors. With a `LineSpectrum` (a body that does not turn) a peak is a mode
when a mode lies within the resolution (the ``matched_modes``), else
unexplained. With a `modalsuper.spectra.rotating.RotatingLineSpectrum` (the
inertial-frame signals of a tumbling body) a peak takes the label of the
strongest predicted line within the resolution among the lines of at least
``tolerances.LABEL_LINE_FRACTION * prominence`` of the sensor's largest line;
the notes say which peaks only the rotation explains.
"""

from __future__ import annotations

from collections.abc import Mapping
import warnings
from dataclasses import asdict, dataclass, field, fields
from typing import Optional

import numpy as np

from .. import tolerances as tol
from .lines import DEFAULT_ALIAS_RTOL, AliasWarning, alias_frequency, check_aliasing
from .peaks import (DEFAULT_PROMINENCE, cluster_note, find_peaks_spectrum, match_peaks,
                    mode_clusters, precision_recall)
from .rotating import RotatingLineSpectrum
from .signal import amplitude_spectrum, window_info
from ..errors import InputError, InputKeyError

__all__ = ["identify", "SensorIdentification", "Identification", "PeakLabel", "PEAK_KINDS"]

#: What a peak can be, in the order `shares` lists them.
PEAK_KINDS = ("mode", "rotation", "sideband", "unexplained")


@dataclass(frozen=True)
class PeakLabel:
    """What one detected peak is.

    Attributes
    ----------
    kind : {"mode", "rotation", "sideband", "unexplained"}
    mode : int or None
        Elastic mode number k (mode and sideband), else None.
    orders : tuple of int or None
        ``(n, s)``: the line is at ``|f_k + n f_body + s f_prec|`` (f_0 = 0 for a
        rotation line; ``(0, 0)`` for a mode); None when unexplained.
    line_hz : float
        Where the labelling line shows, Hz (folded above Nyquist; NaN when unexplained).
    text : str
        ``"f_3"``, ``"f_prec"``, ``"f_3 - f_prec"``, ``"unexplained"``.
    """

    kind: str
    mode: Optional[int]
    orders: Optional[tuple]
    line_hz: float
    text: str


_UNEXPLAINED = PeakLabel("unexplained", None, None, float("nan"), "unexplained")


def _shares(labels, amplitude):
    """Share of each kind in the number of peaks and in their energy (sum of amplitude^2)."""
    n = len(labels)
    a2 = np.asarray(amplitude, dtype=np.float64) ** 2
    total = float(a2.sum())
    count = {k: (sum(lb.kind == k for lb in labels) / n if n else float("nan"))
             for k in PEAK_KINDS}
    energy = {k: (float(sum(a2[j] for j, lb in enumerate(labels) if lb.kind == k)) / total
                  if total > 0 else float("nan")) for k in PEAK_KINDS}
    return {"n_peaks": n, "count": count, "energy": energy}


@dataclass(frozen=True, eq=False)
class SensorIdentification:
    """What one sensor's spectrum shows: peaks, the modes they are, what is missing.

    Fields are also readable by key (``r["recall"]``), as a mapping.

    Attributes
    ----------
    peaks_hz : ndarray
        Detected peak frequencies, Hz.
    peak_amplitude : ndarray
        Their amplitudes, in the units of the signals.
    matched_modes : list of int or None
        The mode each peak is (None: no mode within the resolution).
    candidates : tuple of tuple of int
        Mode numbers within the resolution of each peak.
    predicted_modes : list of int
        Modes the line spectrum predicts above the threshold.
    predicted_hz : ndarray
        Where they show (folded when above Nyquist), Hz.
    missed_modes : list of int
        Predicted but not found.
    precision, recall : float
        Share of peaks explained by a predicted line, share of predicted
        lines found (NaN when undefined).
    resolution_hz : float
        The window's -6 dB main-lobe width, Hz.
    notes : list of str
        Unresolvable clusters (with the record length they need), aliased
        matches, unexplained peaks (and, for a tumbling body, the peaks only
        the rotation explains).
    labels : list of PeakLabel
        What each peak is (mode, rotation, sideband or unexplained).
    shares : dict
        ``n_peaks``, ``count`` and ``energy``: per kind of `PEAK_KINDS` the
        fraction of the peaks and of their energy (sum of squared peak
        amplitudes); NaN without peaks.
    predicted_lines : list of PeakLabel
        For a `RotatingLineSpectrum`: every predicted line (any kind) above the
        threshold, in ascending frequency; empty otherwise.
    missed_lines : list of PeakLabel
        Those of `predicted_lines` with no peak within the resolution.
    """

    peaks_hz: np.ndarray
    peak_amplitude: np.ndarray
    matched_modes: list
    candidates: tuple
    predicted_modes: list
    predicted_hz: np.ndarray
    missed_modes: list
    precision: float
    recall: float
    resolution_hz: float
    notes: list
    labels: list = field(default_factory=list)
    shares: dict = field(default_factory=dict)
    predicted_lines: list = field(default_factory=list)
    missed_lines: list = field(default_factory=list)

    def __getitem__(self, key):
        if key not in self.keys():
            raise InputKeyError(f"no field {key!r}; fields: {self.keys()}")
        return getattr(self, key)

    def keys(self) -> list:
        """The field names."""
        return [f.name for f in fields(self)]

    def to_dict(self) -> dict:
        """The fields as a plain dict (arrays kept as arrays)."""
        return asdict(self)


class Identification(Mapping):
    """Sensor name -> `SensorIdentification`, in the order of the signals.

    A read-only mapping; `to_dict` gives plain nested dicts.
    """

    def __init__(self, per_sensor):
        self._d = dict(per_sensor)

    def __getitem__(self, name) -> SensorIdentification:
        try:
            return self._d[name]
        except KeyError:
            raise InputKeyError(f"no sensor {name!r}; sensors: {list(self._d)}") from None

    def __iter__(self):
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def to_dict(self) -> dict:
        """``{name: SensorIdentification.to_dict()}``."""
        return {k: v.to_dict() for k, v in self._d.items()}

    def shares(self) -> dict:
        """The share of each peak kind over all sensors' peaks (as `SensorIdentification.shares`).

        Returns
        -------
        dict
            ``n_peaks``, ``count`` and ``energy`` (per kind of `PEAK_KINDS`).
        """
        labels = [lb for v in self._d.values() for lb in v.labels]
        amp = np.concatenate([np.asarray(v.peak_amplitude, dtype=np.float64)
                              for v in self._d.values()]) if self._d else np.zeros(0)
        return _shares(labels, amp)

    def __repr__(self) -> str:
        return f"Identification({list(self._d)})"


# -- identification -------------------------------------------------------------------------
def _fs_of(t):
    d = np.diff(t)
    if t.size < 4 or not (np.all(d > 0) and np.ptp(d) <= tol.UNIFORM_RTOL * d.mean()):
        raise InputError("signals must be uniformly sampled (>= 4 samples, ascending), got "
                         f"{t.size} samples, steps {d.min() if d.size else 0.0:.6g} to "
                         f"{d.max() if d.size else 0.0:.6g} s")
    return 1.0 / float(d.mean())


def identify(signals, basis, line, *, window="hann", nfft=None, detrend="constant",
             prominence=DEFAULT_PROMINENCE, rel_threshold=None, f_min=None, f_max=None,
             refine=True, alias_threshold=DEFAULT_ALIAS_RTOL) -> "Identification":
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
    line : LineSpectrum or RotatingLineSpectrum
        Per-sensor rows (three per sensor, the sensors of `signals`). A
        `RotatingLineSpectrum` (`rotating_line_spectrum`, for the
        inertial-frame signals of a tumbling body) predicts the rotation lines
        and sidebands too: precision and recall are then over all its lines,
        ``matched_modes`` / ``predicted_modes`` over its mode lines, and the
        peaks are labelled from every kind of line.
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
    Identification
        Sensor name -> `SensorIdentification` (``peaks_hz``,
        ``peak_amplitude``, ``matched_modes``, ``candidates``,
        ``predicted_modes``, ``predicted_hz``, ``missed_modes``,
        ``precision``, ``recall``, ``resolution_hz``, ``notes``, ``labels``,
        ``shares``, ``predicted_lines``, ``missed_lines``; readable as
        attributes or by key).
    """
    if line.sensors is not None and tuple(line.sensors) != tuple(signals.names):
        raise InputError(f"line is for sensors {list(line.sensors)}, signals for "
                         f"{list(signals.names)}")
    if line.amplitude.shape[0] != 3 * signals.n_sensors:
        raise InputError(f"line has {line.amplitude.shape[0]} rows, signals need "
                         f"3 x {signals.n_sensors}")
    if line.quantity != signals.quantity:
        raise InputError(f"line is for {line.quantity}, signals record {signals.quantity}")
    if not np.all(np.isin(line.mode_numbers, basis.mode_numbers)):
        extra = sorted(set(np.asarray(line.mode_numbers).tolist())
                       - set(np.asarray(basis.mode_numbers).tolist()))
        raise InputError(f"line has modes that are not in the basis: {extra}")
    if isinstance(line, RotatingLineSpectrum):
        return _identify_rotating(signals, line, window=window, nfft=nfft, detrend=detrend,
                                  prominence=prominence, rel_threshold=rel_threshold,
                                  f_min=f_min, f_max=f_max, refine=refine,
                                  alias_threshold=alias_threshold)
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
        for group, fg in mode_clusters(f_show[pred], numbers[pred], res):
            note = cluster_note(group, fg, res, T)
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
        show = dict(zip((int(v) for v in numbers), f_show))
        labels = [PeakLabel("mode", int(v), (0, 0), float(show[int(v)]), f"f_{int(v)}")
                  if v > 0 else _UNEXPLAINED for v in match.modes]
        out[name] = SensorIdentification(
            peaks_hz=pk.freq, peak_amplitude=pk.amplitude,
            matched_modes=[int(v) if v > 0 else None for v in match.modes],
            candidates=match.candidates,
            predicted_modes=[int(v) for v in numbers[pred]],
            predicted_hz=f_show[pred],
            missed_modes=[int(v) for v in numbers[pred][~pr.found]],
            precision=pr.precision, recall=pr.recall, resolution_hz=res, notes=notes,
            labels=labels, shares=_shares(labels, pk.amplitude))
    return Identification(out)


def _identify_rotating(signals, line, *, window, nfft, detrend, prominence, rel_threshold,
                       f_min, f_max, refine, alias_threshold):
    """`identify` against a `RotatingLineSpectrum`: every kind of line labels the peaks."""
    fs = _fs_of(signals.t)
    n = signals.n_t
    T = n / fs
    wi = window_info(window, n, nfft)
    res = wi.resolution_hz(fs)
    f_show = np.where(line.freq > 0.5 * fs, alias_frequency(line.freq, fs), line.freq)
    texts = [line.label(j) for j in range(line.freq.size)]
    amp_line = line.per_sensor()
    rel = (amp_line / np.where(amp_line.max(axis=1, keepdims=True) > 0,
                               amp_line.max(axis=1, keepdims=True), 1.0)).max(axis=0) \
        if amp_line.size else np.zeros(0)
    folded = np.flatnonzero((line.freq > 0.5 * fs) & (rel >= alias_threshold))
    if folded.size:
        listed = ", ".join(f"{texts[j]} ({line.freq[j]:.4g} Hz -> {f_show[j]:.4g} Hz, "
                           f"{rel[j]:.2g})" for j in folded[:8])
        more = f" and {folded.size - 8} more" if folded.size > 8 else ""
        warnings.warn(f"{folded.size} predicted lines above the Nyquist frequency "
                      f"{0.5 * fs:.4g} Hz carry energy and fold into the spectrum: {listed}"
                      f"{more}; sample faster or low-pass filter before sampling",
                      AliasWarning, stacklevel=3)
    lo = 0.0 if f_min is None else float(f_min)
    hi = 0.5 * fs if f_max is None else float(f_max)
    thr = prominence / (1.0 - wi.scalloping_loss) if rel_threshold is None else rel_threshold
    thr = max(float(thr), wi.sidelobe_level)
    if wi.nfft > n:
        prominence = max(prominence, 1.05 * wi.sidelobe_level)
    freq, A = amplitude_spectrum(signals.values, fs, window=window, nfft=nfft,
                                 detrend=detrend, axis=-1)
    A = np.sqrt((A**2).sum(axis=1))
    is_mode = np.array([k == "mode" for k in line.kind], dtype=bool)
    modes = np.asarray(line.mode, dtype=np.int64)
    fk_of = {int(k): float(f) for k, f in zip(line.mode_numbers, line.mode_freq)}
    in_band = (f_show >= lo) & (f_show <= hi) & (f_show > 0)

    def plabel(j):
        k = int(modes[j])
        return PeakLabel(line.kind[j], k if k else None,
                         tuple(int(v) for v in line.orders[j]), float(f_show[j]), texts[j])

    out = {}
    for i, name in enumerate(signals.names):
        pk = find_peaks_spectrum(freq, A[i], prominence=prominence, f_min=f_min, f_max=hi,
                                 refine=refine)
        top = amp_line[i].max() if amp_line.shape[1] else 0.0
        pred = (amp_line[i] >= thr * top) & (top > 0) & in_band
        able = np.flatnonzero((amp_line[i] >= tol.LABEL_LINE_FRACTION * prominence * top)
                              & (top > 0) & in_band)
        chosen = []
        for p in pk.freq:
            near = able[np.abs(f_show[able] - p) <= res]
            chosen.append(int(near[np.argmax(amp_line[i, near])]) if near.size else -1)
        labels = [plabel(j) if j >= 0 else _UNEXPLAINED for j in chosen]
        # a sideband within the resolution of its own mode is that mode's vibration, seen
        # through a rotation too slow to split it: the peak is the mode
        unresolved = []
        for m, (p, j) in enumerate(zip(pk.freq, chosen)):
            if j >= 0 and line.kind[j] == "sideband" and modes[j] in fk_of:
                fk = fk_of[int(modes[j])]
                if abs(line.freq[j] - fk) <= res:
                    shown = alias_frequency(np.array([fk]), fs)[0] if fk > 0.5 * fs else fk
                    labels[m] = PeakLabel("mode", int(modes[j]), (0, 0), float(shown),
                                          f"f_{int(modes[j])}")
                    unresolved.append(f"{p:.4g} Hz (f_{int(modes[j])}, strongest line "
                                      f"{texts[j]})")
        pr = precision_recall(pk.freq, f_show[pred], res)
        pm = pred & is_mode
        match = match_peaks(pk.freq, f_show[is_mode & in_band], modes[is_mode & in_band], res,
                            duration=T)
        pr_modes = precision_recall(pk.freq, f_show[pm], res)
        notes = list(match.notes)
        for group, fg in mode_clusters(f_show[pm], modes[pm], res):
            note = cluster_note(group, fg, res, T)
            if note not in notes:
                notes.append(note)
        for p, j in zip(pk.freq, chosen):
            if j >= 0 and line.freq[j] > 0.5 * fs:
                notes.append(f"peak at {p:.4g} Hz is {texts[j]} ({line.freq[j]:.4g} Hz) aliased")
        if unresolved:
            notes.append(f"peaks whose rotation sidebands lie within the resolution "
                         f"{res:.3g} Hz of their mode, labelled as the mode: "
                         + ", ".join(unresolved))
        rotating = [(p, lb) for p, lb in zip(pk.freq, labels) if lb.kind in ("rotation",
                                                                            "sideband")]
        if rotating:
            notes.append("peaks only the rotation explains: " + ", ".join(
                f"{p:.4g} Hz ({lb.text})" for p, lb in rotating))
        unexplained = pk.freq[~pr.explained]
        if unexplained.size:
            notes.append("peaks not explained by a predicted line: "
                         + ", ".join(f"{v:.4g}" for v in unexplained) + " Hz")
        predicted = [plabel(j) for j in np.flatnonzero(pred)]
        out[name] = SensorIdentification(
            peaks_hz=pk.freq, peak_amplitude=pk.amplitude,
            matched_modes=[lb.mode if lb.kind == "mode" else None for lb in labels],
            candidates=match.candidates,
            predicted_modes=[int(v) for v in modes[pm]],
            predicted_hz=f_show[pm],
            missed_modes=[int(v) for v in modes[pm][~pr_modes.found]],
            precision=pr.precision, recall=pr.recall, resolution_hz=res, notes=notes,
            labels=labels, shares=_shares(labels, pk.amplitude), predicted_lines=predicted,
            missed_lines=[lb for lb, f in zip(predicted, pr.found) if not f])
    return Identification(out)
