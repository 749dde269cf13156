"""Point location in a tetrahedral `Body`: containing cell, reference coordinates, point evaluation.

`locate_points` finds, for every query point, a cell that contains it and
the point's reference coordinates ``xi`` in that cell (barycentrics
``L0 = 1 - xi1 - xi2 - xi3, L1 = xi1, L2 = xi2, L3 = xi3``, as in
`modalsuper.geometry.shape_functions`). `interpolation_matrix` turns point evaluation
of a displacement field into a sparse matrix built once (the style of
scikit-fem's ``CellBasis.probes``). Sensors and loads both use it.

Algorithm
---------
1. **Candidates, never missed.** Every cell gets a bounding sphere that
   provably contains it: centred at the mean of its Bezier control points,
   with the largest distance to them as radius. (A P1 cell is the convex hull
   of its vertices; the quadratic map of a P2 cell is a Bernstein polynomial,
   so the curved cell lies in the convex hull of its Bezier control points:
   the vertices and ``2 m_ij - (v_i + v_j) / 2`` for the edge node ``m_ij``.)
   The radii are inflated to cover the points accepted within `tol` outside
   the cell. Cells are grouped in radius classes (powers of two) with one
   ``scipy.spatial.cKDTree`` of centres each; a ball query of the class's
   largest radius returns every cell of the class whose sphere may contain
   the point, and the exact sphere test removes the rest. So every cell that
   contains a point is a candidate, in graded meshes too.
2. **Inversion.** For each candidate, the straight-sided (vertex
   tetrahedron) barycentric coordinates are the start; Newton iterations on
   the isoparametric map (affine for P1, quadratic for P2, in coordinates
   relative to the cell's first vertex) with a backtracking line search on
   the residual converge when the full Newton step is at most
   `NEWTON_TOL` in every reference coordinate.
3. **Acceptance.** A converged ``xi`` is inside when its smallest
   barycentric coordinate is ``>= -tol`` (default `LOCATE_TOL`). A point on
   a shared face, edge or vertex is inside several cells; the one chosen is
   deterministic: among the accepted cells whose smallest barycentric is
   within `tol` of the largest, the one with the lowest index. ``xi`` is not
   clipped, so ``x(xi) = x`` holds to rounding also for points accepted
   slightly outside a cell.
4. **Outside.** A point in no cell raises `OutsideBodyError` (a
   ``ValueError``) naming the point, its coordinates and its distance to the
   surface: the exact distance to the nearest boundary face triangle of the
   vertex mesh (exact for straight-sided boundaries; for curved P2 boundary
   faces it is the distance to their straight-sided chords).

The search index of a body (spheres, trees; the boundary triangles on first
need) is built once and cached per `Body` object (weakly: it goes with the
body).
"""

from __future__ import annotations

import itertools
import weakref
from numbers import Real

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .._numba import NJIT, njit
from .validate import boundary_faces as _cell_boundary_faces
from .body import TET10_EDGES, Body
from .shape_functions import shape

__all__ = [
    "OutsideBodyError",
    "locate_points",
    "interpolation_matrix",
    "interpolation_matrix_from",
    "boundary_triangles",
    "surface_distance",
    "LOCATE_TOL",
    "NEWTON_TOL",
    "NEWTON_MAXITER",
]

from ..tolerances import LOCATE_TOL  # noqa: E402 (defined in tolerances.py)

from ..tolerances import NEWTON_TOL  # noqa: E402 (defined in tolerances.py)
from ..errors import InputError, InputTypeError, ModalsuperError

#: Newton iterations per (point, cell) pair before giving up.
NEWTON_MAXITER = 50

#: Largest accepted `tol` (a larger one would accept points far outside cells).
_MAX_TOL = 0.1

#: Newton leaves a cell (status 1) when a barycentric drops below this value:
#: the point is then far outside the cell.
_FAR_OUTSIDE = -1.0

#: Newton status codes.
_CONVERGED, _LEFT_CELL, _SINGULAR, _NO_CONVERGENCE = 0, 1, 2, 3

