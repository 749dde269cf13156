"""Jacobi elliptic functions and Legendre's third integral, accurate up to the separatrix m = 1.

The torque-free rotation (`modalsuper.floating.rotation`) needs sn, cn, dn of a
parameter m that may be as close to 1 as the initial data put it (a body spun
near its intermediate axis), and the incomplete integral of the third kind
along the motion. Written in terms of m, these lose accuracy as m -> 1: the
parameter itself cannot hold its distance ``m1 = 1 - m`` from the separatrix
to better than 1e-16 absolute, and `scipy.special.ellipj` switches to a
first-order expansion for ``m1 < 1e-9``. Here every function takes the
complementary parameter `m1` as an independent, accurate input:

- `jacobi(u, m, m1)`: sn, cn, dn for any real u. The argument is reduced
  modulo 2K (``K = ellipkm1(m1)``); below ``m1 = JACOBI_LANDEN_M1`` (in
  `modalsuper.tolerances`) descending Landen transformations, written in the
  complementary modulus k' = sqrt(m1) (which each step maps to
  ``2 sqrt(k') / (1 + k')`` without cancellation), carry the evaluation to a
  parameter where `scipy.special.ellipj` is accurate. At ``m1 == 0`` (the
  separatrix) the functions are tanh, sech, sech.
- `jacobi_inverse(sn, cn, m, m1)`: the u in (-2K, 2K] with those sn and cn,
  through Carlson's `scipy.special.elliprf`.
- `jacobi_pi(u, n, m, m1)`: sn, cn, dn and ``Pi(n; am u | m) = int_0^u dv /
  (1 - n sn^2(v | m))`` for any real u and n < 1, through Carlson's
  `scipy.special.elliprj`: on the reduced argument r in [-K, K], ``Pi = r + (n/3)
  sn^3 R_J(cn^2, dn^2, 1, 1 - n sn^2)``, plus whole periods ``2 j Pi(n | m)``
  added exactly (`complete_pi`). At m1 == 0 the elementary closed form.

Accuracy (tests/test_floating_rotation.py, against mpmath at 30 digits and more):
a few 1e-16 absolute in sn, cn, dn and a few 1e-16 relative in Pi from m1 = 1
down to m1 = 1e-200 and at m1 = 0.

>>> import numpy as np
>>> sn, cn, dn = jacobi(np.array([0.0, 1.0]), 1.0 - 1e-20, 1e-20)
>>> np.allclose([sn[1], cn[1], dn[1]], [np.tanh(1.0), 1 / np.cosh(1.0), 1 / np.cosh(1.0)])
True
"""

from __future__ import annotations

import numpy as np
from scipy.special import ellipj, ellipkm1, elliprc, elliprf, elliprj

from .. import tolerances as tol
from ..errors import InputError

__all__ = ["jacobi", "jacobi_inverse", "jacobi_pi", "complete_pi", "quarter_period"]


def _parameters(m, m1):
    """(m, m1) as floats in [0, 1] with m1 the accurate one (1 - m when not given)."""
    m = float(m)
    m1 = 1.0 - m if m1 is None else float(m1)
    if not (0.0 <= m <= 1.0 and 0.0 <= m1 <= 1.0 and abs(m + m1 - 1.0) <= 1e-12):
        raise InputError(f"the parameter m must be in [0, 1] with m1 = 1 - m, got m = {m!r}, "
                         f"m1 = {m1!r}")
    return m, m1


def quarter_period(m1):
    """The quarter period K(m) from the complementary parameter, exact near m = 1.

    Parameters
    ----------
    m1 : float
        Complementary parameter ``1 - m``, in (0, 1].

    Returns
    -------
    float
        ``K = int_0^(pi/2) dtheta / sqrt(1 - m sin^2 theta)`` (`scipy.special.ellipkm1`).

    Examples
    --------
    >>> round(quarter_period(1.0), 15) == round(np.pi / 2, 15)
    True
    """
    return float(ellipkm1(m1))


#: `scipy.special.elliprj` loses accuracy (1e-3 relative) when the product of its two small
#: arguments underflows (x y below ~1e-310: cn^2 and dn^2 at m1 < 1e-155 near the quarter
#: period). One duplication step first (Carlson; DLMF 19.26.20) raises both to at least
#: max(x, y)^(1/2).
_RJ_SMALL_PRODUCT = 1e-250


