"""Size and memory of an eigen-solve, estimated before it starts.

`estimate_eigen` turns a mesh's node count and the requested number of modes
into an `EigenBudget`: the DOFs (3 per node), the free DOFs after a rigid
insert, the memory of the dense vectors (the Lanczos basis of
``max(2 k + 1, k + 40)`` vectors plus the ``k`` modes over all DOFs, 8 bytes a
value) and of the sparse factorisation of ``K - sigma M``. `check_eigen_budget`
refuses, with the estimate in the message, a request for more than
`tolerances.BUDGET_MAX_MODE_FRACTION` of the free DOFs as modes (a sparse
shift-invert solve is the wrong tool there, and a mesh that coarse cannot
resolve them; the dense path takes every mode of a model up to
`tolerances.DENSE_MAX_DOFS` free DOFs) and one whose estimate exceeds the
memory the machine has available (`available_memory`).

The factor's size follows the nested-dissection law of 3-D meshes,
``nnz(L) = BUDGET_FILL_COEFF * n ** (4/3)``; measured with PARDISO on P2 box
meshes of 2 205, 14 391 and 45 201 DOFs: 10.6, 13.1 and 14.3 ``n ** (4/3)``
(the coefficient of 30 leaves room for compact bodies).

`weyl_mode_count` estimates how many modes lie below a frequency (Weyl's
law of an elastic solid), for requests by ``f_max``.

>>> b = estimate_eigen(1000, 40)
>>> b.n_dofs, b.n_free, b.n_modes
(3000, 3000, 40)
>>> check_eigen_budget(estimate_eigen(1000, 2000), available=2**34)
Traceback (most recent call last):
...
modalsuper.errors.InputError: n_modes=2000 is more than half of the model's 2994 free elastic DOFs (3000 DOFs, 6 rigid): a sparse eigen-solve for that many modes is the wrong tool (estimate 0.131 GiB = vectors 0.112 GiB + factorisation 0.0193 GiB); ask for at most 1497 modes or use a finer mesh
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass

from .. import tolerances as tol
from ..errors import InputError

__all__ = ["EigenBudget", "estimate_eigen", "check_eigen_budget", "available_memory",
           "weyl_mode_count"]

log = logging.getLogger(__name__)

_GIB = 2.0 ** 30


@dataclass(frozen=True)
class EigenBudget:
    """The estimated size of one eigen-solve.

    Attributes
    ----------
    n_dofs : int
        3 x the node count.
    n_free : int
        Unknowns after the constraint (a rigid insert's nodes become its free motions).
    n_rigid : int
        Dimension of the null space H0.
    n_modes : int
        Elastic modes asked for.
    bytes_vectors, bytes_factor : float
        Memory of the dense vectors and of the sparse factorisation, bytes.
    """

    n_dofs: int
    n_free: int
    n_rigid: int
    n_modes: int
    bytes_vectors: float
    bytes_factor: float

    @property
    def bytes_total(self) -> float:
        """Vectors plus factorisation, bytes."""
        return self.bytes_vectors + self.bytes_factor

    @property
    def max_modes(self) -> int:
        """The most elastic modes `check_eigen_budget` accepts for this model."""
        n_elastic = max(self.n_free - self.n_rigid, 0)
        if self.n_free <= tol.DENSE_MAX_DOFS:
            return n_elastic
        return int(tol.BUDGET_MAX_MODE_FRACTION * n_elastic)

    def describe(self) -> str:
        """One line: ``estimate 1.2 GiB = vectors 1 GiB + factorisation 0.2 GiB``."""
        return (f"estimate {self.bytes_total / _GIB:.3g} GiB = vectors "
                f"{self.bytes_vectors / _GIB:.3g} GiB + factorisation "
                f"{self.bytes_factor / _GIB:.3g} GiB")


def estimate_eigen(n_nodes: int, n_modes: int, *, n_free=None, n_rigid: int = 6) -> EigenBudget:
    """Estimate the size of an eigen-solve for `n_modes` modes of a mesh of `n_nodes` nodes.

    Parameters
    ----------
    n_nodes : int
        Nodes of the mesh.
    n_modes : int
        Elastic modes asked for.
    n_free : int, optional
        Unknowns after the constraint; default ``3 n_nodes`` (a free body).
    n_rigid : int, optional
        Dimension of H0 (6 free, the insert's free motions otherwise).

    Returns
    -------
    EigenBudget
    """
    n_dofs = 3 * int(n_nodes)
    n_free = n_dofs if n_free is None else int(n_free)
    k = int(n_modes)
    if n_free <= tol.DENSE_MAX_DOFS:  # dense eigh: two n x n matrices and the modes
        vec = 8.0 * (2 * n_free * n_free + k * n_dofs)
        return EigenBudget(n_dofs, n_free, int(n_rigid), k, vec, 0.0)
    ncv = min(max(2 * k + 1, k + 40), n_free)
    vec = 8.0 * (ncv * n_free + k * n_dofs)
    factor = tol.BUDGET_BYTES_PER_FACTOR_ENTRY * tol.BUDGET_FILL_COEFF * n_free ** (4.0 / 3.0)
    return EigenBudget(n_dofs, n_free, int(n_rigid), k, vec, factor)


def available_memory():
    """Memory available to a new computation, bytes, and where the number came from.

    Reads ``MemAvailable`` of ``/proc/meminfo`` (Linux), else
    ``os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")``.

    Returns
    -------
    (float or None, str)
        Bytes (None when neither source is there: no memory check is made)
        and the source's name.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0, "/proc/meminfo MemAvailable"
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages, size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
        if pages > 0 and size > 0:
            return float(pages) * float(size), "sysconf SC_AVPHYS_PAGES"
    except (AttributeError, ValueError, OSError):
        pass
    return None, "unknown"


def check_eigen_budget(budget: EigenBudget, *, available="auto", what="n_modes",
                       limit_modes: bool = True) -> EigenBudget:
    """Refuse an eigen-solve that is too large for the model or the machine.

    Parameters
    ----------
    budget : EigenBudget
    available : float, None or "auto", optional
        Bytes the solve may use; ``"auto"``: `available_memory` times
        `tolerances.BUDGET_MEMORY_FRACTION`; None: no memory check.
    what : str, optional
        The parameter that asked for the modes, for the message (``what=n``
        is added unless it holds an ``=`` already).
    limit_modes : bool, optional
        Check the number of modes against `EigenBudget.max_modes` (False: the
        memory only, e.g. for a mode count that is an estimate).

    Returns
    -------
    EigenBudget
        `budget`, when it fits.

    Raises
    ------
    InputError
        More modes than `EigenBudget.max_modes`, or more memory than available;
        the message gives the estimate.
    """
    source = "given"
    if isinstance(available, str) and available == "auto":
        avail, source = available_memory()
        if avail is None:
            log.info("available memory unknown (no /proc/meminfo, no sysconf): "
                     "the eigen-solve's memory is not checked")
        else:
            avail *= tol.BUDGET_MEMORY_FRACTION
    else:
        avail = available
    if limit_modes and budget.n_modes > budget.max_modes:
        n_el = budget.n_free - budget.n_rigid
        limit = ("more than the" if budget.n_free <= tol.DENSE_MAX_DOFS
                 else "more than half of the")
        raise InputError(
            f"{what}={budget.n_modes} is {limit} model's {n_el} free elastic DOFs "
            f"({budget.n_dofs} DOFs, {budget.n_rigid} rigid): a sparse eigen-solve for that "
            f"many modes is the wrong tool ({budget.describe()}); ask for at most "
            f"{budget.max_modes} modes or use a finer mesh")
    if avail is not None and budget.bytes_total > avail:
        label = what if "=" in what else f"{what}={budget.n_modes}"
        raise InputError(
            f"{label} on {budget.n_dofs} DOFs needs more memory than this "
            f"machine has available: {budget.describe()} > {avail / _GIB:.3g} GiB ({source}); "
            "ask for fewer modes or use a coarser mesh")
    return budget


def weyl_mode_count(volume: float, f_max: float, E: float, nu: float, rho: float) -> float:
    """Weyl's estimate of the number of elastic modes below `f_max` Hz.

    ``N(f) = (4 pi / 3) V f^3 (1 / c_p^3 + 2 / c_s^3)`` for a solid of volume
    V with the wave speeds ``c_p``, ``c_s``: the leading term, asymptotic in
    N (a free boundary adds a positive surface term; a coarse mesh's
    frequencies lie above the exact ones and it has fewer modes below f): an
    estimate, used for the memory only, never to refuse a mode count.

    Parameters
    ----------
    volume : float
        m^3.
    f_max : float
        Hz.
    E, nu, rho : float
        Pa, -, kg/m^3.

    Returns
    -------
    float

    Examples
    --------
    >>> round(weyl_mode_count(1.0, 100.0, 1e6, 0.25, 1000.0))
    1148
    """
    mu = E / (2 * (1 + nu))
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    c_s, c_p = math.sqrt(mu / rho), math.sqrt((lam + 2 * mu) / rho)
    return 4 * math.pi / 3 * volume * f_max ** 3 * (1 / c_p ** 3 + 2 / c_s ** 3)
