"""A parametric two-humped camel made of OpenCASCADE primitives, meshed with gmsh.

Same frame and conventions as `horse`: nose toward −x, z up, left side at −y,
feet on z = 0, the same six landmarks and a flat muzzle as the wall patch.
The torso is an ellipsoid centred at ``(0, 0, leg_length + torso_height / 2)``
= (0, 0, 1.5) m by default, with two hump ellipsoids on top; the neck has a
lower part (forward, slightly up) and an upper part (steeply up), joined by a
ball. With the defaults the camel is 2.50 m long and 2.52 m tall.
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
from ...errors import InputError

__all__ = ["camel", "CAMEL_PARAMETERS", "CAMEL_INSERT_BOX"]

#: A rigid block inside the default camel's torso (m), like `DEFAULT_INSERT_BOX` for the horse.
CAMEL_INSERT_BOX = ((-0.3, -0.15, 1.35), (0.3, 0.15, 1.65))

#: Default shape parameters of `camel`: lengths in m (before `scale`), angles in degrees.
CAMEL_PARAMETERS = MappingProxyType({
    "torso_length": 1.50,
    "torso_width": 0.60,
    "torso_height": 0.70,
    "hump_length": 0.44,
    "hump_width": 0.34,
    "hump_height": 0.28,
    "hump_spacing": 0.70,
    "leg_length": 1.15,
    "leg_radius": 0.07,
    "hoof_radius": 0.06,
    "neck_length": 0.80,
    "neck_radius": 0.15,
    "neck_angle": 20.0,
    "upper_neck_length": 0.55,
    "upper_neck_angle": 75.0,
    "head_length": 0.50,
    "head_width": 0.20,
    "head_height": 0.22,
    "head_angle": 15.0,
    "ear_length": 0.08,
    "ear_radius": 0.025,
    "tail_length": 0.55,
    "tail_radius": 0.04,
    "tail_angle": 60.0,
})


def _parts(p):
    a, b, c = p["torso_length"] / 2, p["torso_width"] / 2, p["torso_height"] / 2
    zc = p["leg_length"] + c
    torso = Ellipsoid(np.array([0.0, 0.0, zc]), np.array([1.0, 0.0, 0.0]), (a, b, c))
    legs, marks = legs_and_belly(torso, p)

    humps = []
    for sx in (-1.0, 1.0):
        x = sx * p["hump_spacing"] / 2
        top = zc + c * np.sqrt(max(1.0 - (x / a) ** 2, 0.0))
        semi = (p["hump_length"] / 2, p["hump_width"] / 2, p["hump_height"] + 0.1 * c)
        humps.append(Ellipsoid(np.array([x, 0.0, top - 0.1 * c]), np.array([1.0, 0.0, 0.0]),
                               semi))

    # lower neck: forward and slightly up; a ball joint; upper neck: steeply up
    t1, t2 = np.deg2rad(p["neck_angle"]), np.deg2rad(p["upper_neck_angle"])
    d1 = np.array([-np.cos(t1), 0.0, np.sin(t1)])
    d2 = np.array([-np.cos(t2), 0.0, np.sin(t2)])
    base = np.array([-0.6 * a, 0.0, zc + 0.2 * c])
    knee = base + p["neck_length"] * d1
    r_knee = 0.75 * p["neck_radius"]
    r_mid = 0.8 * r_knee
    r_top = 0.7 * min(p["head_width"], p["head_height"]) / 2
    lower = Cone(base, knee, p["neck_radius"], r_mid)
    joint = Ellipsoid(knee, np.array([1.0, 0.0, 0.0]), (r_knee, r_knee, r_knee))
    top = knee + p["upper_neck_length"] * d2
    upper = Cone(knee, top, r_mid, r_top)
    head, ears, head_marks = head_and_ears(top, p)

    tt = np.deg2rad(p["tail_angle"])
    dt = np.array([np.cos(tt), 0.0, -np.sin(tt)])
    t0 = np.array([0.75 * a, 0.0, zc + 0.2 * c])
    tail = Cone(t0, t0 + p["tail_length"] * dt, p["tail_radius"], 0.5 * p["tail_radius"])
    marks.update(head_marks)
    marks["tail"] = tail.at(0.8)

    hint = "reduce neck_radius or enlarge the torso"
    check_embedded(lower, "base", torso, "neck base", hint)
    check_embedded(tail, "base", torso, "tail base", "reduce tail_radius or enlarge the torso")
    check_legs_and_head(torso, legs, upper, head, ears)
    gap = p["hump_spacing"] - p["hump_length"]
    if gap < 0.1 * p["hump_length"]:
        raise InputError(
            f"hump_spacing={p['hump_spacing']!r} must exceed 1.1 * hump_length "
            f"({1.1 * p['hump_length']!r}) so that the humps stay apart"
        )
    if p["hump_spacing"] / 2 + p["hump_length"] / 2 > 0.9 * a:
        raise InputError(
            f"the humps (hump_spacing={p['hump_spacing']!r}, hump_length={p['hump_length']!r}) "
            f"reach beyond the torso (torso_length={2 * a!r})"
        )
    parts = [torso, *humps, *legs, lower, joint, upper, head, *ears, tail]
    check_muzzle_in_front(head, parts)
    return parts, torso, {k: marks[k] for k in LANDMARKS}


def camel(
    scale: float = 1.0,
    *,
    h: float = 0.10,
    order: int = 2,
    insert=None,
    cache: bool = True,
    torso_length: float = CAMEL_PARAMETERS["torso_length"],
    torso_width: float = CAMEL_PARAMETERS["torso_width"],
    torso_height: float = CAMEL_PARAMETERS["torso_height"],
    hump_length: float = CAMEL_PARAMETERS["hump_length"],
    hump_width: float = CAMEL_PARAMETERS["hump_width"],
    hump_height: float = CAMEL_PARAMETERS["hump_height"],
    hump_spacing: float = CAMEL_PARAMETERS["hump_spacing"],
    leg_length: float = CAMEL_PARAMETERS["leg_length"],
    leg_radius: float = CAMEL_PARAMETERS["leg_radius"],
    hoof_radius: float = CAMEL_PARAMETERS["hoof_radius"],
    neck_length: float = CAMEL_PARAMETERS["neck_length"],
    neck_radius: float = CAMEL_PARAMETERS["neck_radius"],
    neck_angle: float = CAMEL_PARAMETERS["neck_angle"],
    upper_neck_length: float = CAMEL_PARAMETERS["upper_neck_length"],
    upper_neck_angle: float = CAMEL_PARAMETERS["upper_neck_angle"],
    head_length: float = CAMEL_PARAMETERS["head_length"],
    head_width: float = CAMEL_PARAMETERS["head_width"],
    head_height: float = CAMEL_PARAMETERS["head_height"],
    head_angle: float = CAMEL_PARAMETERS["head_angle"],
    ear_length: float = CAMEL_PARAMETERS["ear_length"],
    ear_radius: float = CAMEL_PARAMETERS["ear_radius"],
    tail_length: float = CAMEL_PARAMETERS["tail_length"],
    tail_radius: float = CAMEL_PARAMETERS["tail_radius"],
    tail_angle: float = CAMEL_PARAMETERS["tail_angle"],
) -> Body:
    """A meshed parametric two-humped camel, optionally with a rigid insert.

    Nose toward −x, z up, left side at −y, feet on z = 0 (see the module
    docstring). Every shape length is multiplied by `scale`; `h` and `insert`
    are absolute. `h`, `order`, `insert`, `cache` and the returned body are
    as for `modalsuper.geometry.shapes.horse`.

    Parameters
    ----------
    scale : float
        Multiplies every shape length (default 1: 2.50 m long).
    h : float
        Largest element size, m.
    order : {1, 2}
        4-node or curved 10-node tetrahedra.
    insert : ((x0, y0, z0), (x1, y1, z1)), optional
        A box (m) inside the torso, meshed as region ``"insert"``;
        `CAMEL_INSERT_BOX` suits the default camel.
    cache : bool
        Reuse (and store) the mesh in the on-disk cache.
    torso_length, torso_width, torso_height : float
        Axes of the torso ellipsoid, m (1.50, 0.60, 0.70).
    hump_length, hump_width : float
        Length (x) and width (y) of each hump ellipsoid, m (0.44, 0.34).
    hump_height : float
        Height of each hump above the torso's top line, m (0.28).
    hump_spacing : float
        Distance between the hump centres along x, m (0.70); must exceed
        1.1·hump_length.
    leg_length : float
        Ground to torso underside, m (1.15).
    leg_radius, hoof_radius : float
        Leg radius at the body and at the foot, m (0.07, 0.06).
    neck_length, neck_radius : float
        Lower neck length (from inside the torso to the joint) and base
        radius, m (0.80, 0.15).
    neck_angle : float
        Lower neck elevation above the horizontal, degrees in (0, 90) (20).
    upper_neck_length : float
        Upper neck length from the joint to the head, m (0.55).
    upper_neck_angle : float
        Upper neck elevation, degrees in (0, 90) (75).
    head_length, head_width, head_height : float
        Axes of the head ellipsoid, m (0.50, 0.20, 0.22).
    head_angle : float
        Head axis below the horizontal, degrees in (0, 90) (15).
    ear_length, ear_radius : float
        Exposed ear length and base radius, m (0.08, 0.025).
    tail_length, tail_radius : float
        Tail axis length (from inside the torso) and base radius, m (0.55, 0.04).
    tail_angle : float
        Tail axis below the horizontal, degrees in (0, 90) (60).

    Returns
    -------
    Body
        Checked; regions ``"body"`` (and ``"insert"``); landmarks
        ``left_foreleg, left_hindleg, nose, left_ear, tail, belly``; node set
        ``wall_patch`` (boundary nodes within 0.01·scale m of the smallest x:
        the flat muzzle).

    Raises
    ------
    ValueError
        A parameter is out of range (the message names it and its value).
    modalsuper.geometry.MeshError
        gmsh produced no usable mesh.

    Examples
    --------
    >>> from modalsuper.geometry.shapes import camel
    >>> b = camel(h=0.15)  # doctest: +SKIP
    >>> b.landmarks["left_foreleg"][1] < 0  # doctest: +SKIP
    True
    """
    shape = dict(
        torso_length=torso_length, torso_width=torso_width, torso_height=torso_height,
        hump_length=hump_length, hump_width=hump_width, hump_height=hump_height,
        hump_spacing=hump_spacing, leg_length=leg_length, leg_radius=leg_radius,
        hoof_radius=hoof_radius, neck_length=neck_length, neck_radius=neck_radius,
        neck_angle=neck_angle, upper_neck_length=upper_neck_length,
        upper_neck_angle=upper_neck_angle, head_length=head_length, head_width=head_width,
        head_height=head_height, head_angle=head_angle, ear_length=ear_length,
        ear_radius=ear_radius, tail_length=tail_length, tail_radius=tail_radius,
        tail_angle=tail_angle,
    )
    return make_animal("camel", _parts, shape, scale=scale, h=h, order=order, insert=insert,
                       cache=cache)
