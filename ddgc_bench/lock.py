"""Exclusive locks on outputs, so two ``gen``, ``run`` or ``train`` processes never write the same
dataset folder, run folder or checkpoint at once.

A lock is a small JSON file (``{"pid", "host", "command", "started"}``) that appears atomically
with its content (written to a temporary file, then hard-linked into place, which fails when the
name exists) and that its holder keeps ``flock``-ed while it runs. The kernel drops the ``flock``
when the holder ends in any way (``kill -9`` included), so on the same host a lock whose ``flock``
is free or whose pid is dead is stale and is taken over. A lock written on another host cannot
be checked from here: the error names that host and the file to delete once its process is gone.
Released (the file removed) on every exit path of the ``with`` block, Ctrl-C included.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import json
import logging
import os
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from ddgc_bench.errors import LockError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: pid checks alone
    fcntl = None

log = logging.getLogger(__name__)

#: the lock file inside a locked folder
FOLDER_LOCK = ".ddgc-bench.lock"
_ATTEMPTS = 20  # a lock changing hands (a stale one being taken over) is waited for this often
_PAUSE_S = 0.05


def lock_file_for(target: str | os.PathLike, folder: bool) -> Path:
    """The lock file of ``target``: ``<folder>/.ddgc-bench.lock``, or ``<file>.lock``."""
    target = Path(target)
    return target / FOLDER_LOCK if folder else target.with_name(target.name + ".lock")


def _host() -> str:
    return socket.gethostname()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    except OSError:
        return False
    return True


def _try_flock(fd: int) -> bool | None:
    """Take the exclusive ``flock`` of ``fd`` without waiting: True taken, False held by another
    process, None where the file system has no ``flock``."""
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError as exc:
        if exc.errno in (errno.EAGAIN, errno.EACCES):
            return False
        return None  # ENOLCK, EOPNOTSUPP, EINVAL: no flock here
    return True


def _read_holder(fd: int) -> dict:
    os.lseek(fd, 0, os.SEEK_SET)
    try:
        holder = json.loads(os.read(fd, 1 << 16).decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return {}
    return holder if isinstance(holder, dict) else {}


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _describe(holder: dict) -> str:
    return (f"`ddgc-bench {holder.get('command', '?')}` (pid {holder.get('pid', '?')} on "
            f"{holder.get('host', '?')}, since {holder.get('started', '?')})")


class Lock:
    """A held lock (from :func:`exclusive_lock`): ``path`` of the lock file, ``holder`` its content."""

    def __init__(self, path: Path, fd: int, holder: dict) -> None:
        self.path, self._fd, self.holder = path, fd, holder

    def release(self) -> None:
        """Remove the lock file (when it is still this lock's) and drop the ``flock``."""
        if self._fd < 0:
            return
        try:
            if _same_file(self._fd, self.path):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.path)
        finally:
            os.close(self._fd)  # drops the flock
            self._fd = -1


def _new_lock_file(path: Path, holder: dict) -> tuple[int, Path]:
    """A temporary file beside ``path`` holding ``holder``, ``flock``-ed: (its fd, its path)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.write(fd, (json.dumps(holder) + "\n").encode("utf-8"))
        os.fsync(fd)
        _try_flock(fd)
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise
    os.chmod(tmp, 0o644)
    return fd, Path(tmp)


def acquire(path: str | os.PathLike, what: str, command: str) -> Lock:
    """Take the lock file ``path`` for ``command`` (``"gen"``, ``"run"``, ``"train"``) on the
    output ``what`` (named in errors). LockError naming the holder when another process holds it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    holder = {"pid": os.getpid(), "host": _host(), "command": command,
              "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
    fd, tmp = _new_lock_file(path, holder)
    try:
        for _ in range(_ATTEMPTS):
            try:
                os.link(tmp, path)  # fails when the name exists: the lock appears atomically
                return Lock(path, fd, holder)
            except FileExistsError:
                pass
            if _take_over_stale(path, tmp, what):
                return Lock(path, fd, holder)
            time.sleep(_PAUSE_S)  # the lock changed hands meanwhile: look again
        raise LockError(f"{what} is in use: the lock {path} keeps changing hands; wait until "
                        "the other ddgc-bench processes writing it have finished")
    except BaseException:
        os.close(fd)
        raise
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _take_over_stale(path: Path, tmp: Path, what: str) -> bool:
    """Replace the existing lock ``path`` by ``tmp`` when it is stale (True); LockError when its
    holder runs; False when it changed meanwhile (look again)."""
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return False
    try:
        free = _try_flock(fd)
        old = _read_holder(fd)
        same_host = old.get("host") == _host()
        pid = old.get("pid")
        dead = same_host and isinstance(pid, int) and not _pid_alive(pid)
        if free is False:
            if dead:  # its process ended while another one takes the lock over
                return False
            raise LockError(f"{what} is in use by {_describe(old)}; wait for it to finish or "
                            "stop it, or choose another output")
        if not old:
            raise LockError(f"{what}: lock file {path} is unreadable; if no ddgc-bench process "
                            f"writes {what}, delete {path} and rerun")
        if not same_host:
            raise LockError(f"{what} is locked by {_describe(old)}, which cannot be checked from "
                            f"{_host()}; if that process no longer runs, delete {path} and rerun")
        if not (dead or free):  # no flock here: the pid alone decides
            raise LockError(f"{what} is in use by {_describe(old)}; wait for it to finish or "
                            "stop it, or choose another output")
        if not _same_file(fd, path):
            return False
        os.replace(tmp, path)  # we hold the stale file's flock: no one else replaces it now
        log.warning("%s: took over the stale lock of %s", what, _describe(old))
        return True
    finally:
        os.close(fd)


@contextlib.contextmanager
def exclusive_lock(path: str | os.PathLike, what: str, command: str) -> Iterator[Lock]:
    """Hold the lock file ``path`` for the block (see :func:`acquire`); released on any exit."""
    lock = acquire(path, what, command)
    try:
        yield lock
    finally:
        lock.release()


@contextlib.contextmanager
def folder_lock(directory: str | os.PathLike, command: str) -> Iterator[Lock]:
    """Lock the output folder ``directory`` for ``command``. A folder created for the lock is
    removed again when nothing was written into it (a command refused before any work leaves
    no empty output behind)."""
    directory = Path(directory)
    created = not directory.exists()
    try:
        with exclusive_lock(lock_file_for(directory, folder=True), str(directory), command) as lock:
            yield lock
    finally:
        if created:
            with contextlib.suppress(OSError):  # not empty, or already gone: leave it
                directory.rmdir()


def file_lock(target: str | os.PathLike, command: str) -> contextlib.AbstractContextManager[Lock]:
    """Lock the output file ``target`` (lock file ``<target>.lock``) for ``command``."""
    return exclusive_lock(lock_file_for(target, folder=False), str(target), command)