#: Nearest boundary triangles whose exact distance seeds the exact search.
_N_NEAREST_FACES = 8

#: How many outside points an `OutsideBodyError` message lists.
_MAX_LISTED = 5


class OutsideBodyError(ModalsuperError, ValueError):
    """One or more query points lie outside the body.

    Parameters
    ----------
    message : str
        The error message (names every outside point, its coordinates and
        distance to the surface).
    indices, points, distances, names
        Stored as the attributes below (keyword-only).

    Attributes
    ----------
    indices : ndarray of int, shape (n_out,)
        Indices of the outside points among the queried ones.
    points : ndarray, shape (n_out, 3)
        Their coordinates, m.
    distances : ndarray, shape (n_out,)
        Their distances to the body's surface (nearest boundary triangle of
        the vertex mesh), m.
    names : tuple of str or None
        Their names, when the caller named the points.
    """

    def __init__(self, message, *, indices, points, distances, names=None):
        super().__init__(message)
        self.indices = np.asarray(indices)
        self.points = np.asarray(points)
        self.distances = np.asarray(distances)
        self.names = None if names is None else tuple(names)


# -- numba kernel -------------------------------------------------------------
@njit(**NJIT)
def _map_and_jacobian(P, order, xi, X, J):
    """Isoparametric map X(xi) and Jacobian J = dX/dxi of one cell (nodes P, local coords)."""
    L0 = 1.0 - xi[0] - xi[1] - xi[2]
    L1, L2, L3 = xi[0], xi[1], xi[2]
    for d in range(3):
        X[d] = 0.0
        for k in range(3):
            J[d, k] = 0.0
    if order == 1:
        for d in range(3):
            X[d] = L0 * P[0, d] + L1 * P[1, d] + L2 * P[2, d] + L3 * P[3, d]
            for k in range(3):
                J[d, k] = P[k + 1, d] - P[0, d]
        return
    L = (L0, L1, L2, L3)
    # vertices: N_i = L_i (2 L_i - 1), dN_i/dxi_k = (4 L_i - 1) dL_i/dxi_k
    for i in range(4):
        n = L[i] * (2.0 * L[i] - 1.0)
        g = 4.0 * L[i] - 1.0
        for d in range(3):
            X[d] += n * P[i, d]
            if i == 0:
                for k in range(3):
                    J[d, k] -= g * P[0, d]
            else:
                J[d, i - 1] += g * P[i, d]
    # edges (01), (12), (02), (03), (13), (23): N = 4 L_a L_b
    for e in range(6):
        if e == 0:
            a, b = 0, 1
        elif e == 1:
            a, b = 1, 2
        elif e == 2:
            a, b = 0, 2
        elif e == 3:
            a, b = 0, 3
        elif e == 4:
            a, b = 1, 3
        else:
            a, b = 2, 3
        n = 4.0 * L[a] * L[b]
        for d in range(3):
            X[d] += n * P[4 + e, d]
            # d(4 La Lb) = 4 (Lb dLa + La dLb); dL0 = (-1, -1, -1), dLi = e_{i-1}
            for k in range(3):
                dla = -1.0 if a == 0 else (1.0 if k == a - 1 else 0.0)
                dlb = -1.0 if b == 0 else (1.0 if k == b - 1 else 0.0)
                J[d, k] += 4.0 * (L[b] * dla + L[a] * dlb) * P[4 + e, d]


