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
