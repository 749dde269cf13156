"""Contact: the body meets a rigid wall, and the force is found, not prescribed.

- `modalsuper.contact.wall`: `RigidWall` (speed, normal, gap, candidates),
  `contact_time_estimate`.
- `modalsuper.contact.flexibility`: the inertia-relief flexibility at the
  contact DOFs and the residual flexibility of the omitted modes.
- `modalsuper.contact.lcp`: the per-step linear complementarity problem.
- `modalsuper.contact.solver`: `solve_contact`, episodes and re-contact.
- `modalsuper.contact.result`: `ContactResult`, `Episode`.
"""

from .flexibility import ResidualFlexibilityError, contact_flexibility, residual_flexibility
from .lcp import solve_lcp
from .result import ContactResult, Episode
from .solver import ContactError, solve_contact
from .wall import RigidWall, contact_time_estimate

__all__ = ["RigidWall", "solve_contact", "ContactResult", "Episode", "ContactError",
           "contact_time_estimate", "contact_flexibility", "residual_flexibility",
           "ResidualFlexibilityError", "solve_lcp"]
