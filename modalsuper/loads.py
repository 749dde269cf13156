"""Loads ``f(x, t) = F(x) g(t)``: time histories, spatial distributions, the wall impact.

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

Spatial distributions
---------------------
`PointForce`, `NodeSetForce` and `PatchTraction` give nodal weights
(n_points,) in N per N of total force (they sum to 1), and with a direction
the nodal force vector ``F`` (n_dofs,), DOF ``3 * node + component``.
`Load(F, history)` is ``F g(t)``; `Load.build` puts the pieces together.
`WallImpact` turns "the body hits a wall at x = min x" into a `Load` and the
initial velocity field.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from numbers import Real
from typing import ClassVar, Optional

import numpy as np

from . import tolerances as tol
from .geometry.body import TET10_EDGES, Body
from .geometry.validate import boundary_faces
from .locate import OutsideBodyError, locate_points
from .shape_functions import shape

__all__ = [
    "PiecewiseLinear", "Rectangle", "HalfSine", "Hertz", "Haversine", "Triangle", "Tabulated",
    "SHAPES", "history", "PointForce", "NodeSetForce", "PatchTraction", "Load", "WallImpact",
    "direction_vector", "OutsideBodyError",
]

# -- validation helpers -------------------------------------------------------------
def _real(name, value, *, positive=False, nonneg=False, unit=""):
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number{unit and ' in ' + unit}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0{unit and ' ' + unit}, got {value!r}")
    if nonneg and not v >= 0:
        raise ValueError(f"{name} must be >= 0{unit and ' ' + unit}, got {value!r}")
    return v


def direction_vector(direction) -> np.ndarray:
    """The unit vector along `direction`.

    Parameters
    ----------
    direction : array_like, shape (3,)
        Any finite non-zero vector.

    Returns
    -------
    ndarray, shape (3,)
        ``direction / |direction|``.

    Examples
    --------
    >>> from modalsuper.loads import direction_vector
    >>> direction_vector((0, 3.0, 4.0)).tolist()
    [0.0, 0.6, 0.8]
    """
    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise ValueError(f"direction must be 3 finite numbers, got {direction!r}")
    n = float(np.linalg.norm(d))
    if n == 0.0:
        raise ValueError(f"direction must be non-zero, got {direction!r}")
    return d / n


# -- piecewise-linear breakpoints ---------------------------------------------------
def _check_breakpoints(t, f, tname="t", fname="f"):
    t = np.array(t, dtype=np.float64, copy=True).ravel()
    f = np.array(f, dtype=np.float64, copy=True).ravel()
    if t.size < 2 or t.size != f.size:
        raise ValueError(
            f"{tname} and {fname} must be 1-D of the same length >= 2, got {t.size} and {f.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{tname} must be finite, got {t[~np.isfinite(t)][:3]!r}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{fname} must be finite, got {f[~np.isfinite(f)][:3]!r}")
    dt = np.diff(t)
    if np.any(dt < 0):
        k = int(np.flatnonzero(dt < 0)[0])
        raise ValueError(
            f"{tname} must be non-decreasing, but {tname}[{k + 1}]={float(t[k + 1])!r} < "
            f"{tname}[{k}]={float(t[k])!r}")
    if t[-1] == t[0]:
        raise ValueError(f"{tname} spans no time: all values equal {float(t[0])!r}")
    same = dt == 0
    if np.any(same[1:] & same[:-1]):
        k = int(np.flatnonzero(same[1:] & same[:-1])[0])
        raise ValueError(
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
        _real("max_error", self.max_error, nonneg=True)
        _real("impulse_error", self.impulse_error, nonneg=True)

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
        return replace(self, t=self.t + _real("dt", dt))

    def scaled(self, factor) -> "PiecewiseLinear":
        """The history times `factor`."""
        return replace(self, f=self.f * _real("factor", factor))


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
        start = _real(f"{cls} start", self.start, unit="s")
        duration = _real(f"{cls} duration", self.duration, positive=True, unit="s")
        if self.impulse is None and self.peak is None:
            raise TypeError(f"{cls} needs exactly one of impulse (N s) or peak (N), got neither")
        imp = None if self.impulse is None else _real(f"{cls} impulse", self.impulse, unit="N s")
        pk = None if self.peak is None else _real(f"{cls} peak", self.peak, unit="N")
        if imp is None:
            imp = pk * self.kappa * duration
        elif pk is None:
            pk = imp / (self.kappa * duration)
        elif not math.isclose(imp, pk * self.kappa * duration, rel_tol=1e-12, abs_tol=0.0):
            raise ValueError(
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
        return replace(self, start=self.start + _real("dt", dt))

    def scaled(self, factor):
        """The pulse times `factor` (impulse and peak scale)."""
        f = _real("factor", factor)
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
            raise TypeError("give at most one of max_error and n_segments")
        if self.exact_u is not None:
            u = np.array(self.exact_u, dtype=np.float64)
            return self._finish(u, self.shape(u), 0.0)
        if n_segments is not None:
            if isinstance(n_segments, bool) or int(n_segments) != n_segments or n_segments < 1:
                raise ValueError(f"n_segments must be a positive integer, got {n_segments!r}")
            return _pl_cached(self, None, int(n_segments))
        tol_ = tol.PL_MAX_ERROR if max_error is None else _real("max_error", max_error,
                                                                  positive=True)
        if tol_ < 1e-13:
            raise ValueError(f"max_error must be >= 1e-13 (float64 limit), got {max_error!r}")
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
            raise ValueError(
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
        raise ValueError(f"shape must be one of {sorted(SHAPES)}, got {shape!r}")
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
        imp = None if self.impulse is None else _real("Tabulated impulse", self.impulse,
                                                      unit="N s")
        pk = None if self.peak is None else _real("Tabulated peak", self.peak, unit="N")
        if imp is not None:
            if raw.impulse == 0:
                raise ValueError("Tabulated impulse given but the table integrates to 0")
            f = f * (imp / raw.impulse)
        elif pk is not None:
            if raw.peak == 0:
                raise ValueError("Tabulated peak given but the table is all zeros")
            f = f * (pk / raw.peak)
        pl = PiecewiseLinear(t, f)
        if imp is not None and pk is not None and not math.isclose(pl.peak, pk, rel_tol=1e-12):
            raise ValueError(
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
        return Tabulated(self.times + _real("dt", dt), self.values)

    def scaled(self, factor) -> "Tabulated":
        """The history times `factor`."""
        return Tabulated(self.times, self.values * _real("factor", factor))


_HISTORY_TYPES = (_Pulse, Tabulated, PiecewiseLinear)


# -- geometry helpers -------------------------------------------------------------------
def _body_of(obj) -> Body:
    if isinstance(obj, Body):
        return obj
    body = getattr(obj, "body", None)
    if isinstance(body, Body):
        return body
    raise TypeError(f"expected a Body or an FEModel, got {type(obj).__name__}")


_FACE_VERTS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
_EDGE_SLOT = {tuple(e): 4 + k for k, e in enumerate(TET10_EDGES.tolist())}
# 6-node face: corners (a, b, c), then edges (a b), (b c), (a c)
_FACE_NODES = np.array([list(fv) + [_EDGE_SLOT[tuple(sorted(p))]
                                    for p in ((fv[0], fv[1]), (fv[1], fv[2]), (fv[0], fv[2]))]
                        for fv in _FACE_VERTS.tolist()])


def _tri_rule(n=5):
    """Collapsed Gauss rule on the unit triangle, exact to degree 2n - 2."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    r = np.repeat(x, n)
    s = np.tile(x, n) * (1.0 - r)
    ww = np.repeat(w, n) * np.tile(w, n) * (1.0 - r)
    return r, s, ww


