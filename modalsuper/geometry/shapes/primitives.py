"""Simple bodies with known answers: a ball and a rectangular bar.

The ball's P2 boundary nodes are projected onto the exact sphere, so its
volume converges at the rate of the isoparametric boundary; the bar's volume
is L·b·c to rounding. Both are cached like the animals.
"""

from __future__ import annotations

import numpy as np

from .. import _gmsh
from ..body import Body
from ..validate import boundary_nodes, check_body
from ._animal import check_number, check_order, mesh_options
from ._cache import cached_body

__all__ = ["sphere", "bar", "SPHERE_PATCH_DEPTH"]

#: The sphere's wall patch: boundary nodes within SPHERE_PATCH_DEPTH · R of x = -R.
SPHERE_PATCH_DEPTH = 0.1


def _mesh_solid(add, h, order, name):
    with _gmsh.session(name) as gmsh:
        tag = add(gmsh.model.occ)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [tag], name="body")
        _gmsh.set_options(gmsh, mesh_options(h, order, min_ratio=0.5, curvature=0))
        gmsh.model.mesh.generate(3)
        return _gmsh.model_to_body(gmsh)


def sphere(R: float = 1.0, *, h: float | None = None, order: int = 2,
           cache: bool = True) -> Body:
    """A meshed ball of radius `R` centred at the origin.

    Parameters
    ----------
    R : float
        Radius, m.
    h : float, optional
        Element size, m (between 0.5·h and h); default R / 4.
    order : {1, 2}
        1: 4-node tetrahedra. 2: 10-node tetrahedra whose boundary nodes
        (vertices and edge nodes) lie on the sphere |x| = R to rounding; the
        volume error then falls like about h⁴.
    cache : bool
        Reuse (and store) the mesh in the on-disk cache.

    Returns
    -------
    Body
        Checked; region ``"body"`` (every cell); node set ``wall_patch``:
        the boundary nodes with x <= -R + 0.1·R (a cap that touches a wall at
        x = -R).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.geometry.shapes import sphere
    >>> b = sphere(1.0, h=0.5, cache=False)
    >>> r = np.linalg.norm(b.points[b.node_sets["wall_patch"]], axis=1)
    >>> b.order, bool(np.abs(r - 1.0).max() < 1e-12)
    (2, True)
    """
    R = check_number("R", R)
    h = R / 4 if h is None else check_number("h", h)
    order = check_order(order)

    def build():
        body = _mesh_solid(lambda occ: occ.addSphere(0.0, 0.0, 0.0, R), h, order, "sphere")
        nodes = boundary_nodes(body.cells)
        pts = body.points.copy()
        r = np.linalg.norm(pts[nodes], axis=1)
        pts[nodes] *= (R / r)[:, None]
        patch = nodes[pts[nodes, 0] <= -R + SPHERE_PATCH_DEPTH * R]
        return check_body(Body(pts, body.cells, regions=body.regions,
                               node_sets={"wall_patch": patch}))

    return cached_body("sphere", {"R": R, "h": h, "order": order}, build, cache=cache,
                       gmsh_version=_gmsh.gmsh_version)


def bar(L: float = 1.0, b: float = 0.1, c: float = 0.1, *, h: float | None = None,
        order: int = 2, cache: bool = True) -> Body:
    """A meshed rectangular bar occupying the box [0, L] x [0, b] x [0, c].

    The bar's axis is x, one corner is at the origin and the body lies in the
    positive octant.

    Parameters
    ----------
    L, b, c : float
        Length (along x), width (y) and height (z), m.
    h : float, optional
        Element size, m (between 0.5·h and h); default min(b, c) / 2.
    order : {1, 2}
        4-node or 10-node (straight-sided) tetrahedra.
    cache : bool
        Reuse (and store) the mesh in the on-disk cache.

    Returns
    -------
    Body
        Checked; region ``"body"``; node set ``wall_patch``: the nodes on the
        end face x = 0.

    Examples
    --------
    >>> from modalsuper.geometry.shapes import bar
    >>> body = bar(1.0, 0.1, 0.1, h=0.05, cache=False)
    >>> round(float(body.signed_volumes().sum()), 12)
    0.01
    """
    L, b, c = check_number("L", L), check_number("b", b), check_number("c", c)
    h = min(b, c) / 2 if h is None else check_number("h", h)
    order = check_order(order)

    def build():
        body = _mesh_solid(lambda occ: occ.addBox(0.0, 0.0, 0.0, L, b, c), h, order, "bar")
        nodes = boundary_nodes(body.cells)
        patch = nodes[np.abs(body.points[nodes, 0]) <= 1e-12 * L]
        return body.with_node_sets(wall_patch=patch)

    return cached_body("bar", {"L": L, "b": b, "c": c, "h": h, "order": order}, build,
                       cache=cache, gmsh_version=_gmsh.gmsh_version)
