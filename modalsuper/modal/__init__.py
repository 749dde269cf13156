"""The modal stage: the null space H0 and the elastic modes, and their cache.

- `modalsuper.modal.basis`: `ModalBasis` (built H0, shift-invert block
  Lanczos or the dense path), `rigid_basis`, `effective_mass`.
- `modalsuper.modal.lanczos`: the block Lanczos eigen-solver.
- `modalsuper.modal.cache`: `get_basis`, the HDF5 cache keyed by content.
- `modalsuper.modal._sparse_product`: repeated sparse products with blocks.
"""

from .basis import ModalBasis, ModalError, effective_mass, rigid_basis
from .cache import CacheWarning, basis_key, get_basis, load_basis, save_basis
from .lanczos import LanczosBreakdown, block_lanczos

__all__ = ["ModalBasis", "ModalError", "rigid_basis", "effective_mass", "get_basis", "basis_key",
           "save_basis", "load_basis", "CacheWarning", "block_lanczos", "LanczosBreakdown"]
