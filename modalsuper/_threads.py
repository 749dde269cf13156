"""BLAS limited to one thread (`one_blas_thread`), where the threads cost more than they give.

The engine's dense products are small: contact blocks of a few hundred
unknowns, (3 n_nodes, n_modes) @ (n_modes, 2) gap evaluations, per-flight
products of a few hundred modes. On this project's 2-core machines
OpenBLAS's second thread made them slower, not faster: a 300-unknown
Cholesky 7-8 times (22-25 ms against 3 ms, at load), and the demo's tumbling
stage 9.8 s against 6.1 s with one thread (``OPENBLAS_NUM_THREADS=1``,
warm full demo, 2026-12-22). The demo also runs two processes side by side,
one per core.
"""

from __future__ import annotations

import contextlib

__all__ = ["one_blas_thread"]


def one_blas_thread():
    """A context manager limiting the loaded BLAS libraries to one thread (threadpoolctl).

    Returns a null context where threadpoolctl is missing (a dependency, so
    only in a broken install). Forked processes started inside it inherit the
    limit.

    Examples
    --------
    >>> import numpy as np
    >>> with one_blas_thread():
    ...     float(np.ones((3, 3)) @ np.ones(3) @ np.ones(3))
    9.0
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; an optional speed-up
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")
