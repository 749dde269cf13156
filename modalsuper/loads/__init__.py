"""Loads ``f(x, t) = F(x) g(t)``: time histories, spatial distributions, the wall impact.

One module per concept; import every name from here.

- `modalsuper.loads.histories`: time histories g(t) (`Rectangle`, `HalfSine`,
  `Hertz`, `Haversine`, `Triangle`, `Tabulated`, `PiecewiseLinear`,
  `history`, `SHAPES`).
- `modalsuper.loads.spatial`: spatial distributions F (`PointForce`,
  `NodeSetForce`, `PatchTraction`, `direction_vector`).
- `modalsuper.loads.load`: `Load`, the separable load ``F g(t)``.
- `modalsuper.loads.multi`: `ForceHistories`, several distributions with their own
  piecewise-linear histories on shared breakpoints (a contact force).
- `modalsuper.loads.wall`: `WallImpact`, the body hitting a wall.
"""

from ..geometry.locate import OutsideBodyError
from .histories import (SHAPES, HalfSine, Haversine, Hertz, PiecewiseLinear, Rectangle,
                        Tabulated, Triangle, history)
from .load import Load
from .multi import ForceHistories
from .spatial import NodeSetForce, PatchTraction, PointForce, direction_vector
from .wall import WallImpact

__all__ = [
    "PiecewiseLinear", "Rectangle", "HalfSine", "Hertz", "Haversine", "Triangle", "Tabulated",
    "SHAPES", "history", "PointForce", "NodeSetForce", "PatchTraction", "Load", "ForceHistories", "WallImpact",
    "direction_vector", "OutsideBodyError",
]