@njit(**NJIT)
def _solve3(A, r, out):
    """Solve A out = r for a 3x3 A by the adjugate; returns det(A)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    if not (det > 0.0 or det < 0.0):
        return det
    c10 = A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]
    c11 = A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]
    c12 = A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]
    c20 = A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]
    c21 = A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]
    c22 = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    out[0] = (c00 * r[0] + c10 * r[1] + c20 * r[2]) / det
    out[1] = (c01 * r[0] + c11 * r[1] + c21 * r[2]) / det
    out[2] = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det
    return det


@njit(**NJIT)
def _invert_pairs(points, cells, order, xq, pair_pt, pair_cell, tol, maxiter):
    """Reference coordinates of points xq[pair_pt] in cells[pair_cell]; (xi, status)."""
    n_pairs = pair_pt.shape[0]
    nn = cells.shape[1]
    xi_out = np.empty((n_pairs, 3))
    status = np.empty(n_pairs, dtype=np.int8)
    P = np.empty((nn, 3))
    T = np.empty((3, 3))
    J = np.empty((3, 3))
    Jn = np.empty((3, 3))
    X = np.empty(3)
    r = np.empty(3)
    rn = np.empty(3)
    y = np.empty(3)
    xi = np.empty(3)
    xt = np.empty(3)
    dxi = np.empty(3)
    for p in range(n_pairs):
        c = pair_cell[p]
        v0 = cells[c, 0]
        for a in range(nn):
            for d in range(3):
                P[a, d] = points[cells[c, a], d] - points[v0, d]
        for d in range(3):
            y[d] = xq[pair_pt[p], d] - points[v0, d]
            for k in range(3):
                T[d, k] = P[k + 1, d]
        # straight-sided barycentric start
        st = _CONVERGED
        if _solve3(T, y, xi) <= 0.0:
            status[p] = _SINGULAR
            xi_out[p, 0] = xi_out[p, 1] = xi_out[p, 2] = np.nan
            continue
        _map_and_jacobian(P, order, xi, X, J)
        res = 0.0
        for d in range(3):
            r[d] = y[d] - X[d]
            res += r[d] * r[d]
        st = _NO_CONVERGENCE
        for _ in range(maxiter):
            if _solve3(J, r, dxi) <= 0.0:
                st = _SINGULAR
                break
            step_max = max(abs(dxi[0]), abs(dxi[1]), abs(dxi[2]))
            if step_max <= tol:
                for k in range(3):
                    xi[k] += dxi[k]
                st = _CONVERGED
                break
            # backtracking line search on |y - X(xi)|
            s = 1.0
            for _ls in range(30):
                for k in range(3):
                    xt[k] = xi[k] + s * dxi[k]
                _map_and_jacobian(P, order, xt, X, Jn)
                res_new = 0.0
                for d in range(3):
                    rn[d] = y[d] - X[d]
                    res_new += rn[d] * rn[d]
                if res_new <= res:
                    break
                s *= 0.5
            for k in range(3):
                xi[k] = xt[k]
                r[k] = rn[k]
                for d in range(3):
                    J[k, d] = Jn[k, d]
            res = res_new
            lmin = min(1.0 - xi[0] - xi[1] - xi[2], xi[0], xi[1], xi[2])
            if lmin < _FAR_OUTSIDE or not np.isfinite(lmin):
                st = _LEFT_CELL
                break
        status[p] = st
        for k in range(3):
            xi_out[p, k] = xi[k]
    return xi_out, status


# -- search index ---------------------------------------------------------------
def _sphere_scale(tol):
    """Factor on a cell's bounding radius that covers points accepted within `tol` outside."""
    # a point with barycentrics L_i >= -tol is a combination of the control
    # points with sum |B| <= (1 + 6 tol)^order, so |x - c| <= that * radius.
    return (1.0 + 6.0 * tol) ** 2 * (1.0 + 1e-12)


