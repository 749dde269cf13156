"""The `Body`: a tetrahedral mesh with named regions, landmarks and node sets.

Conventions (fixed for the whole package)
-----------------------------------------
- ``points`` has shape ``(n_points, 3)`` (meshio's layout, not scikit-fem's
  ``(3, n)``); coordinates in metres.
- ``cells`` has shape ``(n_cells, 4)`` (linear tetrahedra, P1) or
  ``(n_cells, 10)`` (quadratic tetrahedra, P2) in the VTK / meshio node order:
  the vertices ``v0, v1, v2, v3`` first, then the edge nodes on the edges
  ``(v0 v1), (v1 v2), (v0 v2), (v0 v3), (v1 v3), (v2 v3)``.
- Every cell is positively oriented: ``(v1 - v0) . ((v2 - v0) x (v3 - v0)) > 0``.
- ``regions`` maps a name to the sorted indices of the cells in that region.
- ``landmarks`` maps a name to a point ``(3,)`` of interest (a sensor site).
- ``node_sets`` maps a name to sorted point indices (a contact patch, say).

A `Body` is a frozen value: its arrays are read-only and the methods that
change something return a new `Body`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np
from ..errors import InputError, InputKeyError, InputTypeError

__all__ = ["Body", "MeshError", "TET10_EDGES", "FLIP_PERMUTATION", "as_body"]


class MeshError(InputError):
    """A mesh that cannot be used as an elastic body, with the reason.

    An `InputError` (so a ``ValueError`` and a `ModalsuperError`): the
    command line prints it as one line and exits with 2.
    """

#: Vertex pairs of the six edge nodes of a 10-node tetrahedron (VTK order).
TET10_EDGES = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])

#: Node permutation that reverses a cell's orientation (swaps v1 and v2).
FLIP_PERMUTATION = {
    4: np.array([0, 2, 1, 3]),
    10: np.array([0, 2, 1, 3, 6, 5, 4, 7, 9, 8]),
}


def _xyz(p) -> str:
    """A point as ``(x, y, z)`` with 6 significant digits (for messages)."""
    return "(" + ", ".join(f"{float(c):.6g}" for c in p) + ")"


def _frozen(a, dtype):
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a


def _frozen_map(m, dtype, *, sort=False):
    out = {}
    for name, value in dict(m or {}).items():
        if not isinstance(name, str) or not name:
            raise InputTypeError(f"names must be non-empty strings, got {name!r}")
        arr = np.asarray(value, dtype=dtype).ravel()
        if sort:
            arr = np.unique(arr)
        out[name] = _frozen(arr, dtype)
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class Body:
    """A tetrahedral body with named regions, landmarks and node sets.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
        Node coordinates in metres.
    cells : array_like of int, shape (n_cells, 4) or (n_cells, 10)
        Connectivity in the VTK node order (see the module docstring).
    regions : mapping of str to array_like of int, optional
        Named cell sets (for example the rigid insert).
    landmarks : mapping of str to array_like, shape (3,), optional
        Named points of interest (sensor sites), in metres.
    node_sets : mapping of str to array_like of int, optional
        Named sets of point indices (for example the wall contact patch).

    Notes
    -----
    The constructor checks shapes, index ranges and finite coordinates
    (a NaN or infinite point is a `MeshError` here, not a late failure of
    the model build). The
    mesh checks that take longer (one face-connected piece, orientation, no
    orphan nodes, no degenerate cells) are in
    `modalsuper.geometry.validate.check_body`, which `load_mesh` and the
    built-in shapes call.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.geometry import Body
    >>> b = Body(np.eye(4, 3, k=-1), [[0, 1, 2, 3]])
    >>> b.order, b.n_points, b.n_cells
    (1, 4, 1)
    """

    points: np.ndarray
    cells: np.ndarray
    regions: Mapping[str, np.ndarray] = field(default_factory=dict)
    landmarks: Mapping[str, np.ndarray] = field(default_factory=dict)
    node_sets: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        points = np.asarray(self.points)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InputError(f"points must have shape (n_points, 3), got {points.shape}")
        if not np.issubdtype(points.dtype, np.number):
            raise InputTypeError(f"points must be numeric, got dtype {points.dtype}")
        cells = np.asarray(self.cells)
        if cells.ndim != 2 or cells.shape[1] not in (4, 10):
            raise InputError(
                f"cells must have shape (n_cells, 4) or (n_cells, 10), got {cells.shape}"
            )
        if cells.shape[0] == 0:
            raise InputError("cells is empty: a body needs at least one tetrahedron")
        if not np.issubdtype(cells.dtype, np.integer):
            if not np.all(np.equal(np.mod(cells, 1), 0)):
                raise InputTypeError(f"cells must hold integer indices, got dtype {cells.dtype}")
        object.__setattr__(self, "points", _frozen(points, np.float64))
        bad = ~np.all(np.isfinite(self.points), axis=1)
        if bad.any():
            first = np.flatnonzero(bad)[:3]
            raise MeshError(
                f"{int(bad.sum())} node(s) have NaN or infinite coordinates (first: "
                + ", ".join(f"node {i} at {_xyz(self.points[i])}" for i in first)
                + "); every point of a body needs 3 finite coordinates in metres"
            )
        object.__setattr__(self, "cells", _frozen(cells, np.int64))
        n, m = self.points.shape[0], self.cells.shape[0]
        if self.cells.min() < 0 or self.cells.max() >= n:
            bad = np.flatnonzero(((self.cells < 0) | (self.cells >= n)).any(axis=1))
            raise MeshError(
                f"cells index points outside 0..{n - 1} "
                f"(min {self.cells.min()}, max {self.cells.max()}; {bad.size} cell(s), "
                f"first: cell {int(bad[0])} = {self.cells[bad[0]].tolist()})"
            )
        regions = _frozen_map(self.regions, np.int64, sort=True)
        for name, idx in regions.items():
            if idx.size and (idx[0] < 0 or idx[-1] >= m):
                raise InputError(f"region {name!r} indexes cells outside 0..{m - 1}")
        node_sets = _frozen_map(self.node_sets, np.int64, sort=True)
        for name, idx in node_sets.items():
            if idx.size and (idx[0] < 0 or idx[-1] >= n):
                raise InputError(f"node set {name!r} indexes points outside 0..{n - 1}")
        landmarks = _frozen_map(self.landmarks, np.float64)
        for name, x in landmarks.items():
            if x.shape != (3,) or not np.all(np.isfinite(x)):
                raise InputError(f"landmark {name!r} must be 3 finite coordinates, got {x}")
        object.__setattr__(self, "regions", regions)
        object.__setattr__(self, "node_sets", node_sets)
        object.__setattr__(self, "landmarks", landmarks)

    def __reduce__(self):
        """Pickled as its constructor's arguments: a copy is checked and frozen again.

        (The named maps are read-only views, which pickle cannot store, and
        unpickled arrays would come back writeable.)
        """
        return (Body, (self.points, self.cells, dict(self.regions), dict(self.landmarks),
                       dict(self.node_sets)))

    # -- derived quantities -------------------------------------------------
    @property
    def order(self) -> int:
        """Element order: 1 for 4-node, 2 for 10-node tetrahedra."""
        return 1 if self.cells.shape[1] == 4 else 2

    @property
    def n_points(self) -> int:
        """Number of nodes."""
        return self.points.shape[0]

    @property
    def n_cells(self) -> int:
        """Number of tetrahedra."""
        return self.cells.shape[0]

    @property
    def vertex_cells(self) -> np.ndarray:
        """The four vertex nodes of every cell, shape (n_cells, 4)."""
        return self.cells[:, :4]

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``."""
        return np.array([self.points.min(axis=0), self.points.max(axis=0)])

    def signed_volumes(self) -> np.ndarray:
        """Signed volumes of the straight-sided vertex tetrahedra, m³, shape (n_cells,)."""
        p = self.points[self.vertex_cells]
        a, b, c = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
        return np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0

    def region_mask(self, name: str) -> np.ndarray:
        """Boolean mask over cells of region `name` (KeyError naming the known ones)."""
        if name not in self.regions:
            raise InputKeyError(f"no region {name!r}; known regions: {sorted(self.regions)}")
        mask = np.zeros(self.n_cells, dtype=bool)
        mask[self.regions[name]] = True
        return mask

    def region_nodes(self, name: str) -> np.ndarray:
        """Sorted indices of every node of the cells in region `name`."""
        return np.unique(self.cells[self.region_mask(name)])

    # -- transforms returning new bodies ------------------------------------
    def with_landmarks(self, **landmarks) -> "Body":
        """A copy with landmarks added or replaced."""
        return replace(self, landmarks={**self.landmarks, **landmarks})

    def with_node_sets(self, **node_sets) -> "Body":
        """A copy with node sets added or replaced."""
        return replace(self, node_sets={**self.node_sets, **node_sets})

    def with_regions(self, **regions) -> "Body":
        """A copy with regions added or replaced."""
        return replace(self, regions={**self.regions, **regions})

    def __repr__(self) -> str:
        lo, hi = self.bounds
        return (
            f"Body(P{self.order}, n_points={self.n_points}, n_cells={self.n_cells}, "
            f"extent={np.round(hi - lo, 4).tolist()}, regions={sorted(self.regions)}, "
            f"landmarks={sorted(self.landmarks)}, node_sets={sorted(self.node_sets)})"
        )


def as_body(obj) -> Body:
    """`obj` if it is a `Body`, else its ``.body`` (an `FEModel`'s), else a TypeError.

    >>> from modalsuper.geometry.structured import box_mesh
    >>> b = box_mesh(1.0, 1.0, 1.0, n=1)
    >>> as_body(b) is b
    True
    """
    if isinstance(obj, Body):
        return obj
    body = getattr(obj, "body", None)
    if isinstance(body, Body):
        return body
    raise InputTypeError(f"expected a Body or an FEModel, got {type(obj).__name__}")
