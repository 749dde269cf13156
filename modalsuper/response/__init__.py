"""The response stage: modal coordinates in closed form, and the direct baseline.

- `modalsuper.response.modal`: `modal_response` (any times), `observe` (the
  uniform fast path), `ModalResponse`, `Observation`.
- `modalsuper.response._kernels`: the numba kernels (private).
- `modalsuper.response.direct`: direct time integration of the full FE system
  (Newmark, HHT-alpha, generalized-alpha, central difference).
- `modalsuper.response.penalty_wall`: central difference on the full FE system
  with a penalty rigid wall (the independent check of `modalsuper.contact`).
- `modalsuper.response.truncation`: what a modal response leaves out.
"""

from .direct import DirectResult, StabilityError, estimate_omega_max, integrate, lumped_mass
from .modal import ModalResponse, Observation, modal_response, observe
from .penalty_wall import PenaltyWall, PenaltyWallResult, integrate_penalty_wall

__all__ = ["modal_response", "observe", "ModalResponse", "Observation", "integrate",
           "DirectResult", "StabilityError", "estimate_omega_max", "lumped_mass", "PenaltyWall",
           "PenaltyWallResult", "integrate_penalty_wall"]