class _Index:
    """Bounding spheres and radius-class KD-trees of a body's cells (built once)."""

    def __init__(self, body: Body):
        ctrl = body.points[body.cells]  # (m, nn, 3)
        if body.order == 2:
            ctrl = ctrl.copy()
            ends = ctrl[:, TET10_EDGES]  # (m, 6, 2, 3)
            ctrl[:, 4:] = 2.0 * ctrl[:, 4:] - 0.5 * (ends[:, :, 0] + ends[:, :, 1])
        self.centre = ctrl.mean(axis=1)
        self.radius = np.sqrt(((ctrl - self.centre[:, None]) ** 2).sum(axis=2).max(axis=1))
        del ctrl
        tiny = np.finfo(float).tiny
        klass = np.floor(np.log2(np.maximum(self.radius, tiny))).astype(np.int64)
        self.classes = []
        for k in np.unique(klass):
            idx = np.flatnonzero(klass == k)
            self.classes.append((idx, cKDTree(self.centre[idx]), float(self.radius[idx].max())))
        self._faces = None

    def candidates(self, x, tol):
        """All (point, cell) pairs whose inflated bounding sphere contains the point."""
        scale = _sphere_scale(tol)
        pts, cells = [], []
        for idx, tree, rmax in self.classes:
            hits = tree.query_ball_point(x, rmax * scale, return_sorted=False)
            counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
            flat = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64,
                               count=int(counts.sum()))
            pts.append(np.repeat(np.arange(len(x)), counts))
            cells.append(idx[flat])
        pt, cell = np.concatenate(pts), np.concatenate(cells)
        d2 = ((x[pt] - self.centre[cell]) ** 2).sum(axis=1)
        keep = d2 <= (self.radius[cell] * scale) ** 2
        return pt[keep], cell[keep]

    def faces(self, body):
        """Boundary triangles, their centroids' KD-tree and bounding radii (built on first use)."""
        if self._faces is None:
            tri = boundary_triangles(body)
            v = body.points[tri]
            centre = v.mean(axis=1)
            radius = np.sqrt(((v - centre[:, None]) ** 2).sum(axis=2).max(axis=1))
            self._faces = (tri, cKDTree(centre), radius)
        return self._faces


_INDEX_CACHE: "weakref.WeakKeyDictionary[Body, _Index]" = weakref.WeakKeyDictionary()


def _index(body: Body) -> _Index:
    idx = _INDEX_CACHE.get(body)
    if idx is None:
        idx = _INDEX_CACHE[body] = _Index(body)
    return idx


# -- validation -----------------------------------------------------------------
def _check_body(body):
    if not isinstance(body, Body):
        raise InputTypeError(f"body must be a modalsuper.geometry.Body, got {type(body).__name__}")


def _check_points(x, name="x"):
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (k, 3) (or (3,) for one point), "
                         f"got shape {np.shape(x)}")
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if bad.size:
        raise InputError(f"{name} must be finite; point {bad[0]} is {arr[bad[0]].tolist()}")
    return np.ascontiguousarray(arr)


def _check_tol(tol):
    if isinstance(tol, bool) or not isinstance(tol, Real) or not (0.0 <= tol <= _MAX_TOL):
        raise InputError(f"tol must be a number in [0, {_MAX_TOL}] (barycentric units), "
                         f"got {tol!r}")
    return float(tol)


def _check_names(names, k):
    if names is None:
        return None
    names = tuple(names)
    if len(names) != k:
        raise InputError(f"names must give one name per point ({k}), got {len(names)}")
    return tuple(str(n) for n in names)


