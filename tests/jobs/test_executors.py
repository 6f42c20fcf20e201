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
