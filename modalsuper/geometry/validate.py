"""Mesh checks with errors that say what is wrong and how often.

`check_body` is what `load_mesh` and every built-in shape run before they
return a `Body`. `orient_cells` flips negatively oriented cells.
`find_coincident_nodes` finds nodes that lie on top of each other (an
unmerged export: the mesh is silently cracked there) and
`merge_coincident_nodes` merges them.

An export that wrote every node twice, the cells taking either copy (the
body falls apart into cells that share no node), is refused, then merged:

>>> import numpy as np
>>> from modalsuper.geometry.structured import box_mesh
>>> clean = box_mesh(1.0, 0.5, 0.5, n=(2, 1, 1))
>>> copy = clean.n_points * (np.arange(clean.n_cells) % 2)[:, None]
>>> shattered = Body(np.vstack([clean.points, clean.points]), clean.cells + copy)
>>> try:
...     check_body(shattered)
... except MeshError as exc:
...     print(str(exc)[:44])
12 node(s) coincide with another node (dista
>>> merged = merge_coincident_nodes(shattered)
>>> merged.n_merged, merged.body.n_points == clean.n_points
(12, True)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .body import FLIP_PERMUTATION, TET10_EDGES, Body, MeshError, _xyz

__all__ = [
    "MeshError",
    "find_coincident_nodes",
    "coincident_tolerance",
    "merge_coincident_nodes",
    "Merged",
    "orient_cells",
    "face_components",
    "check_body",
    "p2_jacobian_min",
    "boundary_faces",
    "boundary_nodes",
    "DEGENERATE_QUALITY",
    "COINCIDENT_NODE_RTOL",
]

from ..tolerances import COINCIDENT_NODE_RTOL, DEGENERATE_QUALITY  # noqa: E402
from ..errors import InputError, InputTypeError  # noqa: E402

_FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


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


def find_coincident_nodes(points, tol: float) -> np.ndarray:
    """Group the nodes that lie within `tol` of each other.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
        Finite node coordinates, m.
    tol : float
        Largest distance, m, at which two nodes count as one (> 0). Groups
        are closed transitively (a chain of near neighbours is one group).

    Returns
    -------
    ndarray of int, shape (n_points,)
        ``rep[i]`` is the smallest index of the nodes in the group of node
        ``i``; ``rep[i] == i`` for a node that coincides with no other one.
        The duplicates are ``np.flatnonzero(rep != np.arange(n_points))``.

    Notes
    -----
    A k-d tree (`scipy.spatial.cKDTree`) finds the pairs; 100 000 nodes take
    a few tens of milliseconds.

    Examples
    --------
    >>> import numpy as np
    >>> pts = [[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 1e-12], [1.0, 0, 0]]
    >>> find_coincident_nodes(pts, 1e-9)
    array([0, 1, 0, 1])
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n_points, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError("points must be finite to look for coincident nodes (NaN or inf found)")
    tol = float(tol)
    if not (np.isfinite(tol) and tol > 0):
        raise InputError(f"tol must be a finite distance > 0 in metres, got {tol!r}")
    n = pts.shape[0]
    pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    if pairs.size == 0:
        return np.arange(n, dtype=np.int64)
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    first = np.full(labels.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n, dtype=np.int64))
    return first[labels]


