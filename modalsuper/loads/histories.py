"""Time histories ``g(t)`` of the loads: analytic pulses, tables, piecewise-linear breakpoints.

Time histories
--------------
Frozen values with ``start`` (s), ``duration`` (s) and an amplitude given as
exactly one of ``impulse`` (N s) or ``peak`` (N, the signed largest value);
the other is derived exactly, and both are then attributes. Shapes on
``u = (t - start) / duration`` in ``[0, 1)``, zero elsewhere:

=============  =========================  ==============================
class          shape (peak 1)             impulse / (peak * duration)
=============  =========================  ==============================
`Rectangle`    1                          1
`HalfSine`     sin(pi u)                  2 / pi
`Hertz`        sin(pi u)^1.5              Gamma(5/4) / (sqrt(pi) Gamma(7/4))
`Haversine`    sin(pi u)^2                1 / 2
`Triangle`     1 - |2u - 1|               1 / 2
`Tabulated`    piecewise-linear table     trapezoid rule (exact)
=============  =========================  ==============================

Every history is right-continuous: ``g(start) = shape(0)``, ``g(start +
duration) = 0``. Pass changed copies through `shifted` and `scaled` (a
`dataclasses.replace` that changes the duration leaves impulse and peak
inconsistent and is refused).

The response kernels are exact for piecewise-linear forcing, so every history
has ``piecewise_linear(max_error=None, n_segments=None)`` returning a
`PiecewiseLinear` (breakpoints ``(t_k, f_k)``). Rectangle, triangle and tables
are piecewise-linear already (returned exactly). Smooth shapes are replaced by
an interpolant whose breakpoints are refined (bisection, with inflection
points and the peak as fixed breakpoints) until the largest deviation
``max |g - g_pl|``, measured by golden-section search on every segment (the
deviation is concave or convex there, so the search finds its true
maximum), is at most ``max_error * |peak|`` (default
`tolerances.PL_MAX_ERROR` = 1e-6). The interpolant's values are then scaled
so that its impulse equals the exact impulse (to rounding), and the reported
``max_error`` is the deviation of the scaled interpolant, measured the same
way. The modal response is exact for that interpolant; its difference from
the response to the smooth shape is at most ``|p| max_error |peak| duration
min(t - start, 1/omega)`` in q and ``|p| max_error |peak| duration`` in q'.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import ClassVar, Optional

import numpy as np

from .. import tolerances as tol
from ..errors import InputError, InputTypeError
from ..validation import real_number

__all__ = [
    "PiecewiseLinear", "Rectangle", "HalfSine", "Hertz", "Haversine", "Triangle", "Tabulated",
    "SHAPES", "history",
]

# -- validation helpers -------------------------------------------------------------


# -- piecewise-linear breakpoints ---------------------------------------------------
def _check_breakpoints(t, f, tname="t", fname="f"):
    t = np.array(t, dtype=np.float64, copy=True).ravel()
    f = np.array(f, dtype=np.float64, copy=True).ravel()
    if t.size < 2 or t.size != f.size:
        raise InputError(
            f"{tname} and {fname} must be 1-D of the same length >= 2, got {t.size} and {f.size}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{tname} must be finite, got {t[~np.isfinite(t)][:3]!r}")
    if not np.all(np.isfinite(f)):
        raise InputError(f"{fname} must be finite, got {f[~np.isfinite(f)][:3]!r}")
    dt = np.diff(t)
    if np.any(dt < 0):
        k = int(np.flatnonzero(dt < 0)[0])
        raise InputError(
            f"{tname} must be non-decreasing, but {tname}[{k + 1}]={float(t[k + 1])!r} < "
            f"{tname}[{k}]={float(t[k])!r}")
    if t[-1] == t[0]:
        raise InputError(f"{tname} spans no time: all values equal {float(t[0])!r}")
    same = dt == 0
    if np.any(same[1:] & same[:-1]):
        k = int(np.flatnonzero(same[1:] & same[:-1])[0])
        raise InputError(
            f"{tname} has three equal consecutive times at index {k} ({float(t[k])!r}); a jump is "
            "two equal times (value before, value after)")
    t.setflags(write=False)
    f.setflags(write=False)
    return t, f


@dataclass(frozen=True, eq=False)
class PiecewiseLinear:
    """Breakpoints of a piecewise-linear force history.

    ``g(t) = f_k + (f_k+1 - f_k) (t - t_k) / (t_k+1 - t_k)`` on
    ``t_k <= t < t_k+1``; 0 before ``t_0`` and from ``t_last`` on
    (right-continuous). Two equal consecutive times make a jump: the first
    value is the left limit, the second the value from then on.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Non-decreasing times, s (never three equal in a row).
    f : ndarray, shape (K,)
        Values, N.
    max_error : float
        Bound of ``max |g_exact - g| / |peak|`` of the history this
        interpolates (0 when exact).
    impulse_error : float
        ``|impulse_exact - impulse| / |impulse_exact|`` (0 when exact).
    """

    t: np.ndarray
    f: np.ndarray
    max_error: float = 0.0
    impulse_error: float = 0.0

    def __post_init__(self):
        t, f = _check_breakpoints(self.t, self.f)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "f", f)
        real_number("max_error", self.max_error, nonneg=True)
        real_number("impulse_error", self.impulse_error, nonneg=True)

    @property
    def n_segments(self) -> int:
        """Number of segments (including zero-length jumps)."""
        return self.t.size - 1

    @property
    def start(self) -> float:
        """First breakpoint time, s."""
        return float(self.t[0])

    @property
    def duration(self) -> float:
        """Last minus first breakpoint time, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def impulse(self) -> float:
        """Integral of g, N s (trapezoid rule: exact)."""
        return float(np.sum(0.5 * (self.f[1:] + self.f[:-1]) * np.diff(self.t)))

    @property
    def peak(self) -> float:
        """The value of largest magnitude, N (signed)."""
        return float(self.f[np.argmax(np.abs(self.f))])

    @property
    def total_variation(self) -> float:
        """Total variation of g including the jumps from and to 0 at the ends, N."""
        return float(abs(self.f[0]) + np.abs(np.diff(self.f)).sum() + abs(self.f[-1]))

    def value(self, t):
        """Force at times `t`: exactly the function the kernels integrate.

        Parameters
        ----------
        t : array_like, s

        Returns
        -------
        ndarray or float, N (same shape as `t`)
        """
        t = np.asarray(t, dtype=np.float64)
        k = np.searchsorted(self.t, t, side="right") - 1
        inside = (k >= 0) & (k < self.t.size - 1)
        kk = np.clip(k, 0, self.t.size - 2)
        t0, t1 = self.t[kk], self.t[kk + 1]
        f0, f1 = self.f[kk], self.f[kk + 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            g = f0 + (f1 - f0) * ((t - t0) / (t1 - t0))
        return np.where(inside, g, 0.0)[()]

    def piecewise_linear(self, max_error=None, n_segments=None) -> "PiecewiseLinear":
        """Itself (already piecewise-linear)."""
        return self

    def shifted(self, dt) -> "PiecewiseLinear":
        """The same history delayed by `dt` seconds."""
        return replace(self, t=self.t + real_number("dt", dt))

    def scaled(self, factor) -> "PiecewiseLinear":
        """The history times `factor`."""
        return replace(self, f=self.f * real_number("factor", factor))


# -- analytic pulses -----------------------------------------------------------------
def _golden_max(fun, a, b, iters=64):
    """max of fun over [a, b] for fun unimodal there, vectorised over intervals."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = a.copy(), b.copy()
    for _ in range(iters):
        c, d = b - r * (b - a), a + r * (b - a)
        left = fun(c) > fun(d)
        b = np.where(left, d, b)
        a = np.where(left, a, c)
    return np.maximum(fun(0.5 * (a + b)), np.maximum(fun(a), fun(b)))


def _deviation(shape, a, b, inflections, ga=None, gb=None):
    """max |shape - l| on every segment [a_k, b_k], l linear from ga to gb (true max).

    Default ``ga, gb``: the shape's values (the chord, zero deviation at the
    ends). Each segment is split at the inflections inside it; on every piece
    ``shape - l`` has a one-signed second derivative, so it is concave or
    convex: golden-section search finds the maximum of the one sign, the
    piece's ends bound the other.
    """
    chord = ga is None
    ga = shape(a) if ga is None else ga
    gb = shape(b) if gb is None else gb
    h = np.where(b > a, b - a, 1.0)

    def dev(x, sgn):
        return sgn * (shape(x) - (ga + (gb - ga) * ((x - a) / h)))

    if chord and not any(np.any((a < x) & (x < b)) for x in inflections):
        # one piece with zero deviation at both ends: one sign, that at the midpoint
        sgn = np.where(dev(0.5 * (a + b), 1.0) < 0, -1.0, 1.0)
        return np.abs(_golden_max(lambda x: dev(x, sgn), a, b))
    cuts = [a]
    for x in inflections:
        cuts.append(np.where((a < x) & (x < b), x, a))
    cuts.append(b)
    cuts = np.sort(np.stack(cuts), axis=0)
    out = np.zeros(a.size)
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        out = np.maximum(out, np.maximum(np.abs(dev(lo, 1.0)), np.abs(dev(hi, 1.0))))
        for sgn in (1.0, -1.0):
            out = np.maximum(out, _golden_max(lambda x: dev(x, sgn), lo, hi))
    return out


def _adaptive(shape, inflections, target):
    """Bisect [0, 1] until every segment deviates by at most `target`."""
    u = np.unique(np.concatenate([[0.0, 0.5, 1.0], inflections]))
    a, b = u[:-1], u[1:]
    dev = _deviation(shape, a, b, inflections)
    for _ in range(200):
        bad = dev > target
        if not bad.any():
            return a, b, dev
        m = 0.5 * (a[bad] + b[bad])
        d1 = _deviation(shape, a[bad], m, inflections)
        d2 = _deviation(shape, m, b[bad], inflections)
        a = np.concatenate([a[~bad], a[bad], m])
        b = np.concatenate([b[~bad], m, b[bad]])
        dev = np.concatenate([dev[~bad], d1, d2])
        order = np.argsort(a, kind="stable")
        a, b, dev = a[order], b[order], dev[order]
    raise RuntimeError(f"no piecewise-linear interpolant within {target} found")


@dataclass(frozen=True)
class _Pulse:
    """Common part of the analytic pulses (see the module docstring)."""

    start: float
    duration: float
    impulse: Optional[float] = None
    peak: Optional[float] = None

    name: ClassVar[str] = ""
    kappa: ClassVar[float] = 1.0          # impulse / (peak * duration)
    inflections: ClassVar[tuple] = ()      # of the shape, in (0, 1)
    exact_u: ClassVar[Optional[tuple]] = None  # breakpoints of an exactly linear shape

    def __post_init__(self):
        cls = type(self).__name__
        start = real_number(f"{cls} start", self.start, unit="s")
        duration = real_number(f"{cls} duration", self.duration, positive=True, unit="s")
        if self.impulse is None and self.peak is None:
            raise InputTypeError(f"{cls} needs exactly one of impulse (N s) or peak (N), got neither")
        imp = None if self.impulse is None else real_number(f"{cls} impulse", self.impulse, unit="N s")
        pk = None if self.peak is None else real_number(f"{cls} peak", self.peak, unit="N")
        if imp is None:
            imp = pk * self.kappa * duration
        elif pk is None:
            pk = imp / (self.kappa * duration)
        elif not math.isclose(imp, pk * self.kappa * duration, rel_tol=1e-12, abs_tol=0.0):
            raise InputError(
                f"{cls} needs exactly one of impulse or peak: impulse={imp!r} N s and "
                f"peak={pk!r} N disagree for duration={duration!r} s (expected impulse "
                f"{pk * self.kappa * duration!r})")
        for k, v in (("start", start), ("duration", duration), ("impulse", imp), ("peak", pk)):
            object.__setattr__(self, k, v)

    # -- shape -------------------------------------------------------------------
    @staticmethod
    def shape(u):
        """Shape with peak 1 on u in [0, 1] (vectorised)."""
        raise NotImplementedError

    def value(self, t):
        """Exact force at times `t`.

        Parameters
        ----------
        t : array_like, s

        Returns
        -------
        ndarray or float, N (same shape as `t`)
        """
        t = np.asarray(t, dtype=np.float64)
        u = (t - self.start) / self.duration
        inside = (t >= self.start) & (t < self.end)
        g = self.peak * self.shape(np.clip(u, 0.0, 1.0))
        return np.where(inside, g, 0.0)[()]

    @property
    def end(self) -> float:
        """start + duration, s."""
        return self.start + self.duration

    def shifted(self, dt):
        """The same pulse delayed by `dt` seconds."""
        return replace(self, start=self.start + real_number("dt", dt))

    def scaled(self, factor):
        """The pulse times `factor` (impulse and peak scale)."""
        f = real_number("factor", factor)
        return type(self)(self.start, self.duration, impulse=self.impulse * f)

    # -- interpolant ---------------------------------------------------------------
    def piecewise_linear(self, max_error=None, n_segments=None) -> PiecewiseLinear:
        """Breakpoints the response kernels integrate exactly.

        Parameters
        ----------
        max_error : float, optional
            Bound of ``max |g - g_pl| / |peak|`` (default
            `tolerances.PL_MAX_ERROR`, 1e-6). Segments are bisected until the
            measured deviation is within it (module docstring).
        n_segments : int, optional
            Instead: that many equal segments (the error is then reported,
            not controlled). Not both.

        Returns
        -------
        PiecewiseLinear
            Times in s, values in N; its impulse equals `impulse` to rounding;
            ``max_error`` and ``impulse_error`` report the approximation. For
            `Rectangle` and `Triangle` the exact breakpoints (errors 0).
        """
        if max_error is not None and n_segments is not None:
            raise InputTypeError("give at most one of max_error and n_segments")
        if self.exact_u is not None:
            u = np.array(self.exact_u, dtype=np.float64)
            return self._finish(u, self.shape(u), 0.0)
        if n_segments is not None:
            if isinstance(n_segments, bool) or int(n_segments) != n_segments or n_segments < 1:
                raise InputError(f"n_segments must be a positive integer, got {n_segments!r}")
            return _pl_cached(self, None, int(n_segments))
        tol_ = tol.PL_MAX_ERROR if max_error is None else real_number("max_error", max_error,
                                                                  positive=True)
        if tol_ < 1e-13:
            raise InputError(f"max_error must be >= 1e-13 (float64 limit), got {max_error!r}")
        return _pl_cached(self, tol_, None)

    def _compute_pl(self, tol_, n_segments):
        if n_segments is not None:
            return self._scaled_pl(np.linspace(0.0, 1.0, n_segments + 1))
        target = tol_
        while True:  # the impulse scaling adds about 2/3 of the deviation: shrink
            a, b, dev = _adaptive(self.shape, self.inflections, target)
            pl = self._scaled_pl(np.append(a, b[-1]))
            if pl.max_error <= tol_:
                return pl
            target *= 0.8

    def _scaled_pl(self, u):
        """Interpolant at u scaled to the exact impulse; its true max deviation."""
        g = self.shape(u)
        trap = float(np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(u)))
        g = g * (self.kappa / trap)
        err = float(_deviation(self.shape, u[:-1], u[1:], self.inflections, g[:-1], g[1:]).max())
        return self._finish(u, g, err)

    def _finish(self, u, g, err):
        t = self.start + u * self.duration
        t[-1] = self.end
        if np.any(np.diff(t) <= 0) and self.exact_u is None:
            raise InputError(
                f"{type(self).__name__}: duration={self.duration!r} s is too short relative to "
                f"start={self.start!r} s for float64 breakpoints; shift the time origin")
        f = self.peak * g
        pl = PiecewiseLinear(t, f, max_error=err)
        ie = 0.0 if self.impulse == 0 else abs(pl.impulse - self.impulse) / abs(self.impulse)
        return replace(pl, impulse_error=ie)


@functools.lru_cache(maxsize=128)
def _pl_cached(pulse, tol_, n_segments):
    return pulse._compute_pl(tol_, n_segments)


@dataclass(frozen=True)
class Rectangle(_Pulse):
    """Constant force `peak` from `start` for `duration` (exactly piecewise-linear).

    Examples
    --------
    >>> from modalsuper.loads import Rectangle
    >>> g = Rectangle(start=0.0, duration=2e-3, impulse=1.0)
    >>> g.peak, g.piecewise_linear().t.tolist()
    (500.0, [0.0, 0.002])
    """

    name: ClassVar[str] = "rectangle"
    kappa: ClassVar[float] = 1.0
    exact_u: ClassVar[Optional[tuple]] = (0.0, 1.0)

    @staticmethod
    def shape(u):
        """1 on [0, 1)."""
        return np.ones_like(np.asarray(u, dtype=np.float64))


@dataclass(frozen=True)
class HalfSine(_Pulse):
    """Half-sine pulse ``peak sin(pi u)``, impulse ``2 peak duration / pi``.

    Examples
    --------
    >>> from modalsuper.loads import HalfSine
    >>> g = HalfSine(start=0.0, duration=1e-3, impulse=2.0)
    >>> pl = g.piecewise_linear()
    >>> pl.max_error <= 1e-6, abs(pl.impulse - 2.0) < 1e-14
    (True, True)
    """

    name: ClassVar[str] = "half-sine"
    kappa: ClassVar[float] = 2.0 / math.pi

    @staticmethod
    def shape(u):
        """sin(pi u), symmetric to rounding."""
        u = np.asarray(u, dtype=np.float64)
        return np.sin(np.pi * np.minimum(u, 1.0 - u))


@dataclass(frozen=True)
class Hertz(_Pulse):
    """Hertz-like contact pulse ``peak sin(pi u)^1.5``."""

    name: ClassVar[str] = "hertz"
    kappa: ClassVar[float] = math.gamma(1.25) / (math.sqrt(math.pi) * math.gamma(1.75))
    # (sin^1.5)'' changes sign where tan^2(pi u) = 1/2
    inflections: ClassVar[tuple] = (math.atan(math.sqrt(0.5)) / math.pi,
                                    1.0 - math.atan(math.sqrt(0.5)) / math.pi)

    @staticmethod
    def shape(u):
        """sin(pi u)^1.5."""
        u = np.asarray(u, dtype=np.float64)
        return np.sin(np.pi * np.clip(np.minimum(u, 1.0 - u), 0.0, 0.5)) ** 1.5


@dataclass(frozen=True)
class Haversine(_Pulse):
    """Haversine pulse ``peak sin(pi u)^2 = peak (1 - cos 2 pi u) / 2``."""

    name: ClassVar[str] = "haversine"
    kappa: ClassVar[float] = 0.5
    inflections: ClassVar[tuple] = (0.25, 0.75)

    @staticmethod
    def shape(u):
        """sin(pi u)^2."""
        u = np.asarray(u, dtype=np.float64)
        return np.sin(np.pi * np.minimum(u, 1.0 - u)) ** 2


@dataclass(frozen=True)
class Triangle(_Pulse):
    """Symmetric triangle, peak at mid-duration (exactly piecewise-linear)."""

    name: ClassVar[str] = "triangle"
    kappa: ClassVar[float] = 0.5
    exact_u: ClassVar[Optional[tuple]] = (0.0, 0.5, 1.0)

    @staticmethod
    def shape(u):
        """1 - |2u - 1|."""
        u = np.asarray(u, dtype=np.float64)
        return 1.0 - np.abs(2.0 * u - 1.0)


#: History classes by shape name (for `WallImpact` and scene files).
SHAPES = {c.name: c for c in (Rectangle, HalfSine, Hertz, Haversine, Triangle)}


def history(shape: str, start: float, duration: float, *, impulse=None, peak=None):
    """A pulse by shape name.

    Parameters
    ----------
    shape : str
        A key of `SHAPES`: "rectangle", "half-sine", "hertz", "haversine",
        "triangle".
    start, duration : float
        s (duration > 0).
    impulse, peak : float, optional
        Exactly one: N s or N.

    Returns
    -------
    Rectangle, HalfSine, Hertz, Haversine or Triangle

    Examples
    --------
    >>> from modalsuper.loads import history
    >>> history("triangle", 0.0, 1.0, peak=4.0).impulse
    2.0
    """
    if shape not in SHAPES:
        raise InputError(f"shape must be one of {sorted(SHAPES)}, got {shape!r}")
    return SHAPES[shape](start, duration, impulse=impulse, peak=peak)


@dataclass(frozen=True, eq=False)
class Tabulated:
    """A tabulated piecewise-linear history.

    Parameters
    ----------
    times : array_like, shape (K,)
        Non-decreasing times, s; two equal consecutive times are a jump (the
        first value the left limit, the second the value from then on);
        never three. ``g`` is 0 before ``times[0]`` and from ``times[-1]``
        on (right-continuous).
    values : array_like, shape (K,)
        Finite values: in N when neither `impulse` nor `peak` is given,
        otherwise a shape scaled to that amplitude.
    impulse : float, optional
        Scale the values so that the integral is this, N s.
    peak : float, optional
        Scale the values so that the value of largest magnitude is this, N.

    Examples
    --------
    >>> from modalsuper.loads import Tabulated
    >>> g = Tabulated([0.0, 1e-3, 1e-3, 2e-3], [0.0, 1.0, 2.0, 0.0], impulse=1.0)
    >>> round(g.peak, 6), float(g.value(1e-3))
    (1333.333333, 1333.3333333333333)
    """

    times: np.ndarray
    values: np.ndarray
    impulse: Optional[float] = None
    peak: Optional[float] = None

    def __post_init__(self):
        t, f = _check_breakpoints(self.times, self.values, "times", "values")
        raw = PiecewiseLinear(t, f)
        imp = None if self.impulse is None else real_number("Tabulated impulse", self.impulse,
                                                      unit="N s")
        pk = None if self.peak is None else real_number("Tabulated peak", self.peak, unit="N")
        if imp is not None:
            if raw.impulse == 0:
                raise InputError("Tabulated impulse given but the table integrates to 0")
            f = f * (imp / raw.impulse)
        elif pk is not None:
            if raw.peak == 0:
                raise InputError("Tabulated peak given but the table is all zeros")
            f = f * (pk / raw.peak)
        pl = PiecewiseLinear(t, f)
        if imp is not None and pk is not None and not math.isclose(pl.peak, pk, rel_tol=1e-12):
            raise InputError(
                f"Tabulated needs at most one of impulse or peak: impulse={imp!r} N s gives "
                f"peak {pl.peak!r} N, not {pk!r}")
        object.__setattr__(self, "times", pl.t)
        object.__setattr__(self, "values", pl.f)
        object.__setattr__(self, "impulse", pl.impulse)
        object.__setattr__(self, "peak", pl.peak)
        object.__setattr__(self, "_pl", pl)

    @property
    def start(self) -> float:
        """First time, s."""
        return float(self.times[0])

    @property
    def duration(self) -> float:
        """Last minus first time, s."""
        return float(self.times[-1] - self.times[0])

    def value(self, t):
        """Force at times `t`.

        Parameters
        ----------
        t : array_like, s

        Returns
        -------
        ndarray or float, N (same shape as `t`)
        """
        return self._pl.value(t)

    def piecewise_linear(self, max_error=None, n_segments=None) -> PiecewiseLinear:
        """The table itself (exact; the options are ignored)."""
        return self._pl

    def shifted(self, dt) -> "Tabulated":
        """The same history delayed by `dt` seconds."""
        return Tabulated(self.times + real_number("dt", dt), self.values)

    def scaled(self, factor) -> "Tabulated":
        """The history times `factor`."""
        return Tabulated(self.times, self.values * real_number("factor", factor))


_HISTORY_TYPES = (_Pulse, Tabulated, PiecewiseLinear)
