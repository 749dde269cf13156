"""Peaks of a 1-D array by height, distance and prominence: `scipy.signal.find_peaks`'s rules.

`find_peaks` gives the peaks and prominences that ``scipy.signal.find_peaks(x,
height=, distance=, prominence=)`` gives (the same local maxima with flat tops
at their middle sample, the same removal of the lower of two peaks closer than
`distance`, the same prominences with an unbounded window), checked against it
in tests/test_spectra.py. It exists because importing scipy.signal takes
0.6 s (it imports scipy.stats, scipy.integrate and scipy.ndimage and parses
docstrings), a quarter of ``modalsuper demo``'s start-up, for the one function
the spectra need.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import NJIT, njit

__all__ = ["find_peaks"]


@njit(**NJIT)
def _local_maxima(x):
    """Local maxima of x (flat tops: their middle sample, the lower middle of an even one)."""
    out = np.empty(x.size // 2 + 1, dtype=np.int64)
    m = 0
    i = 1
    i_max = x.size - 1
    while i < i_max:
        if x[i - 1] < x[i]:
            i_ahead = i + 1
            while i_ahead < i_max and x[i_ahead] == x[i]:
                i_ahead += 1
            if x[i_ahead] < x[i]:
                out[m] = (i + i_ahead - 1) // 2
                m += 1
                i = i_ahead
        i += 1
    return out[:m]


@njit(**NJIT)
def _keep_apart(peaks, order, distance):
    """Peaks kept, highest first, removing those closer than `distance` samples to a kept one.

    `order`: the peaks by increasing height (``np.argsort`` of their heights)."""
    n = peaks.size
    keep = np.ones(n, dtype=np.bool_)
    for i in range(n - 1, -1, -1):
        j = order[i]
        if not keep[j]:
            continue
        k = j - 1
        while 0 <= k and peaks[j] - peaks[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < n and peaks[k] - peaks[j] < distance:
            keep[k] = False
            k += 1
    return keep


@njit(**NJIT)
def _prominences(x, peaks):
    """Height of each peak above the higher of its two bases (the lowest sample on each side
    before a higher one, or the array's end)."""
    out = np.empty(peaks.size)
    for p in range(peaks.size):
        peak = peaks[p]
        top = x[peak]
        left = top
        i = peak
        while i >= 0 and x[i] <= top:
            if x[i] < left:
                left = x[i]
            i -= 1
        right = top
        i = peak
        while i < x.size and x[i] <= top:
            if x[i] < right:
                right = x[i]
            i += 1
        out[p] = top - max(left, right)
    return out


def find_peaks(x, *, prominence, height=None, distance=None):
    """Peaks of `x` and their prominences, as ``scipy.signal.find_peaks`` finds them.

    Parameters
    ----------
    x : array_like, shape (n,)
        Finite values.
    prominence : float
        Smallest prominence kept (units of `x`).
    height : float, optional
        Smallest peak value kept.
    distance : float, optional
        Smallest distance between peaks, samples (>= 1): of two closer peaks
        the lower goes.

    Returns
    -------
    peaks : ndarray of int, shape (k,)
        Increasing indices.
    prominences : ndarray, shape (k,)

    Examples
    --------
    >>> peaks, prom = find_peaks([0.0, 2.0, 1.0, 1.0, 3.0, 3.0, 0.0], prominence=0.5)
    >>> peaks.tolist(), prom.tolist()
    ([1, 4], [1.0, 3.0])
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    peaks = _local_maxima(x)
    if height is not None:
        peaks = peaks[height <= x[peaks]]
    if distance is not None:
        peaks = peaks[_keep_apart(peaks, np.argsort(x[peaks]), math.ceil(distance))]
    prom = _prominences(x, peaks)
    keep = prominence <= prom
    return peaks[keep], prom[keep]
