"""The line spectrum of a sensor fixed to a tumbling body (inertial-frame signals).

A sensor at the reference point X of a free body in the floating frame
(`modalsuper.floating.floating_response`) moves as
``x(t) = c(t) + R(t) y(t)``, ``y = X - X_c + u_e(X, t)``, so its inertial
velocity is ``v = c' + d/dt [R(t) y(t)]`` (the same as ``c' + Omega x R y +
R u_e'``). The elastic part ``u_e`` is a sum of sinusoids at the modal
frequencies ``f_k``; the rotation R(t) is quasi-periodic:

- a steady spin about a principal axis (or any rotation of a body with three
  equal moments) is ``R(t) = R_L(2 pi f_prec t) R0``: one frequency, the spin
  ``f_prec = |Omega| / (2 pi)``;
- the general torque-free motion is ``R(t) = R_L(2 pi f_prec t) B(t)``, with
  R_L the rotation about the fixed angular momentum L and B(t) periodic with
  the period T of the body angular velocity (`TorqueFreeRotation.period`):
  ``f_body = 1 / T`` and ``f_prec = precession_per_period / (2 pi T)``.

With ``R_L(a) = E_0 + e^{i a} E_+ + e^{-i a} E_-`` (``E_0 = l l^T``,
``E_+- = (I - l l^T) / 2 -+ i [l]x / 2``, l = L / |L|) and the Fourier series
``B(t) = sum_n B_n e^{2 pi i n f_body t}`` (an FFT of B over one period from
the closed form `TorqueFreeRotation.at`, the number of samples doubled until
the coefficients beyond the kept harmonics are below `tolerances.ROTATION_FOURIER_RTOL`),
``R(t) = sum_{n, s} E_s B_n e^{2 pi i (n f_body + s f_prec) t}``, s in {-1, 0, 1}.
The product with y(t) gives the predicted lines:

- ``rotation`` lines at ``|n f_body + s f_prec|`` (the rigid part ``R(t) (X - X_c)``),
- ``mode`` lines at ``f_k`` (the part of the elastic motion the rotation's mean
  ``E_0 B_0`` keeps: the component along L for a steady spin),
- ``sideband`` lines at ``|f_k + n f_body + s f_prec|``,

each with the complex amplitude ``E_s B_n`` times the rigid position or the
modal amplitude ``C phi_k (q_k - i qd_k / omega_k) / 2`` (velocity: times
``2 pi i f``). Lines that coincide are summed (complex) and keep the label of
the largest contribution. The constant centre-of-mass velocity is the 0 Hz
part and is left out (the displacement's uniform drift ``c' t`` is not a line
either: remove it with a linear detrend). For a steady spin the spectrum is
exact; in general it is exact up to the Fourier truncation (relative 1e-12 of
R by default). The gyroscopic coupling the floating frame neglects is not in
it either (`FloatingResponse.coupling`).

>>> import numpy as np
>>> from modalsuper.floating import TorqueFreeRotation
>>> rot = TorqueFreeRotation(np.diag([1.0, 2.0, 3.0]), [0.0, 0.0, 2 * np.pi])  # 1 turn/s
>>> rf = rotation_fourier(rot)
>>> rf.regime, float(rf.f_prec), rf.orders.tolist()
('steady', 1.0, [[0, -1], [0, 0], [0, 1]])
>>> R, _ = rot.at(0.3)
>>> bool(np.abs(rf.at(0.3) - R).max() < 1e-14)
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import UNITS as _UNITS
from ..errors import InputError, InputTypeError
from ..tolerances import (LINE_MERGE_RTOL, ROTATING_LINE_RTOL, ROTATION_FOURIER_MAX_SAMPLES,
                          ROTATION_FOURIER_RTOL)

__all__ = ["RotationFourier", "rotation_fourier", "RotatingLineSpectrum",
           "rotating_line_spectrum", "LINE_KINDS"]

#: Kinds of predicted line, in the order of `RotatingLineSpectrum.kind` codes.
LINE_KINDS = ("mode", "rotation", "sideband")

_FIRST_SAMPLES = 64


def _projectors(axis):
    """E_0, E_+, E_- of the rotation about the unit `axis`:
    ``R(a) = E_0 + e^{ia} E_+ + e^{-ia} E_-``."""
    l = np.asarray(axis, dtype=np.float64)
    K = np.array([[0.0, -l[2], l[1]], [l[2], 0.0, -l[0]], [-l[1], l[0], 0.0]])
    E0 = np.outer(l, l)
    Ep = 0.5 * (np.eye(3) - E0) - 0.5j * K
    return {0: E0.astype(complex), 1: Ep, -1: Ep.conj()}


@dataclass(frozen=True, eq=False)
class RotationFourier:
    """The torque-free rotation as a sum of complex exponentials (see the module docstring).

    Build with `rotation_fourier`. ``R(t) = Re sum_j C_j exp(2 pi i freq_j t)``
    (the sum is real: it holds every line with its conjugate).

    Attributes
    ----------
    regime : str
        `TorqueFreeRotation.regime`.
    f_body : float
        ``1 / period`` of the body angular velocity, Hz (nan for a steady spin, a
        spherical body or rest).
    f_prec : float
        Precession rate about L, Hz (the spin rate for a steady spin; 0 at rest).
    axis : ndarray, shape (3,)
        Unit vector along the angular momentum L (e_z at rest).
    orders : ndarray of int, shape (n_terms, 2)
        ``(n, s)`` of each term: frequency ``n f_body + s f_prec``.
    freq : ndarray, shape (n_terms,)
        Hz (signed).
    coef : ndarray of complex, shape (n_terms, 3, 3)
        ``E_s B_n``.
    n_samples : int
        Samples per period of the FFT that gave B_n (0 when B is constant).
    tail : float
        Largest dropped ``max |B_n|`` relative to the largest ``max |B_n|`` (0: none dropped).
    """

    regime: str
    f_body: float
    f_prec: float
    axis: np.ndarray
    orders: np.ndarray
    freq: np.ndarray
    coef: np.ndarray
    n_samples: int
    tail: float

    def at(self, t):
        """R(t) from the series, shape ``t.shape + (3, 3)`` (a check against the closed form).

        Parameters
        ----------
        t : array_like
            Times on the rotation's own clock, s.

        Returns
        -------
        ndarray
        """
        t = np.asarray(t, dtype=np.float64)
        ph = np.exp(2j * np.pi * np.multiply.outer(t, self.freq))
        return np.einsum("...j,jab->...ab", ph, self.coef).real


def rotation_fourier(rotation, *, rtol=ROTATION_FOURIER_RTOL,
                     max_samples=ROTATION_FOURIER_MAX_SAMPLES) -> RotationFourier:
    """The Fourier series of a torque-free rotation R(t).

    Parameters
    ----------
    rotation : TorqueFreeRotation
    rtol : float, optional
        Harmonics of B(t) below ``rtol * max |B_n|`` are dropped, and the FFT
        samples per period are doubled until every dropped one is.
    max_samples : int, optional
        Most samples per period.

    Returns
    -------
    RotationFourier

    Raises
    ------
    InputError
        The rotation is on the separatrix (its period is infinite: the motion is
        not quasi-periodic), or the series does not converge within
        `max_samples`; a non-positive `rtol`.
    InputTypeError
        `rotation` is not a `TorqueFreeRotation`.
    """
    for name in ("at", "period", "precession_per_period", "angular_momentum", "regime"):
        if not hasattr(rotation, name):
            raise InputTypeError(f"rotation must be a TorqueFreeRotation, got "
                                 f"{type(rotation).__name__}")
    rtol = float(rtol)
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise InputError(f"rtol must be in (0, 1), got {rtol!r}")
    regime = rotation.regime
    L = np.asarray(rotation.angular_momentum, dtype=np.float64)
    if regime == "rest":
        R0, _ = rotation.at(0.0)
        return _fourier(regime, np.nan, 0.0, np.array([0.0, 0.0, 1.0]),
                        {0: R0.astype(complex)}, 0, 0.0)
    axis = L / np.linalg.norm(L)
    period = float(rotation.period)
    if not np.isfinite(period):
        if np.isinf(period):
            raise InputError(f"rotation is on the separatrix (regime {regime!r}, period = inf): "
                             "its motion is not quasi-periodic and has no line spectrum")
        # constant body angular velocity: R = R_L(|Omega| t) R0
        R0, omega = rotation.at(0.0)
        f_prec = float(np.linalg.norm(omega)) / (2 * np.pi)
        return _fourier(regime, np.nan, f_prec, axis, {0: R0.astype(complex)}, 0, 0.0)
    nu = float(rotation.precession_per_period) / period  # rad/s about L
    n = _FIRST_SAMPLES
    while True:
        tau = period * np.arange(n) / n
        R, _ = rotation.at(tau)
        B = _axis_rotation(axis, -nu * tau) @ R             # periodic with the period
        Bn = np.fft.fft(B, axis=0) / n                       # (n, 3, 3), harmonic h at index h
        size = np.abs(Bn).max(axis=(1, 2))
        top = size.max()
        half = n // 2
        tail = size[half // 2: n - half // 2 + 1].max() / top  # the upper half of |h|
        if tail <= rtol:
            break
        if 2 * n > max_samples:
            raise InputError(f"the Fourier series of R(t) needs more than max_samples = "
                             f"{max_samples} samples per period to reach rtol = {rtol:g} (reached "
                             f"{tail:.3g}; regime {regime!r}, period {period:.6g} s)")
        n *= 2
    h = np.fft.fftfreq(n, 1.0 / n).round().astype(int)
    keep = size >= rtol * top
    dropped = float(size[~keep].max() / top) if np.any(~keep) else 0.0
    return _fourier(regime, 1.0 / period, nu / (2 * np.pi), axis,
                    {int(k): Bn[i] for i, k in enumerate(h) if keep[i]}, n, dropped)


def _axis_rotation(axis, angle):
    E = _projectors(axis)
    a = np.asarray(angle, dtype=np.float64)[..., None, None]
    return (E[0] + np.exp(1j * a) * E[1] + np.exp(-1j * a) * E[-1]).real


def _fourier(regime, f_body, f_prec, axis, harmonics, n_samples, tail):
    E = _projectors(axis)
    spins = (-1, 0, 1) if f_prec != 0.0 else (0,)
    fb = 0.0 if not np.isfinite(f_body) else f_body
    orders, freq, coef = [], [], []
    for n in sorted(harmonics):
        for s in spins:
            C = E[s] @ harmonics[n] if f_prec != 0.0 else harmonics[n]
            if np.abs(C).max() == 0.0:
                continue
            orders.append((n, s))
            freq.append(n * fb + s * f_prec)
            coef.append(C)
    axis = np.array(axis, dtype=np.float64)
    arrays = dict(axis=axis, orders=np.array(orders, dtype=np.int64).reshape(-1, 2),
                  freq=np.array(freq), coef=np.array(coef).reshape(-1, 3, 3))
    for a in arrays.values():
        a.setflags(write=False)
    return RotationFourier(regime=regime, f_body=float(f_body), f_prec=float(f_prec),
                           n_samples=int(n_samples), tail=float(tail), **arrays)


# -- the predicted line spectrum --------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RotatingLineSpectrum:
    """The predicted lines of sensors on a tumbling body (see the module docstring).

    Build with `rotating_line_spectrum`.

    Attributes
    ----------
    freq : ndarray, shape (n_lines,)
        Line frequencies, Hz (> 0, ascending).
    amplitude : ndarray, shape (n_obs, n_lines)
        One-sided amplitudes per channel (3 rows per sensor, x y z), in `units`.
    kind : tuple of str, length n_lines
        ``"mode"``, ``"rotation"`` or ``"sideband"``.
    mode : ndarray of int, shape (n_lines,)
        Elastic mode number k (0 for a rotation line).
    orders : ndarray of int, shape (n_lines, 2)
        ``(n, s)``: the line is at ``|f_k + n f_body + s f_prec|`` (f_0 = 0 for a
        rotation line; (0, 0) for a mode line).
    quantity : str
    sensors : tuple of str
    f_body, f_prec : float
        The rotation's two frequencies, Hz (`RotationFourier`).
    mode_freq : ndarray, shape (n_modes,)
        The elastic frequencies f_k, Hz, of `mode_numbers`.
    mode_numbers : ndarray of int, shape (n_modes,)
    regime : str
    """

    freq: np.ndarray
    amplitude: np.ndarray
    kind: tuple
    mode: np.ndarray
    orders: np.ndarray
    quantity: str
    sensors: tuple
    f_body: float
    f_prec: float
    mode_freq: np.ndarray
    mode_numbers: np.ndarray
    regime: str

    def __post_init__(self):
        f = np.array(self.freq, dtype=np.float64)
        a = np.array(self.amplitude, dtype=np.float64)
        mode = np.array(self.mode, dtype=np.int64)
        orders = np.array(self.orders, dtype=np.int64).reshape(-1, 2)
        kind = tuple(self.kind)
        sensors = tuple(self.sensors)
        if (f.ndim != 1 or a.shape != (3 * len(sensors), f.size) or mode.shape != f.shape
                or orders.shape != (f.size, 2) or len(kind) != f.size):
            raise InputError(f"RotatingLineSpectrum: freq (n_lines,), amplitude (3 n_sensors, "
                             f"n_lines), mode (n_lines,), orders (n_lines, 2) and kind disagree "
                             f"for {len(sensors)} sensors: {f.shape}, {a.shape}, {mode.shape}, "
                             f"{orders.shape}, {len(kind)}")
        bad = sorted(set(kind) - set(LINE_KINDS))
        if bad:
            raise InputError(f"RotatingLineSpectrum: kind must be one of {list(LINE_KINDS)}, "
                             f"got {bad}")
        if self.quantity not in _UNITS:
            raise InputError(f"quantity must be one of {list(_UNITS)}, got {self.quantity!r}")
        for key, val in (("freq", f), ("amplitude", a), ("mode", mode), ("orders", orders),
                         ("mode_freq", np.array(self.mode_freq, dtype=np.float64)),
                         ("mode_numbers", np.array(self.mode_numbers, dtype=np.int64))):
            val.setflags(write=False)
            object.__setattr__(self, key, val)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "sensors", sensors)

    @property
    def units(self) -> str:
        """SI unit of the amplitudes."""
        return _UNITS[self.quantity]

    def per_sensor(self) -> np.ndarray:
        """Amplitude of each line's 3-vector at each sensor, (n_sensors, n_lines)."""
        a = self.amplitude
        return np.sqrt((a.reshape(-1, 3, a.shape[1]) ** 2).sum(axis=1))

    def label(self, j) -> str:
        """A readable name of line j, e.g. ``"f_3 - f_prec"``, ``"2 f_body + f_prec"``.

        Parameters
        ----------
        j : int
            Line index.

        Returns
        -------
        str
        """
        n, s = (int(v) for v in self.orders[j])
        k = int(self.mode[j])
        terms = [f"f_{k}"] if k else []
        for c, name in ((n, "f_body"), (s, "f_prec")):
            if c:
                mag = "" if abs(c) == 1 else f"{abs(c)} "
                sign = "-" if c < 0 else "+"
                terms.append(f"{sign} {mag}{name}" if terms else
                             f"{'-' if c < 0 else ''}{mag}{name}")
        text = " ".join(terms)
        fk = self.mode_freq[np.flatnonzero(self.mode_numbers == k)[0]] if k else 0.0
        fb = self.f_body if np.isfinite(self.f_body) else 0.0
        return f"|{text}|" if fk + n * fb + s * self.f_prec < 0.0 else text

    def to_dict(self) -> dict:
        """Plain values: per line its frequency, kind, mode, orders, label and amplitudes."""
        return dict(quantity=self.quantity, units=self.units, sensors=list(self.sensors),
                    regime=self.regime, f_body=self.f_body, f_prec=self.f_prec,
                    freq=self.freq.copy(), kind=list(self.kind), mode=self.mode.copy(),
                    orders=self.orders.copy(), labels=[self.label(j) for j in
                                                       range(self.freq.size)],
                    amplitude=self.amplitude.copy())


