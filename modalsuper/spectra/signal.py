"""Sampled signals and their amplitude spectrum: windows, the FFT, the elastic part.

- `amplitude_spectrum`: one-sided amplitude spectrum in the units of x (a
  sinusoid of amplitude A peaks at A, less the window's scalloping loss).
- `window_info`: a window's coherent gain, scalloping loss, resolution and
  side-lobe level (`WindowInfo`).
- `elastic_signals`: the sensor signals with the rigid-body part (H0)
  removed exactly through the modal coordinates, not by filtering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..response.modal import observe
from ..errors import InputError, InputTypeError

__all__ = ["WindowInfo", "window_info", "amplitude_spectrum", "elastic_signals"]

#: Dense-grid size (points) for the window's main-lobe and side-lobe
#: properties in `window_info`.
_WINDOW_GRID = 2**20


# -- windows --------------------------------------------------------------------------------
def _hann(n):
    """``scipy.signal.get_window("hann", n)`` (periodic), computed as scipy computes it."""
    if n <= 1:
        return np.ones(n)
    fac = np.linspace(-np.pi, np.pi, n + 1)
    w = np.zeros(n + 1)
    for k, a in enumerate((0.5, 0.5)):
        w += a * np.cos(k * fac)
    return w[:-1]


def _window(window, n):
    if isinstance(window, str) and window == "hann":   # without importing scipy.signal (0.6 s)
        return _hann(n)
    if isinstance(window, (str, tuple)):
        import scipy.signal as sig

        try:
            return sig.get_window(window, n, fftbins=True)
        except ValueError as exc:
            raise InputError(f"window {window!r} is not a scipy.signal window: {exc}") from None
    w = np.asarray(window, dtype=np.float64)
    if w.shape != (n,) or not np.all(np.isfinite(w)):
        raise InputError(f"window must be a scipy.signal window name or a finite array of "
                         f"length n={n}, got shape {w.shape}")
    if w.sum() <= 0:
        raise InputError(f"window must have a positive sum (coherent gain), got "
                         f"{float(w.sum())!r}")
    return w


def _check_nfft(nfft, n):
    if nfft is None:
        return n
    if isinstance(nfft, bool) or int(nfft) != nfft or nfft < n:
        raise InputError(f"nfft must be an integer >= the number of samples {n} "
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
        raise InputError(f"n must be an integer >= 4 (samples), got {n!r}")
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
        raise InputTypeError("x must be real (a one-sided spectrum of a complex signal is not "
                        "defined)")
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0:
        raise InputError("x must have at least one dimension (time along axis)")
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise InputError(f"fs must be a positive sampling frequency in Hz, got {fs!r}")
    x = np.moveaxis(x, axis, -1)
    n = x.shape[-1]
    if n < 4:
        raise InputError(f"x needs at least 4 samples along axis {axis}, got {n}")
    if not np.all(np.isfinite(x)):
        raise InputError(f"x must be finite: {int(np.sum(~np.isfinite(x)))} of {x.size} "
                         "samples are NaN or infinite")
    nfft = _check_nfft(nfft, n)
    if detrend == "constant":
        x = x - x.mean(axis=-1, keepdims=True)
    elif detrend == "linear":
        import scipy.signal as sig

        x = sig.detrend(x, axis=-1, type="linear")
    elif detrend is not False and detrend is not None:
        raise InputError(f'detrend must be "constant", "linear" or False, got {detrend!r}')
    w = _window(window, n)
    amp = np.abs(np.fft.rfft(x * w, n=nfft, axis=-1)) * (2.0 / w.sum())
    amp[..., 0] *= 0.5
    if nfft % 2 == 0:
        amp[..., -1] *= 0.5
    return np.fft.rfftfreq(nfft, 1.0 / fs), np.moveaxis(amp, -1, axis)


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
        raise InputError(f"sensor_set must be a SensorSet of one quantity, got {kinds}")
    if quantity is None:
        quantity = kinds[0]
    if quantity != kinds[0]:
        raise InputError(f"quantity {quantity!r} differs from the sensors' {kinds[0]!r}")
    if "rigid" in observe_options:
        raise InputTypeError("elastic_signals always removes the rigid part; use observe for "
                        "rigid=True")
    obs = observe(basis, load, sensor_set, t0, dt, n_t, quantity, v0=v0, u0=u0,
                  model=model, modes=modes, rigid=False, **observe_options)
    return obs.signals
