"""The line spectrum the modal solution predicts, and where modes above Nyquist show.

After the pulse every elastic mode is a sinusoid, so the elastic part of a
sensor signal has a *line spectrum* that the modal solution gives exactly
(`line_spectrum`): the amplitude of mode i at a sensor channel c is
``|c . phi_i| a_i``, with the modal amplitude ``a_i = sqrt(q_i^2 + (qd_i /
omega_i)^2)`` (displacement), ``omega_i a_i = sqrt(qd_i^2 + (omega_i q_i)^2)``
(velocity) or ``omega_i^2 a_i`` (acceleration), the same at every time after
the pulse.

- `line_spectrum`: those amplitudes per channel and mode (`LineSpectrum`).
- `alias_frequency`: where a frequency shows after sampling.
- `check_aliasing`: an `AliasWarning` when modes above the Nyquist frequency
  carry energy, with the folded frequencies where they show (`AliasedMode`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np

from ..conventions import UNITS as _UNITS
from ..modal.basis import mode_positions
from ..response.modal import ModalResponse, modal_rows
from .peaks import DEFAULT_PROMINENCE

__all__ = ["DEFAULT_ALIAS_RTOL", "AliasWarning", "alias_frequency", "LineSpectrum",
           "line_spectrum", "AliasedMode", "check_aliasing"]

from ..tolerances import DEFAULT_ALIAS_RTOL  # noqa: E402 (defined in tolerances.py)
from ..errors import InputError, InputTypeError, ModalsuperWarning

class AliasWarning(ModalsuperWarning):
    """Modes above the Nyquist frequency carry energy and fold into the spectrum."""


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
        raise InputError(f"fs must be a positive sampling frequency in Hz, got {fs!r}")
    out = np.abs(f - np.round(f / fs) * fs)
    return float(out) if out.ndim == 0 else out

# -- the line spectrum the modal solution predicts ------------------------------------------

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
            raise InputError(f"LineSpectrum: freq (n_modes,), amplitude (n_obs, n_modes) and "
                             f"mode_numbers (n_modes,) disagree: {f.shape}, {a.shape}, {m.shape}")
        if not (np.all(np.isfinite(a)) and np.all(a >= 0) and np.all(np.isfinite(f))):
            raise InputError("LineSpectrum: amplitude must be finite and >= 0, freq finite, got "
                             f"amplitude min {float(a.min()) if a.size else 0.0!r}, "
                             f"{int(np.sum(~np.isfinite(f)))} non-finite freq")
        if self.quantity not in _UNITS:
            raise InputError(f"quantity must be one of {list(_UNITS)}, got {self.quantity!r}")
        if self.sensors is not None:
            s = tuple(self.sensors)
            if 3 * len(s) != a.shape[0]:
                raise InputError(f"{len(s)} sensors need 3 rows each, amplitude has "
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
            raise InputError(f"per_sensor needs 3 rows per sensor, amplitude has {a.shape[0]}")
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
        raise InputError(f"quantity must be one of {list(_UNITS)}, got {quantity!r}")
    n_rigid = basis.phi0.shape[1]
    if isinstance(response_or_coords, ModalResponse):
        r = response_or_coords
        if r.q is None or r.qd is None:
            raise InputError("the response needs q and qd (derivatives including 0 and 1)")
        end = float(r.breakpoints.t[-1]) if r.breakpoints is not None else float(r.t.min())
        t_after = end if t_after is None else float(t_after)
        if t_after < end:
            raise InputError(f"t_after={t_after!r} s is before the end of the load at {end!r} s;"
                             " the modes are pure sinusoids only after it")
        later = np.flatnonzero(r.t >= t_after)
        if not later.size:
            raise InputError(f"the response has no sample at or after t_after={t_after!r} s")
        j = later[np.argmin(r.t[later])]
        q, qd = r.q[n_rigid:, j], r.qd[n_rigid:, j]
        numbers = r.mode_numbers
        sel = mode_positions(basis, numbers)
    else:
        try:
            q, qd = (np.asarray(v, dtype=np.float64) for v in response_or_coords)
        except (TypeError, ValueError):
            raise InputTypeError("response_or_coords must be a ModalResponse or a pair (q, qd)") \
                from None
        n = basis.omega.size
        if q.shape != qd.shape or q.shape not in ((n,), (n + n_rigid,)):
            raise InputError(f"q and qd must have shape ({n},) or ({n + n_rigid},), got "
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
        raise InputError(f"fs must be a positive sampling frequency in Hz, got {fs!r}")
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

