"""Run independent jobs: in this process, in local worker processes, or on a Dask cluster.

Every executor has the same shape: ``for job, result in ex.run(fn, jobs): ...`` yields each job
with its result as it finishes (any order), and the executor is a context manager that stops all
outstanding work on exit, including on Ctrl-C. ``fn`` must be a module-level function and jobs
and results picklable; results must not depend on which worker ran a job.

``ex.run(fn, jobs, shared={name: value})`` calls ``fn(job, shared)``: values every job may need
(a checkpoint's bytes, canonical grasp sets) sent to each worker once, not with every job.
``ex.shares_files`` says whether the workers see this process's file system (this process and
local workers: True; Dask: False, a cluster is assumed to share no disk), so a job planner
either names input files by path or carries their bytes.

Every job runs as a *work unit* (:func:`run_unit`): one thread of its own, with BLAS / OpenMP
(threadpoolctl where installed, and the ``*_NUM_THREADS`` variables for libraries loaded later)
and torch limited to one thread for the job's duration. PyBullet redirects file descriptors 1
and 2 and BLAS pools oversubscribe the cores, so a Dask worker must be a process with one
thread: :class:`DaskExecutor` refuses one with more, naming it and the fix.

This module imports nothing heavy, so worker processes set their thread limits before numpy
loads.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

from ddgc_bench.errors import DdgcBenchError, InputError
from ddgc_bench.signals import interrupts_deferred

log = logging.getLogger(__name__)

J = TypeVar("J")
R = TypeVar("R")

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_units_running = 0  # work units open in this process (SerialExecutor nests them in the caller)


def default_workers() -> int:
    """The default number of local worker processes: the CPUs this process may use (at most 8)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