def _tri_shape(order, r, s):
    """Face shape functions (n_q, 3 | 6) and their r, s derivatives."""
    l0, l1, l2 = 1.0 - r - s, r, s
    if order == 1:
        N = np.stack([l0, l1, l2], axis=1)
        dr = np.tile([-1.0, 1.0, 0.0], (r.size, 1))
        ds = np.tile([-1.0, 0.0, 1.0], (r.size, 1))
        return N, dr, ds
    N = np.stack([l0 * (2 * l0 - 1), l1 * (2 * l1 - 1), l2 * (2 * l2 - 1),
                  4 * l0 * l1, 4 * l1 * l2, 4 * l0 * l2], axis=1)
    z = np.zeros_like(r)
    dr = np.stack([-(4 * l0 - 1), 4 * l1 - 1, z, 4 * (l0 - l1), 4 * l2, -4 * l2], axis=1)
    ds = np.stack([-(4 * l0 - 1), z, 4 * l2 - 1, -4 * l1, 4 * l1, 4 * (l0 - l2)], axis=1)
    return N, dr, ds


def _face_integrals(body):
    """Boundary faces: node indices (n_f, 3|6) and ``int N_a dA`` (n_f, 3|6), m^2.

    Exact on flat faces (the integrand is polynomial); a 25-point rule of
    degree 8 on curved P2 faces.
    """
    cells = body.cells
    c, f = boundary_faces(cells)
    slots = _FACE_NODES[f] if body.order == 2 else _FACE_VERTS[f]
    nodes = cells[c[:, None], slots]
    X = body.points[nodes]  # (n_f, nn, 3)
    r, s, w = _tri_rule(5)
    N, dr, ds = _tri_shape(body.order, r, s)
    xr = np.einsum("qa,fak->fqk", dr, X)
    xs = np.einsum("qa,fak->fqk", ds, X)
    dA = np.linalg.norm(np.cross(xr, xs), axis=2)  # (n_f, n_q)
    I = np.einsum("fq,q,qa->fa", dA, w, N)
    return nodes, I


