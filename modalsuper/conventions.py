"""Names and units shared by every stage, defined once.

- `MOTIONS`: the six rigid motions, translations then infinitesimal rotations
  about the centre of mass (or an insert's reference point).
- `COMPONENTS`: the Cartesian components of a nodal vector; DOF
  ``3 * node + component``.
- `QUANTITIES`: what a response can be observed as, with the integer code the
  numba kernels take and the SI unit.
- `BODY_SHAPES`: the built-in parametric bodies (`modalsuper.geometry.shapes`).

Units are SI throughout: m, kg, s, N; ``omega`` in rad/s, ``freq`` in Hz;
time is the last axis of every time series.
"""

from __future__ import annotations

__all__ = ["MOTIONS", "COMPONENTS", "QUANTITIES", "QUANTITY_CODES", "UNITS", "BODY_SHAPES"]

#: Rigid motions, in the column order of H0 for a free body.
MOTIONS = ("x", "y", "z", "rx", "ry", "rz")

#: Components of a nodal vector (``dof = 3 * node + component``).
COMPONENTS = ("x", "y", "z")

#: Observable quantities, in kernel-code order.
QUANTITIES = ("displacement", "velocity", "acceleration")

#: Quantity -> integer code of the numba kernels.
QUANTITY_CODES = {q: i for i, q in enumerate(QUANTITIES)}

#: Quantity -> SI unit.
UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s^2"}

#: The built-in parametric bodies.
BODY_SHAPES = ("horse", "camel", "sphere", "bar")
