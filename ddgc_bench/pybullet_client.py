"""PyBullet at arm's length: a quiet import and a headless client as a context manager.

PyBullet prints its build banner (to stderr) on import and keeps global state per client id; everything in
the toolkit goes through :func:`bullet_client` so clients are always disconnected.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


def _flush_c_stdout() -> None:
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def _silence_c_output() -> Iterator[None]:
    """Redirect the C-level stdout and stderr (fds 1, 2) to /dev/null for the duration."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
    except (OSError, ValueError):  # no real fd 1 (e.g. captured); nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        _flush_c_stdout()  # C stdio buffers its own output; flush it while the fds are /dev/null
        for fd, old in zip((1, 2), saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


with _silence_c_output():
    import pybullet  # noqa: E402
    import pybullet_data  # noqa: E402,F401

p = pybullet


@contextlib.contextmanager
def bullet_client() -> Iterator[int]:
    """Yield a fresh headless (``DIRECT``) PyBullet client id; disconnect on exit."""
    with _silence_c_output():
        cid = p.connect(p.DIRECT)
    try:
        yield cid
    finally:
        with contextlib.suppress(Exception):
            p.disconnect(physicsClientId=cid)