def _node_set(body, node_set, what):
    if isinstance(node_set, str):
        if node_set not in body.node_sets:
            raise KeyError(f"{what}: no node set {node_set!r}; the body has "
                           f"{sorted(body.node_sets)}")
        idx = body.node_sets[node_set]
    else:
        idx = np.unique(np.asarray(node_set, dtype=np.int64).ravel())
        if idx.size and (idx[0] < 0 or idx[-1] >= body.n_points):
            raise ValueError(f"{what}: node indices must be in 0..{body.n_points - 1}, got "
                             f"min {idx[0]}, max {idx[-1]}")
    if idx.size == 0:
        raise ValueError(f"{what}: the node set {node_set!r} is empty")
    mask = np.zeros(body.n_points, dtype=bool)
    mask[idx] = True
    return mask


def _force_vector(weights, direction):
    d = direction_vector(direction)
    return (weights[:, None] * d[None, :]).ravel()


# -- spatial distributions ------------------------------------------------------------------
@dataclass(frozen=True)
class PointForce:
    """A concentrated force at a point of the body, consistent nodal loads.

    The nodal weights are the shape functions of the containing cell at the
    point (located by the shared `modalsuper.locate.locate_points`: Newton
    on the curved P2 map), so ``sum F = direction`` and the moment of ``F``
    about any point o is ``(x - o) x direction``; ``F`` is the transpose of
    the point's interpolation rows (work-conjugate to a sensor there).

    Parameters
    ----------
    point : array_like, shape (3,)
        Point of application, m (inside the body or on its surface).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import PointForce
    >>> body = box_mesh(1.0, 1.0, 1.0, n=2, order=2)
    >>> F = PointForce((0.3, 0.2, 0.9)).force_vector(body, (0, 0, 1))
    >>> np.round(F.reshape(-1, 3).sum(axis=0), 12).tolist()
    [0.0, 0.0, 1.0]
    """

    point: tuple

    def __post_init__(self):
        p = np.asarray(self.point, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"PointForce point must be 3 finite coordinates in m, "
                             f"got {self.point!r}")
        object.__setattr__(self, "point", tuple(float(v) for v in p))

    def weights(self, body) -> np.ndarray:
        """Nodal weights of the point force.

        Parameters
        ----------
        body : Body or FEModel

        Returns
        -------
        ndarray, shape (n_points,)
            N per N of total force, summing to 1 (non-zero on one cell's nodes).

        Raises
        ------
        OutsideBodyError
            The point is outside the body (the message gives its distance to
            the surface, m).
        """
        body = _body_of(body)
        cells, xi = locate_points(body, np.asarray(self.point)[None], names=["PointForce"])
        w = np.zeros(body.n_points)
        np.add.at(w, body.cells[cells[0]], shape(body.order, xi[0]))
        return w

    def force_vector(self, body, direction) -> np.ndarray:
        """Nodal force vector of a unit total force along `direction`.

        Parameters
        ----------
        body : Body or FEModel
        direction : array_like, shape (3,)
            Normalised here; zero is an error.

        Returns
        -------
        ndarray, shape (n_dofs,)
            N per N of total force, DOF ``3 * node + component``;
            ``F.reshape(-1, 3).sum(axis=0)`` is the unit direction.
        """
        return _force_vector(self.weights(body), direction)


