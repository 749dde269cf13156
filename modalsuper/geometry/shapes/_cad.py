"""CAD primitives of the animals as plain numpy data, and the anatomy they share.

`Ellipsoid` and `Cone` describe a part without gmsh (so landmarks, overlaps
and the insert can be checked cheaply) and build themselves in gmsh's
OpenCASCADE kernel. `legs_and_belly` and `head_and_ears` assemble the parts
that the horse and the camel have in common, with their landmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ...errors import InputError

__all__ = [
    "Ellipsoid",
    "Cone",
    "check_embedded",
    "EMBED_MARGIN",
    "legs_and_belly",
    "head_and_ears",
    "check_legs_and_head",
    "LANDMARKS",
    "check_muzzle_in_front",
]

#: Landmark names (the paper's six sensor sites; "left" is the −y side).
LANDMARKS = ("left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly")


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid whose first axis lies in the x–z plane and second along y.

    ``centre`` (3,) in m; ``axis`` (3,) direction of the first semi-axis (its
    y component must be 0); ``semi`` = (a, b, c), the semi-axes in m along
    ``axis``, along y and along ``axis × y``; ``cut_x``: keep only the part
    with x >= cut_x (a flat face there), or None.
    """

    centre: np.ndarray
    axis: np.ndarray
    semi: tuple
    cut_x: float | None = None

    @property
    def frame(self) -> np.ndarray:
        """Columns: the three unit axis directions."""
        u = _unit(self.axis)
        y = np.array([0.0, 1.0, 0.0])
        return np.column_stack([u, y, np.cross(u, y)])

    def radius(self, x) -> np.ndarray:
        """Ellipsoidal radius of points x (..., 3): < 1 inside, 1 on the surface."""
        local = (np.asarray(x, dtype=np.float64) - self.centre) @ self.frame
        return np.linalg.norm(local / np.asarray(self.semi), axis=-1)

    def extreme_point(self, direction) -> np.ndarray:
        """The surface point furthest along `direction` (3,)."""
        M = self.frame * np.asarray(self.semi)  # x = c + M s, |s| = 1
        g = M.T @ _unit(direction)
        return self.centre + M @ (g / np.linalg.norm(g))

    def min_x(self) -> float:
        """Smallest x of the part (after the cut), m."""
        x = float(self.extreme_point([-1.0, 0.0, 0.0])[0])
        return x if self.cut_x is None else max(x, self.cut_x)

    def build(self, occ):
        """Add the part to gmsh's OCC model; return its (dim, tag) list."""
        a, b, c = self.semi
        if a == b == c:  # an exact (analytic) sphere is cheaper for the booleans
            tag = occ.addSphere(0.0, 0.0, 0.0, a)
        else:
            tag = occ.addSphere(0.0, 0.0, 0.0, 1.0)
            # Turn the unit sphere's poles onto ±y before stretching: with the
            # poles at the sides, away from every joint, gmsh's curvature sizes
            # on the stretched (B-spline) surface stay sane and the booleans
            # are faster (measured: 1.2-1.9 s vs 3.3-4.7 s to the surface mesh).
            occ.rotate([(3, tag)], 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, math.pi / 2)
            occ.dilate([(3, tag)], 0.0, 0.0, 0.0, a, b, c)
        u = _unit(self.axis)
        theta = math.atan2(-u[2], u[0])  # rotation about +y taking x to u
        if theta:
            occ.rotate([(3, tag)], 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, theta)
        occ.translate([(3, tag)], *map(float, self.centre))
        if self.cut_x is None:
            return [(3, tag)]
        big = 4.0 * max(self.semi)
        lo = self.centre - big
        knife = occ.addBox(lo[0], lo[1], lo[2], self.cut_x - lo[0], 2 * big, 2 * big)
        out, _ = occ.cut([(3, tag)], [(3, knife)])
        return out