# -- public API -------------------------------------------------------------------
def locate_points(body: Body, x, *, tol: float = LOCATE_TOL, names=None):
    """Containing cell and reference coordinates of each query point.

    Parameters
    ----------
    body : Body
        P1 or P2 tetrahedral body (curved P2 cells are handled exactly).
    x : array_like, shape (k, 3) or (3,)
        Query points, m.
    tol : float, optional
        A point is inside a cell when its smallest barycentric coordinate
        there is ``>= -tol`` (dimensionless, default `LOCATE_TOL`; at most
        0.1).
    names : sequence of str, optional
        One name per point, used in error messages (sensor names, say).

    Returns
    -------
    cells : ndarray of int, shape (k,)
        Index of a containing cell (on shared faces, edges and vertices:
        among the cells where the point is deepest, to within `tol`, the
        lowest index).
    xi : ndarray, shape (k, 3)
        Reference coordinates in that cell: ``x = sum_a N_a(xi) p_a`` over the
        cell's nodes ``p_a`` to rounding (Newton converged to `NEWTON_TOL`).

    Raises
    ------
    OutsideBodyError
        A point lies in no cell; the message names each such point (index
        and name), its coordinates and its distance to the surface (m).
    ValueError
        `x` has the wrong shape or non-finite entries, or `tol` is out of range.
    RuntimeError
        Newton failed in a cell whose straight-sided tetrahedron contains the
        point (a badly curved cell); the message names point and cell.

    Examples
    --------
    >>> from modalsuper.geometry import box_mesh
    >>> from modalsuper.geometry.locate import locate_points
    >>> body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    >>> cells, xi = locate_points(body, [[0.5, 0.2, 0.1]])
    >>> cells.shape, xi.shape
    ((1,), (1, 3))
    """
    _check_body(body)
    x = _check_points(x)
    tol = _check_tol(tol)
    names = _check_names(names, len(x))
    k = len(x)
    if k == 0:
        return np.empty(0, dtype=np.int64), np.empty((0, 3))
    index = _index(body)
    pt, cell = index.candidates(x, tol)
    xi, status = _invert_pairs(body.points, body.cells, body.order, x, pt, cell,
                               NEWTON_TOL, NEWTON_MAXITER)
    with np.errstate(invalid="ignore"):
        score = np.min(np.column_stack([1.0 - xi.sum(axis=1), xi]), axis=1)
    ok = (status == _CONVERGED) & (score >= -tol)
    best = np.full(k, -np.inf)
    np.maximum.at(best, pt[ok], score[ok])
    tie = ok & (score >= best[pt] - tol)
    sel = np.flatnonzero(tie)
    sel = sel[np.lexsort((cell[sel], pt[sel]))]
    found_pt, first = np.unique(pt[sel], return_index=True)
    chosen = sel[first]
    out_cells = np.full(k, -1, dtype=np.int64)
    out_xi = np.full((k, 3), np.nan)
    out_cells[found_pt] = cell[chosen]
    out_xi[found_pt] = xi[chosen]
    missing = np.flatnonzero(out_cells < 0)
    if missing.size:
        _raise_not_found(body, x, missing, names, pt, cell, status, tol)
    return out_cells, out_xi


def _straight_inside(body, x, pts, cells, tol):
    """Smallest straight-sided barycentric of x[pts] in cells (vectorised)."""
    v = body.points[body.vertex_cells[cells]]
    T = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]], axis=2)
    lam = np.linalg.solve(T, (x[pts] - v[:, 0])[..., None])[..., 0]
    return np.min(np.column_stack([1.0 - lam.sum(axis=1), lam]), axis=1) >= -tol


def _label(i, names):
    return f"point {i}" + (f" ({names[i]!r})" if names is not None else "")


def _raise_not_found(body, x, missing, names, pt, cell, status, tol):
    failed = np.isin(pt, missing) & (status != _CONVERGED) & (status != _LEFT_CELL)
    if failed.any():
        f = np.flatnonzero(failed)
        hope = f[_straight_inside(body, x, pt[f], cell[f], tol)]
        if hope.size:
            p, c = int(pt[hope[0]]), int(cell[hope[0]])
            why = "singular Jacobian" if status[hope[0]] == _SINGULAR else "no convergence"
            raise RuntimeError(
                f"could not invert the isoparametric map of cell {c} at {_label(p, names)} "
                f"{x[p].tolist()} m ({why} in {NEWTON_MAXITER} Newton iterations); the "
                "cell may be badly curved")
    dist = surface_distance(body, x[missing])
    listed = "; ".join(
        f"{_label(i, names)} at ({x[i, 0]:.6g}, {x[i, 1]:.6g}, {x[i, 2]:.6g}) m is "
        f"{d:.6g} m from the surface"
        for i, d in zip(missing[:_MAX_LISTED], dist[:_MAX_LISTED]))
    more = f" (and {missing.size - _MAX_LISTED} more)" if missing.size > _MAX_LISTED else ""
    n_what = "1 point lies" if missing.size == 1 else f"{missing.size} points lie"
    raise OutsideBodyError(
        f"{n_what} outside the body: {listed}{more}",
        indices=missing, points=x[missing], distances=dist,
        names=None if names is None else [names[i] for i in missing])


