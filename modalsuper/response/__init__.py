"""The response stage: modal coordinates in closed form, and the direct baseline.

- `modalsuper.response.modal`: `modal_response` (any times), `observe` (the
  uniform fast path), `ModalResponse`, `Observation`.
- `modalsuper.response._kernels`: the numba kernels (private).
- `modalsuper.response.direct`: direct time integration of the full FE system
  (Newmark, HHT-alpha, generalized-alpha, central difference).
"""

from .direct import DirectResult, StabilityError, estimate_omega_max, integrate, lumped_mass
from .modal import ModalResponse, Observation, modal_response, observe

__all__ = ["modal_response", "observe", "ModalResponse", "Observation", "integrate",
           "DirectResult", "StabilityError", "estimate_omega_max", "lumped_mass"]