def coincident_tolerance(body: Body) -> float:
    """The distance, m, below which `check_body` calls two nodes coincident.

    ``COINCIDENT_NODE_RTOL`` times the median length of the cells' vertex
    edges (the typical element size; on a large mesh, of an evenly spaced
    sample of 50 000 cells).

    Parameters
    ----------
    body : Body

    Returns
    -------
    float

    Examples
    --------
    >>> from modalsuper.geometry.structured import box_mesh
    >>> tol = coincident_tolerance(box_mesh(1.0, 1.0, 1.0, n=1))
    >>> round(tol / COINCIDENT_NODE_RTOL, 6)      # edges 1, 1, 1, √2, √2, √3: median (1 + √2) / 2
    1.207107
    """
    cells = body.vertex_cells
    cells = cells[::max(1, cells.shape[0] // 50_000)]
    v = body.points[cells]
    edges = np.linalg.norm(v[:, TET10_EDGES[:, 0]] - v[:, TET10_EDGES[:, 1]], axis=2)
    return float(COINCIDENT_NODE_RTOL * np.median(edges))


class Merged(NamedTuple):
    """What `merge_coincident_nodes` did: the new body and the counts."""

    body: Body
    #: Nodes removed because they coincided with a node of lower index.
    n_merged: int
    #: Cells removed because, after merging, they repeated another cell.
    n_duplicate_cells: int
    #: The distance used, m.
    tol: float


def merge_coincident_nodes(body: Body, tol: float | None = None) -> Merged:
    """Merge the nodes that coincide (an unmerged export, a crack) and renumber.

    Parameters
    ----------
    body : Body
    tol : float, optional
        Largest distance, m, at which two nodes are one; default
        `coincident_tolerance(body)`.

    Returns
    -------
    Merged
        ``(body, n_merged, n_duplicate_cells, tol)``. Every group of
        coincident nodes keeps its lowest-index node; the cells, node sets
        and regions are renumbered; cells that become copies of another
        cell (a mesh exported twice) are dropped. The body is returned
        unchanged (``n_merged == 0``) when nothing coincides.

    Raises
    ------
    MeshError
        Two nodes of one cell coincide: merging would collapse the cell (the
        cell is degenerate; merging cannot repair it).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.geometry.structured import box_mesh
    >>> b = box_mesh(1.0, 1.0, 1.0, n=1)
    >>> twice = Body(np.vstack([b.points, b.points]), b.cells + b.n_points)
    >>> m = merge_coincident_nodes(twice)      # the first copy is orphaned: it goes
    >>> m.n_merged, m.body.n_points, m.n_duplicate_cells
    (8, 8, 0)
    """
    if not isinstance(body, Body):
        raise InputTypeError(f"body must be a Body, got {type(body).__name__}")
    tol = coincident_tolerance(body) if tol is None else tol
    rep = find_coincident_nodes(body.points, tol)
    n = body.n_points
    merged = rep != np.arange(n)
    if not merged.any():
        return Merged(body, 0, 0, float(tol))
    cells = rep[body.cells]
    srt = np.sort(cells, axis=1)
    collapsed = np.flatnonzero((srt[:, 1:] == srt[:, :-1]).any(axis=1))
    if collapsed.size:
        c = int(collapsed[0])
        raise MeshError(
            f"merging coincident nodes would collapse {collapsed.size} cell(s) (first: cell {c}, "
            f"nodes {body.cells[c].tolist()}): nodes of one cell lie within {tol:.3g} m of each "
            "other, the cells are degenerate"
        )
    # a node survives unless it was merged into another: orphans that coincide with
    # nothing stay (and check_body still reports them)
    keep = ~merged
    new = np.cumsum(keep) - 1
    new_of = new[rep]                                # every old node -> its new index
    cells = new_of[body.cells]
    _, first, inverse = np.unique(np.sort(cells[:, :4], axis=1), axis=0,
                                  return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    n_dup = body.n_cells - first.size
    regions = dict(body.regions)
    if n_dup:
        kept = np.sort(first)                        # keep each cell's first copy, in order
        slot = np.empty(body.n_cells, dtype=np.int64)
        slot[kept] = np.arange(kept.size)
        cell_of = slot[first[inverse]]               # old cell -> index of its kept copy
        cells = cells[kept]
        regions = {k: np.unique(cell_of[v]) for k, v in regions.items()}
    node_sets = {k: np.unique(new_of[v]) for k, v in body.node_sets.items()}
    out = Body(body.points[keep], cells, regions=regions, landmarks=dict(body.landmarks),
               node_sets=node_sets)
    return Merged(out, int(merged.sum()), int(n_dup), float(tol))


def _coincident_message(body: Body, rep: np.ndarray, tol: float) -> str:
    dup = np.flatnonzero(rep != np.arange(body.n_points))
    used = np.zeros(body.n_points, dtype=bool)
    used[body.cells.ravel()] = True
    grouped = np.zeros(body.n_points, dtype=bool)
    grouped[dup] = grouped[rep[dup]] = True
    n_orphan = int((grouped & ~used).sum())
    where = ", ".join(_xyz(body.points[i]) for i in dup[:3]) + (", ..." if dup.size > 3 else "")
    return (
        f"{dup.size} node(s) coincide with another node (distance <= {tol:.3g} m, "
        f"{COINCIDENT_NODE_RTOL:g} x the median edge length), first at {where}"
        + (f"; {n_orphan} of the coincident nodes belong to no cell" if n_orphan else "")
        + ": an unmerged export (the mesh is cracked there); merge them with --merge-nodes "
        "(modalsuper modes, run), [body] merge_nodes = true, load_mesh(path, merge=True) or "
        "merge_coincident_nodes(body)"
    )


def check_body(body: Body) -> Body:
    """Raise `MeshError` unless `body` is a usable elastic body.

    Checks, in order: no coincident nodes (`find_coincident_nodes` at
    `coincident_tolerance`), no orphan nodes, no degenerate cells, positive
    orientation (straight and, for P2, curved), one face-connected piece,
    and no face shared by more than two cells. (Finite coordinates and
    index ranges are checked when the `Body` is made.)

    Returns
    -------
    Body
        The same body, for chaining.
    """
    pts, cells = body.points, body.cells
    tol = coincident_tolerance(body)
    rep = find_coincident_nodes(pts, tol)
    if (rep != np.arange(body.n_points)).any():
        raise MeshError(_coincident_message(body, rep, tol))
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
