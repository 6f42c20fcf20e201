"""Flat tables of run results and dataset labels, as CSV or Parquet (``ddgc-bench export
--format csv|parquet``); every column is documented in README.md, section "Exports".

* :func:`run_table`: one row per grasp a run (or a ``score`` folder) scored, i.e. every grasp of
  every scored target, with its harness figures; the pose and the final DOFs where the run
  stored them (its top-k grasps: ``has_pose``), NaN elsewhere;
* :func:`labels_table`: one row per labelled grasp of a dataset (every object of every scene).

Parquet needs ``pyarrow`` (not a dependency of ddgc-bench): without it the export is one line
saying ``pip install pyarrow``.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import math
from pathlib import Path

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.io import atomic_path, atomic_write_text

POSE = tuple(f"T{i}{j}" for i in range(4) for j in range(4))
TABLE_FORMATS = ("csv", "parquet")


def _dof_names() -> list[str]:
    from ddgc_bench.hand.model import BARRETT

    return BARRETT.dof_names


def run_columns() -> list[str]:
    return ["method", "scene", "target", "level", "object_id", "grasp", "rank", "epsilon", "score",
            "paper_code", "collision_free", "force_closure", "harness_error", "file_row", "has_pose",
            *POSE, *_dof_names()]


def run_table(run) -> dict[str, list]:
    """The rows of run folder ``run`` (see the module notes) as ``{column: values}``."""
    from ddgc_bench.runner.run import load_records, load_run

    doc = load_run(run)
    method = doc["config"]["method"]
    cols: dict[str, list] = {c: [] for c in run_columns()}
    dofs = _dof_names()
    for rec in load_records(run):
        if not rec["ok"]:
            continue
        rank_of = {int(g): p for p, g in enumerate(rec["rank"])}
        top = {int(rec["rank"][p]): t for p, t in enumerate(rec.get("top_grasps", []))}
        failed = {int(f["grasp"]) for f in rec.get("grasp_failures", [])}
        rows = rec.get("file_rows")
        for g, (eps, free) in enumerate(zip(rec["epsilon"], rec["collision_free"])):
            stored = top.get(g)
            pc = rec["paper_code"][g] if g < len(rec.get("paper_code", [])) else None
            values = {"method": method, "scene": rec["scene"], "target": rec["target"], "level": rec["level"],
                      "object_id": rec["object_id"], "grasp": g, "rank": rank_of[g], "epsilon": eps,
                      "score": eps if (free and eps > 0) else 0.0,
                      "paper_code": math.nan if pc is None else pc, "collision_free": bool(free),
                      "force_closure": bool(eps > 0), "harness_error": g in failed,
                      "file_row": -1 if rows is None else int(rows[g]), "has_pose": stored is not None}
            T = np.asarray(stored["world_T_hand"], np.float64).ravel() if stored else np.full(16, np.nan)
            d = np.asarray(stored["dofs"], np.float64) if stored else np.full(len(dofs), np.nan)
            if not stored:
                d[0] = rec["spread"][g]  # the final spread of every grasp is in the record
            values.update(zip(POSE, T.tolist()))
            values.update(zip(dofs, d.tolist()))
            for c in cols:
                cols[c].append(values[c])
    return cols


def labels_columns() -> list[str]:
    return ["scene", "level", "object", "object_id", "grasp", "epsilon", "collision_free", "scene_evaluated",
            "object_epsilon", "volume", "standoff", "roll", "sampled_spread", "approach_x", "approach_y",
            "approach_z", *POSE, *_dof_names(), *(f"object_{c}" for c in POSE)]


def labels_table(data) -> dict[str, list]:
    """The rows of dataset ``data``'s grasp labels (see the module notes) as ``{column: values}``."""
    from ddgc_bench.data.reader import open_dataset

    cols: dict[str, list] = {c: [] for c in labels_columns()}
    dofs = _dof_names()
    with open_dataset(data) as ds:
        for scene in ds.iter_scenes(images=False):
            for k, g in sorted(scene.grasps.items()):
                n = len(g)
                ev = g.extra.get("scene_evaluated", np.ones(n, bool))
                block = {"scene": [scene.index] * n, "level": [scene.level] * n, "object": [k] * n,
                         "object_id": [scene.object_ids[k]] * n, "grasp": list(range(n)),
                         "epsilon": g.epsilon.tolist(), "collision_free": g.collision_free.astype(bool).tolist(),
                         "scene_evaluated": np.asarray(ev, bool).tolist(),
                         "object_epsilon": np.asarray(g.extra.get("object_epsilon", np.full(n, np.nan))).tolist(),
                         "volume": g.volume.tolist(), "standoff": g.standoff.tolist(), "roll": g.roll.tolist(),
                         "sampled_spread": g.spread.tolist(), "approach_x": g.approach[:, 0].tolist(),
                         "approach_y": g.approach[:, 1].tolist(), "approach_z": g.approach[:, 2].tolist()}
                block.update(zip(POSE, g.poses.reshape(n, 16).T.tolist()))
                block.update(zip(dofs, g.dofs.T.tolist()))
                block.update(zip((f"object_{c}" for c in POSE),
                                 np.asarray(g.extra["object_T_hand"]).reshape(n, 16).T.tolist()))
                for c in cols:
                    cols[c].extend(block[c])
    return cols


def require_pyarrow() -> None:
    """InputError, one line, when pyarrow (for Parquet) is not installed."""
    if importlib.util.find_spec("pyarrow") is None:
        raise InputError("--format parquet needs pyarrow, which is not installed: `pip install pyarrow` "
                         "(or use --format csv)")


def write_table(cols: dict[str, list], path: Path, fmt: str) -> Path:
    """Write ``cols`` to ``path`` as CSV (floats with full precision, NaN as empty) or Parquet,
    atomically."""
    path = Path(path)
    if fmt == "parquet":
        require_pyarrow()
        import pyarrow as pa
        import pyarrow.parquet as pq

        with atomic_path(path) as tmp:
            pq.write_table(pa.table(cols), tmp)
        return path
    if fmt != "csv":
        raise InputError(f"table format {fmt!r}: one of {', '.join(TABLE_FORMATS)}")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(cols)
    w.writerow(names)
    for row in zip(*(cols[c] for c in names)):
        w.writerow(["" if isinstance(v, float) and math.isnan(v) else repr(v) if isinstance(v, float) else v
                    for v in row])
    atomic_write_text(path, buf.getvalue())
    return path
