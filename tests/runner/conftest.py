"""Fixtures of the runner tests: a tiny dataset with a finished run on it, made once."""

from __future__ import annotations

import pytest

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.runner.run import RunConfig, run_benchmark
from tests.runner._util import GEN


@pytest.fixture(scope="session")
def made(tmp_path_factory):
    """``(root, config)``: ``root/ds`` (:data:`GEN`), ``root/run`` a finished 2-shard random run
    on it, and ``root/other`` another dataset of the same set (another seed); read-only, tests
    copy them."""
    root = tmp_path_factory.mktemp("made")
    generate_dataset(root / "ds", GEN)
    generate_dataset(root / "other", GenConfig(**{**GEN.__dict__, "seed": 3}))
    cfg = RunConfig(method="random", data=str(root / "ds"), n_grasps=6, n_timing=2, top_k=3, targets_per_shard=2)
    run_benchmark(root / "run", cfg)
    return root, cfg
