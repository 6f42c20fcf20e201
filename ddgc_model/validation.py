"""Validation during training, scored by the benchmark harness.

:func:`validate_checkpoint` runs a checkpoint's method plug-in on the first targets of a held-out
dataset through the path ``ddgc-bench run`` takes (:func:`ddgc_bench.runner.run.evaluate_target`:
the plug-in's inference, then :func:`ddgc_bench.runner.evaluate.score_grasps`), with a fixed seed
and few grasps per target, and averages the run's figures (:func:`ddgc_bench.runner.run.aggregate`).
:func:`write_validation` keeps them as ``<out>.val.csv`` and ``<out>.val.png``.
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import replace
from pathlib import Path

log = logging.getLogger(__name__)

__all__ = ["VAL_COLUMNS", "validate_checkpoint", "write_validation"]

#: columns of ``<out>.val.csv`` (figures: means over the targets the harness scored)
VAL_COLUMNS = ("epoch", "val_top10_epsilon", "val_collision_free", "val_below_table",
               "val_interpenetration_cm3", "val_targets", "val_failures", "val_seconds")


def validate_checkpoint(checkpoint: str | os.PathLike, method: str, data: str | os.PathLike, *,
                        targets: int = 20, grasps: int = 20, seed: int = 0,
                        threads: int | None = None) -> dict:
    """Score ``checkpoint`` (a ``method`` checkpoint) on the first ``targets`` targets of dataset
    ``data``, ``grasps`` grasps each, run seed ``seed``: the ``val_*`` fields of
    :data:`VAL_COLUMNS` (NaN figures where no target could be scored)."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.runner import run as R
    from ddgc_model.method import forget_model

    options = {"checkpoint": str(checkpoint), **({"threads": int(threads)} if threads else {})}
    config = R.RunConfig(method=method, data=str(data), method_options=options, n_grasps=int(grasps),
                       n_timing=1, seed=int(seed), top_k=10)
    _, inputs = R.configured_method(config)  # the checkpoint's sha256: new weights, a new method
    config = replace(config, method_inputs=inputs)
    t0 = time.perf_counter()
    with open_dataset(data) as ds:
        records = [R.evaluate_target(config, ds, ds.scene(i, grasps=False), k)
                   for i, k in R.plan_targets(ds, int(targets))]
    forget_model(checkpoint)  # the next validation sees new weights; keep one model in memory
    agg = R.aggregate(records)
    for r in records:
        if not r["ok"]:
            log.warning("validation: scene %d target %d failed: %s", r["scene"], r["target"], r["failure"])
    nan = math.nan
    return {"val_top10_epsilon": agg.get("top_k_epsilon", nan),
            "val_collision_free": agg.get("fraction_collision_free", nan),
            "val_below_table": agg.get("fraction_below_table", nan),
            "val_interpenetration_cm3": (nan if agg.get("top_k_interpenetration_cm3") is None
                                         else agg["top_k_interpenetration_cm3"]),
            "val_targets": agg["ok"], "val_failures": agg["failures"],
            "val_seconds": round(time.perf_counter() - t0, 2)}


def write_validation(out: Path, history: list[dict]) -> None:
    """``<out>.val.csv`` (one row per validated epoch of ``history``) and ``<out>.val.png``."""
    from ddgc_model.curves import plot_columns, write_columns_csv

    rows = [r for r in history if "val_top10_epsilon" in r]
    write_columns_csv(out.with_suffix(".val.csv"), VAL_COLUMNS, rows)
    plot_columns(out.with_suffix(".val.png"), rows,
                 (("val_top10_epsilon", "val top-10 ε"), ("val_collision_free", "val collision-free"),
                  ("val_below_table", "val below the table")), marker="o")