def thread_budget() -> int:
    """Threads a computation may start now: 1 inside a work unit (:func:`single_threaded`), else
    the CPUs this process may use. Code with its own thread pool (the GraspIt! planner's chains)
    sizes it with this, so a unit never runs more than one thread however it was scheduled."""
    if _units_running:
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _worker_init() -> None:
    """In each worker process: leave Ctrl-C to the parent, one BLAS thread per process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """For the duration of a work unit: BLAS and OpenMP pools of the libraries loaded now
    limited to one thread (threadpoolctl, when installed), ``OMP/OPENBLAS/MKL_NUM_THREADS=1``
    for those a unit loads (torch reads it at import), and ``torch.set_num_threads(1)`` when torch
    is loaded, and :func:`thread_budget` 1 for the code's own pools; everything is put back
    afterwards (this matters for :class:`SerialExecutor`, whose units run in the caller's
    process). A method option that sets its own threads inside the unit (``--option threads=N``)
    still wins."""
    global _units_running
    saved_env = {var: os.environ.get(var) for var in _THREAD_VARS}
    torch = sys.modules.get("torch")
    torch_threads = torch.get_num_threads() if torch is not None else None
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional: the variables below still cover libraries loaded later
        threadpool_limits = None
    _units_running += 1
    try:
        with threadpool_limits(limits=1) if threadpool_limits is not None else contextlib.nullcontext():
            for var in _THREAD_VARS:
                os.environ[var] = "1"
            if torch is not None and torch_threads != 1:
                torch.set_num_threads(1)
            yield
    finally:  # after threadpoolctl has put back the pools it limited
        _units_running -= 1
        for var, value in saved_env.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value
        if torch is not None and torch_threads != 1:
            torch.set_num_threads(torch_threads)


def run_unit(fn: Callable[..., R], job: Any, shared: dict | None = None) -> R:
    """Run one job as a work unit (:func:`single_threaded`): ``fn(job)``, or ``fn(job, shared)``
    when the executor was given shared values."""
    with single_threaded():
        return fn(job) if shared is None else fn(job, shared)


class SerialExecutor:
    """Runs jobs one after the other in this process."""

    workers = 1
    description = "1 process (this one)"
    shares_files = True

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def run(self, fn: Callable[..., R], jobs: Iterable[J],
            shared: dict | None = None) -> Iterator[tuple[J, R]]:
        for job in jobs:
            yield job, run_unit(fn, job, shared)


class ProcessExecutor:
    """Runs jobs in ``workers`` local processes, each fed one job at a time over its own pipe.

    Processes are started with ``forkserver`` where available (else ``spawn``), never plain
    ``fork``, so each worker owns its own PyBullet and library state; they start on demand (never
    more than there are jobs) and serve every later :meth:`run` of this executor. ``preload``:
    modules the fork server imports once so every worker starts warm. A worker that dies (kill
    -9, out of memory) ends the run with one DdgcBenchError; results yielded before stay the
    caller's. On exit after an error or Ctrl-C the workers are terminated, their jobs discarded.
    The workers share this machine's disk (``shares_files``), so jobs may name files by path;
    ``shared`` values go with each job.
    """

    shares_files = True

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

    def run(self, fn: Callable[..., R], jobs: Iterable[J],
            shared: dict | None = None) -> Iterator[tuple[J, R]]:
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
                conn.send((fn, job, shared))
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
        fn, job, shared = msg
        try:
            reply = ("ok", run_unit(fn, job, shared), "")
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
            reply = ("error", exc, traceback.format_exc())
        try:
            conn.send(reply)
        except Exception as exc:  # an unpicklable result or exception
            conn.send(("error", DdgcBenchError(f"a job's {reply[0]} could not be sent back from "
                                               f"its worker: {exc}"), reply[2]))


THREADS_FIX = "start each worker as `dask worker ADDRESS --nthreads 1 --nworkers N`"


def _thread_problem(name: str, info: dict) -> str | None:
    """Why the Dask worker ``name`` (its scheduler info) cannot run work units, or None."""
    nthreads = int(info.get("nthreads", 1) or 1)
    if nthreads > 1:
        return (f"Dask worker {name} has {nthreads} threads; ddgc-bench work units need worker "
                f"processes with one thread each (PyBullet redirects file descriptors 1 and 2, "
                f"BLAS pools oversubscribe): {THREADS_FIX}")
    return None


def _shared_value(value: Any) -> Any:
    """A shared value as a Dask task's result (see :meth:`DaskExecutor.run`)."""
    return value


def _dask_unit(fn: Callable[..., R], job: Any, shared: dict | None, client: tuple[int, str]) -> R:
    """A work unit on a Dask worker: refuse a worker with more than one thread or one that runs
    inside the client's process (a threaded in-process cluster), then :func:`run_unit`."""
    import socket

    from distributed import get_worker

    worker = get_worker()
    nthreads = getattr(getattr(worker, "state", None), "nthreads", None) or getattr(worker, "nthreads", 1)
    problem = _thread_problem(worker.address, {"nthreads": nthreads})
    if problem is None and (os.getpid(), socket.gethostname()) == tuple(client):
        problem = (f"Dask worker {worker.address} runs inside the client's process (a threaded "
                   "cluster, e.g. LocalCluster(processes=False)); ddgc-bench needs worker "
                   f"processes with one thread each: {THREADS_FIX}")
    if problem is not None:
        raise InputError(problem)
    return run_unit(fn, job, shared)