@dataclass(frozen=True)
class NodeSetForce:
    """A force spread over a node set by consistent surface-area weights.

    Node a of the set gets ``w_a = sum over boundary faces touching the set
    of int_face N_a dA`` (nodes outside the set get nothing), normalised to
    sum 1. On P2 faces a corner's consistent weight is zero on a flat face,
    so a set of corner nodes alone carries no load (an error says so).

    Parameters
    ----------
    node_set : str or array_like of int
        A name in ``body.node_sets`` or point indices.
    """

    node_set: object

    def weights(self, body) -> np.ndarray:
        """Nodal weights of the spread force.

        Parameters
        ----------
        body : Body or FEModel

        Returns
        -------
        ndarray, shape (n_points,)
            N per N of total force, summing to 1, zero off the set.

        Raises
        ------
        KeyError
            Unknown node-set name (the message lists the body's).
        ValueError
            The set carries no consistent surface weight.
        """
        body = _body_of(body)
        mask = _node_set(body, self.node_set, "NodeSetForce")
        nodes, I = _face_integrals(body)
        inset = mask[nodes]
        touch = inset.any(axis=1)
        w = np.zeros(body.n_points)
        np.add.at(w, nodes[touch][inset[touch]], I[touch][inset[touch]])
        total = w.sum()
        area = I[touch].sum()
        if not touch.any() or not total > 1e-12 * max(area, 1e-300):
            raise ValueError(
                f"NodeSetForce: the node set {self.node_set!r} has no surface weight "
                f"({int(touch.sum())} boundary faces touch it, consistent weight {total:.3g} "
                "m^2); include edge nodes of P2 faces or use PatchTraction")
        return w / total

    def force_vector(self, body, direction) -> np.ndarray:
        """Nodal force vector of a unit total force along `direction`.

        Parameters
        ----------
        body : Body or FEModel
        direction : array_like, shape (3,)
            Normalised here; zero is an error.

        Returns
        -------
        ndarray, shape (n_dofs,)
            N per N of total force, DOF ``3 * node + component``;
            ``F.reshape(-1, 3).sum(axis=0)`` is the unit direction.
        """
        return _force_vector(self.weights(body), direction)


