"""modalsuper.workflows._forked.ForkedCall: a result, an exception, a lost child, no fork."""

import os
import signal

import numpy as np
import pytest

from modalsuper.workflows._forked import ForkedCall


def _pid_and_sum(a):
    return os.getpid(), float(np.sum(a))


def _fails(x):
    raise ValueError(f"bad x = {x!r}")


def _dies():
    os.kill(os.getpid(), signal.SIGKILL)


class _Unpicklable:
    def __reduce__(self):
        raise TypeError("not picklable")


def _returns_unpicklable():
    return _Unpicklable()


class _NeedsTwo(Exception):
    """An exception that pickles but does not unpickle (as scipy's ArpackNoConvergence)."""

    def __init__(self, msg, extra):
        super().__init__(msg)
        self.extra = extra


def _raises_needs_two():
    raise _NeedsTwo("no convergence after 7 restarts", extra=[1, 2])


class _Lost:
    """A result that pickles but fails to unpickle in the caller."""

    def __reduce__(self):
        return (_refuse, ())


def _refuse():
    if os.environ.get("_FORKED_TEST_CHILD") != str(os.getpid()):
        raise ValueError("refused outside the child")
    return _Lost()


def _returns_lost():
    os.environ["_FORKED_TEST_CHILD"] = str(os.getpid())
    return _Lost()


def test_the_call_runs_in_a_child_and_its_result_comes_back():
    a = np.arange(200_000.0)                       # inherited, not pickled
    call = ForkedCall(_pid_and_sum, a)
    pid, total = call.wait()
    assert call.forked and pid != os.getpid() and total == float(a.sum())


def test_without_fork_the_call_runs_in_wait_in_this_process():
    call = ForkedCall(_pid_and_sum, np.ones(3), _fork=False)
    assert not call.forked
    assert call.wait() == (os.getpid(), 3.0)


@pytest.mark.parametrize("fork", [True, False])
def test_the_exception_of_the_call_is_raised_by_wait(fork):
    call = ForkedCall(_fails, 7, _fork=fork)
    with pytest.raises(ValueError, match="bad x = 7") as info:
        call.wait()
    if fork:   # the child's traceback comes along as a note
        assert any("raised in the worker process" in n and "_fails" in n
                   for n in info.value.__notes__)


def test_a_killed_child_is_a_runtime_error_naming_its_exit_code():
    call = ForkedCall(_dies)
    with pytest.raises(RuntimeError, match=r"_dies ended with exit code -9 without a result"):
        call.wait()


def test_an_unpicklable_result_is_a_runtime_error():
    with pytest.raises(RuntimeError, match="could not be pickled|not picklable"):
        ForkedCall(_returns_unpicklable).wait()


def test_wait_twice_or_after_cancel_is_an_error():
    call = ForkedCall(divmod, 7, 2)
    assert call.wait() == (3, 1)
    with pytest.raises(RuntimeError, match="cancelled or has already returned"):
        call.wait()
    other = ForkedCall(divmod, 7, 2)
    other.cancel()
    with pytest.raises(RuntimeError, match="cancelled or has already returned"):
        other.wait()


def test_an_exception_that_does_not_unpickle_comes_back_as_its_traceback():
    with pytest.raises(RuntimeError, match=r"(?s)_raises_needs_two failed.*_NeedsTwo: no "
                                           r"convergence after 7 restarts"):
        ForkedCall(_raises_needs_two).wait()


def test_a_result_that_does_not_unpickle_here_is_a_runtime_error():
    with pytest.raises(RuntimeError, match=r"_returns_lost ended with exit code 0 without a "
                                           r"result \(ValueError: refused outside the child\)"):
        ForkedCall(_returns_lost).wait()
