"""Simple bodies with known answers: a ball and a rectangular bar.

The ball's P2 boundary nodes are projected onto the exact sphere, so its
volume converges at the rate of the isoparametric boundary; the bar's volume
is L·b·c to rounding. The ball can be refined around a point (``refine_at``,
``refine_h``, ``refine_radius``: a gmsh Distance field through a Threshold
field), e.g. at a pole for a Hertz contact whose radius is far below R. Both
are cached like the animals.
"""

from __future__ import annotations

import numpy as np

from .. import _gmsh
from ..body import Body
from ..validate import boundary_nodes, check_body
from ._animal import check_number, check_order, mesh_options
from ._cache import cached_body
from ...errors import InputError

__all__ = ["sphere", "bar", "SPHERE_PATCH_DEPTH", "REFINE_GROWTH"]

#: The sphere's wall patch: boundary nodes within SPHERE_PATCH_DEPTH · R of x = -R.
SPHERE_PATCH_DEPTH = 0.1

#: Outside a refinement's radius the element size grows by REFINE_GROWTH metres
#: per metre of distance (neighbouring elements differ by about 30 %) up to h.
REFINE_GROWTH = 0.3


def _mesh_solid(add, h, order, name, refine=None):
    with _gmsh.session(name) as gmsh:
        tag = add(gmsh.model.occ)
        min_ratio = 0.5
        if refine is not None:
            point, h_r, radius = refine
            pt = gmsh.model.occ.addPoint(*point)  # a free vertex: no tetrahedron uses it
            min_ratio = 0.5 * h_r / h
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [tag], name="body")
        _gmsh.set_options(gmsh, mesh_options(h, order, min_ratio=min_ratio, curvature=0))
        if refine is not None:
            field = gmsh.model.mesh.field
            dist = field.add("Distance")
            field.setNumbers(dist, "PointsList", [pt])
            thr = field.add("Threshold")
            field.setNumber(thr, "InField", dist)
            field.setNumber(thr, "SizeMin", h_r)
            field.setNumber(thr, "SizeMax", h)
            field.setNumber(thr, "DistMin", radius)
            field.setNumber(thr, "DistMax", radius + (h - h_r) / REFINE_GROWTH)
            field.setAsBackgroundMesh(thr)
        gmsh.model.mesh.generate(3)
        return _gmsh.model_to_body(gmsh)


def _check_refinement(refine_at, refine_h, refine_radius, h):
    """Validated ``(point (3,) list, size, radius)`` or None."""
    if refine_at is None:
        if refine_h is not None or refine_radius is not None:
            raise InputError("refine_h and refine_radius need refine_at (the point to refine "
                             "around), got refine_at=None")
        return None
    try:
        point = np.asarray(refine_at, dtype=np.float64)
    except (TypeError, ValueError):
        point = None
    if point is None or point.shape != (3,) or not np.all(np.isfinite(point)):
        raise InputError(f"refine_at must be a point (x, y, z) of finite coordinates in "
                         f"metres, got {refine_at!r}")
    if refine_h is None:
        raise InputError("refine_at needs refine_h, the element size there (m)")
    h_r = check_number("refine_h", refine_h)
    if h_r > h:
        raise InputError(f"refine_h must not exceed the element size h={h!r}, got {refine_h!r}")
    radius = 2.0 * h_r if refine_radius is None else check_number("refine_radius",
                                                                    refine_radius,
                                                                    positive=False)
    if radius < 0:
        raise InputError(f"refine_radius must be >= 0, got {refine_radius!r}")
    return [float(x) for x in point], h_r, radius


def sphere(R: float = 1.0, *, h: float | None = None, order: int = 2,
           refine_at=None, refine_h: float | None = None,
           refine_radius: float | None = None, cache: bool = True) -> Body:
    """A meshed ball of radius `R` centred at the origin, optionally refined near a point.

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
    refine_at : array_like, shape (3,), optional
        A point (m) near which the mesh is finer, e.g. where the ball meets a
        wall. The sphere's two geometric vertices are its poles (0, 0, ±R):
        refine at one of them to have a mesh node exactly there.
    refine_h : float, optional
        Element size within `refine_radius` of `refine_at`, m (<= h; needed
        with `refine_at`). Beyond it the size grows linearly with the
        distance, by `REFINE_GROWTH` m per m, up to h (a gmsh Distance field
        through a Threshold field); sizes then lie between 0.5·refine_h and h.
    refine_radius : float, optional
        Radius of the uniformly refined ball around `refine_at`, m (>= 0;
        default 2·refine_h).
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

    Refined at the south pole (a wall below the ball, normal (0, 0, 1)):

    >>> f = sphere(1.0, h=0.5, refine_at=(0, 0, -1), refine_h=0.1, cache=False)
    >>> bool(np.linalg.norm(f.points - (0, 0, -1), axis=1).min() < 1e-12)
    True
    >>> bool(f.n_cells > 2 * b.n_cells)
    True
    """
    R = check_number("R", R)
    h = R / 4 if h is None else check_number("h", h)
    order = check_order(order)
    refine = _check_refinement(refine_at, refine_h, refine_radius, h)
    params = {"R": R, "h": h, "order": order}
    if refine is not None:  # the keys of unrefined spheres stay as they were
        params.update(refine_at=refine[0], refine_h=refine[1], refine_radius=refine[2])

    def build():
        body = _mesh_solid(lambda occ: occ.addSphere(0.0, 0.0, 0.0, R), h, order, "sphere",
                           refine)
        nodes = boundary_nodes(body.cells)
        pts = body.points.copy()
        r = np.linalg.norm(pts[nodes], axis=1)
        pts[nodes] *= (R / r)[:, None]
        patch = nodes[pts[nodes, 0] <= -R + SPHERE_PATCH_DEPTH * R]
        return check_body(Body(pts, body.cells, regions=body.regions,
                               node_sets={"wall_patch": patch}))

    return cached_body("sphere", params, build, cache=cache, gmsh_version=_gmsh.gmsh_version)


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