class DaskExecutor:
    """Runs jobs on a Dask distributed cluster (``dask.distributed.Client(address)``).

    Needs the ``[dask]`` extra (``dask[distributed]``): without it, building one is the one-line
    error naming it. The workers need ddgc-bench installed (same version) and nothing else: they are assumed to
    share no disk with this process (``shares_files = False``), so jobs carry their inputs and
    return their outputs, and this process alone writes the output folder. Each worker must be a
    process with one thread (``dask worker ADDRESS --nthreads 1 --nworkers N``): a worker with
    more is refused with one line naming it, at connection and again in each work unit (for
    workers that join later). ``shared`` values are tasks of their own that each worker fetches
    once per :meth:`run` (the scheduler makes one again when the workers holding it are lost,
    which scattered data would not survive); jobs are submitted
    as the earlier ones finish, a few per worker at a time, so the client holds only those.
    A worker that dies mid-job has its job rescheduled by Dask on another worker (a job whose
    workers die ``distributed.scheduler.allowed-failures`` times, 3 by default, ends the run).
    """

    shares_files = False

    def __init__(self, address: str, connect_timeout: float = 20.0, in_flight_per_worker: int = 2) -> None:
        from ddgc_bench.extras import require

        require("dask", f"--scheduler {address}")  # the [dask] extra, checked before any work
        self.address = address
        self._timeout = connect_timeout
        self._client = None
        self._per_worker = max(1, int(in_flight_per_worker))
        self.description = f"Dask scheduler {address}"
        self.workers = 0

    def __enter__(self) -> DaskExecutor:
        from dask.distributed import Client
        try:
            self._client = Client(self.address, timeout=self._timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {self.address}: cannot connect to a Dask scheduler "
                             f"({type(exc).__name__}: {exc}); check the address "
                             "(tcp://HOST:8786) and that the scheduler runs") from None
        try:
            self.check_workers()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        self.description = f"Dask scheduler {self.address} ({self.workers} workers)"
        return self

    def _worker_info(self) -> dict:
        try:
            return dict(self._client.scheduler_info(n_workers=-1).get("workers", {}))
        except TypeError:  # an older distributed without n_workers
            return dict(self._client.scheduler_info().get("workers", {}))

    def check_workers(self) -> None:
        """InputError naming the first connected worker with more than one thread."""
        info = self._worker_info()
        self.workers = len(info)
        for address, w in sorted(info.items()):
            name = str(w.get("name", ""))
            problem = _thread_problem(address if name in ("", address) else f"{address} ({name})", w)
            if problem is not None:
                raise InputError(f"--scheduler {self.address}: {problem}")

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
            self._client = None

    def run(self, fn: Callable[..., R], jobs: Iterable[J],
            shared: dict | None = None) -> Iterator[tuple[J, R]]:
        import socket

        from dask.distributed import as_completed

        client = self._client
        me = (os.getpid(), socket.gethostname())
        if not self._worker_info():  # e.g. a batch system still starting them
            log.info("%s: waiting for a Dask worker", self.address)
            client.wait_for_workers(1)
        self.check_workers()
        remote_shared = None
        if shared is not None:
            # each value as a task of its own: a worker fetches it once, whatever its number of
            # jobs, and the scheduler can make it again if the workers holding it are lost
            # (scattered data could not be)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "large object in the graph"
                remote_shared = {name: client.submit(_shared_value, value, pure=False)
                                 for name, value in shared.items()}
        pending = iter(jobs)
        running: dict[str, tuple[Any, J]] = {}
        done = as_completed(loop=client.loop)

        def submit_next() -> bool:
            for job in pending:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)  # a job's scenes in the graph
                    fut = client.submit(_dask_unit, fn, job, remote_shared, me, pure=False)
                running[fut.key] = (fut, job)
                done.add(fut)
                return True
            return False

        try:
            window = self._per_worker * max(1, len(self._worker_info()))
            while len(running) < window and submit_next():
                pass
            for fut in done:
                _, job = running.pop(fut.key)
                result = fut.result()
                yield job, result
                submit_next()
        finally:
            with contextlib.suppress(Exception):
                client.cancel([f for f, _ in running.values()])
            running.clear()
            if remote_shared:
                with contextlib.suppress(Exception):
                    client.cancel(list(remote_shared.values()))


def executor_description(executor: Any) -> str:
    """Where an executor runs its jobs, in words (None: this process, as the jobs default)."""
    ex = SerialExecutor() if executor is None else executor
    return str(getattr(ex, "description", type(ex).__name__))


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

