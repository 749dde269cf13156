"""Several nodal forces with their own histories on shared breakpoints.

`ForceHistories(F, t, f)` is ``sum_c F[:, c] g_c(t)`` with every ``g_c``
piecewise linear on the same times ``t``: the form of a contact force, whose
distribution over the contact nodes changes in time (`modalsuper.contact`
returns one). The modal response takes it as is: each mode is driven by its
own piecewise-linear history ``phi_i^T F f(t)``, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from ..errors import InputError

__all__ = ["ForceHistories"]


@dataclass(frozen=True, eq=False)
class ForceHistories:
    """A sum of nodal force distributions, each with its own piecewise-linear history.

    Parameters
    ----------
    F : array_like or sparse, shape (n_dofs, n_c)
        Force distributions per N of history (e.g. one column per contact
        node: the unit normal on that node's three DOFs).
    t : array_like, shape (K,)
        Breakpoint times, s, finite, non-decreasing (two equal times are a
        jump), ``t[0] >= 0``.
    f : array_like, shape (n_c, K)
        History values at the breakpoints, N; each history is zero before
        ``t[0]`` and from ``t[-1]`` on (right-continuous).

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.loads import ForceHistories
    >>> F = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    >>> load = ForceHistories(F, [0.0, 1.0, 2.0], [[0.0, 2.0, 0.0], [0.0, 0.0, 4.0]])
    >>> load.value(0.5).tolist(), load.impulse().tolist()
    ([1.0, 0.0, 0.0], [2.0, 2.0, 0.0])
    """

    F: object
    t: np.ndarray
    f: np.ndarray

    def __post_init__(self):
        F = sp.csc_matrix(self.F, dtype=np.float64) if sp.issparse(self.F) else sp.csc_matrix(
            np.atleast_2d(np.asarray(self.F, dtype=np.float64)))
        if F.shape[0] == 0 or F.shape[1] == 0 or not np.all(np.isfinite(F.data)):
            raise InputError(f"ForceHistories F must be finite, shape (n_dofs, n_c), got {F.shape}")
        t = np.array(self.t, dtype=np.float64, copy=True)
        f = np.array(self.f, dtype=np.float64, copy=True)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
            raise InputError(f"ForceHistories t must be finite, 1-D with at least 2 times, "
                             f"got shape {t.shape}")
        if np.any(np.diff(t) < 0):
            k = int(np.flatnonzero(np.diff(t) < 0)[0])
            raise InputError(f"ForceHistories t must be non-decreasing, got t[{k}]={float(t[k])!r} > "
                             f"t[{k + 1}]={float(t[k + 1])!r}")
        if t[0] < 0:
            raise InputError(f"ForceHistories t must start at t >= 0 (the initial conditions are "
                             f"at t = 0), got t[0]={float(t[0])!r}")
        if f.shape != (F.shape[1], t.size) or not np.all(np.isfinite(f)):
            raise InputError(f"ForceHistories f must be finite, shape (n_c, K) = "
                             f"({F.shape[1]}, {t.size}), got {f.shape}")
        for a in (t, f):
            a.setflags(write=False)
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "f", f)

    @property
    def n_dofs(self) -> int:
        """Rows of F."""
        return self.F.shape[0]

    @property
    def n_histories(self) -> int:
        """Columns of F, n_c."""
        return self.F.shape[1]

    def history_values(self, t) -> np.ndarray:
        """The histories at time `t` (scalar, s), shape (n_c,), N (right-continuous)."""
        t = float(t)
        tb = self.t
        if t < tb[0] or t >= tb[-1]:
            return np.zeros(self.n_histories)
        k = int(np.searchsorted(tb, t, side="right")) - 1
        h = tb[k + 1] - tb[k]
        s = (t - tb[k]) / h
        return (1.0 - s) * self.f[:, k] + s * self.f[:, k + 1]

    def value(self, t) -> np.ndarray:
        """Nodal force at time `t` (scalar, s), shape (n_dofs,), N."""
        return np.asarray(self.F @ self.history_values(t)).ravel()

    def history_impulses(self) -> np.ndarray:
        """``int g_c dt`` of every history (trapezoid, exact), shape (n_c,), N s."""
        return 0.5 * (self.f[:, 1:] + self.f[:, :-1]) @ np.diff(self.t)

    def impulse(self) -> np.ndarray:
        """Nodal impulse ``F int g dt``, shape (n_dofs,), N s."""
        return np.asarray(self.F @ self.history_impulses()).ravel()

    def modal_histories(self, phi) -> np.ndarray:
        """Histories of the modal forces ``phi^T F f``, shape (n_modes, K).

        Parameters
        ----------
        phi : ndarray, shape (n_dofs, n_modes)
            Only the rows that F touches are read (O(nnz(F) n_modes)).
        """
        rows = np.unique(self.F.indices)
        P = np.asarray(self.F[rows].T @ phi[rows]).T  # (n_modes, n_c)
        return P @ self.f
