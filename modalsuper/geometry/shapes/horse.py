"""A parametric horse made of OpenCASCADE primitives, meshed with gmsh.

Frame: nose toward −x, z up, the horse's left side at −y, hooves on the plane
z = 0. The torso is an ellipsoid centred at ``(0, 0, leg_length +
torso_height / 2)`` = (0, 0, 1.2) m by default; neck and tail are truncated
cones, the head an ellipsoid whose tip is cut flat (the muzzle, normal −x,
at the body's smallest x), the ears and legs truncated cones. All parts are
fused into one volume. With the defaults the horse is 2.40 m from muzzle to
tail tip and 2.15 m tall at the ear tips.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from ..body import Body
from ._animal import make_animal
from ._cad import (
    LANDMARKS,
    Cone,
    Ellipsoid,
    check_embedded,
    check_legs_and_head,
    check_muzzle_in_front,
    head_and_ears,
    legs_and_belly,
)

__all__ = ["horse", "HORSE_PARAMETERS", "DEFAULT_INSERT_BOX"]

#: The rigid block of the paper's Fig. 2, in metres, for ``scale=1`` and the
#: default shape: ((x0, y0, z0), (x1, y1, z1)), well inside the torso.
DEFAULT_INSERT_BOX = ((-0.3, -0.15, 1.05), (0.3, 0.15, 1.35))

#: Default shape parameters of `horse`: lengths in m (before `scale`), angles in degrees.
HORSE_PARAMETERS = MappingProxyType({
    "torso_length": 1.45,
    "torso_width": 0.60,
    "torso_height": 0.66,
    "leg_length": 0.87,
    "leg_radius": 0.075,
    "hoof_radius": 0.055,
    "neck_length": 0.85,
    "neck_radius": 0.16,
    "neck_angle": 50.0,
    "head_length": 0.60,
    "head_width": 0.22,
    "head_height": 0.27,
    "head_angle": 40.0,
    "ear_length": 0.15,
    "ear_radius": 0.035,
    "tail_length": 0.75,
    "tail_radius": 0.05,
    "tail_angle": 35.0,
})


def _parts(p):
    a, b, c = p["torso_length"] / 2, p["torso_width"] / 2, p["torso_height"] / 2
    zc = p["leg_length"] + c
    torso = Ellipsoid(np.array([0.0, 0.0, zc]), np.array([1.0, 0.0, 0.0]), (a, b, c))
    legs, marks = legs_and_belly(torso, p)

    tn = np.deg2rad(p["neck_angle"])
    dn = np.array([-np.cos(tn), 0.0, np.sin(tn)])
    base = np.array([-0.55 * a, 0.0, zc + 0.3 * c])
    top = base + p["neck_length"] * dn
    r_top = 0.7 * min(p["head_width"], p["head_height"]) / 2
    neck = Cone(base, top, p["neck_radius"], r_top)
    head, ears, head_marks = head_and_ears(top, p)

    tt = np.deg2rad(p["tail_angle"])
    dt = np.array([np.cos(tt), 0.0, -np.sin(tt)])
    t0 = np.array([0.75 * a, 0.0, zc + 0.25 * c])
    tail = Cone(t0, t0 + p["tail_length"] * dt, p["tail_radius"], 0.5 * p["tail_radius"])
    marks.update(head_marks)
    marks["tail"] = tail.at(0.8)
    check_embedded(neck, "base", torso, "neck base", "reduce neck_radius or enlarge the torso")
    check_embedded(tail, "base", torso, "tail base", "reduce tail_radius or enlarge the torso")
    check_legs_and_head(torso, legs, neck, head, ears)
    parts = [torso, *legs, neck, head, *ears, tail]
    check_muzzle_in_front(head, parts)
    return parts, torso, {k: marks[k] for k in LANDMARKS}


def horse(
    scale: float = 1.0,
    *,
    h: float = 0.10,
    order: int = 2,
    insert=None,
    cache: bool = True,
    torso_length: float = HORSE_PARAMETERS["torso_length"],
    torso_width: float = HORSE_PARAMETERS["torso_width"],
    torso_height: float = HORSE_PARAMETERS["torso_height"],
    leg_length: float = HORSE_PARAMETERS["leg_length"],
    leg_radius: float = HORSE_PARAMETERS["leg_radius"],
    hoof_radius: float = HORSE_PARAMETERS["hoof_radius"],
    neck_length: float = HORSE_PARAMETERS["neck_length"],
    neck_radius: float = HORSE_PARAMETERS["neck_radius"],
    neck_angle: float = HORSE_PARAMETERS["neck_angle"],
    head_length: float = HORSE_PARAMETERS["head_length"],
    head_width: float = HORSE_PARAMETERS["head_width"],
    head_height: float = HORSE_PARAMETERS["head_height"],
    head_angle: float = HORSE_PARAMETERS["head_angle"],
    ear_length: float = HORSE_PARAMETERS["ear_length"],
    ear_radius: float = HORSE_PARAMETERS["ear_radius"],
    tail_length: float = HORSE_PARAMETERS["tail_length"],
    tail_radius: float = HORSE_PARAMETERS["tail_radius"],
    tail_angle: float = HORSE_PARAMETERS["tail_angle"],
) -> Body:
    """A meshed parametric horse: one elastic volume, optionally with a rigid insert.

    Nose toward −x, z up, left side at −y, hooves on z = 0 (see the module
    docstring). Every shape length is multiplied by `scale`; `h` and `insert`
    are absolute.

    Parameters
    ----------
    scale : float
        Multiplies every shape length (default 1: 2.40 m long).
    h : float
        Largest element size, m. Thin parts are refined by curvature
        (about 7 elements around a leg) and no element is smaller than
        0.15·h.
    order : {1, 2}
        1: 4-node tetrahedra; 2: 10-node tetrahedra with boundary edge nodes
        on the curved CAD surfaces. The few cells whose curved Jacobian
        ratio falls below 0.1 (at the creases where parts meet) are
        straightened, so no cell is inverted
        (`modalsuper.geometry._gmsh.straighten_bad_p2`).
    insert : ((x0, y0, z0), (x1, y1, z1)), optional
        A box (m) that is fragmented into the mesh: its faces are conforming
        and its cells form region ``"insert"``, the rest region ``"body"``.
        It must lie inside the torso ellipsoid (corners at ellipsoidal radius
        < 0.97). `DEFAULT_INSERT_BOX` is the paper's block. Without an insert
        every cell is in region ``"body"``.
    cache : bool
        Reuse (and store) the mesh in the on-disk cache
        (``$MODALSUPER_CACHE_DIR/meshes`` or ``~/.cache/modalsuper/meshes``).
    torso_length, torso_width, torso_height : float
        Axes of the torso ellipsoid, m (1.45, 0.60, 0.66).
    leg_length : float
        Ground to torso underside, m (0.87); the torso centre is at
        z = leg_length + torso_height / 2.
    leg_radius, hoof_radius : float
        Leg radius at the body and at the hoof, m (0.075, 0.055).
    neck_length, neck_radius : float
        Neck axis length from inside the torso to the head, and its radius
        at the base, m (0.85, 0.16).
    neck_angle : float
        Neck elevation above the horizontal, degrees in (0, 90) (50).
    head_length, head_width, head_height : float
        Axes of the head ellipsoid, m (0.60, 0.22, 0.27); its front 5 % is
        cut off, leaving the flat muzzle.
    head_angle : float
        Head axis below the horizontal, degrees in (0, 90) (40).
    ear_length, ear_radius : float
        Exposed ear length and base radius, m (0.15, 0.035).
    tail_length, tail_radius : float
        Tail axis length (from inside the torso) and base radius, m (0.75, 0.05).
    tail_angle : float
        Tail axis below the horizontal, degrees in (0, 90) (35).

    Returns
    -------
    Body
        Checked (one face-connected piece, positive cells, P2 Jacobians > 0),
        with regions ``"body"`` (and ``"insert"``), landmarks
        ``left_foreleg, left_hindleg, nose, left_ear, tail, belly`` (points
        inside the body, 2–7 cm below its surface; none lies in
        `DEFAULT_INSERT_BOX`) and node
        set ``wall_patch``: the boundary nodes within 0.01·scale m of the
        smallest x, i.e. the flat muzzle face that touches a wall at
        x = min x.

    Raises
    ------
    ValueError
        A parameter is out of range (the message names it and its value).
    modalsuper.geometry.MeshError
        gmsh produced no usable mesh.
    modalsuper.geometry._gmsh.GmshUnavailableError
        gmsh is not installed (``pip install "modalsuper[shapes]"``).

    Examples
    --------
    Meshing takes a few seconds (hence the skips), a cache hit milliseconds:

    >>> from modalsuper.geometry.shapes import horse, DEFAULT_INSERT_BOX
    >>> b = horse(h=0.15, insert=DEFAULT_INSERT_BOX)  # doctest: +SKIP
    >>> sorted(b.regions), b.landmarks["left_foreleg"][1] < 0  # doctest: +SKIP
    (['body', 'insert'], True)
    """
    shape = dict(
        torso_length=torso_length, torso_width=torso_width, torso_height=torso_height,
        leg_length=leg_length, leg_radius=leg_radius, hoof_radius=hoof_radius,
        neck_length=neck_length, neck_radius=neck_radius, neck_angle=neck_angle,
        head_length=head_length, head_width=head_width, head_height=head_height,
        head_angle=head_angle, ear_length=ear_length, ear_radius=ear_radius,
        tail_length=tail_length, tail_radius=tail_radius, tail_angle=tail_angle,
    )
    return make_animal("horse", _parts, shape, scale=scale, h=h, order=order, insert=insert,
                       cache=cache)

