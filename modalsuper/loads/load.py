"""The separable load ``f(x, t) = F g(t)``.

`Load(F, history)` is ``F g(t)``; `Load.build` puts the pieces together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .histories import _HISTORY_TYPES
from ..errors import InputError, InputTypeError

__all__ = ["Load"]


# -- the load -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Load:
    """A separable load ``f(x, t) = F g(t)``.

    Parameters
    ----------
    F : array_like, shape (n_dofs,)
        Nodal force per N of history, N/N (from a spatial part's
        ``force_vector``; any DOF layout the modal basis uses).
    history : Rectangle, HalfSine, Hertz, Haversine, Triangle, Tabulated or PiecewiseLinear
        g(t), N.

    Examples
    --------
    >>> from modalsuper.geometry.structured import box_mesh
    >>> from modalsuper.loads import HalfSine, Load, PointForce
    >>> body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    >>> load = Load.build(body, PointForce((0.5, 0.5, 1.0)), (0, 0, -1),
    ...                   HalfSine(0.0, 1e-3, impulse=1.0))
    >>> load.F.shape, round(float(load.F.sum()), 12)
    ((81,), -1.0)
    """

    F: np.ndarray
    history: object

    def __post_init__(self):
        F = np.array(self.F, dtype=np.float64, copy=True)
        if F.ndim != 1 or F.size == 0 or not np.all(np.isfinite(F)):
            raise InputError(f"Load F must be a finite 1-D array (n_dofs,), got shape {F.shape}")
        F.setflags(write=False)
        object.__setattr__(self, "F", F)
        if not isinstance(self.history, _HISTORY_TYPES):
            raise InputTypeError(
                "Load history must be Rectangle, HalfSine, Hertz, Haversine, Triangle, "
                f"Tabulated or PiecewiseLinear, got {type(self.history).__name__}")

    @classmethod
    def build(cls, body, spatial, direction, history) -> "Load":
        """``Load(spatial.force_vector(body, direction), history)``.

        Parameters
        ----------
        body : Body or FEModel
        spatial : PointForce, NodeSetForce or PatchTraction
        direction : array_like, shape (3,)
            Normalised here; zero is an error.
        history : a history (see the class docstring)
        """
        if not hasattr(spatial, "force_vector"):
            raise InputTypeError(f"spatial must be a PointForce, NodeSetForce or PatchTraction, "
                            f"got {type(spatial).__name__}")
        return cls(spatial.force_vector(body, direction), history)

    @property
    def n_dofs(self) -> int:
        """Length of F."""
        return self.F.size

    def value(self, t) -> np.ndarray:
        """Nodal force at time `t` (scalar, s), shape (n_dofs,), N."""
        return self.F * float(self.history.value(float(t)))

    def scaled(self, factor) -> "Load":
        """The load times `factor`."""
        return Load(self.F, self.history.scaled(factor))

    def shifted(self, dt) -> "Load":
        """The load delayed by `dt` seconds."""
        return Load(self.F, self.history.shifted(dt))