@dataclass(frozen=True)
class PatchTraction:
    """A uniform traction over a surface patch: the boundary faces whose nodes
    all belong to the node set.

    ``F_a = int_patch N_a dA / area``: a traction of ``1 / area`` Pa per N of
    total force, so ``sum F = direction`` even on a curved patch (the shape
    functions sum to 1).

    Parameters
    ----------
    patch : str or array_like of int
        A name in ``body.node_sets`` (e.g. ``"wall_patch"``) or point indices.
    """

    patch: object = "wall_patch"

    def faces(self, body):
        """The boundary faces of the patch.

        Parameters
        ----------
        body : Body or FEModel

        Returns
        -------
        nodes : ndarray of int, shape (n_faces, 3) or (n_faces, 6)
            Face nodes (P1: corners; P2: corners then edge nodes).
        integrals : ndarray, shape like `nodes`
            ``int_face N_a dA`` per face node, m^2 (exact on flat faces).
        """
        body = _body_of(body)
        mask = _node_set(body, self.patch, "PatchTraction")
        nodes, I = _face_integrals(body)
        full = mask[nodes].all(axis=1)
        if not full.any():
            raise ValueError(
                f"PatchTraction: no boundary face has all its nodes in the node set "
                f"{self.patch!r} ({int(mask.sum())} nodes)")
        return nodes[full], I[full]

    def area(self, body) -> float:
        """Patch area, m^2 (`body`: Body or FEModel)."""
        return float(self.faces(body)[1].sum())

    def weights(self, body) -> np.ndarray:
        """Nodal weights of the uniform traction.

        Parameters
        ----------
        body : Body or FEModel

        Returns
        -------
        ndarray, shape (n_points,)
            ``int_patch N_a dA / area``, N per N of total force, summing to 1.
        """
        body = _body_of(body)
        nodes, I = self.faces(body)
        w = np.zeros(body.n_points)
        np.add.at(w, nodes.ravel(), I.ravel())
        return w / I.sum()

    def force_vector(self, body, direction) -> np.ndarray:
        """Nodal force vector of a unit total force along `direction`.

        Parameters
        ----------
        body : Body or FEModel
        direction : array_like, shape (3,)
            Normalised here; zero is an error.

        Returns
        -------
        ndarray, shape (n_dofs,)
            N per N of total force, DOF ``3 * node + component``;
            ``F.reshape(-1, 3).sum(axis=0)`` is the unit direction.
        """
        return _force_vector(self.weights(body), direction)


# -- the load -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Load:
    """A separable load ``f(x, t) = F g(t)``.

    Parameters
    ----------
    F : array_like, shape (n_dofs,)
        Nodal force per N of history, N/N (from a spatial part's
        ``force_vector``; any DOF layout the modal basis uses).
    history : Rectangle, HalfSine, Hertz, Haversine, Triangle, Tabulated or PiecewiseLinear
        g(t), N.

    Examples
    --------
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import HalfSine, Load, PointForce
    >>> body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    >>> load = Load.build(body, PointForce((0.5, 0.5, 1.0)), (0, 0, -1),
    ...                   HalfSine(0.0, 1e-3, impulse=1.0))
    >>> load.F.shape, round(float(load.F.sum()), 12)
    ((81,), -1.0)
    """

    F: np.ndarray
    history: object

    def __post_init__(self):
        F = np.array(self.F, dtype=np.float64, copy=True)
        if F.ndim != 1 or F.size == 0 or not np.all(np.isfinite(F)):
            raise ValueError(f"Load F must be a finite 1-D array (n_dofs,), got shape {F.shape}")
        F.setflags(write=False)
        object.__setattr__(self, "F", F)
        if not isinstance(self.history, _HISTORY_TYPES):
            raise TypeError(
                "Load history must be Rectangle, HalfSine, Hertz, Haversine, Triangle, "
                f"Tabulated or PiecewiseLinear, got {type(self.history).__name__}")

    @classmethod
    def build(cls, body, spatial, direction, history) -> "Load":
        """``Load(spatial.force_vector(body, direction), history)``.

        Parameters
        ----------
        body : Body or FEModel
        spatial : PointForce, NodeSetForce or PatchTraction
        direction : array_like, shape (3,)
            Normalised here; zero is an error.
        history : a history (see the class docstring)
        """
        if not hasattr(spatial, "force_vector"):
            raise TypeError(f"spatial must be a PointForce, NodeSetForce or PatchTraction, "
                            f"got {type(spatial).__name__}")
        return cls(spatial.force_vector(body, direction), history)

    @property
    def n_dofs(self) -> int:
        """Length of F."""
        return self.F.size

    def value(self, t) -> np.ndarray:
        """Nodal force at time `t` (scalar, s), shape (n_dofs,), N."""
        return self.F * float(self.history.value(float(t)))

    def scaled(self, factor) -> "Load":
        """The load times `factor`."""
        return Load(self.F, self.history.scaled(factor))

    def shifted(self, dt) -> "Load":
        """The load delayed by `dt` seconds."""
        return Load(self.F, self.history.shifted(dt))


