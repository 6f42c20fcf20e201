"""Signal handling shared by the long commands: SIGTERM stops like Ctrl-C, and short critical
sections hold both back so they are never cut in half.

Signals reach only the main thread; elsewhere these helpers do nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM (a batch system ending the job, ``kill``) raises ``KeyboardInterrupt`` like
    Ctrl-C, so the same clean-up runs: workers are ended, finished work stays recorded."""
    if not _in_main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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
