"""The rigid insert: a master-slave constraint ``u = T q``.

Every node of the cells of a region follows one rigid body (the paper's
block of rigid material in the horse's torso, Part II Fig. 2). The rigid
body moves about a reference point ``x_ref`` with the motions declared free,
a non-empty subset of ``("x", "y", "z", "rx", "ry", "rz")`` (infinitesimal
rotations); its other motions are held at zero. The paper's block moves
along x only: ``RigidInsert(free=("x",))``.

Layout of q (``n_q = n_dofs - 3 * n_insert_nodes + n_free``)
------------------------------------------------------------
1. the DOFs of the nodes outside the insert, in their original order
   (``3 * node + component``, increasing);
2. the insert's free motions in the canonical order x, y, z, rx, ry, rz
   (translations in m, rotations in rad), whatever order `free` was given in.

An insert node at x gets ``u = t + theta x (x - x_ref)`` with t and theta
zero except for their free components.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Tuple

import numpy as np
import scipy.sparse as sp

__all__ = ["RigidInsert", "MOTIONS"]

#: Names of the six rigid motions, in canonical order.
from ..conventions import MOTIONS  # noqa: E402  (re-exported)
from ..errors import InputError, InputKeyError, InputTypeError


@dataclass(frozen=True)
class RigidInsert:
    """A region of the body that moves as one rigid body.

    Parameters
    ----------
    region : str, optional
        Name of the cell region (``body.regions``); all nodes of its cells
        are slaved, including those on the interface with the elastic part.
    free : str or tuple of str, optional
        The free motions of the rigid body, a non-empty subset of
        ``MOTIONS``; stored in canonical order.
    reference : array_like, shape (3,), optional
        The point the rotations turn about, m. Default (None): the centre of
        mass of the region, resolved by `FEModel.from_body` from the
        region's densities (exact quadrature). It only matters when a
        rotation is free.

    Examples
    --------
    >>> from modalsuper.fem.constraints import RigidInsert
    >>> RigidInsert(free=("rz", "x")).free
    ('x', 'rz')
    """

    region: str = "insert"
    free: Tuple[str, ...] = ("x",)
    reference: Optional[Tuple[float, float, float]] = None

    def __post_init__(self):
        if not isinstance(self.region, str) or not self.region:
            raise InputTypeError(f"region must be a non-empty string, got {self.region!r}")
        free = (self.free,) if isinstance(self.free, str) else tuple(self.free)
        unknown = [m for m in free if m not in MOTIONS]
        if unknown:
            raise InputError(f"free has unknown motion(s) {unknown}; choose from {MOTIONS}")
        if not free:
            raise InputError(f"free must name at least one motion of {MOTIONS}, got ()")
        if len(set(free)) != len(free):
            raise InputError(f"free names a motion twice: {free}")
        object.__setattr__(self, "free", tuple(m for m in MOTIONS if m in free))
        if self.reference is not None:
            ref = np.asarray(self.reference, dtype=np.float64)
            if ref.shape != (3,) or not np.all(np.isfinite(ref)):
                raise InputError(f"reference must be 3 finite coordinates in m, got {self.reference!r}")
            object.__setattr__(self, "reference", tuple(float(v) for v in ref))

    # -- geometry --------------------------------------------------------------
    def cells(self, body) -> np.ndarray:
        """Cell indices of the region (errors name the known regions)."""
        if self.region not in body.regions:
            raise InputKeyError(
                f"RigidInsert region {self.region!r} is not a region of the body; "
                f"known regions: {sorted(body.regions)}"
            )
        cells = body.regions[self.region]
        if cells.size == 0:
            raise InputError(f"RigidInsert region {self.region!r} has no cells")
        return cells

    def nodes(self, body) -> np.ndarray:
        """Sorted indices of the slaved nodes, shape (n_insert_nodes,)."""
        return np.unique(body.cells[self.cells(body)])

    def resolved(self, body, cell_mass, cell_moment) -> "RigidInsert":
        """A copy with `reference` set (the region's centre of mass if it was None).

        Parameters
        ----------
        body : Body
        cell_mass : ndarray, shape (n_cells,)
            Mass of every cell, kg.
        cell_moment : ndarray, shape (n_cells, 3)
            First moment ``int rho x dV`` of every cell, kg m.
        """
        cells = self.cells(body)
        nodes = self.nodes(body)
        if nodes.size == body.n_points:
            raise InputError(
                f"RigidInsert region {self.region!r} holds every node: nothing stays elastic"
            )
        if self.reference is not None:
            return self
        ref = np.asarray(cell_moment)[cells].sum(axis=0) / np.asarray(cell_mass)[cells].sum()
        return replace(self, reference=tuple(float(v) for v in ref))

    def _ref(self):
        if self.reference is None:
            raise InputError("the reference point is not resolved; use RigidInsert.resolved")
        return np.asarray(self.reference)

    # -- the transformation ---------------------------------------------------------
    def transformation(self, body) -> sp.csr_matrix:
        """The master-slave matrix T with ``u = T q``.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_dofs, n_q)
            Identity on the DOFs outside the insert (q layout in the module
            docstring); for an insert node the rigid map of the free motions.
        """
        ref = self._ref()
        n_dofs = 3 * body.n_points
        nodes = self.nodes(body)
        slave = np.zeros(body.n_points, dtype=bool)
        slave[nodes] = True
        free_dofs = (3 * np.flatnonzero(~slave)[:, None] + np.arange(3)).ravel()
        n_el = free_dofs.size
        rows, cols, vals = [free_dofs], [np.arange(n_el)], [np.ones(n_el)]
        G = _motion_fields(body.points[nodes] - ref)  # (n_nodes, 3, 6)
        sdofs = 3 * nodes[:, None] + np.arange(3)  # (n_nodes, 3)
        for k, m in enumerate(self.free):
            g = G[:, :, MOTIONS.index(m)]
            nz = g != 0.0
            rows.append(sdofs[nz])
            cols.append(np.full(int(nz.sum()), n_el + k))
            vals.append(g[nz])
        T = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n_dofs, n_el + len(self.free)),
        )
        T.sort_indices()
        return T

    def rigid_coefficients(self, center) -> np.ndarray:
        """Whole-body rigid motions compatible with the insert, as generator coefficients.

        Parameters
        ----------
        center : array_like, shape (3,)
            The point the whole-body rotation generators turn about, m.

        Returns
        -------
        ndarray, shape (6, n_free)
            Column k: coefficients (t, theta) on the generators x ... rz
            about `center` of the rigid motion whose insert motion is the
            unit free motion ``free[k]`` about `reference`: a translation, or
            a rotation about the axis through the reference
            (``t = -e_k x (x_ref - center)``).
        """
        d = self._ref() - np.asarray(center, dtype=np.float64)
        C = np.zeros((6, len(self.free)))
        for k, m in enumerate(self.free):
            j = MOTIONS.index(m)
            C[j, k] = 1.0
            if j >= 3:
                C[:3, k] = -np.cross(np.eye(3)[j - 3], d)
        return C

    def restrict(self, body, u, T=None) -> np.ndarray:
        """The q of nodal fields that the insert can follow (``T q = u``).

        Parameters
        ----------
        body : Body
        u : ndarray, shape (n_dofs,) or (n_dofs, k)
            Nodal fields that are rigid on the insert with only free motions.
        T : scipy.sparse matrix, optional
            ``self.transformation(body)`` if already built.

        Returns
        -------
        ndarray, shape (n_q,) or (n_q, k)
            Exact least-squares coordinates (``T`` has full column rank).
        """
        T = self.transformation(body) if T is None else T
        n_el = self._n_el(body)
        u = np.asarray(u, dtype=np.float64)
        if u.ndim not in (1, 2) or u.shape[0] != T.shape[0]:
            raise InputError(f"u must have shape ({T.shape[0]},) or ({T.shape[0]}, k), got {u.shape}")
        free_dofs = T[:, :n_el].tocsc().indices  # identity block: one row per column
        Ti = T[:, n_el:]
        q_rb = np.linalg.solve((Ti.T @ Ti).toarray(), np.asarray(Ti.T @ u))
        return np.concatenate([u[free_dofs], q_rb], axis=0)

    def _n_el(self, body):
        return 3 * (body.n_points - self.nodes(body).size)


def _motion_fields(d):
    """(n, 3, 6): unit translations and e_k x d at offsets d (n, 3)."""
    n = d.shape[0]
    G = np.zeros((n, 3, 6))
    for k in range(3):
        G[:, k, k] = 1.0
    G[:, 1, 3], G[:, 2, 3] = -d[:, 2], d[:, 1]
    G[:, 0, 4], G[:, 2, 4] = d[:, 2], -d[:, 0]
    G[:, 0, 5], G[:, 1, 5] = -d[:, 1], d[:, 0]
    return G