@dataclass(frozen=True)
class WallImpact:
    """The body moving toward -x at `speed` hits a wall at x = min x.

    The wall pushes the patch along +x with a pulse of total impulse
    ``(1 + restitution) m speed`` (m the total mass), so that the rigid
    velocity after the pulse is ``+restitution * speed`` along x (the
    momentum is reversed as asked, whatever the pulse shape and duration).

    Parameters
    ----------
    speed : float
        Approach speed, m/s (> 0).
    restitution : float, optional
        Coefficient of restitution, 0 <= e <= 1 (1: elastic bounce).
    duration : float, optional
        Contact time, s. Default: the bar-wave estimate ``2 L / c`` with L
        the extent of the body along x and ``c = sqrt(E / rho)`` (the
        slowest bar speed among the model's materials): the time a
        compression wave needs to run to the far end and back, the contact
        time of a bar hitting a rigid wall end-on.
    shape : str, optional
        A key of `SHAPES` ("half-sine", "hertz", "haversine", "rectangle",
        "triangle").
    patch : str, optional
        Node set of the contact patch (uniform traction, `PatchTraction`).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.fem import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import WallImpact
    >>> body = box_mesh(1.0, 0.2, 0.2, n=(2, 1, 1), order=2)
    >>> body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0))
    >>> model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    >>> load, v0 = WallImpact(speed=2.0).build(model)
    >>> round(load.history.impulse, 9), round(load.history.duration, 12)  # 2 L / c
    (160.0, 0.063245553203)
    """

    speed: float
    restitution: float = 1.0
    duration: Optional[float] = None
    shape: str = "half-sine"
    patch: str = "wall_patch"

    def __post_init__(self):
        object.__setattr__(self, "speed", _real("WallImpact speed", self.speed, positive=True,
                                                unit="m/s"))
        e = _real("WallImpact restitution", self.restitution)
        if not 0.0 <= e <= 1.0:
            raise ValueError(f"WallImpact restitution must be in [0, 1], got {self.restitution!r}")
        object.__setattr__(self, "restitution", e)
        if self.duration is not None:
            object.__setattr__(self, "duration", _real("WallImpact duration", self.duration,
                                                       positive=True, unit="s"))
        if self.shape not in SHAPES:
            raise ValueError(f"WallImpact shape must be one of {sorted(SHAPES)}, "
                             f"got {self.shape!r}")
        if not isinstance(self.patch, str) or not self.patch:
            raise TypeError(f"WallImpact patch must be a node-set name, got {self.patch!r}")

    @staticmethod
    def default_duration(model) -> float:
        """The bar-wave contact time estimate.

        Parameters
        ----------
        model : FEModel

        Returns
        -------
        float
            ``2 L / c``, s: L the body's extent along x (m), c the slowest bar
            speed ``sqrt(E / rho)`` among the model's materials (m/s).
        """
        L = float(np.ptp(model.body.points[:, 0]))
        c = min(m.c_bar for m in model.materials.values())
        return 2.0 * L / c

    def impulse(self, model) -> float:
        """Total impulse of the wall, ``(1 + restitution) m speed``, N s.

        Parameters
        ----------
        model : FEModel
            Supplies the total mass m, kg.
        """
        return (1.0 + self.restitution) * model.total_mass * self.speed

    def build(self, model):
        """The load and the initial velocity.

        Parameters
        ----------
        model : FEModel

        Returns
        -------
        load : Load
            Uniform traction on the patch along +x, pulse from t = 0.
        v0 : ndarray, shape (n_dofs,)
            ``-speed`` on every x DOF (a rigid translation, in H0), m/s.
        """
        body = _body_of(model)
        if self.patch not in body.node_sets:
            raise KeyError(f"WallImpact patch {self.patch!r} is not a node set of the body; "
                           f"it has {sorted(body.node_sets)}")
        duration = self.duration if self.duration is not None else self.default_duration(model)
        hist = SHAPES[self.shape](0.0, duration, impulse=self.impulse(model))
        F = PatchTraction(self.patch).force_vector(body, (1.0, 0.0, 0.0))
        v0 = np.zeros(3 * body.n_points)
        v0[0::3] = -self.speed
        return Load(F, hist), v0
