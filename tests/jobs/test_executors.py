"""Executors: the same jobs give the same results in this process and in worker processes; job
errors reach the caller unchanged."""

from __future__ import annotations

import os

import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.jobs.executors import (DaskExecutor, ProcessExecutor, SerialExecutor,
                                      default_workers, make_executor)


def square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def fail_on_three(x: int) -> int:
    if x == 3:
        raise InputError(f"job {x}: bad")
    return x


def test_serial_and_processes_agree():
    jobs = list(range(6))
    with SerialExecutor() as ex:
        serial = dict((j, r[0]) for j, r in ex.run(square_and_pid, jobs))
    with ProcessExecutor(2) as ex:
        results = list(ex.run(square_and_pid, jobs))
    assert sorted(j for j, _ in results) == jobs
    assert {j: r[0] for j, r in results} == serial
    assert all(pid != os.getpid() for _, (_, pid) in results)  # really in other processes


def test_job_errors_propagate():
    with pytest.raises(InputError, match="job 3: bad"):
        with ProcessExecutor(2) as ex:
            list(ex.run(fail_on_three, range(5)))


def test_make_executor():
    assert isinstance(make_executor(1), SerialExecutor)
    assert isinstance(make_executor(None), SerialExecutor if default_workers() == 1 else ProcessExecutor)
    assert isinstance(make_executor(scheduler="tcp://127.0.0.1:8786"), DaskExecutor)  # lazy connect
    with pytest.raises(InputError, match="--workers 0"):
        make_executor(0)


def thread_limits(_: int) -> dict:
    """Inside a work unit: the thread counts of the loaded BLAS / OpenMP pools, the variables,
    torch's threads."""
    import numpy  # noqa: F401 - its BLAS pool is loaded before the unit in this process
    from threadpoolctl import threadpool_info

    import torch

    return {"pools": sorted({p["num_threads"] for p in threadpool_info()}),
            "env": {v: os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
            "torch": torch.get_num_threads()}


def test_work_units_run_single_threaded_and_restore_this_process(monkeypatch):
    pytest.importorskip("threadpoolctl")
    import torch
    from threadpoolctl import threadpool_info

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before_pools = [p["num_threads"] for p in threadpool_info()]
    before_torch = torch.get_num_threads()
    with SerialExecutor() as ex:
        [(_, inside)] = list(ex.run(thread_limits, [0]))
    assert inside["pools"] == [1] and inside["torch"] == 1
    assert set(inside["env"].values()) == {"1"}
    assert [p["num_threads"] for p in threadpool_info()] == before_pools  # put back afterwards
    assert torch.get_num_threads() == before_torch and "OMP_NUM_THREADS" not in os.environ
    with ProcessExecutor(2) as ex:
        results = [r for _, r in ex.run(thread_limits, [0, 1])]
    assert all(r["pools"] == [1] and r["torch"] == 1 for r in results)


def shared_sum(job: int, shared: dict) -> int:
    return job + sum(shared.values())


def test_shared_values_reach_every_job():
    for ex in (SerialExecutor(), ProcessExecutor(2)):
        with ex:
            assert sorted(r for _, r in ex.run(shared_sum, [1, 2, 3], shared={"a": 10, "b": 100})) == [111, 112, 113]
    assert SerialExecutor.shares_files and ProcessExecutor.shares_files and not DaskExecutor.shares_files


def budget(_: int) -> int:
    from ddgc_bench.jobs.executors import thread_budget

    return thread_budget()


def test_thread_budget_is_one_inside_work_units():
    from ddgc_bench.jobs.executors import thread_budget

    outside = thread_budget()
    assert outside == len(os.sched_getaffinity(0))
    with SerialExecutor() as ex:
        assert [r for _, r in ex.run(budget, [0, 1])] == [1, 1]
    assert thread_budget() == outside  # put back after the units
    with ProcessExecutor(2) as ex:
        assert [r for _, r in ex.run(budget, [0, 1])] == [1, 1]