def _rj(x, y, z, p):
    """Carlson's R_J(x, y, z, p) for x, y >= 0, z, p > 0 (arrays), robust to tiny x y."""
    x, y, z, p = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, y, z, p)))
    out = np.asarray(elliprj(x, y, z, p), dtype=np.float64)
    bad = x * y < _RJ_SMALL_PRODUCT
    if np.any(bad):
        x, y, z, p = x[bad], y[bad], z[bad], p[bad]
        sx, sy, sz, sp = np.sqrt(x), np.sqrt(y), np.sqrt(z), np.sqrt(p)
        lam = sx * sy + sy * sz + sz * sx
        d = (sp + sx) * (sp + sy) * (sp + sz)
        delta = (p - x) * (p - y) * (p - z)
        out = out.copy()
        out[bad] = (2.0 * elliprj(x + lam, y + lam, z + lam, p + lam)
                    + 6.0 * elliprc(d * d, d * d + delta))
    return out


def _reduce(u, K):
    """u = 2 K j + r with r in [-K, K]; returns (j, r, (-1)^j)."""
    j = np.rint(u / (2.0 * K))
    r = u - (2.0 * K) * j
    sign = 1.0 - 2.0 * np.mod(j, 2.0)
    return j, r, sign


def _jacobi_reduced(r, m, m1):
    """sn, cn, dn of r in [-K, K] (no reduction); m1 > 0."""
    if m == 0.0:
        return np.sin(r), np.cos(r), np.ones_like(r)
    kp = np.sqrt(m1)
    steps = []
    z = r
    while kp * kp < tol.JACOBI_LANDEN_M1:
        k1 = (1.0 - kp) / (1.0 + kp)          # the smaller modulus
        one_minus_k1 = 2.0 * kp / (1.0 + kp)  # 1 - k1 without cancellation
        steps.append((k1, one_minus_k1))
        z = z / (1.0 + k1)
        kp = 2.0 * np.sqrt(kp) / (1.0 + kp)   # its complementary modulus
    sn, cn, dn, _ = ellipj(z, 1.0 - kp * kp)
    for k1, one_minus_k1 in reversed(steps):
        den = 1.0 + k1 * sn * sn
        sn, cn, dn = (1.0 + k1) * sn / den, cn * dn / den, (one_minus_k1 + k1 * cn * cn) / den
    return sn, cn, dn


def jacobi(u, m, m1=None):
    """Jacobi elliptic functions sn, cn, dn, accurate up to and at m = 1.

    Parameters
    ----------
    u : array_like
        Argument (any real values, any shape).
    m : float
        Parameter in [0, 1].
    m1 : float, optional
        Complementary parameter ``1 - m``, given independently so that it keeps
        its relative accuracy near m = 1 (default ``1 - m``).

    Returns
    -------
    sn, cn, dn : ndarray
        Same shape as `u`.

    Examples
    --------
    >>> sn, cn, dn = jacobi([0.3], 0.0)
    >>> bool(sn[0] == np.sin(0.3) and cn[0] == np.cos(0.3) and dn[0] == 1.0)
    True
    """
    m, m1 = _parameters(m, m1)
    u = np.asarray(u, dtype=np.float64)
    if m1 == 0.0:
        e = np.exp(-np.abs(u))
        sech = 2.0 * e / (1.0 + e * e)  # no overflow of cosh
        return np.tanh(u), sech, sech.copy()
    _, r, sign = _reduce(u, quarter_period(m1))
    sn, cn, dn = _jacobi_reduced(r, m, m1)
    return sign * sn, sign * cn, dn


