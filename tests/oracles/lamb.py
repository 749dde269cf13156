"""Independent oracle: natural frequencies of a free elastic sphere (Lamb 1882).

A homogeneous isotropic elastic sphere of radius ``R`` with a traction-free
surface has two families of vibration modes, both labelled by the angular
degree ``l`` of a spherical harmonic ``Y_l^m`` and each ``2l + 1``-fold
degenerate (one mode per ``m``):

* **torsional** (toroidal), ``u = curl(r j_l(k r) Y_l^m)``, ``l >= 1``;
* **spheroidal**, ``u = A grad(j_l(h r) Y_l^m) + B curl curl(r j_l(k r) Y_l^m)``,
  ``l >= 0`` (``l = 0`` is the purely radial "breathing" family).

Here ``h = omega / c_p`` and ``k = omega / c_s``.  Everything is expressed in
the dimensionless frequency ``xi = omega R / c_s``; the compressional argument
is ``eta = gamma xi`` with ``gamma = c_s / c_p``.

Derivation of the frequency equations
-------------------------------------
Write a spheroidal/torsional field as ``u = U(r) Y e_r + V(r) r grad Y`` (the
tangential part ``r grad Y`` is the surface gradient of ``Y``).  With
``L = l (l + 1)``:

* ``div u = (U' + 2 U / r - L V / r) Y``,
* ``sigma_rr = lambda div u + 2 mu U'`` (times ``Y``),
* ``sigma_r,tangential = mu (V' - V / r + U / r)`` (times the surface gradient).

Potential part, ``phi = j_l(h r) Y``: ``U = h j_l'(h r)``, ``V = j_l(h r) / r``.
Shear part, ``chi = j_l(k r) Y``, using ``curl curl(r chi) = grad d(r chi)/dr +
k^2 r chi e_r`` and the spherical Bessel equation: ``U = L j_l(k r) / r``,
``V = (j_l(k r) + k r j_l'(k r)) / r``.  Eliminating derivatives with
``x j_l'(x) = l j_l(x) - x j_{l+1}(x)`` and the Bessel equation, the surface
tractions (divided by ``mu / R^2``) are::

    potential:  t_r = [2 l (l - 1) - xi^2] j_l(eta) + 4 eta j_{l+1}(eta)
                t_t = 2 [(l - 1) j_l(eta) - eta j_{l+1}(eta)]
    shear:      t_r = 2 L [(l - 1) j_l(xi) - xi j_{l+1}(xi)]
                t_t = (2 l^2 - 2 - xi^2) j_l(xi) + 2 xi j_{l+1}(xi)

and the spheroidal frequency equation is the 2x2 determinant
``t_r^pot t_t^shear - t_r^shear t_t^pot = 0`` (``l >= 1``).  This agrees,
up to positive factors and the row/column layout, with Sato & Usami (1962)
eq. 2.2.

For ``l = 0`` only ``sigma_rr`` exists; dividing it by ``-4 mu eta^2``
gives the non-singular form ``(K / 4 mu) j_0(eta) - j_2(eta) / 3 = 0``
(``K`` the bulk modulus), which is equivalent to Lamb's
``eta cot eta = 1 - eta^2 (lambda + 2 mu) / (4 mu)``.

The torsional field has ``U = 0``, ``V = j_l(k r)``, so the condition is
``d/dr (j_l(k r) / r) = 0``, i.e. ``xi j_l'(xi) - j_l(xi) =
(l - 1) j_l(xi) - xi j_{l+1}(xi) = 0``.

Rigid-body modes
----------------
``xi = 0`` solves the ``l = 1`` torsional equation (rigid rotation,
``-xi j_2(xi)`` has a triple zero) and the ``l = 1`` spheroidal equation
(rigid translation).  The scan starts at ``xi = 1e-3`` and never brackets
``xi = 0``, so these are excluded; all nonzero ``l = 1`` roots are returned.

Root finding
------------
Each equation is scanned on a uniform grid in ``xi`` (step ``0.01``) for sign
changes of a continuous form: the determinant columns and the torsional
expression are divided by positive, never-vanishing norms (for example
``hypot(j_l, j_{l+1})``), which preserves signs and zeros and keeps values of
order one.  The equations are entire functions of ``xi``, so there are no
poles that could create spurious sign changes.  Sign changes are refined
with :func:`scipy.optimize.brentq` to about 1e-15 relative.  A
local-minimum check of ``|f|`` catches pairs of roots closer together than
one grid step.

Angular degrees are added until two consecutive degrees ``l >= 2`` contribute
no root below the requested limit.  This relies on the lowest root of each
family increasing with ``l`` for ``l >= 2`` (true for the fundamental
``0S_l`` and ``0T_l`` branches), which the self-tests spot-check.

Limitations
-----------
* The spherical Bessel functions are evaluated as ``J_{l+1/2}`` (scipy
  ``jv``) with the common positive factor ``sqrt(pi / 2x)`` dropped, which
  changes no sign or root.  Grid points where both Bessel values fall below
  ``1e-250`` (``xi`` far below ``l``, no roots there) are skipped.
* For ``nu -> -1`` the bulk modulus vanishes and the lowest ``l = 0`` and
  ``l = 1`` spheroidal roots go to zero like ``sqrt(1 + nu)`` (``xi ~ 0.06``
  at ``nu = -0.999``); roots below the scan start ``xi = 1e-3`` (only for
  ``1 + nu`` below about ``1e-7``) would be missed.
* Frequencies are ``f = xi c_s / (2 pi R)`` with ``c_s = sqrt(mu / rho)``,
  ``mu = E / (2 (1 + nu))``.

References
----------
H. Lamb, "On the vibrations of an elastic sphere", Proc. London Math. Soc.
13 (1882) 189-212.
Y. Sato and T. Usami, "Basic study on the oscillation of a homogeneous
elastic sphere, part I", Geophys. Mag. 31 (1962) 15-24.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from scipy.optimize import brentq, minimize_scalar
from scipy.special import jv

__all__ = [
    "SPHEROIDAL",
    "TORSIONAL",
    "expand",
    "frequency_function",
    "lamb_frequencies",
    "material_speeds",
    "xi_roots",
]

SPHEROIDAL = "spheroidal"
TORSIONAL = "torsional"

#: Scan step in ``xi = omega R / c_s``; the smallest root spacing of a single
#: family is of order 1, so this is a factor ~100 finer.
SCAN_STEP = 0.01
#: Start of the scan in ``xi``; keeps the rigid roots at ``xi = 0`` out.
SCAN_START = 1e-3
#: Roots below this ``xi`` are treated as rigid-body (zero) roots.
ZERO_XI = 1e-6
#: Bessel values below this are treated as underflowed (far below any root).
_TINY = 1e-250


# --------------------------------------------------------------------------
# validation and material
# --------------------------------------------------------------------------
def _positive(name, value):
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _poisson(nu):
    if isinstance(nu, bool):
        raise ValueError(f"nu must be a finite number in (-1, 0.5), got {nu!r}")
    try:
        v = float(nu)
    except (TypeError, ValueError):
        raise ValueError(f"nu must be a finite number in (-1, 0.5), got {nu!r}") from None
    if not math.isfinite(v) or not (-1.0 < v < 0.5):
        raise ValueError(f"nu must be a finite number in (-1, 0.5), got {nu!r}")
    return v


def material_speeds(E, nu, rho):
    """Shear and compressional wave speeds of an isotropic solid.

    Parameters
    ----------
    E : float
        Young's modulus (Pa), > 0.
    nu : float
        Poisson ratio, in (-1, 0.5).
    rho : float
        Density (kg/m^3), > 0.

    Returns
    -------
    c_s, c_p : float
        Shear and compressional wave speeds (m/s).

    Raises
    ------
    ValueError
        If a parameter is out of range; the message names it.
    """
    E = _positive("E", E)
    nu = _poisson(nu)
    rho = _positive("rho", rho)
    mu = E / (2.0 * (1.0 + nu))
    c_s = math.sqrt(mu / rho)
    c_p = c_s / _gamma(nu)
    return c_s, c_p


def _bessel_pair(l, x):
    """``(j_l(x), j_{l+1}(x))`` up to one common positive factor.

    Uses ``j_l(x) = sqrt(pi / (2 x)) J_{l+1/2}(x)`` and drops the common
    factor ``sqrt(pi / (2 x))``: every frequency function below is either
    homogeneous of degree 0 in the pair or only its sign matters.  (The raw
    ``jv`` ufunc is ~100x cheaper per scalar call than ``spherical_jn``.)
    """
    return jv(l + 0.5, x), jv(l + 1.5, x)


def _gamma(nu):
    """``c_s / c_p = sqrt((1 - 2 nu) / (2 (1 - nu)))``."""
    return math.sqrt((1.0 - 2.0 * nu) / (2.0 * (1.0 - nu)))


# --------------------------------------------------------------------------
# frequency equations
# --------------------------------------------------------------------------
def frequency_function(family, l, xi, nu):
    """Continuous, sign-preserving form of a free-sphere frequency equation.

    Parameters
    ----------
    family : {"spheroidal", "torsional"}
        Mode family.
    l : int
        Angular degree (``>= 0`` spheroidal, ``>= 1`` torsional).
    xi : float or array_like
        Dimensionless frequency ``omega R / c_s`` (> 0).
    nu : float
        Poisson ratio in (-1, 0.5).

    Returns
    -------
    numpy.ndarray or float
        A function of ``xi`` that is continuous for ``xi > 0``, of order one,
        and vanishes (changing sign) exactly at the roots of the frequency
        equation.  Values may be NaN where the spherical Bessel functions
        underflow (``xi`` far below ``l``, where there are no roots).
    """
    nu = _poisson(nu)
    l = int(l)
    x = np.atleast_1d(np.asarray(xi, dtype=float))
    scalar = np.ndim(xi) == 0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if family == TORSIONAL:
            if l < 1:
                raise ValueError(f"l must be >= 1 for torsional modes, got {l}")
            jl, jl1 = _bessel_pair(l, x)
            out = ((l - 1) * jl - x * jl1) / np.hypot(jl, jl1)
            out[np.hypot(jl, jl1) < _TINY] = np.nan
        elif family == SPHEROIDAL:
            if l < 0:
                raise ValueError(f"l must be >= 0 for spheroidal modes, got {l}")
            eta = _gamma(nu) * x
            if l == 0:
                # sigma_rr / (-4 mu eta^2) = (K / 4 mu) j0(eta) - j2(eta) / 3
                k_over_4mu = (1.0 + nu) / (6.0 * (1.0 - 2.0 * nu))
                # (common positive factor sqrt(pi / 2 eta) dropped)
                out = k_over_4mu * jv(0.5, eta) - jv(2.5, eta) / 3.0
            else:
                L = l * (l + 1)
                pj, pj1 = _bessel_pair(l, eta)
                sj, sj1 = _bessel_pair(l, x)
                pr = (2.0 * l * (l - 1) - x * x) * pj + 4.0 * eta * pj1
                pt = 2.0 * ((l - 1) * pj - eta * pj1)
                sr = 2.0 * L * ((l - 1) * sj - x * sj1)
                st = (2.0 * l * l - 2.0 - x * x) * sj + 2.0 * x * sj1
                # normalise the columns first (no under/overflow in products)
                npot, nsh = np.hypot(pr, pt), np.hypot(sr, st)
                out = (pr / npot) * (st / nsh) - (sr / nsh) * (pt / npot)
                out[(np.hypot(pj, pj1) < _TINY) | (np.hypot(sj, sj1) < _TINY)] = np.nan
        else:
            raise ValueError(f"family must be {SPHEROIDAL!r} or {TORSIONAL!r}, got {family!r}")
    return out[0] if scalar else out


def xi_roots(family, l, nu, xi_max, step=SCAN_STEP):
    """Nonzero roots ``xi = omega R / c_s`` of one frequency equation.

    Parameters
    ----------
    family : {"spheroidal", "torsional"}
        Mode family.
    l : int
        Angular degree.
    nu : float
        Poisson ratio in (-1, 0.5).
    xi_max : float
        Upper limit; all roots in ``(0, xi_max]`` are returned.
    step : float, optional
        Scan step in ``xi``.

    Returns
    -------
    numpy.ndarray
        Sorted roots, refined to about machine precision.  Rigid-body roots
        at ``xi = 0`` are never included.
    """
    nu = _poisson(nu)
    xi_max = float(xi_max)
    if not xi_max > SCAN_START:
        return np.empty(0)

    def f(t):
        return float(frequency_function(family, l, t, nu))

    n_pts = int(math.ceil((xi_max - SCAN_START) / step)) + 2
    x = SCAN_START + step * np.arange(n_pts)
    y = np.asarray(frequency_function(family, l, x, nu), dtype=float)
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    roots = []

    def refine(a, b):
        r = brentq(f, a, b, xtol=1e-15 * max(abs(a), 1.0), rtol=1e-15, maxiter=200)
        roots.append(r)

    for i in range(len(x) - 1):
        if y[i] == 0.0:
            roots.append(x[i])
        elif y[i] * y[i + 1] < 0.0:
            refine(x[i], x[i + 1])
    # Two roots closer than one step: |f| has an interior local minimum
    # without a sign change; look inside for a crossing.
    ay = np.abs(y)
    for i in range(1, len(x) - 1):
        if (
            ay[i] < ay[i - 1]
            and ay[i] <= ay[i + 1]
            and y[i - 1] * y[i] > 0.0
            and y[i] * y[i + 1] > 0.0
        ):
            s = math.copysign(1.0, y[i])
            res = minimize_scalar(
                lambda t: s * f(t),
                bounds=(x[i - 1], x[i + 1]),
                method="bounded",
                options={"xatol": 1e-13},
            )
            if res.fun < 0.0:  # s * f changed sign inside: two roots
                refine(x[i - 1], res.x)
                refine(res.x, x[i + 1])
    r = np.unique(np.asarray(roots, dtype=float))
    r = r[(r > ZERO_XI) & (r <= xi_max)]
    if r.size > 1:  # merge duplicates found twice by the two passes
        keep = np.concatenate(([True], np.diff(r) > 1e-12 * r[1:]))
        r = r[keep]
    return r


def _all_roots(nu, xi_max, step=SCAN_STEP):
    """All ``(xi, family, l)`` with ``0 < xi <= xi_max``, unsorted."""
    out = []
    empty_run = 0
    l = 0
    while True:
        found = 0
        fams = (SPHEROIDAL,) if l == 0 else (SPHEROIDAL, TORSIONAL)
        for fam in fams:
            for r in xi_roots(fam, l, nu, xi_max, step):
                out.append((float(r), fam, l))
                found += 1
        if l >= 2:
            empty_run = empty_run + 1 if found == 0 else 0
            if empty_run >= 2:
                break
        l += 1
    return out


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def lamb_frequencies(R, E, nu, rho, f_max=None, n=None):
    """Natural frequencies of a free homogeneous isotropic elastic sphere.

    Parameters
    ----------
    R : float
        Radius (m), > 0.
    E : float
        Young's modulus (Pa), > 0.
    nu : float
        Poisson ratio, in (-1, 0.5).
    rho : float
        Density (kg/m^3), > 0.
    f_max : float, optional
        Return every mode with frequency ``<= f_max`` (Hz).
    n : int, optional
        Return the lowest distinct frequencies until at least ``n`` modes,
        counting multiplicity, are covered (the last multiplet is complete).
        Exactly one of ``f_max`` and ``n`` must be given.

    Returns
    -------
    list of tuple
        ``(freq_hz, family, l, multiplicity)`` sorted by ascending frequency,
        one entry per distinct nonzero frequency of each ``(family, l)``
        branch; ``family`` is ``"spheroidal"`` or ``"torsional"``,
        ``multiplicity = 2 l + 1``.  The six rigid-body modes (``l = 1``,
        zero frequency) are excluded.

    Raises
    ------
    ValueError
        For out-of-range parameters, or unless exactly one of ``f_max`` and
        ``n`` is given.  The message names the offending parameter.
    """
    R = _positive("R", R)
    c_s, _ = material_speeds(E, nu, rho)
    nu = float(nu)
    if (f_max is None) == (n is None):
        raise ValueError("exactly one of f_max and n must be given")
    to_hz = c_s / (2.0 * math.pi * R)

    def package(roots):
        roots = sorted(roots, key=lambda t: (t[0], t[1], t[2]))
        return [(xi * to_hz, fam, l, 2 * l + 1) for xi, fam, l in roots]

    if f_max is not None:
        f_max = _positive("f_max", f_max)
        xi_max = f_max / to_hz
        roots = [t for t in _all_roots(nu, xi_max) if t[0] * to_hz <= f_max]
        return package(roots)

    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    n = int(n)
    xi_max = 4.0
    while True:
        roots = sorted(_all_roots(nu, xi_max), key=lambda t: (t[0], t[1], t[2]))
        if sum(2 * l + 1 for _, _, l in roots) >= n:
            break
        xi_max *= 1.5
    out, count = [], 0
    for t in roots:
        out.append(t)
        count += 2 * t[2] + 1
        if count >= n:
            break
    return package(out)


def expand(freqs):
    """Flatten multiplicities into one frequency per mode.

    Parameters
    ----------
    freqs : list of tuple
        Output of :func:`lamb_frequencies`.

    Returns
    -------
    numpy.ndarray
        Sorted 1-D array with each frequency repeated ``multiplicity`` times.
    """
    if len(freqs) == 0:
        return np.empty(0)
    f = np.array([t[0] for t in freqs], dtype=float)
    m = np.array([t[3] for t in freqs], dtype=int)
    return np.sort(np.repeat(f, m))
