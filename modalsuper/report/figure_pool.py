"""Figures written by forked worker processes while the caller goes on (`start_figures`).

A demo writes some thirty figures, and matplotlib draws each one in a single
thread. `start_figures` hands the figure tasks of `save_figures` to a few
forked worker processes and returns at once; the caller writes its other
files (the motion, the VTU, the HDF5 results) meanwhile, then collects the
result with `FigureJob.wait`. On a 2-core machine this overlaps the figures
with the rest of the writing instead of adding them to it. The tasks are
claimed one at a time from a list the processes share: the workers take them
from the front, and the caller, in `FigureJob.help` or `FigureJob.wait` (which
helps first), draws from the back until the two meet, instead of waiting idle
for the last figures.

The workers are forked (the task arguments are inherited, never pickled); on a
platform without ``fork``, or with ``workers=0``, the figures are drawn by the
caller itself in `wait`. A worker that dies (killed, out of memory) loses no
figure: `wait` draws the figures it had claimed in the caller and says so in
`FigureJob.notes`; one that died holding the list's lock (a window of
microseconds) leaves the lock taken, and then the caller stops every worker
and draws all the figures itself.

>>> import tempfile
>>> from modalsuper.report.plot import plot_frequency_table
>>> tasks = [(f"f{n}.png", plot_frequency_table, ([1.0, 2.0, 3.0],), dict(n=n))
...          for n in (2, 3)]
>>> job = start_figures(tasks, tempfile.mkdtemp(), workers=2)
>>> job.wait()
(['f2.png', 'f3.png'], [])
"""

from __future__ import annotations

import multiprocessing
import os
import time
from pathlib import Path

from ..errors import InputError
from ._figures import save_figures

__all__ = ["FigureJob", "start_figures", "default_workers"]


