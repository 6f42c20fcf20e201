"""Exclusive output locks: held, refused with the holder named, released on every exit, stale ones
taken over."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys

import pytest

from ddgc_bench.errors import DdgcBenchError, LockError
from ddgc_bench.lock import FOLDER_LOCK, file_lock, folder_lock, lock_file_for
from tests.conftest import REPO_ROOT


def _dead_pid() -> int:
    """The pid of a process that has ended (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _write_lock(path, **holder):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"command": "gen", "started": "2020-01-01T00:00:00+00:00", **holder}))


def test_lock_names_its_holder_and_refuses_a_second_taker(tmp_path):
    out = tmp_path / "ds"
    with folder_lock(out, "gen") as lock:
        assert lock.path == out / FOLDER_LOCK
        holder = json.loads(lock.path.read_text())
        assert holder["pid"] == os.getpid() and holder["host"] == socket.gethostname()
        assert holder["command"] == "gen"
        with pytest.raises(LockError) as exc, folder_lock(out, "run"):
            pass
    msg = str(exc.value)
    assert isinstance(exc.value, DdgcBenchError) and "\n" not in msg
    assert f"pid {os.getpid()} on {socket.gethostname()}" in msg and "`ddgc-bench gen`" in msg
    assert str(out) in msg
    assert not (out / FOLDER_LOCK).exists()  # released
    assert not out.exists()  # made for the lock, empty after it (no temporary file left either)
    out.mkdir()
    with folder_lock(out, "gen"):
        (out / "work").write_text("done")
    assert sorted(p.name for p in out.iterdir()) == ["work"]  # a folder with work in it stays


@pytest.mark.parametrize("error", [ValueError, KeyboardInterrupt])
def test_lock_is_released_after_an_exception(tmp_path, error):
    target = tmp_path / "ckpt.pt"
    with pytest.raises(error), file_lock(target, "train") as lock:
        assert lock.path == tmp_path / "ckpt.pt.lock" and lock.path.exists()
        raise error
    assert not lock_file_for(target, folder=False).exists()
    with file_lock(target, "train"):  # free again
        pass


def test_stale_lock_of_a_dead_pid_on_this_host_is_taken_over(tmp_path, caplog):
    path = tmp_path / "ds" / FOLDER_LOCK
    dead = _dead_pid()
    _write_lock(path, pid=dead, host=socket.gethostname())
    with folder_lock(tmp_path / "ds", "gen"):
        assert json.loads(path.read_text())["pid"] == os.getpid()
    assert f"took over the stale lock of `ddgc-bench gen` (pid {dead}" in caplog.text
    assert not path.exists()


def test_holder_killed_with_sigkill_leaves_a_lock_that_is_taken_over(tmp_path):
    """The holder is alive and holds the lock, then is killed -9: its file stays, its flock goes."""
    out = tmp_path / "ds"
    code = ("import sys, time; from ddgc_bench.lock import folder_lock\n"
            f"with folder_lock({str(out)!r}, 'gen'):\n"
            "    print('held', flush=True); time.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO_ROOT)})
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(LockError, match=f"pid {proc.pid} on"), folder_lock(out, "gen"):
            pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert (out / FOLDER_LOCK).exists()  # left behind by kill -9
    with folder_lock(out, "gen") as lock:
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()


def test_lock_of_another_host_is_refused_with_how_to_remove_it(tmp_path):
    path = tmp_path / "ds" / FOLDER_LOCK
    _write_lock(path, pid=_dead_pid(), host="other-node-17")
    with pytest.raises(LockError) as exc, folder_lock(tmp_path / "ds", "gen"):
        pass
    msg = str(exc.value)
    assert "on other-node-17" in msg and f"delete {path}" in msg and "\n" not in msg
    assert path.exists()  # not ours to remove


def test_unreadable_lock_file_is_named(tmp_path):
    path = tmp_path / "ds" / FOLDER_LOCK
    path.parent.mkdir()
    path.write_text("garbage")
    with pytest.raises(LockError, match=f"lock file {path} is unreadable.*delete"), \
            folder_lock(tmp_path / "ds", "gen"):
        pass
