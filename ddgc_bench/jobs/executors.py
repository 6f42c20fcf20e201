"""Run independent jobs: in this process, in local worker processes, or on a Dask cluster.

Every executor has the same shape: ``for job, result in ex.run(fn, jobs): ...`` yields each job
with its result as it finishes (any order), and the executor is a context manager that stops all
outstanding work on exit, including on Ctrl-C. ``fn`` must be a module-level function and jobs
and results picklable; results must not depend on which worker ran a job.

This module imports nothing heavy, so worker processes set their thread limits before numpy
loads.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

from ddgc_bench.errors import DdgcBenchError, InputError
from ddgc_bench.signals import interrupts_deferred

log = logging.getLogger(__name__)

J = TypeVar("J")
R = TypeVar("R")

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def default_workers() -> int:
    """The default number of local worker processes: the CPUs this process may use (at most 8)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


def _worker_init() -> None:
    """In each worker process: leave Ctrl-C to the parent, one BLAS thread per process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")


class SerialExecutor:
    """Runs jobs one after the other in this process."""

    workers = 1
    description = "1 process (this one)"

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def run(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[J, R]]:
        for job in jobs:
            yield job, fn(job)


class ProcessExecutor:
    """Runs jobs in ``workers`` local processes, each fed one job at a time over its own pipe.

    Processes are started with ``forkserver`` where available (else ``spawn``), never plain
    ``fork``, so each worker owns its own PyBullet and library state; they start on demand (never
    more than there are jobs) and serve every later :meth:`run` of this executor. ``preload``:
    modules the fork server imports once so every worker starts warm. A worker that dies (kill
    -9, out of memory) ends the run with one DdgcBenchError; results yielded before stay the
    caller's. On exit after an error or Ctrl-C the workers are terminated, their jobs discarded.
    """

    def __init__(self, workers: int, preload: Sequence[str] = ()) -> None:
        self.workers = int(workers)
        methods = multiprocessing.get_all_start_methods()
        self._method = "forkserver" if "forkserver" in methods else "spawn"
        self._ctx = multiprocessing.get_context(self._method)
        if self._method == "forkserver" and preload:
            self._ctx.set_forkserver_preload(list(preload))
        self._workers: list[tuple[Any, Any]] = []   # (process, parent end of its pipe)
        self.description = f"{self.workers} local worker processes"

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self._close()
        else:
            self._terminate()

    def _start(self, n: int) -> None:
        while len(self._workers) < n:
            parent, child = self._ctx.Pipe(duplex=True)
            proc = self._ctx.Process(target=_worker_main, args=(child,), daemon=True)
            proc.start()
            child.close()
            self._workers.append((proc, parent))

    def _close(self) -> None:
        """Ask every worker to stop, wait a little, then end what is left."""
        for _, conn in self._workers:
            with contextlib.suppress(OSError):
                conn.send(None)
        for proc, _ in self._workers:
            proc.join(timeout=10)
        self._terminate()

    def _terminate(self) -> None:
        """Stop now: end every worker (a job in progress is discarded)."""
        for proc, _ in self._workers:
            if proc.is_alive():
                with contextlib.suppress(Exception):
                    proc.terminate()
        for proc, conn in self._workers:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)
            conn.close()
        self._workers = []

    def run(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[J, R]]:
        from multiprocessing.connection import wait

        pending = list(jobs)[::-1]
        if not pending:
            return
        # a Ctrl-C while a worker starts would leave it outside _terminate's list
        with interrupts_deferred():
            self._start(min(self.workers, len(pending)))
        busy: dict[Any, tuple[Any, J]] = {}                       # pipe -> (process, job)

        def hand_out(proc, conn) -> None:
            if pending:
                job = pending.pop()
                conn.send((fn, job))
                busy[conn] = (proc, job)

        for proc, conn in self._workers:
            hand_out(proc, conn)
        while busy:
            ready = wait([*busy, *(p.sentinel for p, _ in busy.values())])
            for conn in [c for c in busy if c in ready or c.poll()]:
                proc, job = busy.pop(conn)
                try:
                    kind, value, trace = conn.recv()
                except (EOFError, OSError):
                    raise _worker_died(proc) from None
                if kind == "error":
                    log.debug("job %r failed in worker %s:\n%s", job, proc.pid, trace)
                    raise value
                hand_out(proc, conn)
                yield job, value
            dead = [p for p, _ in busy.values() if not p.is_alive()]
            if dead:
                raise _worker_died(dead[0])


def _worker_died(proc) -> DdgcBenchError:
    return DdgcBenchError(f"a worker process died (pid {proc.pid}, exit code {proc.exitcode}); "
                          "finished work is kept, run the same command again to resume (fewer "
                          "--workers if memory is short)")


def _worker_main(conn) -> None:
    """A worker process: run ``(fn, job)`` messages until ``None`` or the pipe closes; reply
    ``("ok", result, "")`` or ``("error", exception, traceback text)``."""
    import traceback

    _worker_init()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        fn, job = msg
        try:
            reply = ("ok", fn(job), "")
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
            reply = ("error", exc, traceback.format_exc())
        try:
            conn.send(reply)
        except Exception as exc:  # an unpicklable result or exception
            conn.send(("error", DdgcBenchError(f"a job's {reply[0]} could not be sent back from "
                                               f"its worker: {exc}"), reply[2]))


class DaskExecutor:
    """Runs jobs on a Dask distributed cluster (``dask.distributed.Client(address)``).

    The workers need ddgc-bench installed (same version) and the inputs a job names (object-set
    files); results come back to this process, so they need no access to its output folder.
    """

    def __init__(self, address: str, connect_timeout: float = 20.0) -> None:
        self.address = address
        self._timeout = connect_timeout
        self._client = None
        self.description = f"Dask scheduler {address}"
        self.workers = 0

    def __enter__(self) -> DaskExecutor:
        try:
            from dask.distributed import Client
        except ImportError as exc:  # pragma: no cover - dask is a dependency
            raise InputError(f"--scheduler {self.address}: dask.distributed is not installed "
                             f"({exc}); pip install 'dask[distributed]'") from None
        try:
            self._client = Client(self.address, timeout=self._timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {self.address}: cannot connect to a Dask scheduler "
                             f"({type(exc).__name__}: {exc}); check the address "
                             "(tcp://HOST:8786) and that the scheduler runs") from None
        with contextlib.suppress(Exception):
            self.workers = len(self._client.scheduler_info().get("workers", {}))
        self.description = f"Dask scheduler {self.address} ({self.workers} workers)"
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
            self._client = None

    def run(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[J, R]]:
        from dask.distributed import as_completed

        jobs = list(jobs)
        futures = [self._client.submit(fn, job, pure=False) for job in jobs]
        by_key = {f.key: job for f, job in zip(futures, jobs)}
        try:
            for fut in as_completed(futures, loop=self._client.loop):
                yield by_key[fut.key], fut.result()
        finally:
            with contextlib.suppress(Exception):
                self._client.cancel([f for f in futures if not f.done()])


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  preload: Sequence[str] = ()) -> Any:
    """The executor for ``--workers N`` (``N = 1``: this process) or ``--scheduler ADDRESS``."""
    if scheduler:
        return DaskExecutor(scheduler)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise InputError(f"--workers {workers}: must be at least 1")
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers, preload=preload)

