import os
import signal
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
