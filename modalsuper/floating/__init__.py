"""Floating frame: the rigid motion of a free body after the last load, in closed form.

- `modalsuper.floating.rotation`: `TorqueFreeRotation`, the Euler–Poinsot
  rotation R(t), omega(t) of a rigid body on which no torque acts, exact at any time.
- `modalsuper.floating.response`: `floating_response`, the floating-frame
  response after the last load (`FloatingResponse`: c(t), R(t) and the
  body-frame elastic modes combined, conservation, coupling estimates).
- `modalsuper.floating.coupled`: `coupled_response`, the reduced FFRF model
  with every rotation-deformation coupling kept (`CoupledResponse`, the same
  API), and `decoupling_error`, the estimate `floating_response(frame="floating")`
  switches on.
- `modalsuper.floating.recontact`: `wall_return`, the first return of a floating
  body to the wall (conservative advancement: cannot step over a touch).
- `modalsuper.floating.tumbling`: `tumbling_motion`, contact, flight and every
  return to the wall chained (`TumblingMotion`), each contact linearised about
  the body's current orientation.
- `modalsuper.floating.elliptic`: Jacobi elliptic functions and the integral of
  the third kind, accurate up to the separatrix (m -> 1), which it is built on.

>>> import numpy as np
>>> from modalsuper.floating import TorqueFreeRotation
>>> R, omega = TorqueFreeRotation(np.diag([1.0, 2.0, 3.0]), [1.0, 0.1, 0.1]).at([0.0, 1.0])
>>> bool(np.allclose(R[0], np.eye(3)))
True
"""

from .coupled import CoupledResponse, coupled_response, decoupling_error, inertia_invariants
from .elliptic import complete_pi, jacobi, jacobi_inverse, jacobi_pi, quarter_period
from .response import FloatingResponse, floating_response, rotation_from_vector
from .recontact import WallReturn, wall_return
from .rotation import TorqueFreeRotation
from .tumbling import TumblingMotion, TumblingSegment, tumbling_motion

__all__ = ["TorqueFreeRotation", "FloatingResponse", "floating_response", "rotation_from_vector",
           "CoupledResponse", "coupled_response", "decoupling_error", "inertia_invariants",
           "wall_return", "WallReturn", "tumbling_motion", "TumblingMotion", "TumblingSegment",
           "jacobi", "jacobi_inverse", "jacobi_pi", "complete_pi", "quarter_period"]
