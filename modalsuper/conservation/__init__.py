"""Energy, momentum and angular momentum of a response, and their balance with the load.

After the pulse the body is free again, so its energy, linear momentum and
angular momentum are constant (Part II, Theorems 3-5); across the pulse they
change by the work, the impulse and the moment of the impulse of the applied
force. The package computes each quantity by two independent routes, modal
and nodal:

- `modalsuper.conservation.quantities`: energies and momenta of nodal fields
  (`kinetic_energy`, `strain_energy`, `total_energy`, `linear_momentum`,
  `angular_momentum`) and of modal coordinates (`momentum_coefficients`,
  `modal_energy`, `modal_momentum`).
- `modalsuper.conservation.work`: what the load puts in (`applied_impulse`,
  `applied_moment`, `applied_work` and its `Work`).
- `modalsuper.conservation.balance_check`: `balance`, all of it checked against
  the tolerances of `modalsuper.tolerances`, in a `Balance`.

Every name is re-exported here: ``from modalsuper.conservation import balance``.

Layout of six-vectors: ``[x, y, z, rx, ry, rz]`` (`modalsuper.conventions.MOTIONS`):
linear momentum (kg m/s) or impulse (N s) first, then angular momentum
(kg m^2/s) or moment of the impulse (N m s) about the centre of mass.
"""

from .balance_check import Balance, balance
from .quantities import (angular_momentum, kinetic_energy, linear_momentum, modal_energy,
                         modal_momentum, momentum_coefficients, strain_energy, total_energy)
from .work import Work, applied_impulse, applied_moment, applied_work

__all__ = [
    "kinetic_energy", "strain_energy", "total_energy", "linear_momentum", "angular_momentum",
    "momentum_coefficients", "modal_energy", "modal_momentum", "applied_impulse",
    "applied_moment", "applied_work", "Work", "Balance", "balance",
]
