"""Spatial distributions ``F(x)`` of the loads: point, node-set and patch forces.

Spatial distributions
---------------------
`PointForce`, `NodeSetForce` and `PatchTraction` give nodal weights
(n_points,) in N per N of total force (they sum to 1), and with a direction
the nodal force vector ``F`` (n_dofs,), DOF ``3 * node + component``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.body import TET10_EDGES, as_body
from ..geometry.validate import boundary_faces
from ..geometry.locate import locate_points
from ..geometry.shape_functions import shape
from ..errors import InputError, InputKeyError

__all__ = ["PointForce", "NodeSetForce", "PatchTraction", "direction_vector"]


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
        raise InputError(f"direction must be 3 finite numbers, got {direction!r}")
    n = float(np.linalg.norm(d))
    if n == 0.0:
        raise InputError(f"direction must be non-zero, got {direction!r}")
    return d / n


# -- geometry helpers -------------------------------------------------------------------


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
            raise InputKeyError(f"{what}: no node set {node_set!r}; the body has "
                           f"{sorted(body.node_sets)}")
        idx = body.node_sets[node_set]
    else:
        idx = np.unique(np.asarray(node_set, dtype=np.int64).ravel())
        if idx.size and (idx[0] < 0 or idx[-1] >= body.n_points):
            raise InputError(f"{what}: node indices must be in 0..{body.n_points - 1}, got "
                             f"min {idx[0]}, max {idx[-1]}")
    if idx.size == 0:
        raise InputError(f"{what}: the node set {node_set!r} is empty")
    mask = np.zeros(body.n_points, dtype=bool)
    mask[idx] = True
    return mask


def _force_vector(weights, direction):
    d = direction_vector(direction)
    return (weights[:, None] * d[None, :]).ravel()


# -- spatial distributions ------------------------------------------------------------------
class _Spatial:
    """Shared part of the spatial distributions: `weights` (n_points,) -> nodal forces."""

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
class PointForce(_Spatial):
    """A concentrated force at a point of the body, consistent nodal loads.

    The nodal weights are the shape functions of the containing cell at the
    point (located by the shared `modalsuper.geometry.locate.locate_points`: Newton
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
            raise InputError(f"PointForce point must be 3 finite coordinates in m, "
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
        body = as_body(body)
        cells, xi = locate_points(body, np.asarray(self.point)[None], names=["PointForce"])
        w = np.zeros(body.n_points)
        np.add.at(w, body.cells[cells[0]], shape(body.order, xi[0]))
        return w


@dataclass(frozen=True)
class NodeSetForce(_Spatial):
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
        body = as_body(body)
        mask = _node_set(body, self.node_set, "NodeSetForce")
        nodes, I = _face_integrals(body)
        inset = mask[nodes]
        touch = inset.any(axis=1)
        w = np.zeros(body.n_points)
        np.add.at(w, nodes[touch][inset[touch]], I[touch][inset[touch]])
        total = w.sum()
        area = I[touch].sum()
        if not touch.any() or not total > 1e-12 * max(area, 1e-300):
            raise InputError(
                f"NodeSetForce: the node set {self.node_set!r} has no surface weight "
                f"({int(touch.sum())} boundary faces touch it, consistent weight {total:.3g} "
                "m^2); include edge nodes of P2 faces or use PatchTraction")
        return w / total


@dataclass(frozen=True)
class PatchTraction(_Spatial):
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
        body = as_body(body)
        mask = _node_set(body, self.patch, "PatchTraction")
        nodes, I = _face_integrals(body)
        full = mask[nodes].all(axis=1)
        if not full.any():
            raise InputError(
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
        body = as_body(body)
        nodes, I = self.faces(body)
        w = np.zeros(body.n_points)
        np.add.at(w, nodes.ravel(), I.ravel())
        return w / I.sum()
