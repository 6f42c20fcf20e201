import os
import signal
import sys
import threading

import pytest

from ddgc_bench.signals import interrupts_deferred, terminate_as_interrupt


@pytest.fixture(autouse=True)
def ctrl_c_as_at_a_terminal():
    """Python's own Ctrl-C handler (a test run started in the background ignores SIGINT)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_a_deferred_block_arrives_when_it_ends(signum):
    """Held back, then given to the handler in place before: Ctrl-C's, or SIGTERM's as
    ``terminate_as_interrupt`` sets it; both raise KeyboardInterrupt."""
    reached_end = False
    with pytest.raises(KeyboardInterrupt), terminate_as_interrupt():
        with interrupts_deferred():
            os.kill(os.getpid(), signum)
            reached_end = True
    assert reached_end
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_quiet_deferred_block_raises_nothing_and_restores_the_handlers():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with interrupts_deferred():
        pass
    assert {s: signal.getsignal(s) for s in before} == before


def test_outside_the_main_thread_the_helpers_change_nothing():
    seen = []

    def body():
        with interrupts_deferred(), terminate_as_interrupt():
            seen.append(signal.getsignal(signal.SIGTERM))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen == [signal.SIG_DFL]


def _ctypes_callback(module: str = __name__, finished: list | None = None):
    """A ctypes callback, with its code in ``module``, that gets a SIGTERM: ctypes drops an
    exception raised inside it, as it does in llvmlite's callbacks while numba compiles.
    ``finished`` gets an entry when the callback runs to its end."""
    import ctypes
    import types

    def body():
        os.kill(os.getpid(), signal.SIGTERM)
        total = 0
        for i in range(100_000):  # Python code to run the handler in, inside the callback
            total += i
        done.append(total)
        return 0

    names = {"__name__": module, "os": os, "signal": signal, "range": range,
             "done": finished if finished is not None else []}
    return ctypes.CFUNCTYPE(ctypes.c_int)(types.FunctionType(body.__code__, names))


class _SignalledOnCollection:
    """A ``__del__`` that gets a SIGTERM: an exception raised there is dropped too (llvmlite's
    finalisers run numba code)."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        total = 0
        for i in range(100_000):
            total += i


@pytest.fixture
def dropped(monkeypatch):
    """The exceptions dropped where nothing could receive them (``sys.unraisablehook``)."""
    seen: list = []
    monkeypatch.setattr(sys, "unraisablehook", lambda info: seen.append(info.exc_type))
    return seen


def _wait_for_the_redelivery():
    for _ in range(500):
        threading.Event().wait(0.01)


def test_a_signal_dropped_in_a_ctypes_callback_is_sent_again_and_stops(dropped):
    callback = _ctypes_callback()
    hook_before = sys.unraisablehook
    with pytest.raises(KeyboardInterrupt), terminate_as_interrupt():
        callback()
        _wait_for_the_redelivery()
    assert dropped == []  # handled, not shown
    assert sys.unraisablehook is hook_before and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_signal_is_not_raised_inside_llvmlite_but_after_it(dropped):
    """Raised in llvmlite's object-cache callback it would also leave the compiled library
    without its code; there the callback runs to its end, and the signal stops the command
    after it."""
    finished: list = []
    callback = _ctypes_callback("llvmlite.binding.fake", finished)
    with pytest.raises(KeyboardInterrupt), terminate_as_interrupt():
        callback()
        assert finished  # not cut short
        _wait_for_the_redelivery()
    assert dropped == []


def test_a_signal_dropped_in_a_finaliser_is_sent_again_and_stops(dropped):
    with pytest.raises(KeyboardInterrupt), terminate_as_interrupt():
        _SignalledOnCollection()  # collected at once
        _wait_for_the_redelivery()
    assert dropped == []


def test_without_the_redelivery_the_callbacks_signal_is_lost(dropped):
    """The case above with a handler that only raises: ctypes drops the exception, and nothing
    stops. This is why the redelivery exists."""
    def raise_at_once(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, raise_at_once)
    try:
        _ctypes_callback()()
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert dropped == [KeyboardInterrupt]


def test_other_dropped_exceptions_still_reach_the_hook_in_place(dropped):
    class Fails:
        def __del__(self):
            raise ValueError("in a finaliser")

    with terminate_as_interrupt():
        Fails()
    assert dropped == [ValueError]


def test_ctrl_c_is_handled_too_unless_ignored():
    with terminate_as_interrupt():
        assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with terminate_as_interrupt():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