def jacobi_inverse(sn, cn, m, m1=None):
    """The argument u in (-2K, 2K] (all of R at m = 1) with sn(u) = `sn` and cn(u) = `cn`.

    Parameters
    ----------
    sn, cn : array_like
        Values on the unit circle (``sn^2 + cn^2 = 1``; normalised here). At
        m = 1 `cn` must be > 0 (sech is positive).
    m : float
        Parameter in [0, 1].
    m1 : float, optional
        Complementary parameter ``1 - m`` (default ``1 - m``).

    Returns
    -------
    u : ndarray
        ``F(am | m)`` with ``am = atan2(sn, cn)``: through Carlson's
        ``sn R_F(cn^2, m1 + m cn^2, 1)`` and ``F(pi - phi) = 2K - F(phi)``.

    Examples
    --------
    >>> u = jacobi_inverse(*jacobi([2.5], 0.7)[:2], 0.7)
    >>> round(float(u[0]), 14)
    2.5
    """
    m, m1 = _parameters(m, m1)
    x = np.asarray(sn, dtype=np.float64)
    y = np.asarray(cn, dtype=np.float64)
    h = np.hypot(x, y)
    x, y = x / h, y / h
    if m1 == 0.0:
        if np.any(y <= 0):
            raise InputError(f"at m = 1, cn = sech(u) must be > 0, got {cn!r}")
        return np.arcsinh(x / y)
    f = x * elliprf(y * y, m1 + m * y * y, 1.0)
    two_k = 2.0 * quarter_period(m1)
    return np.where(y >= 0, f, np.where(x >= 0, two_k, -two_k) - f)


def complete_pi(n, m, m1=None):
    """Complete elliptic integral of the third kind Pi(n | m), for n < 1 and m < 1.

    Parameters
    ----------
    n : float
        Characteristic, < 1.
    m : float
        Parameter in [0, 1).
    m1 : float, optional
        Complementary parameter ``1 - m`` (> 0; default ``1 - m``).

    Returns
    -------
    float
        ``Pi(n | m) = K + (n / 3) R_J(0, m1, 1, 1 - n)``.

    Examples
    --------
    >>> bool(abs(complete_pi(-0.5, 0.0) - np.pi / (2 * np.sqrt(1.5))) < 1e-15)
    True
    """
    m, m1 = _parameters(m, m1)
    n = float(n)
    if not n < 1.0:
        raise InputError(f"the characteristic n must be < 1, got {n!r}")
    if m1 == 0.0:
        raise InputError("Pi(n | m) is infinite at m = 1 (m1 = 0)")
    K = quarter_period(m1)
    return K if n == 0.0 else K + n / 3.0 * float(elliprj(0.0, m1, 1.0, 1.0 - n))


def jacobi_pi(u, n, m, m1=None):
    """sn, cn, dn and the incomplete third integral ``Pi(n; am u | m)`` for any real u.

    Parameters
    ----------
    u : array_like
        Argument (any real values, any shape).
    n : float
        Characteristic, < 1.
    m : float
        Parameter in [0, 1].
    m1 : float, optional
        Complementary parameter ``1 - m`` (default ``1 - m``).

    Returns
    -------
    sn, cn, dn : ndarray
        Same shape as `u`.
    pi : ndarray
        ``int_0^u dv / (1 - n sn^2(v | m))``, same shape as `u`: quasi-periodic,
        ``pi(u + 2K) = pi(u) + 2 Pi(n | m)``.

    Examples
    --------
    >>> sn, cn, dn, pi = jacobi_pi([1.0], -2.0, 0.0)
    >>> ref = np.arctan(np.sqrt(3.0) * np.tan(1.0)) / np.sqrt(3.0)  # int_0^1 dv / (1 + 2 sin^2 v)
    >>> bool(abs(pi[0] - ref) < 1e-15)
    True
    """
    m, m1 = _parameters(m, m1)
    n = float(n)
    if not n < 1.0:
        raise InputError(f"the characteristic n must be < 1, got {n!r}")
    u = np.asarray(u, dtype=np.float64)
    if m1 == 0.0:
        sn, cn, dn = jacobi(u, m, m1)
        if n == 0.0:
            return sn, cn, dn, u.copy()
        # int dt / ((1 - n t^2)(1 - t^2)) with t = tanh v, by partial fractions
        s = np.sqrt(abs(n))
        rest = np.arctan(s * sn) if n < 0 else -np.arctanh(s * sn)
        return sn, cn, dn, (u + s * rest) / (1.0 - n)
    j, r, sign = _reduce(u, quarter_period(m1))
    sn, cn, dn = _jacobi_reduced(r, m, m1)
    if n == 0.0:
        return sign * sn, sign * cn, dn, u.copy()
    per_half_period = n / 3.0 * float(elliprj(0.0, m1, 1.0, 1.0 - n))  # Pi(n|m) - K
    pi = u + 2.0 * j * per_half_period + n / 3.0 * sn ** 3 * _rj(cn * cn, dn * dn, 1.0,
                                                                1.0 - n * sn * sn)
    return sign * sn, sign * cn, dn, pi
