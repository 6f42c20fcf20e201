"""Signal handling shared by the long commands: SIGTERM stops like Ctrl-C, and short critical
sections hold both back so they are never cut in half.

Signals reach only the main thread; elsewhere these helpers do nothing.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# how long a stop signal that was not raised (or whose KeyboardInterrupt was dropped) waits
# before it is sent again
_REDELIVER_S = 0.05
# modules whose code C calls back into while numba compiles (llvmlite's object-cache callbacks
# and finalisers): an exception raised there is dropped, and one raised in the object-cache
# callback also leaves the compiled library without its code ("no compiled object yet")
_UNINTERRUPTIBLE = ("llvmlite",)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _uninterruptible(frame) -> bool:
    """Whether ``frame`` or one of its callers runs code of :data:`_UNINTERRUPTIBLE`."""
    while frame is not None:
        if frame.f_globals.get("__name__", "").startswith(_UNINTERRUPTIBLE):
            return True
        frame = frame.f_back
    return False


def _send_again(signum: int) -> None:
    timer = threading.Timer(_REDELIVER_S, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM (a batch system ending the job, ``kill``) raises ``KeyboardInterrupt`` like
    Ctrl-C, so the same clean-up runs: workers are ended, finished work stays recorded.

    Python drops an exception raised where nothing can receive it (a ctypes callback, a
    ``__del__``) and hands it to ``sys.unraisablehook``. While numba compiles a kernel the main
    thread is mostly in such places (llvmlite's callbacks and finalisers). So a stop signal that
    arrives while llvmlite's code runs is not raised but sent again shortly, and one whose
    ``KeyboardInterrupt`` is dropped elsewhere is sent again too (and not shown), until it
    lands where it stops the command. A SIGINT that the process was started ignoring (a
    background job) stays ignored."""
    if not _in_main_thread():
        yield
        return
    last: list[int] = []

    def handler(signum, frame):
        last[:] = [signum]
        if _uninterruptible(frame):
            _send_again(signum)
            return
        raise KeyboardInterrupt

    previous_hook = sys.unraisablehook

    def hook(info):
        if last and isinstance(info.exc_value, KeyboardInterrupt):
            _send_again(last[0])
            return
        previous_hook(info)

    signums = [signal.SIGTERM]
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signums.append(signal.SIGINT)
    previous = {s: signal.signal(s, handler) for s in signums}
    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        for s, handler_before in previous.items():
            signal.signal(s, handler_before)


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back until the block ends, then deliver the first one caught to
    the handler that was in place before (so Ctrl-C still raises ``KeyboardInterrupt`` right
    after the block). For short sections only: writing a file and its manifest entry,
    starting worker processes."""
    if not _in_main_thread():
        yield
        return
    caught: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum))
                for s in _STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if caught:
            signal.raise_signal(caught[0])