def rotating_line_spectrum(response, basis, sensors, *, quantity="velocity",
                           rtol=ROTATING_LINE_RTOL,
                           fourier_rtol=ROTATION_FOURIER_RTOL) -> RotatingLineSpectrum:
    """The predicted line spectrum of sensors on a body in the floating frame.

    Parameters
    ----------
    response : FloatingResponse
        From `modalsuper.floating.floating_response` (its rotation, the
        elastic state at t_start and the reference centre of mass are used).
    basis : ModalBasis
        The basis the response was built from (its elastic modes at the sensors).
    sensors : SensorSet
        Where the lines are predicted (3 rows per sensor).
    quantity : {"displacement", "velocity", "acceleration"}, optional
        Inertial-frame quantity (displacement: without the uniform drift c' t).
    rtol : float, optional
        Lines below ``rtol`` of a channel's largest line at every channel are dropped.
    fourier_rtol : float, optional
        `rotation_fourier` truncation.

    Returns
    -------
    RotatingLineSpectrum

    Raises
    ------
    InputError
        An unknown `quantity`, a basis whose elastic frequencies are not the
        response's, a separatrix rotation (`rotation_fourier`).
    InputTypeError
        `response` is not a FloatingResponse or `sensors` not a SensorSet.
    """
    for name in ("rotation", "q_start", "qd_start", "omega", "reference_com"):
        if not hasattr(response, name):
            raise InputTypeError(f"response must be a FloatingResponse, got "
                                 f"{type(response).__name__}")
    if not (hasattr(sensors, "C") and hasattr(sensors, "positions") and hasattr(sensors, "names")):
        raise InputTypeError(f"sensors must be a SensorSet, got {type(sensors).__name__}")
    if quantity not in _UNITS:
        raise InputError(f"quantity must be one of {list(_UNITS)}, got {quantity!r}")
    rtol = float(rtol)
    if not (np.isfinite(rtol) and 0 <= rtol < 1):
        raise InputError(f"rtol must be in [0, 1), got {rtol!r}")
    omega = np.asarray(basis.omega, dtype=np.float64)
    if omega.shape != response.omega.shape or not np.array_equal(omega, response.omega):
        raise InputError(f"basis has elastic frequencies {omega.size} that are not the "
                         f"response's ({response.omega.size}): give the basis the response "
                         "was built from")
    rf = rotation_fourier(response.rotation, rtol=fourier_rtol)
    X = np.asarray(sensors.positions, dtype=np.float64)
    n_p = X.shape[0]
    r = X - np.asarray(response.reference_com)                      # (n_p, 3)
    Ce = np.asarray(sensors.C @ np.asarray(basis.phi)).reshape(n_p, 3, -1)
    q, qd = np.asarray(response.q_start), np.asarray(response.qd_start)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = q - 1j * np.where(omega > 0, qd / omega, 0.0)          # q(tau) = Re(z e^{i w tau})
    fk = omega / (2 * np.pi)
    numbers = np.asarray(basis.mode_numbers)
    # every complex exponential: (frequency, vector coefficient (n_p, 3), mode, n, s, sigma)
    freqs, coefs, modes, orders = [], [], [], []
    rigid = np.einsum("jab,pb->jpa", rf.coef, r)                    # (n_terms, n_p, 3)
    freqs.append(rf.freq)
    coefs.append(rigid)
    modes.append(np.zeros(rf.freq.size, dtype=np.int64))
    orders.append(rf.orders)
    shapes = 0.5 * Ce * z[None, None, :]                            # (n_p, 3, n_modes)
    for sigma in (1, -1):
        el = shapes if sigma == 1 else shapes.conj()
        c = np.einsum("jab,pbk->jkpa", rf.coef, el)                 # (n_terms, n_modes, n_p, 3)
        f = sigma * fk[None, :] + rf.freq[:, None]
        freqs.append(f.ravel())
        coefs.append(c.reshape(-1, n_p, 3))
        modes.append(np.broadcast_to(numbers[None, :], f.shape).ravel())
        # a sigma = -1 term at f > 0 is the conjugate image of (k, -n, -s)
        orders.append(np.repeat(sigma * rf.orders, fk.size, axis=0))
    freq = np.concatenate(freqs)
    coef = np.concatenate(coefs).reshape(freq.size, 3 * n_p)
    mode = np.concatenate(modes)
    order = np.concatenate(orders)
    power = {"displacement": 0, "velocity": 1, "acceleration": 2}[quantity]
    coef = coef * ((2j * np.pi * freq) ** power)[:, None]
    scale = max(float(np.abs(freq).max()), float(fk.max()) if fk.size else 0.0, 1e-300)
    pos = freq > LINE_MERGE_RTOL * scale
    freq, coef, mode, order = freq[pos], coef[pos], mode[pos], order[pos]
    # merge coincident lines (complex sum); the label of the largest contribution
    idx = np.argsort(freq, kind="stable")
    freq, coef, mode, order = freq[idx], coef[idx], mode[idx], order[idx]
    group = np.concatenate([[0], np.cumsum(np.diff(freq) > LINE_MERGE_RTOL * scale)]) \
        if freq.size else np.zeros(0, dtype=np.int64)
    n_g = int(group[-1]) + 1 if freq.size else 0
    summed = np.zeros((n_g, coef.shape[1]), dtype=complex)
    np.add.at(summed, group, coef)
    size = np.abs(coef).max(axis=1)
    lead = np.zeros(n_g, dtype=np.int64)
    best = np.full(n_g, -1.0)
    for i, g in enumerate(group):  # n_lines is small (a few thousand at most)
        if size[i] > best[g]:
            best[g], lead[g] = size[i], i
    weights = np.zeros(n_g)
    np.add.at(weights, group, 1.0)
    gfreq = np.zeros(n_g)
    np.add.at(gfreq, group, freq)
    gfreq /= np.maximum(weights, 1.0)
    amp = 2.0 * np.abs(summed).T                                     # (n_obs, n_lines)
    top = amp.max(axis=1, keepdims=True)
    keep = np.any(amp >= rtol * np.where(top > 0, top, np.inf), axis=0) & (amp.max(axis=0) > 0)
    lead = lead[keep]
    kinds = tuple("rotation" if mode[i] == 0 else
                  ("mode" if order[i, 0] == 0 and order[i, 1] == 0 else "sideband")
                  for i in lead)
    arrays = dict(freq=gfreq[keep], amplitude=amp[:, keep], mode=mode[lead],
                  orders=order[lead], mode_freq=fk, mode_numbers=numbers)
    return RotatingLineSpectrum(kind=kinds, quantity=quantity, sensors=tuple(sensors.names),
                                f_body=rf.f_body, f_prec=rf.f_prec, regime=rf.regime, **arrays)
