"""A gmsh-free structured box mesher, for fast tests and benchmarks.

`box_mesh` fills the box ``[x0, x0 + L] x [y0, y0 + b] x [z0, z0 + c]`` with
``nx * ny * nz`` hexahedra and splits each into six tetrahedra along its main
diagonal (the Kuhn / Freudenthal split). Every hexahedron is split the same
way, so the split is conforming: the face diagonals of neighbouring
hexahedra coincide. All tetrahedra are positively oriented.

Node numbering: the grid vertices first, ``i + (nx+1) * (j + (ny+1) * k)``
for grid indices ``(i, j, k)`` along ``(x, y, z)``; for ``order=2`` the edge
midpoints follow, in the order of first appearance of their edge in the cell
list. Cells are in the VTK / meshio node order of `modalsuper.geometry.body`.
"""

from __future__ import annotations

from itertools import permutations
from numbers import Integral

import numpy as np

from .body import TET10_EDGES, Body
from ..errors import InputError

__all__ = ["box_mesh", "cells_in_box"]

#: Corners of the unit cube, index = ix + 2 iy + 4 iz.
_CORNERS = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)


def _kuhn_tets():
    """The six tetrahedra of the unit cube along the diagonal 0 -> 7, positively oriented."""
    tets = []
    for perm in permutations(range(3)):
        path = [0]
        for axis in perm:
            path.append(path[-1] + (1 << axis))
        v = _CORNERS[path]
        vol = np.dot(v[1] - v[0], np.cross(v[2] - v[0], v[3] - v[0]))
        if vol < 0:
            path[1], path[2] = path[2], path[1]
        tets.append(path)
    return np.array(tets, dtype=np.int64)


_KUHN = _kuhn_tets()


def _check_positive(name, value):
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a finite length > 0 in metres, got {value!r}")
    return value


def box_mesh(L, b, c, n=(2, 2, 2), order=1, origin=(0.0, 0.0, 0.0)) -> Body:
    """Structured tetrahedral mesh of a rectangular box.

    Parameters
    ----------
    L, b, c : float
        Edge lengths along x, y and z, m (> 0).
    n : int or tuple of 3 int, optional
        Number of hexahedra ``(nx, ny, nz)`` along x, y, z (each >= 1); an
        int is used for all three. Each hexahedron becomes six tetrahedra.
    order : {1, 2}, optional
        1 for 4-node, 2 for 10-node tetrahedra (straight-sided: the edge
        nodes are the exact edge midpoints).
    origin : array_like, shape (3,), optional
        The corner with the smallest coordinates, m.

    Returns
    -------
    Body
        ``(nx+1)(ny+1)(nz+1)`` nodes for P1 (plus one per edge for P2) and
        ``6 nx ny nz`` cells, no regions.

    Examples
    --------
    >>> from modalsuper.geometry.structured import box_mesh
    >>> body = box_mesh(1.0, 0.5, 0.25, n=(2, 1, 1), order=2)
    >>> body.n_cells, body.n_points
    (12, 45)
    >>> round(float(body.signed_volumes().sum()), 12)
    0.125
    """
    L, b, c = (_check_positive(k, v) for k, v in (("L", L), ("b", b), ("c", c)))
    if isinstance(n, Integral):
        n = (n, n, n)
    n = tuple(n)
    if len(n) != 3 or not all(isinstance(k, Integral) and k >= 1 for k in n):
        raise InputError(f"n must be an int >= 1 or three ints >= 1, got {n!r}")
    if order not in (1, 2):
        raise InputError(f"order must be 1 or 2, got {order!r}")
    origin = np.asarray(origin, dtype=np.float64)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise InputError(f"origin must be 3 finite coordinates in metres, got {origin!r}")
    nx, ny, nz = (int(k) for k in n)

    axes = [np.linspace(0.0, length, k + 1) for length, k in ((L, nx), (b, ny), (c, nz))]
    zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    points = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()]) + origin

    def vid(i, j, k):
        return i + (nx + 1) * (j + (ny + 1) * k)

    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    i, j, k = i.ravel(), j.ravel(), k.ravel()
    corners = np.stack(
        [vid(i + (q & 1), j + ((q >> 1) & 1), k + ((q >> 2) & 1)) for q in range(8)], axis=1
    )  # (n_hex, 8)
    cells = corners[:, _KUHN].reshape(-1, 4)  # (6 n_hex, 4)

    if order == 2:
        pairs = np.sort(cells[:, TET10_EDGES].reshape(-1, 2), axis=1)
        uniq, first, inv = np.unique(pairs, axis=0, return_index=True, return_inverse=True)
        # number edges in order of first appearance, for a stable layout
        rank = np.empty(len(uniq), dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(uniq))
        edge_id = rank[inv.ravel()].reshape(-1, 6)
        edges = np.empty_like(uniq)
        edges[rank] = uniq
        mid = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]])
        cells = np.hstack([cells, len(points) + edge_id])
        points = np.vstack([points, mid])
    return Body(points, cells)


def cells_in_box(body: Body, lo, hi) -> np.ndarray:
    """Indices of the cells whose vertex centroid lies in the box ``[lo, hi]``.

    Parameters
    ----------
    body : Body
    lo, hi : array_like, shape (3,)
        Opposite corners of an axis-aligned box, m (``lo <= hi``).

    Returns
    -------
    ndarray of int, shape (k,)
        Sorted cell indices, for ``body.with_regions(insert=...)``.

    Examples
    --------
    >>> from modalsuper.geometry.structured import box_mesh, cells_in_box
    >>> body = box_mesh(1.0, 1.0, 1.0, n=2)
    >>> cells_in_box(body, (0, 0, 0), (0.5, 0.5, 0.5)).size
    6
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(lo > hi):
        raise InputError(f"lo and hi must be 3 coordinates with lo <= hi, got {lo!r}, {hi!r}")
    centroid = body.points[body.vertex_cells].mean(axis=1)
    inside = np.all((centroid >= lo) & (centroid <= hi), axis=1)
    return np.flatnonzero(inside)
