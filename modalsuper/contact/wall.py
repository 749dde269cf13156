"""The rigid wall: a plane the body meets, and the nodes that can touch it.

`RigidWall(speed, normal, gap, candidates)` describes the collision: the body
moves with the uniform velocity ``-speed * normal`` toward a rigid,
frictionless plane whose normal ``normal`` points from the wall into the body.
At t = 0 the nearest boundary node is `gap` metres from the plane. The gap of
node i is ``g_i = normal . (x_i + u_i) - d`` with ``d = min_i normal . x_i -
gap`` over the boundary nodes (gaps from the undeformed geometry, small
deformation).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from ..geometry.validate import boundary_nodes
from ..validation import real_number
from ..errors import InputError, InputKeyError

__all__ = ["RigidWall", "contact_time_estimate"]


@dataclass(frozen=True)
class RigidWall:
    """A rigid frictionless plane the body moves into.

    Parameters
    ----------
    speed : float
        Approach speed, m/s (> 0): the body's initial velocity is
        ``-speed * normal`` on every node (a rigid translation).
    normal : array_like, shape (3,), optional
        Wall normal, pointing from the wall into the body (normalised here).
        Default (1, 0, 0): the wall is on the -x side (the horse's nose).
    gap : float, optional
        Distance from the nearest boundary node to the plane at t = 0, m.
    candidates : "auto", str or array_like of int, optional
        Nodes that may touch: ``"auto"`` (boundary nodes within reach of the
        wall during a contact-time estimate, widened while any other node
        penetrates), the name of a node set of the body, or node indices.
    dt : float, optional
        Contact step h, s (default: `contact_time_estimate` / 400, halved until
        the a-priori stability number is below its limit).
    n_modes_contact : int, optional
        Elastic modes kept dynamic during the contact (default: every mode of
        the basis with ``omega h <= 1``); the rest enter through the residual
        flexibility.

    Examples
    --------
    >>> RigidWall(0.1).normal.tolist()
    [1.0, 0.0, 0.0]
    >>> RigidWall(0.1, normal=(0, 0, 2)).normal.tolist()
    [0.0, 0.0, 1.0]
    """

    speed: float
    normal: np.ndarray = (1.0, 0.0, 0.0)
    gap: float = 0.0
    candidates: Union[str, np.ndarray] = "auto"
    dt: Optional[float] = None
    n_modes_contact: Optional[int] = None

    def __post_init__(self):
        object.__setattr__(self, "speed", real_number("RigidWall speed", self.speed,
                                                      positive=True, unit="m/s"))
        object.__setattr__(self, "gap", real_number("RigidWall gap", self.gap, nonneg=True,
                                                    unit="m"))
        n = np.asarray(self.normal, dtype=np.float64) if not isinstance(self.normal, str) else None
        if n is None or n.shape != (3,) or not np.all(np.isfinite(n)) or not np.linalg.norm(n):
            raise InputError(f"RigidWall normal must be a finite non-zero 3-vector, "
                             f"got {self.normal!r}")
        n = n / np.linalg.norm(n)
        n.setflags(write=False)
        object.__setattr__(self, "normal", n)
        c = self.candidates
        if isinstance(c, str):
            if not c:
                raise InputError("RigidWall candidates must be 'auto', a node-set name or "
                                 "node indices, got ''")
        else:
            idx = np.asarray(c)
            if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer) \
                    or np.any(idx < 0):
                raise InputError(f"RigidWall candidates must be 'auto', a node-set name or a "
                                 f"non-empty 1-D array of node indices >= 0, got {c!r}")
            idx = np.unique(idx.astype(np.int64))
            idx.setflags(write=False)
            object.__setattr__(self, "candidates", idx)
        if self.dt is not None:
            object.__setattr__(self, "dt", real_number("RigidWall dt", self.dt, positive=True,
                                                       unit="s"))
        if self.n_modes_contact is not None:
            k = self.n_modes_contact
            if isinstance(k, bool) or int(k) != k or k < 0:
                raise InputError(f"RigidWall n_modes_contact must be an integer >= 0, got {k!r}")
            object.__setattr__(self, "n_modes_contact", int(k))

    # -- geometry ------------------------------------------------------------------------
    def plane_offset(self, body, boundary=None) -> float:
        """``d`` of the plane ``normal . x = d``, m.

        `boundary` (the body's boundary nodes, `boundary_nodes`) saves
        finding them again.
        """
        nb = boundary_nodes(body.cells) if boundary is None else boundary
        return float((body.points[nb] @ self.normal).min()) - self.gap

    def initial_gaps(self, body, nodes, boundary=None) -> np.ndarray:
        """Gaps of `nodes` at t = 0 (undeformed), m, shape (len(nodes),)."""
        return body.points[np.asarray(nodes)] @ self.normal - self.plane_offset(body, boundary)

    def initial_velocity(self, n_dofs) -> np.ndarray:
        """``-speed * normal`` on every node, shape (n_dofs,), m/s."""
        v = np.zeros(n_dofs)
        for k in range(3):
            v[k::3] = -self.speed * self.normal[k]
        return v

    def candidate_nodes(self, model, reach, boundary=None) -> np.ndarray:
        """The candidate nodes: explicit, a node set, or the boundary within `reach` m."""
        body = model.body
        c = self.candidates
        if isinstance(c, np.ndarray):
            if c.max() >= body.n_points:
                raise InputError(f"RigidWall candidates has node {int(c.max())}, the body has "
                                 f"{body.n_points} nodes")
            return c
        if c != "auto":
            if c not in body.node_sets:
                raise InputKeyError(f"RigidWall candidates {c!r} is not a node set of the body; it "
                               f"has {sorted(body.node_sets)}")
            return np.asarray(body.node_sets[c], dtype=np.int64)
        nb = boundary_nodes(body.cells) if boundary is None else boundary
        g = self.initial_gaps(body, nb, nb)
        return nb[g <= self.gap + reach]


def contact_time_estimate(model, normal) -> float:
    """The bar-wave estimate ``2 L / c`` of a contact's duration, s.

    Parameters
    ----------
    model : FEModel
    normal : array_like, shape (3,)
        Unit wall normal; L is the body's extent along it (m), c the slowest
        bar speed ``sqrt(E / rho)`` of the model's materials (m/s).
    """
    L = float(np.ptp(model.body.points @ np.asarray(normal, dtype=np.float64)))
    c = min(m.c_bar for m in model.materials.values())
    return 2.0 * L / c
