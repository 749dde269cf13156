"""Mesh checks with errors that say what is wrong and how often.

`check_body` is what `load_mesh` and every built-in shape run before they
return a `Body`. `orient_cells` flips negatively oriented cells.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .body import FLIP_PERMUTATION, TET10_EDGES, Body

__all__ = [
    "MeshError",
    "orient_cells",
    "face_components",
    "check_body",
    "p2_jacobian_min",
    "boundary_faces",
    "boundary_nodes",
    "DEGENERATE_QUALITY",
]

from ..tolerances import DEGENERATE_QUALITY  # noqa: E402 (defined in tolerances.py)
from ..errors import ModalsuperError

_FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


class MeshError(ModalsuperError, ValueError):
    """A mesh that cannot be used as an elastic body, with the reason."""


def _signed_volumes(points, cells):
    p = points[cells[:, :4]]
    a, b, c = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
    return np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0


def orient_cells(points, cells):
    """Flip negatively oriented cells.

    Parameters
    ----------
    points : ndarray, shape (n_points, 3)
    cells : ndarray of int, shape (n_cells, 4) or (n_cells, 10), VTK order

    Returns
    -------
    cells : ndarray
        A copy in which every cell with a negative vertex volume has v1 and
        v2 (and the matching edge nodes) swapped.
    n_flipped : int
        How many cells were flipped.
    """
    cells = np.array(cells, dtype=np.int64, copy=True)
    neg = _signed_volumes(np.asarray(points, dtype=np.float64), cells) < 0
    cells[neg] = cells[neg][:, FLIP_PERMUTATION[cells.shape[1]]]
    return cells, int(neg.sum())


def face_components(cells):
    """Label the face-connected pieces of a tetrahedral mesh.

    Two cells are adjacent when they share a whole triangular face; sharing a
    node or an edge is not enough.

    Parameters
    ----------
    cells : ndarray of int, shape (n_cells, >=4)

    Returns
    -------
    n_pieces : int
    labels : ndarray of int, shape (n_cells,)
        Piece number of each cell.
    max_face_use : int
        The largest number of cells sharing one face (2 for a manifold mesh).
    """
    v = np.asarray(cells)[:, :4]
    m = v.shape[0]
    faces = np.sort(v[:, _FACES].reshape(-1, 3), axis=1)
    owner = np.repeat(np.arange(m), 4)
    _, inv, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    inv_sorted, owner_sorted = inv[order], owner[order]
    same = inv_sorted[1:] == inv_sorted[:-1]
    a, b = owner_sorted[:-1][same], owner_sorted[1:][same]
    graph = sp.coo_matrix((np.ones(a.size), (a, b)), shape=(m, m))
    n, labels = connected_components(graph, directed=False)
    return int(n), labels, int(counts.max())


def p2_jacobian_min(points, cells):
    """Smallest Jacobian determinant ratio of curved 10-node cells.

    The determinant of the quadratic map is evaluated at the four vertices,
    the six edge midpoints and the centroid of each cell, divided by the
    determinant of its straight-sided vertex tetrahedron.

    Returns
    -------
    ndarray, shape (n_cells,)
        1 for a straight-sided cell, <= 0 for an inverted one.
    """
    from .shape_functions import tet10_dshape

    pts = np.array(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1],
         [.5, 0, 0], [.5, .5, 0], [0, .5, 0], [0, 0, .5], [.5, 0, .5], [0, .5, .5],
         [.25, .25, .25]], dtype=np.float64)
    x = np.asarray(points)[np.asarray(cells)]  # (m, 10, 3)
    ref = 6.0 * _signed_volumes(points, cells)
    worst = np.full(x.shape[0], np.inf)
    for xi in pts:
        dN = tet10_dshape(xi)  # (10, 3) d N_a / d xi_j
        J = np.einsum("maj,ak->mjk", x, dN)  # dx_j/dxi_k
        worst = np.minimum(worst, np.linalg.det(J) / ref)
    return worst


def check_body(body: Body) -> Body:
    """Raise `MeshError` unless `body` is a usable elastic body.

    Checks, in order: finite coordinates, no orphan nodes, no degenerate
    cells, positive orientation (straight and, for P2, curved), one
    face-connected piece, and no face shared by more than two cells.

    Returns
    -------
    Body
        The same body, for chaining.
    """
    pts, cells = body.points, body.cells
    bad = ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        raise MeshError(
            f"{int(bad.sum())} node(s) have NaN or infinite coordinates "
            f"(first: node {int(np.flatnonzero(bad)[0])})"
        )
    used = np.zeros(body.n_points, dtype=bool)
    used[cells.ravel()] = True
    if not used.all():
        orphans = np.flatnonzero(~used)
        raise MeshError(
            f"{orphans.size} orphan node(s) belong to no cell (first: node {int(orphans[0])}); "
            "load_mesh(..., drop_orphans=True) removes them"
        )
    vol = _signed_volumes(pts, cells)
    v = pts[cells[:, :4]]
    lmax = np.max(
        [np.linalg.norm(v[:, i] - v[:, j], axis=1) for i, j in TET10_EDGES], axis=0
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        quality = np.abs(vol) * 6.0 / lmax**3
    degenerate = ~(quality > DEGENERATE_QUALITY)
    if degenerate.any():
        raise MeshError(
            f"{int(degenerate.sum())} degenerate cell(s) with (nearly) zero volume "
            f"(first: cell {int(np.flatnonzero(degenerate)[0])}, quality "
            f"{quality[degenerate][0]:.3g} < {DEGENERATE_QUALITY:g})"
        )
    if (vol < 0).any():
        raise MeshError(
            f"{int((vol < 0).sum())} negatively oriented cell(s); orient_cells() flips them"
        )
    if body.order == 2:
        jmin = p2_jacobian_min(pts, cells)
        if (jmin <= 0).any():
            raise MeshError(
                f"{int((jmin <= 0).sum())} curved 10-node cell(s) are inverted "
                f"(Jacobian ratio down to {jmin.min():.3g})"
            )
    n, labels, max_use = face_components(cells)
    if max_use > 2:
        raise MeshError(f"a face is shared by {max_use} cells: the mesh is not a manifold")
    if n != 1:
        sizes = np.bincount(labels)
        raise MeshError(
            f"the mesh has {n} face-connected pieces (cells per piece: "
            f"{sorted(sizes.tolist(), reverse=True)[:10]}); a free body must be one piece"
        )
    return body


# For face (a, b, c) of _FACES: VTK edge-node slots of its edges.
_EDGE_SLOT = {tuple(e): 4 + k for k, e in enumerate(TET10_EDGES.tolist())}


def _face_edge_slots():
    out = []
    for a, b, c in _FACES:
        out.append([_EDGE_SLOT[tuple(sorted(p))] for p in ((a, b), (b, c), (a, c))])
    return np.array(out)


_FACE_EDGES = _face_edge_slots()


def boundary_faces(cells) -> tuple[np.ndarray, np.ndarray]:
    """Faces of a tetrahedral mesh that belong to one cell only.

    Parameters
    ----------
    cells : ndarray of int, shape (n_cells, 4) or (n_cells, 10)

    Returns
    -------
    cell : ndarray of int, shape (n_faces,)
        The cell owning each boundary face.
    local : ndarray of int, shape (n_faces,)
        Which face of that cell (0..3; face ``i`` is opposite vertex ``i``).
    """
    v = np.asarray(cells)[:, :4]
    faces = np.sort(v[:, _FACES].reshape(-1, 3), axis=1)
    _, inv, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
    once = np.flatnonzero(counts[inv.ravel()] == 1)
    return once // 4, once % 4


def boundary_nodes(cells) -> np.ndarray:
    """Sorted indices of the nodes on the boundary surface (P2: edge nodes too).

    Parameters
    ----------
    cells : ndarray of int, shape (n_cells, 4) or (n_cells, 10)

    Returns
    -------
    ndarray of int
        Sorted point indices.
    """
    cells = np.asarray(cells)
    c, f = boundary_faces(cells)
    slots = _FACES[f]
    if cells.shape[1] == 10:
        slots = np.concatenate([slots, _FACE_EDGES[f]], axis=1)
    return np.unique(cells[c[:, None], slots])
