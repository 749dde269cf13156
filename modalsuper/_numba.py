"""The one place where numba options are set.

Every kernel in the package is decorated with ``@njit(**NJIT)``:

- ``cache=True``: compiled machine code is written next to the sources
  (``__pycache__``), so only the first run on a machine pays the compilation;
- ``nogil=True``: kernels release the GIL, so a caller may run them from
  threads;
- ``error_model="numpy"``: division follows IEEE rules (no Python
  ``ZeroDivisionError`` checks inside loops); kernels do not validate, their
  public wrappers do.

``fastmath`` is deliberately *not* set: conservation checks (energy,
momentum) must hold to rounding, and fastmath allows reassociation and
flush-to-zero that break bitwise symmetry and reproducibility.
"""

from __future__ import annotations

from numba import njit

__all__ = ["NJIT", "njit"]

#: Keyword options for ``numba.njit`` used by every kernel of the package.
NJIT = dict(cache=True, nogil=True, error_model="numpy")
