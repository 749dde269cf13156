"""modalsuper._threads.one_blas_thread: BLAS at one thread inside, as before outside."""

import numpy as np
import pytest

from modalsuper._threads import one_blas_thread


def test_blas_runs_one_thread_inside_and_its_setting_comes_back():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    np.ones((2, 2)) @ np.ones((2, 2))                          # BLAS loaded
    before = {p["filepath"]: p["num_threads"] for p in threadpoolctl.threadpool_info()
              if p["user_api"] == "blas"}
    assert before, "numpy's BLAS was not found by threadpoolctl"
    if max(before.values()) == 1:
        pytest.skip("BLAS already runs one thread here: nothing to limit")
    with one_blas_thread():
        inside = [p["num_threads"] for p in threadpoolctl.threadpool_info()
                  if p["user_api"] == "blas"]
        assert inside and set(inside) == {1}
    after = {p["filepath"]: p["num_threads"] for p in threadpoolctl.threadpool_info()
             if p["user_api"] == "blas"}
    assert after == before


def test_the_scene_workflows_run_with_one_blas_thread(monkeypatch):
    """run_scene and animate_scene are wrapped (blas_one_thread_call): seen from inside."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from modalsuper.workflows import animate, run

    np.ones((2, 2)) @ np.ones((2, 2))
    if max(p["num_threads"] for p in threadpoolctl.threadpool_info()
           if p["user_api"] == "blas") == 1:
        pytest.skip("BLAS already runs one thread here: nothing to limit")
    seen = []

    def spy(*args, **kwargs):
        seen.append({p["num_threads"] for p in threadpoolctl.threadpool_info()
                     if p["user_api"] == "blas"})
        raise RuntimeError("stop here")

    monkeypatch.setattr(run, "check_run", spy)     # the first thing both workflows call
    for call in (lambda: run.run_scene(None), lambda: animate.animate_scene(None, ".")):
        with pytest.raises(RuntimeError, match="stop here"):
            call()
    assert seen == [{1}, {1}]


def test_nested_contexts_limit_once_and_restore_at_the_outermost(monkeypatch):
    """Inside one `one_blas_thread`, another does not call threadpoolctl again (it scans the
    loaded libraries every time); the outermost one restores the setting."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    np.ones((2, 2)) @ np.ones((2, 2))
    before = {p["filepath"]: p["num_threads"] for p in threadpoolctl.threadpool_info()
              if p["user_api"] == "blas"}
    calls = []
    real = threadpoolctl.threadpool_limits

    def counted(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(threadpoolctl, "threadpool_limits", counted)
    with one_blas_thread():
        with one_blas_thread():
            inner = {p["num_threads"] for p in threadpoolctl.threadpool_info()
                     if p["user_api"] == "blas"}
        still = {p["num_threads"] for p in threadpoolctl.threadpool_info()
                 if p["user_api"] == "blas"}
    after = {p["filepath"]: p["num_threads"] for p in threadpoolctl.threadpool_info()
             if p["user_api"] == "blas"}
    assert len(calls) == 1 and inner == still == {1} and after == before
