"""The wall impact.

`WallImpact` turns "the body hits a wall at x = min x" into a `Load` and the
initial velocity field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..validation import real_number
from .histories import SHAPES
from .load import Load
from ..geometry.body import as_body
from .spatial import PatchTraction
from ..errors import InputError, InputKeyError, InputTypeError

__all__ = ["WallImpact"]


@dataclass(frozen=True)
class WallImpact:
    """The body moving toward -x at `speed` hits a wall at x = min x.

    The wall pushes the patch along +x with a pulse of total impulse
    ``(1 + restitution) m speed`` (m the total mass), so that the rigid
    velocity after the pulse is ``+restitution * speed`` along x (the
    momentum is reversed as asked, whatever the pulse shape and duration).

    Parameters
    ----------
    speed : float
        Approach speed, m/s (> 0).
    restitution : float, optional
        Coefficient of restitution, 0 <= e <= 1 (1: elastic bounce).
    duration : float, optional
        Contact time, s. Default: the bar-wave estimate ``2 L / c`` with L
        the extent of the body along x and ``c = sqrt(E / rho)`` (the
        slowest bar speed among the model's materials): the time a
        compression wave needs to run to the far end and back, the contact
        time of a bar hitting a rigid wall end-on.
    shape : str, optional
        A key of `SHAPES` ("half-sine", "hertz", "haversine", "rectangle",
        "triangle").
    patch : str, optional
        Node set of the contact patch (uniform traction, `PatchTraction`).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.fem.model import FEModel, Material
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import WallImpact
    >>> body = box_mesh(1.0, 0.2, 0.2, n=(2, 1, 1), order=2)
    >>> body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0))
    >>> model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    >>> load, v0 = WallImpact(speed=2.0).build(model)
    >>> round(load.history.impulse, 9), round(load.history.duration, 12)  # 2 L / c
    (160.0, 0.063245553203)
    """

    speed: float
    restitution: float = 1.0
    duration: Optional[float] = None
    shape: str = "half-sine"
    patch: str = "wall_patch"

    def __post_init__(self):
        object.__setattr__(self, "speed", real_number("WallImpact speed", self.speed, positive=True,
                                                unit="m/s"))
        e = real_number("WallImpact restitution", self.restitution)
        if not 0.0 <= e <= 1.0:
            raise InputError(f"WallImpact restitution must be in [0, 1], got {self.restitution!r}")
        object.__setattr__(self, "restitution", e)
        if self.duration is not None:
            object.__setattr__(self, "duration", real_number("WallImpact duration", self.duration,
                                                       positive=True, unit="s"))
        if self.shape not in SHAPES:
            raise InputError(f"WallImpact shape must be one of {sorted(SHAPES)}, "
                             f"got {self.shape!r}")
        if not isinstance(self.patch, str) or not self.patch:
            raise InputTypeError(f"WallImpact patch must be a node-set name, got {self.patch!r}")

    @staticmethod
    def default_duration(model) -> float:
        """The bar-wave contact time estimate.

        Parameters
        ----------
        model : FEModel

        Returns
        -------
        float
            ``2 L / c``, s: L the body's extent along x (m), c the slowest bar
            speed ``sqrt(E / rho)`` among the model's materials (m/s).
        """
        L = float(np.ptp(model.body.points[:, 0]))
        c = min(m.c_bar for m in model.materials.values())
        return 2.0 * L / c

    def impulse(self, model) -> float:
        """Total impulse of the wall, ``(1 + restitution) m speed``, N s.

        Parameters
        ----------
        model : FEModel
            Supplies the total mass m, kg.
        """
        return (1.0 + self.restitution) * model.total_mass * self.speed

    def build(self, model):
        """The load and the initial velocity.

        Parameters
        ----------
        model : FEModel

        Returns
        -------
        load : Load
            Uniform traction on the patch along +x, pulse from t = 0.
        v0 : ndarray, shape (n_dofs,)
            ``-speed`` on every x DOF (a rigid translation, in H0), m/s.
        """
        body = as_body(model)
        if self.patch not in body.node_sets:
            raise InputKeyError(f"WallImpact patch {self.patch!r} is not a node set of the body; "
                           f"it has {sorted(body.node_sets)}")
        duration = self.duration if self.duration is not None else self.default_duration(model)
        hist = SHAPES[self.shape](0.0, duration, impulse=self.impulse(model))
        F = PatchTraction(self.patch).force_vector(body, (1.0, 0.0, 0.0))
        v0 = np.zeros(3 * body.n_points)
        v0[0::3] = -self.speed
        return Load(F, hist), v0
