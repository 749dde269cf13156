"""Figures drawn by forked workers (`modalsuper.report.figure_pool`) and written atomically.

Oracle: the same tasks drawn by the caller alone (`workers=0`), pixel for pixel.
"""

import os

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.image import imread  # noqa: E402

from modalsuper.report.figure_pool import FigureJob, default_workers, start_figures  # noqa: E402
from modalsuper.report.plot import (plot_frequency_table, plot_signal_overview,  # noqa: E402
                                    save_figure)
from modalsuper.sensors import Signals  # noqa: E402

PARENT = os.getpid()


def _tasks():
    t = np.linspace(0.0, 40.0, 4001)
    tasks = []
    for k in range(3):
        v = np.stack([np.vstack([np.sin((k + 1) * t), np.cos(2 * t), 0.1 * t]) * (k + 1)] * 2)
        s = Signals(t, v, ("nose", "tail"), np.zeros((2, 3)), "velocity")
        tasks.append((f"signal_{k}.png", plot_signal_overview, (s, ("nose", "tail")[k % 2]),
                      dict(t_detail=4.0 + k, shade=[(0.0, 0.5)])))
        tasks.append((f"table_{k}.png", plot_frequency_table, ([1.0, 2.0, 3.0 + k],),
                      dict(n=3)))
    return tasks


def _dies_in_a_worker(*args, **kwargs):
    if os.getpid() != PARENT:
        os._exit(3)
    return plot_frequency_table(*args, **kwargs)


def _fails(*args, **kwargs):
    raise RuntimeError("a builder that fails")