@dataclass(frozen=True)
class Cone:
    """A truncated cone from ``base`` (3,) to ``tip`` (3,), radii ``r_base``, ``r_tip`` (m)."""

    base: np.ndarray
    tip: np.ndarray
    r_base: float
    r_tip: float

    def at(self, s: float) -> np.ndarray:
        """The point a fraction `s` of the way from base to tip on the axis."""
        return self.base + s * (self.tip - self.base)

    def radius_at(self, s: float) -> float:
        """Radius (m) a fraction `s` of the way from base to tip."""
        return self.r_base + s * (self.r_tip - self.r_base)

    def rim(self, s: float, n: int = 48) -> np.ndarray:
        """n points (n, 3) on the circle of the cone a fraction `s` along its axis."""
        d = _unit(self.tip - self.base)
        e1 = _unit(np.cross(d, [0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.cross(d, [1.0, 0, 0]))
        e2 = np.cross(d, e1)
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)[:, None]
        return self.at(s) + self.radius_at(s) * (np.cos(t) * e1 + np.sin(t) * e2)

    def min_x(self) -> float:
        """Smallest x of the part, m."""
        return float(min(self.rim(0.0)[:, 0].min(), self.rim(1.0)[:, 0].min()))

    def build(self, occ):
        """Add the part to gmsh's OCC model; return its (dim, tag) list."""
        d = self.tip - self.base
        tag = occ.addCone(*map(float, self.base), *map(float, d), float(self.r_base),
                          float(self.r_tip))
        return [(3, tag)]


#: A cone's end disk must lie inside the part it is embedded in with every rim
#: point at an ellipsoidal radius below this value.
EMBED_MARGIN = 0.93


def check_embedded(cone: Cone, end: str, parent: Ellipsoid, what: str, hint: str) -> None:
    """ValueError unless the `end` ("base" or "tip") disk of `cone` lies inside `parent`.

    Parts are fused; an end disk poking just out of its parent would leave a
    sliver face that gmsh cannot mesh well, so the parameters are refused.
    """
    r = parent.radius(cone.rim(0.0 if end == "base" else 1.0)).max()
    if r >= EMBED_MARGIN:
        raise InputError(
            f"these shape parameters put the {what} too close to the surface "
            f"(ellipsoidal radius {r:.3f} >= {EMBED_MARGIN}); {hint}"
        )


def head_and_ears(neck_top, p, muzzle_fraction: float = 0.05):
    """The head, two ears and the ``nose`` and ``left_ear`` landmarks.

    The head is an ellipsoid (axes ``head_length, head_width, head_height``)
    pointing forward and down at ``head_angle`` degrees below the horizontal,
    placed so that `neck_top` (3,), where the neck's axis ends, sits behind
    and above its centre (head-local (-0.35 a, 0, 0.2 c)). Its front
    `muzzle_fraction` of ``head_length`` (measured along x from its tip) is
    cut off, leaving a flat muzzle at the smallest x. Ears are truncated cones
    standing on the upper back of the head, tilted outward; ``left_ear`` is
    30 % up the exposed part of the −y ear, ``nose`` is on the line from the
    head's tip to its centre, 0.18·head_length from the tip.
    """
    a, b, c = p["head_length"] / 2, p["head_width"] / 2, p["head_height"] / 2
    th = np.deg2rad(p["head_angle"])
    dh = np.array([-np.cos(th), 0.0, -np.sin(th)])  # forward and down
    y = np.array([0.0, 1.0, 0.0])
    up = np.array([-np.sin(th), 0.0, np.cos(th)])  # the head's third axis, upward
    centre = neck_top + 0.35 * a * dh - 0.2 * c * up
    tip = Ellipsoid(centre, dh, (a, b, c)).extreme_point([-1.0, 0.0, 0.0])
    depth = muzzle_fraction * p["head_length"]
    head = Ellipsoid(centre, dh, (a, b, c), cut_x=float(tip[0] + depth))
    towards = (centre - tip) / np.linalg.norm(centre - tip)
    nose = tip + (muzzle_fraction + 0.13) * p["head_length"] * towards
    ears, left_ear = [], None
    for sy in (-1.0, 1.0):
        # a point on the head surface, then the ear axis through it
        q = centre - 0.45 * a * dh + sy * 0.45 * b * y + np.sqrt(1 - 2 * 0.45**2) * c * up
        e = up + 0.25 * sy * y
        e /= np.linalg.norm(e)
        ear = Cone(q - 0.4 * p["ear_length"] * e, q + p["ear_length"] * e,
                   p["ear_radius"], 0.3 * p["ear_radius"])
        ears.append(ear)
        if sy < 0:
            left_ear = q + 0.3 * p["ear_length"] * e
    return head, ears, {"nose": nose, "left_ear": left_ear}


def legs_and_belly(torso: Ellipsoid, p, *, x_frac: float = 0.58, y_frac: float = 0.38):
    """Four legs and the ``left_foreleg``, ``left_hindleg`` and ``belly`` landmarks.

    Legs are truncated cones standing on z = 0 (radius ``hoof_radius``) and
    ending at the torso's centre height (radius ``leg_radius``), at
    x = ±x_frac·a, y = ±y_frac·b for torso semi-axes a, b. Leg landmarks are
    on the −y legs' axes at 0.35·leg_length above the ground; ``belly`` is
    0.2·c above the torso's underside at x = 0, y = −0.25·b.
    """
    a, b, c = torso.semi
    zc = float(torso.centre[2])
    legs, marks = [], {}
    for sx, fore_hind in ((-1.0, "fore"), (1.0, "hind")):
        for sy in (-1.0, 1.0):
            x, y = sx * x_frac * a, sy * y_frac * b
            legs.append(Cone(np.array([x, y, 0.0]), np.array([x, y, zc]),
                             p["hoof_radius"], p["leg_radius"]))
            if sy < 0:
                marks[f"left_{fore_hind}leg"] = np.array([x, y, 0.35 * p["leg_length"]])
    yb = -0.25 * b
    marks["belly"] = np.array([0.0, yb, zc - c * np.sqrt(1 - 0.25**2) + 0.2 * c])
    return legs, marks


def check_muzzle_in_front(head: Ellipsoid, parts) -> None:
    """ValueError unless the flat muzzle is the front-most (smallest-x) part."""
    for part in parts:
        if part is not head and part.min_x() <= head.cut_x + 0.01 * head.semi[0]:
            raise InputError(
                "these shape parameters bring another part in front of the muzzle "
                f"(x = {part.min_x():.3f} m vs the muzzle at x = {head.cut_x:.3f} m); "
                "lengthen the neck (neck_length) or the head (head_length)"
            )


def check_legs_and_head(torso, legs, neck, head, ears):
    """`check_embedded` for the parts that horse and camel share."""
    for leg in legs:
        check_embedded(leg, "tip", torso, "top of a leg",
                       "reduce leg_radius or enlarge torso_width / torso_length")
    check_embedded(neck, "tip", head, "top of the neck", "enlarge head_width / head_height")
    for ear in ears:
        check_embedded(ear, "base", head, "base of an ear",
                       "reduce ear_radius or enlarge the head")
