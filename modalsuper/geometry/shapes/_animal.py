"""The mesh pipeline shared by the animal shapes: OCC build, fuse, insert, mesh, landmarks.

An animal is a list of primitives (`_cad.Ellipsoid`, `_cad.Cone`) described
as plain numpy data, so its geometry (landmarks inside, insert inside the
torso, parts overlapping) can be checked without gmsh. `mesh_parts`
builds them with gmsh's OpenCASCADE kernel, fuses them into one volume,
optionally fragments a rigid-insert box into it, and meshes with size fields
(global bounds plus curvature; no Python size callback).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .. import _gmsh
from ..body import Body
from ..validate import MeshError, boundary_nodes
from ._cad import Ellipsoid
from ...errors import InputError, InputTypeError, ModalsuperWarning

__all__ = [
    "mesh_parts",
    "wall_patch",
    "check_insert",
    "CURVATURE_ELEMENTS",
    "MIN_SIZE_RATIO",
    "INSERT_MARGIN",
    "WALL_PATCH_DEPTH",
]

#: Target number of elements per 2·pi radians of boundary curvature
#: (gmsh option Mesh.MeshSizeFromCurvature): thin parts (legs, ears, tail) get
#: elements of about 2·pi·r / CURVATURE_ELEMENTS whatever `h` is.
CURVATURE_ELEMENTS = 7

#: The smallest element size is MIN_SIZE_RATIO · h (Mesh.MeshSizeMin).
MIN_SIZE_RATIO = 0.15

#: An insert box must lie inside the torso ellipsoid with every corner at an
#: ellipsoidal radius below this value (1 is the torso surface).
INSERT_MARGIN = 0.97

#: The wall patch holds the boundary nodes within WALL_PATCH_DEPTH · scale
#: (metres) of the body's smallest x: the flat muzzle face (exactly at the
#: smallest x) and a thin ring around it.
WALL_PATCH_DEPTH = 0.01


def check_insert(insert, torso: Ellipsoid, name: str = "insert"):
    """Validate a rigid-insert box and return it as a float array (2, 3).

    The box ``((x0, y0, z0), (x1, y1, z1))`` (m) must have x0 < x1, y0 < y1,
    z0 < z1 and all eight corners inside the torso ellipsoid at ellipsoidal
    radius < `INSERT_MARGIN`.
    """
    try:
        box = np.asarray(insert, dtype=np.float64)
    except (TypeError, ValueError):
        box = None
    if box is None or box.shape != (2, 3) or not np.all(np.isfinite(box)):
        raise InputError(
            f"{name} must be None or a box ((x0, y0, z0), (x1, y1, z1)) of finite "
            f"coordinates in metres, got {insert!r}"
        )
    if not np.all(box[1] > box[0]):
        raise InputError(f"{name} box must have x0 < x1, y0 < y1 and z0 < z1, got {box.tolist()}")
    corners = np.array([[box[i, 0], box[j, 1], box[k, 2]]
                        for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    r = torso.radius(corners)
    if r.max() >= INSERT_MARGIN:
        worst = corners[np.argmax(r)]
        raise InputError(
            f"{name} box {box.tolist()} must lie inside the torso (ellipsoid centred at "
            f"{np.round(torso.centre, 4).tolist()} with semi-axes "
            f"{np.round(torso.semi, 4).tolist()} m): corner {worst.tolist()} is at "
            f"ellipsoidal radius {r.max():.3f} >= {INSERT_MARGIN}"
        )
    return box


def wall_patch(body: Body, depth: float) -> np.ndarray:
    """Boundary nodes within `depth` (m) of the body's smallest x, sorted."""
    nodes = boundary_nodes(body.cells)
    x = body.points[nodes, 0]
    return nodes[x <= body.points[:, 0].min() + depth]


def mesh_options(h: float, order: int, *, min_ratio: float = MIN_SIZE_RATIO,
                 curvature: int = CURVATURE_ELEMENTS) -> dict:
    """gmsh options shared by every built-in shape: size field bounds, algorithms, order.

    `curvature` elements per 2 pi of surface curvature (0: off), sizes between
    ``min_ratio * h`` and `h`.
    """
    return {
        "Mesh.MeshSizeMax": h,
        "Mesh.MeshSizeMin": min_ratio * h,
        "Mesh.MeshSizeFromCurvature": curvature,
        "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeExtendFromBoundary": 1,
        "Mesh.Algorithm": 6,
        "Mesh.Algorithm3D": 1,
        "Mesh.Optimize": 1,
        "Mesh.ElementOrder": order,
        "Mesh.SecondOrderLinear": 0,
        "Mesh.HighOrderOptimize": 0,  # see _gmsh.straighten_bad_p2
    }


