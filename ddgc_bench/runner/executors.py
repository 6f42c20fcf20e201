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
    """Runs jobs in ``workers`` local processes (``concurrent.futures.ProcessPoolExecutor``).

    Processes are started with ``forkserver`` where available (else ``spawn``), never plain
    ``fork``, so each worker owns its own PyBullet and library state. ``preload``: modules the
    fork server imports once so every worker starts warm.
    """

    def __init__(self, workers: int, preload: Sequence[str] = ()) -> None:
        self.workers = int(workers)
        methods = multiprocessing.get_all_start_methods()
        self._method = "forkserver" if "forkserver" in methods else "spawn"
        self._ctx = multiprocessing.get_context(self._method)
        if self._method == "forkserver" and preload:
            self._ctx.set_forkserver_preload(list(preload))
        self._pool = None
        self.description = f"{self.workers} local worker processes"

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._pool is None:
            return
        if exc_type is None:
            self._pool.shutdown(wait=True)
        else:
            self._terminate()
        self._pool = None

    def _terminate(self) -> None:
        """Stop now: cancel queued jobs and end the running ones (their output is discarded)."""
        pool = self._pool
        # ProcessPoolExecutor has no public way to stop running jobs before Python 3.14; take
        # the processes, the result pipe and the manager thread before shutdown() forgets them
        procs = list((getattr(pool, "_processes", None) or {}).values())
        result_queue = getattr(pool, "_result_queue", None)
        manager = getattr(pool, "_executor_manager_thread", None)
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)
        # A worker ended in the middle of sending its result leaves the pool's manager thread
        # waiting for the rest of the message, and interpreter exit waits for that thread
        # forever. This process holds the last write end of that pipe: closing it gives the
        # thread end-of-file, it declares the pool broken and winds down. Waiting for it here
        # also keeps it from closing its wake-up pipe while interpreter exit writes to it.
        writer = getattr(result_queue, "_writer", None)
        if writer is not None:
            with contextlib.suppress(Exception):
                writer.close()
        if manager is not None:
            manager.join(timeout=5)
            if manager.is_alive():
                log.warning("the worker pool's manager thread did not stop within 5 s")

    def run(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[J, R]]:
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        from concurrent.futures import ProcessPoolExecutor

        jobs = list(jobs)
        if not jobs:
            return
        # Worker processes start inside submit(). A Ctrl-C that lands while one starts would
        # leave it unrecorded, outside _terminate's reach, and failing noisily once this
        # process exits; so interrupts wait until every job is handed over.
        with interrupts_deferred():
            if self._pool is None:  # processes start on demand, never more than there are jobs
                self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                                 initializer=_worker_init)
            futures = {self._pool.submit(fn, job): job for job in jobs}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BrokenProcessPool as exc:
            raise DdgcBenchError(f"a worker process died ({exc}); finished work is kept, run the "
                                 "same command again to resume (fewer --workers if memory is "
                                 "short)") from None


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