def interpolation_matrix(body: Body, x, *, tol: float = LOCATE_TOL, names=None) -> sp.csr_matrix:
    """Sparse point-evaluation matrix of a displacement field at points `x`.

    Parameters
    ----------
    body : Body
    x : array_like, shape (k, 3) or (3,)
        Evaluation points, m (inside the body).
    tol : float, optional
        Inside tolerance, see `locate_points`.
    names : sequence of str, optional
        Point names for error messages.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (3 k, n_dofs)
        Row ``3 i + c`` holds the shape functions of the cell containing
        point ``i`` in the columns ``3 node + c`` (``n_dofs = 3 n_points``);
        ``(A @ u)[3 i + c]`` is component ``c`` of the field ``u`` (any
        unit: m, m/s, m/s²) at point ``i``. Each row sums to 1.

    Raises
    ------
    OutsideBodyError
        A point is outside the body (see `locate_points`).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.geometry import box_mesh
    >>> from modalsuper.geometry.locate import interpolation_matrix
    >>> body = box_mesh(1.0, 1.0, 1.0, n=2, order=1)
    >>> A = interpolation_matrix(body, [[0.3, 0.4, 0.5]])
    >>> u = body.points.ravel()  # the field u(x) = x
    >>> np.allclose(A @ u, [0.3, 0.4, 0.5])
    True
    """
    cells, xi = locate_points(body, x, tol=tol, names=names)
    return interpolation_matrix_from(body, cells, xi)


def interpolation_matrix_from(body: Body, cells, xi) -> sp.csr_matrix:
    """Point-evaluation matrix from located points (the output of `locate_points`).

    Parameters
    ----------
    body : Body
    cells : array_like of int, shape (k,)
        Cell of each point.
    xi : array_like, shape (k, 3)
        Reference coordinates of each point in its cell.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (3 k, n_dofs)
        As `interpolation_matrix`: row ``3 i + c`` holds the shape functions
        ``N_a(xi_i)`` in the columns ``3 node_a + c``.

    Raises
    ------
    ValueError
        Shapes disagree or a cell index is out of range.

    Examples
    --------
    >>> from modalsuper.geometry import box_mesh
    >>> from modalsuper.geometry.locate import interpolation_matrix_from
    >>> body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    >>> interpolation_matrix_from(body, [0], [[0.25, 0.25, 0.25]]).nnz
    30
    """
    _check_body(body)
    cells = np.asarray(cells)
    xi = np.asarray(xi, dtype=np.float64)
    if cells.ndim != 1 or (cells.size and not np.issubdtype(cells.dtype, np.integer)):
        raise InputError(f"cells must be a 1-D integer array, got {cells!r}")
    cells = cells.astype(np.int64)
    if xi.shape != (len(cells), 3) or not np.all(np.isfinite(xi)):
        raise InputError(f"xi must be finite with shape (k, 3) = {(len(cells), 3)}, "
                         f"got shape {xi.shape}")
    if cells.size and (cells.min() < 0 or cells.max() >= body.n_cells):
        raise InputError(f"cells must index 0..{body.n_cells - 1}, got min {cells.min()}, "
                         f"max {cells.max()}")
    k, nn = len(cells), body.cells.shape[1]
    N = shape(body.order, xi).reshape(k, 1, nn)
    nodes = body.cells[cells][:, None, :]
    comp = np.arange(3)[None, :, None]
    cols = (3 * nodes + comp).reshape(-1)
    rows = np.broadcast_to(np.arange(3 * k).reshape(k, 3, 1), (k, 3, nn)).reshape(-1)
    vals = np.broadcast_to(N, (k, 3, nn)).reshape(-1)
    return sp.csr_matrix((vals, (rows, cols)), shape=(3 * k, 3 * body.n_points))