def default_workers() -> int:
    """Worker processes for figures: the usable cores, at most 2 (0 without ``fork``)."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return 0
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    return max(1, min(2, n))


def _timed(tasks, directory, dpi):
    """``(written, errors, seconds, span)`` of `save_figures` on `tasks`: `span` is the
    `time.perf_counter` when the first task was taken and when the last was written (None
    when there was none; the clock is the machine's, the same in every process)."""
    first = []

    def stamped():
        for task in tasks:
            if not first:
                first.append(time.perf_counter())
            yield task

    t0 = time.perf_counter()
    written, errors = save_figures(stamped(), directory, on_error="collect", dpi=dpi)
    t1 = time.perf_counter()
    return written, errors, t1 - t0, ((first[0], t1) if first else None)


class _Claims:
    """Indices into one task list, claimed one at a time from the front (the forked workers)
    and from the back (the caller, in `FigureJob.help`), in memory the forks share."""

    def __init__(self, ctx, n):
        self._lock = ctx.Lock()
        self._ends = ctx.RawArray("q", [0, n])
        self._owner = ctx.RawArray("i", n)           # claimant + 1 per task, 0: unclaimed

    def take(self, who, back=False, timeout=None):
        """The next task index for claimant `who` (an int >= 0), or None when none is left.

        With a `timeout` (s): `_LockLost` when the lock could not be had in that
        time (its holder may have died inside it)."""
        if not self._lock.acquire(timeout=-1 if timeout is None else timeout):
            raise _LockLost
        try:
            lo, hi = self._ends
            if lo >= hi:
                return None
            i = hi - 1 if back else lo
            self._ends[1 if back else 0] = i if back else lo + 1
            self._owner[i] = who + 1
            return i
        finally:
            self._lock.release()

    def owned_by(self, who):
        return [i for i, o in enumerate(self._owner) if o == who + 1]


class _LockLost(Exception):
    """The task list's lock stayed taken (`_Claims.take`)."""


#: Seconds the caller waits for the task list's lock before it checks its workers; each
#: claim holds it for microseconds.
_LOCK_TIMEOUT = 2.0


def _claimed(tasks, claims, who, back=False, alive=None):
    """The tasks `who` claims, one by one, until none is left (lazily: `save_figures` draws
    each before the next is claimed). `alive`: a callable that says whether every worker is
    still running; given, a lock held past `_LOCK_TIMEOUT` while one is not raises `_LockLost`
    (the workers themselves wait without limit: the caller stops them then)."""
    while True:
        if alive is None:
            i = claims.take(who, back)
        else:
            while True:
                try:
                    i = claims.take(who, back, timeout=_LOCK_TIMEOUT)
                    break
                except _LockLost:
                    if not alive():
                        raise
        if i is None:
            return
        yield tasks[i]


def _worker(tasks, claims, k, directory, dpi, conn):
    """Child `k`: draw the tasks it claims, send ``(written, errors, seconds, span)`` back."""
    try:
        conn.send(_timed(_claimed(tasks, claims, k), directory, dpi))
    finally:
        conn.close()


class FigureJob:
    """Figures being written (`start_figures`); `wait` collects them.

    Attributes
    ----------
    workers : int
        Worker processes started (0: drawn by the caller in `wait`).
    notes : list of str
        After `wait`: what went wrong with a worker (the figures it had
        claimed were drawn by the caller instead); empty when all went well.
    seconds : float or None
        After `wait`: the longest time one process (a worker, or the caller
        in `wait`) spent drawing its figures (the figures' wall time when they
        ran side by side), s.
    span : (float, float) or None
        After `wait`: the `time.perf_counter` at which the first figure was
        begun and the last one written, over all processes (None: no figure).
    """

    def __init__(self, tasks, directory, dpi, workers):
        self._tasks = list(tasks)
        self._directory = Path(directory)
        self._dpi = dpi
        self._procs, self._result, self._claims, self._helped = [], None, None, []
        self.notes = []
        self.seconds = None
        self.span = None
        self.workers = 0
        if workers > 0 and len(self._tasks) > 1:
            ctx = multiprocessing.get_context("fork")
            n = min(workers, len(self._tasks))
            self._claims = _Claims(ctx, len(self._tasks))
            for k in range(n):
                recv, send = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_worker, daemon=True, name=f"modalsuper-figures-{k}",
                                args=(self._tasks, self._claims, k, self._directory, dpi, send))
                p.start()
                send.close()
                self._procs.append((p, recv))
            self.workers = n

    def cancel(self) -> None:
        """Stop the workers (their figures are not needed any more); `wait` then returns nothing."""
        for p, recv in self._procs:
            if p.is_alive():
                p.terminate()
            p.join()
            recv.close()
        self._procs = []
        self._result = ([], [])

    def help(self) -> None:
        """Draw figures in the caller, from the back of the list, until none is left to claim.

        The workers go on with theirs; `wait` collects everything (and helps
        first). A caller with nothing else to do calls this instead of
        waiting idle, e.g. before it waits for something else. Without
        workers, after `cancel` or once collected: nothing.
        """
        if not self._procs or self._result is not None:
            return
        try:
            self._helped.append(_timed(
                _claimed(self._tasks, self._claims, len(self._procs), back=True,
                         alive=lambda: all(p.is_alive() or p.exitcode == 0
                                           for p, _ in self._procs)),
                self._directory, self._dpi))
        except _LockLost:   # a worker died holding the lock: no claim can be trusted
            dead = [p.name for p, _ in self._procs if not p.is_alive() and p.exitcode != 0]
            self.cancel()
            written, errors, self.seconds, self.span = _timed(self._tasks, self._directory,
                                                              self._dpi)
            self.notes.append(f"figure worker {', '.join(dead)} died holding the task list's "
                              "lock: every figure was drawn by the main process")
            self._result = (written, errors)

    def wait(self):
        """Wait for the workers; ``(written, errors)`` as `save_figures` returns them.

        Returns
        -------
        written : list of str
            File names written, in task order.
        errors : list of str
            ``"name: ExceptionType: message"`` per figure that failed.
        """
        if self._result is not None:
            return self._result
        if not self._procs:
            written, errors, self.seconds, self.span = _timed(self._tasks, self._directory,
                                                              self._dpi)
            self._result = (written, errors)
            return self._result
        self.help()   # the caller draws too, from the back of the list, until it meets the workers
        if self._result is not None:   # help() drew everything (a worker died in the lock)
            return self._result
        done, errors = set(), []
        spans = [h[3] for h in self._helped]
        for written, errs, _, _ in self._helped:
            done.update(written)
            errors.extend(errs)
        seconds = [sum(h[2] for h in self._helped)]
        for k, (p, recv) in enumerate(self._procs):
            got = None
            try:
                got = recv.recv()
            except (EOFError, OSError):
                pass
            recv.close()
            p.join()
            if got is None or p.exitcode != 0:
                mine = self._claims.owned_by(k)
                self.notes.append(f"figure worker {p.name} ended with exit code {p.exitcode}: "
                                  f"its {len(mine)} figures were drawn by the main process")
                got = _timed([self._tasks[i] for i in mine], self._directory, self._dpi)
            written, errs, secs, span = got
            done.update(written)
            errors.extend(errs)
            seconds.append(secs)
            spans.append(span)
        self.seconds = max(seconds)
        spans = [sp for sp in spans if sp is not None]
        self.span = (min(a for a, _ in spans), max(b for _, b in spans)) if spans else None
        written = [t[0] for t in self._tasks if t[0] in done]
        order = {t[0]: i for i, t in enumerate(self._tasks)}
        errors.sort(key=lambda e: order.get(e.split(":", 1)[0], len(order)))
        self._result = (written, errors)
        return self._result


def start_figures(tasks, directory, *, workers=None, dpi=100) -> FigureJob:
    """Start writing figures in forked worker processes; collect them with ``.wait()``.

    Parameters
    ----------
    tasks : iterable of (str, callable, tuple, dict)
        As `save_figures`: file name, builder, positional and keyword arguments.
    directory : str or os.PathLike
        Where the files go (created here, before the workers start).
    workers : int, optional
        Worker processes; default `default_workers` (the usable cores, at most
        2). 0 draws the figures in the caller, in `FigureJob.wait`.
    dpi : int, optional
        As `save_figure`.

    Returns
    -------
    FigureJob

    Raises
    ------
    ValueError
        `workers` not a non-negative integer.
    """
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise InputError(f"workers must be an integer >= 0, got {workers!r}")
    if workers and "fork" not in multiprocessing.get_all_start_methods():
        workers = 0
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if workers:
        # imported once here, so that the forked workers inherit it instead of each importing it
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401
    return FigureJob(tasks, directory, dpi, workers)
