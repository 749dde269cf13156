"""BLAS limited to one thread (`one_blas_thread`), where the threads cost more than they give.

The engine's dense products are small: contact blocks of a few hundred
unknowns, (3 n_nodes, n_modes) @ (n_modes, 2) gap evaluations, per-flight
products of a few hundred modes. On this project's 2-core machines
OpenBLAS's second thread made them slower, not faster: a 300-unknown
Cholesky 7-8 times (22-25 ms against 3 ms, at load), and the demo's tumbling
stage 9.8 s against 6.1 s with one thread (``OPENBLAS_NUM_THREADS=1``,
warm full demo, 2026-12-22), and the horse-wall scene of the tests 6.7-7.4 s
against 4.3-4.8 s. The demo also runs two processes side by side, one per
core. `run_scene`, `animate_scene` and `run_and_write_demo` run with one
thread; the eigen-solve alone (`modalsuper modes`) keeps the BLAS default.
"""

from __future__ import annotations

import contextlib
import functools

__all__ = ["one_blas_thread", "blas_one_thread_call"]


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
    return _limited(threadpool_limits)


#: How many `one_blas_thread` contexts are open in this process (forks inherit it with the
#: limit): inside one, another is free. threadpoolctl scans the loaded libraries at every
#: call, 2 ms each, and the contact solver opens one per contact (28 in the quick demo's
#: tumble, 0.06 s).
_DEPTH = [0]


@contextlib.contextmanager
def _limited(threadpool_limits):
    if _DEPTH[0]:
        outer = contextlib.nullcontext()
    else:
        outer = threadpool_limits(1, user_api="blas")
    with outer:
        _DEPTH[0] += 1
        try:
            yield
        finally:
            _DEPTH[0] -= 1


def blas_one_thread_call(fn):
    """Decorator: `fn` runs inside `one_blas_thread` (the scene and demo workflows).

    Examples
    --------
    >>> @blas_one_thread_call
    ... def f(x):
    ...     return 2 * x
    >>> f(3)
    6
    """
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