def test_workers_draw_the_same_pictures_as_the_caller(tmp_path):
    serial = start_figures(_tasks(), tmp_path / "serial", workers=0)
    assert serial.workers == 0
    pool = start_figures(_tasks(), tmp_path / "pool", workers=2)
    assert pool.workers == 2
    names = [t[0] for t in _tasks()]
    assert serial.wait() == (names, [])
    assert pool.wait() == (names, [])
    assert pool.notes == [] and pool.seconds > 0
    for name in names:
        a, b = imread(tmp_path / "serial" / name), imread(tmp_path / "pool" / name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert not [p for p in (tmp_path / "pool").iterdir() if p.suffix == ".tmp"]


def test_a_worker_that_dies_loses_no_figure(tmp_path):
    tasks = _tasks()
    tasks[0] = ("dies.png", _dies_in_a_worker, ([1.0, 2.0],), dict(n=2))   # a worker's first
    job = start_figures(tasks, tmp_path, workers=2)
    written, errors = job.wait()
    assert written == [t[0] for t in tasks] and errors == []
    assert len(job.notes) == 1 and "exit code 3" in job.notes[0]
    assert all((tmp_path / t[0]).stat().st_size > 0 for t in tasks)
    assert job.wait() == (written, errors)          # collected once, returned again


def _slow_in_a_worker(log, *args, **kwargs):
    """A frequency table, after 0.4 s in a worker; who drew it goes to the file `log`. The
    caller draws only once the worker has begun (its flag file exists)."""
    import time

    flag = log.with_suffix(".started")
    if os.getpid() != PARENT:
        flag.touch()
        time.sleep(0.4)
    else:
        t0 = time.monotonic()
        while not flag.exists() and time.monotonic() - t0 < 30.0:
            time.sleep(0.01)
    with open(log, "a") as f:
        f.write(f"{args[0][-1]} {'caller' if os.getpid() == PARENT else 'worker'}\n")
    return plot_frequency_table(*args, **kwargs)


def test_the_caller_draws_from_the_back_while_it_waits(tmp_path):
    """`help` (and `wait`, which helps first) does not idle: the caller takes tasks from the
    back of the list until it meets the worker; every figure is drawn once, and the result is
    in task order."""
    log = tmp_path / "who.txt"
    tasks = [(f"t{k}.png", _slow_in_a_worker, (log, [1.0, 2.0, 3.0 + k]), dict(n=3))
             for k in range(8)]
    job = start_figures(tasks, tmp_path, workers=1)
    job.help()                                      # returns once nothing is left to claim
    assert (tmp_path / "t7.png").is_file()          # the last task: the caller's first
    assert job.wait() == ([t[0] for t in tasks], [])
    job.help()                                      # collected: nothing more to do
    who = dict(line.split() for line in log.read_text().splitlines())
    assert sorted(who) == sorted(str(3.0 + k) for k in range(8))       # each drawn once
    by_caller = sorted(float(k) - 3.0 for k, w in who.items() if w == "caller")
    assert by_caller and len(by_caller) < 8
    assert by_caller == list(range(8 - len(by_caller), 8))             # from the back


_CLAIMS = []


def _dies_holding_the_lock(*args, **kwargs):
    if os.getpid() != PARENT:
        _CLAIMS[0]._lock.acquire()
        os._exit(5)
    return plot_frequency_table(*args, **kwargs)


def test_a_worker_that_dies_holding_the_lock_loses_no_figure(tmp_path, monkeypatch):
    """The lock of the task list stays taken when its holder dies: the caller notices (a
    timeout and a dead worker), stops the workers and draws every figure itself."""
    from modalsuper.report import figure_pool

    init = figure_pool._Claims.__init__

    def recorded(self, ctx, n):
        init(self, ctx, n)
        _CLAIMS[:] = [self]

    monkeypatch.setattr(figure_pool._Claims, "__init__", recorded)
    monkeypatch.setattr(figure_pool, "_LOCK_TIMEOUT", 0.2)
    tasks = _tasks()
    tasks[0] = ("dies.png", _dies_holding_the_lock, ([1.0, 2.0],), dict(n=2))
    job = start_figures(tasks, tmp_path, workers=1)
    written, errors = job.wait()
    assert written == [t[0] for t in tasks] and errors == []
    assert len(job.notes) == 1 and "died holding the task list's lock" in job.notes[0]
    assert all((tmp_path / t[0]).stat().st_size > 0 for t in tasks)


def test_a_failing_figure_is_reported_in_task_order_and_the_others_written(tmp_path):
    tasks = _tasks()
    tasks.insert(0, ("bad_a.png", _fails, (), {}))
    tasks.append(("bad_b.png", _fails, (), {}))
    written, errors = start_figures(tasks, tmp_path, workers=2).wait()
    assert written == [t[0] for t in tasks[1:-1]]
    assert [e.split(":")[0] for e in errors] == ["bad_a.png", "bad_b.png"]
    assert all("RuntimeError: a builder that fails" in e for e in errors)


@pytest.mark.parametrize("workers", [-1, 1.5, True, "2"])
def test_bad_workers(tmp_path, workers):
    with pytest.raises(ValueError, match=r"workers must be an integer >= 0, got"):
        start_figures(_tasks(), tmp_path, workers=workers)


def test_default_workers_is_at_most_two_and_at_least_one():
    n = default_workers()
    assert isinstance(n, int) and 1 <= n <= 2
    assert isinstance(start_figures([], "/tmp", workers=0), FigureJob)


def test_an_interrupted_figure_write_keeps_the_earlier_file(tmp_path, monkeypatch):
    fig = plot_frequency_table([1.0, 2.0, 3.0], n=3)
    path = save_figure(fig, tmp_path / "f.png")
    before = path.read_bytes()

    def broken(fig, target, dpi):      # interrupted half-way through writing the PNG
        with open(target, "wb") as fh:
            fh.write(b"\x89PNG half")
        raise KeyboardInterrupt

    from modalsuper.report import _figures

    fig2 = plot_frequency_table([5.0, 6.0, 7.0], n=3)
    monkeypatch.setattr(_figures, "_write_png", broken)
    with pytest.raises(KeyboardInterrupt):
        save_figure(fig2, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]


def test_bad_strip_times():
    from modalsuper.workflows.animate import MAX_STRIP, _strip_at
    from modalsuper.workflows.demo_output import tumble_snapshots

    assert _strip_at([0.0, 1.0]).tolist() == [0.0, 1.0]
    for bad in ([], [1.0, 1.0], [0.0, np.nan], list(range(MAX_STRIP + 1)), [[0.0, 1.0]], "x"):
        with pytest.raises(ValueError, match="strip_at must be"):
            _strip_at(bad)
    assert tumble_snapshots([(0.0, 0.5)], 1.0, 0.8).tolist() == [-0.5, 0.0, 0.5, 0.8]
    for iv, period in (([], 1.0), ([(0.0, 0.5)], 0.0)):
        with pytest.raises(ValueError, match="intervals must not be empty and period > 0"):
            tumble_snapshots(iv, period, 10.0)
