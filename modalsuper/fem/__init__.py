"""The finite-element stage: materials, stiffness and mass, constraints.

- `modalsuper.fem.model`: `Material`, `FEModel` (K and M assembled with numba
  kernels or scikit-fem, P1/P2, curved P2 cells).
- `modalsuper.fem.constraints`: `RigidInsert`, the master-slave rigid region.
- `modalsuper.fem.mass`: `lumped_mass`, the diagonal (row-sum or HRZ) mass.
- `modalsuper.fem._assembly`: the numba element kernels (private).
"""

from .constraints import MOTIONS, RigidInsert
from .mass import lumped_mass
from .model import ASSEMBLERS, STRAIGHT_EDGE_RTOL, FEModel, LockingWarning, Material, curved_cells

__all__ = ["Material", "FEModel", "LockingWarning", "curved_cells", "RigidInsert", "MOTIONS",
           "ASSEMBLERS", "STRAIGHT_EDGE_RTOL", "lumped_mass"]