def mesh_parts(parts, *, h: float, order: int, insert=None, name: str = "animal") -> Body:
    """Fuse `parts` into one volume, fragment the `insert` box in, mesh, convert.

    Parameters
    ----------
    parts : sequence of Ellipsoid or Cone
    h : float
        Largest element size, m.
    order : {1, 2}
    insert : ndarray, shape (2, 3), optional
        A validated box; its cells become region ``"insert"``, the rest ``"body"``.
    name : str
        gmsh model name (for messages).

    Returns
    -------
    Body
        Checked; regions ``"body"`` (and ``"insert"``); no landmarks yet.
    """
    with _gmsh.session(name) as gmsh:
        occ = gmsh.model.occ
        pieces = []
        try:
            for part in parts:
                pieces.extend(part.build(occ))
            fused, _ = occ.fuse(pieces[:1], pieces[1:])
        except Exception as exc:
            raise MeshError(f"OpenCASCADE could not build the {name}: {exc}") from exc
        vols = [dt for dt in fused if dt[0] == 3]
        if len(vols) != 1:
            raise MeshError(
                f"the {name}'s parts fused into {len(vols)} volumes instead of one: "
                "some part does not overlap the rest (check the shape parameters)"
            )
        insert_tags = []
        if insert is not None:
            (x0, y0, z0), (x1, y1, z1) = np.asarray(insert, dtype=float)
            box = occ.addBox(x0, y0, z0, x1 - x0, y1 - y0, z1 - z0)
            _, fmap = occ.fragment(vols, [(3, box)])
            insert_tags = [t for d, t in fmap[1] if d == 3]
            if len(insert_tags) != 1:
                raise MeshError(f"the insert box did not fragment cleanly into the {name}")
        occ.synchronize()
        all_tags = [t for _, t in gmsh.model.getEntities(3)]
        body_tags = [t for t in all_tags if t not in insert_tags]
        gmsh.model.addPhysicalGroup(3, body_tags, name="body")
        if insert_tags:
            gmsh.model.addPhysicalGroup(3, insert_tags, name="insert")
        _gmsh.set_options(gmsh, mesh_options(h, order))
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:
            raise MeshError(f"gmsh failed to mesh the {name} at h={h!r}: {exc}") from exc
        return _gmsh.model_to_body(gmsh)


def finish(body: Body, landmarks: dict, *, scale: float, name: str) -> Body:
    """Add landmarks and the wall patch; warn about landmarks outside the (curved) mesh."""
    from ..locate import OutsideBodyError, locate_points

    names = list(landmarks)
    try:
        locate_points(body, np.array([landmarks[k] for k in names]), names=names)
    except OutsideBodyError as exc:
        warnings.warn(f"{name} landmark(s) outside the mesh ({exc}); use a smaller h",
                      ModalsuperWarning, stacklevel=3)
    patch = wall_patch(body, WALL_PATCH_DEPTH * scale)
    return body.with_landmarks(**landmarks).with_node_sets(wall_patch=patch)


def check_number(name: str, value, *, positive: bool = True, lo=None, hi=None) -> float:
    """A finite float (> 0 if `positive`, inside (lo, hi) if given), else ValueError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {value!r}")
    if positive and not v > 0:
        raise InputError(f"{name} must be > 0, got {value!r}")
    if lo is not None and not (lo < v < hi):
        raise InputError(f"{name} must lie strictly between {lo} and {hi}, got {value!r}")
    return v


def check_order(order) -> int:
    if order not in (1, 2) or isinstance(order, bool):
        raise InputError(f"order must be 1 (4-node) or 2 (10-node tetrahedra), got {order!r}")
    return int(order)


def make_animal(kind: str, parts_fn, shape_params: dict, *, scale, h, order, insert,
                cache) -> Body:
    """Validate, then return the cached or freshly meshed animal `kind`.

    `parts_fn(p)` takes the scaled shape parameters (lengths in m, angles in
    degrees), raises ValueError for combinations that cannot be built, and
    returns ``(parts, torso, landmarks)``.
    """
    from ._cache import cached_body

    scale = check_number("scale", scale)
    h = check_number("h", h)
    order = check_order(order)
    if not isinstance(cache, bool):
        raise InputTypeError(f"cache must be True or False, got {cache!r}")
    params = {}
    for key, value in shape_params.items():
        if key.endswith("_angle"):
            params[key] = check_number(key, value, lo=0.0, hi=90.0)
        else:
            params[key] = check_number(key, value)
    scaled = {k: (v if k.endswith("_angle") else v * scale) for k, v in params.items()}
    parts, torso, landmarks = parts_fn(scaled)
    box = None if insert is None else check_insert(insert, torso)
    key = {"scale": scale, "h": h, "order": order,
           "insert": None if box is None else box.tolist(), **params}

    def build() -> Body:
        body = mesh_parts(parts, h=h, order=order, insert=box, name=kind)
        return finish(body, landmarks, scale=scale, name=kind)

    return cached_body(kind, key, build, cache=cache, gmsh_version=_gmsh.gmsh_version)