def boundary_triangles(body: Body) -> np.ndarray:
    """Vertex triangles of the boundary faces (faces owned by one cell only).

    Parameters
    ----------
    body : Body

    Returns
    -------
    ndarray of int, shape (n_faces, 3)
        Point indices of the three vertices of each boundary face (edge nodes
        of P2 faces are left out), orientation unspecified. Built on
        `modalsuper.geometry.validate.boundary_faces`.

    Examples
    --------
    >>> from modalsuper.geometry import box_mesh
    >>> from modalsuper.geometry.locate import boundary_triangles
    >>> boundary_triangles(box_mesh(1.0, 1.0, 1.0, n=1)).shape  # 6 squares, 2 each
    (12, 3)
    """
    _check_body(body)
    cell, local = _cell_boundary_faces(body.cells)
    face_verts = np.array([[j for j in range(4) if j != i] for i in range(4)])
    return body.vertex_cells[cell[:, None], face_verts[local]]


def _point_triangle_distance(p, a, b, c):
    """Exact Euclidean distance from points p to triangles (a, b, c), all (n, 3)."""
    def seg(p, a, b):
        ab = b - a
        den = np.einsum("ij,ij->i", ab, ab)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(den > 0, np.einsum("ij,ij->i", p - a, ab) / den, 0.0)
        s = np.clip(s, 0.0, 1.0)
        return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)

    d = np.minimum(np.minimum(seg(p, a, b), seg(p, b, c)), seg(p, c, a))
    e1, e2, w = b - a, c - a, p - a
    n = np.cross(e1, e2)
    nn = np.einsum("ij,ij->i", n, n)
    good = nn > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        # barycentrics of the projection of p onto the plane
        s = np.einsum("ij,ij->i", np.cross(w, e2), n) / nn
        t = np.einsum("ij,ij->i", np.cross(e1, w), n) / nn
        inside = good & (s >= 0) & (t >= 0) & (s + t <= 1)
        plane = np.abs(np.einsum("ij,ij->i", w, n)) / np.sqrt(nn)
    return np.where(inside, np.minimum(plane, d), d)


def surface_distance(body: Body, x) -> np.ndarray:
    """Unsigned distance of points to the body's surface.

    Parameters
    ----------
    body : Body
    x : array_like, shape (k, 3) or (3,)
        Points, m (inside or outside).

    Returns
    -------
    ndarray, shape (k,)
        Exact distance (to rounding) to the nearest boundary triangle of the
        vertex mesh (`boundary_triangles`), m. For curved P2 boundary faces
        this is the distance to their straight-sided chords.

    Examples
    --------
    >>> from modalsuper.geometry import box_mesh
    >>> from modalsuper.geometry.locate import surface_distance
    >>> body = box_mesh(1.0, 0.5, 0.5, n=2)
    >>> round(float(surface_distance(body, [1.3, 0.25, 0.25])[0]), 12)
    0.3
    """
    _check_body(body)
    x = _check_points(x)
    tri, tree, radius = _index(body).faces(body)
    pts = body.points
    k_near = min(_N_NEAREST_FACES, len(tri))
    _, near = tree.query(x, k=k_near)
    near = np.asarray(near).reshape(len(x), k_near)
    rep = np.repeat(np.arange(len(x)), k_near)
    f = near.ravel()
    d = _point_triangle_distance(x[rep], pts[tri[f, 0]], pts[tri[f, 1]], pts[tri[f, 2]])
    seed = d.reshape(len(x), k_near).min(axis=1)
    # every face closer than `seed` has its centroid within seed + its radius
    rmax = float(radius.max())
    out = seed.copy()
    for i, hits in enumerate(tree.query_ball_point(x, seed + rmax)):
        hits = np.asarray(hits, dtype=np.int64)
        if hits.size <= k_near:
            continue
        xi = np.broadcast_to(x[i], (hits.size, 3))
        di = _point_triangle_distance(xi, pts[tri[hits, 0]], pts[tri[hits, 1]],
                                      pts[tri[hits, 2]])
        out[i] = min(out[i], float(di.min()))
    return out
