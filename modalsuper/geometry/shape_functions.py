"""Shape functions of the 4- and 10-node tetrahedron in the VTK node order.

Reference coordinates ``xi = (xi1, xi2, xi3)`` with barycentrics
``L0 = 1 - xi1 - xi2 - xi3, L1 = xi1, L2 = xi2, L3 = xi3``. The 10-node
functions are ``L_i (2 L_i - 1)`` at the vertices and ``4 L_i L_j`` on the
edges ``(0 1), (1 2), (0 2), (0 3), (1 3), (2 3)``.
"""

from __future__ import annotations

import numpy as np

from .body import TET10_EDGES

__all__ = ["tet4_shape", "tet10_shape", "tet4_dshape", "tet10_dshape", "shape", "dshape"]

_EDGES = tuple(tuple(e) for e in TET10_EDGES.tolist())
# d L_i / d xi_k
_DL = np.array([[-1.0, -1.0, -1.0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _bary(xi):
    xi = np.asarray(xi, dtype=np.float64)
    return np.stack([1.0 - xi[..., 0] - xi[..., 1] - xi[..., 2], xi[..., 0], xi[..., 1], xi[..., 2]], axis=-1)


def tet4_shape(xi):
    """Linear shape functions at reference points ``xi`` (..., 3) -> (..., 4)."""
    return _bary(xi)


def tet4_dshape(xi):
    """Reference gradients of the linear shape functions, (4, 3) (constant)."""
    return _DL.copy()


def tet10_shape(xi):
    """Quadratic shape functions at reference points ``xi`` (..., 3) -> (..., 10)."""
    L = _bary(xi)
    vert = L * (2.0 * L - 1.0)
    edge = np.stack([4.0 * L[..., i] * L[..., j] for i, j in _EDGES], axis=-1)
    return np.concatenate([vert, edge], axis=-1)


def tet10_dshape(xi):
    """Reference gradients of the quadratic shape functions at one point, (10, 3)."""
    L = _bary(xi)
    d = np.empty((10, 3))
    for i in range(4):
        d[i] = (4.0 * L[i] - 1.0) * _DL[i]
    for e, (i, j) in enumerate(_EDGES):
        d[4 + e] = 4.0 * (L[i] * _DL[j] + L[j] * _DL[i])
    return d


def shape(order, xi):
    """Shape functions of order 1 or 2 at ``xi``."""
    return tet4_shape(xi) if order == 1 else tet10_shape(xi)


def dshape(order, xi):
    """Reference gradients of order 1 or 2 at one point ``xi``."""
    return tet4_dshape(xi) if order == 1 else tet10_dshape(xi)
