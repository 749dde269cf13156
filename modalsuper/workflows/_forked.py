"""A function called in a forked process while the caller goes on (`ForkedCall`).

The demo computes its two variants side by side on two cores: the constrained
horse in a forked child (computed, its VTU, motion and figures written), the
free horse in the main process. The child inherits everything (the imports,
the numba kernels, the arguments: nothing is pickled on the way in); its
return value comes back pickled through a pipe (`FEModel` and `Body` pickle
for this), and an exception raised in it is raised again by `ForkedCall.wait`
with the child's traceback as a note (an exception that does not pickle, as
some of scipy's, as a RuntimeError with that traceback).

Where ``fork`` is not available (macOS' and Windows' default start methods
pickle the arguments, which would need the whole demo to be importable as a
script), the function is called by `ForkedCall.wait` in the caller instead:
the same result, one after the other.

>>> call = ForkedCall(divmod, 17, 5)
>>> call.wait()
(3, 2)
"""

from __future__ import annotations

import multiprocessing
import pickle
import traceback

__all__ = ["ForkedCall"]


def _exception_blob(exc):
    """`exc` pickled, or None when it does not survive a round trip (then only its text goes)."""
    try:
        blob = pickle.dumps(exc)
        pickle.loads(blob)
        return blob
    except Exception:  # noqa: BLE001 - many exceptions take arguments they do not pickle
        return None


def _child(fn, args, kwargs, conn):
    try:
        try:
            out = ("ok", fn(*args, **kwargs), None)
        except BaseException as exc:  # noqa: BLE001 - sent to the caller, raised there
            out = ("error", _exception_blob(exc), traceback.format_exc())
        try:
            conn.send(out)
        except Exception:  # noqa: BLE001 - an unpicklable result
            conn.send(("error", None, f"the result ({type(out[1]).__name__}) could not be "
                                      "pickled"))
    finally:
        conn.close()


class ForkedCall:
    """``fn(*args, **kwargs)`` in a forked child process; `wait` returns its result.

    Parameters
    ----------
    fn : callable
    *args, **kwargs
        Inherited by the child as they are (not pickled).
    _fork : bool, optional
        False calls `fn` in `wait`, in this process; default: True where
        the ``fork`` start method exists.

    Attributes
    ----------
    forked : bool
        Whether a child process was started.
    """

    def __init__(self, fn, *args, _fork=None, **kwargs):
        self._fn, self._args, self._kwargs = fn, args, kwargs
        self._proc = self._recv = None
        self._done = False
        if _fork is None:
            _fork = "fork" in multiprocessing.get_all_start_methods()
        self.forked = bool(_fork)
        if self.forked:
            ctx = multiprocessing.get_context("fork")
            self._recv, send = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_child, args=(fn, args, kwargs, send), daemon=True,
                                     name=f"modalsuper-{getattr(fn, '__name__', 'call')}")
            self._proc.start()
            send.close()

    def cancel(self) -> None:
        """Stop the child (its result is not needed any more); `wait` may not be called after."""
        if self._proc is not None:
            if self._proc.is_alive():
                self._proc.terminate()
            self._proc.join()
            self._recv.close()
            self._proc = None
        self._done = True

    def wait(self):
        """The result of the call; the call's exception is raised here.

        Raises
        ------
        RuntimeError
            The child ended without a result (killed, out of memory), its
            result or exception could not be pickled (the child's traceback
            is in the message), or the call was cancelled or already waited for.
        """
        if self._done:
            raise RuntimeError("this ForkedCall was cancelled or has already returned")
        self._done = True
        if not self.forked:
            return self._fn(*self._args, **self._kwargs)
        try:
            kind, value, tb = self._recv.recv()    # before join: a large result fills the pipe
        except Exception as exc:  # noqa: BLE001 - nothing came, or it does not unpickle here
            kind, value, tb = "lost", None, f"{type(exc).__name__}: {exc}"
        finally:
            self._recv.close()
        self._proc.join()
        code, self._proc = self._proc.exitcode, None
        if kind == "ok":
            return value
        name = getattr(self._fn, "__name__", "a call")
        if kind == "lost":
            raise RuntimeError(f"the worker process of {name} ended with exit code {code} "
                               f"without a result ({tb})")
        if value is not None:
            exc = pickle.loads(value)
            exc.add_note(f"raised in the worker process:\n{tb}")
            raise exc
        raise RuntimeError(f"the worker process of {name} failed:\n{tb}")
