"""Training labels taken from a ``ddgc-bench run``: the grasps the harness scored best.

A run folder keeps, per target, its ``top_grasps`` (best first): the method's hand pose, the
final DOFs the harness closed to, and their ε / score (score = ε for a collision-free grasp,
else 0). :func:`run_labels` turns those with a positive score into one label set per
(scene, target), which :class:`~ddgc_model.data.SceneGraspDataset` learns from in place of the
dataset's own labels. Labels made this way are exactly what the harness rewards: a generator
trained on the best-scored outputs of a strong sampler (for example the untrained network with
table-aware inference) imitates grasps that are usable in their scene, where the dataset's
canonical grasps transferred into clutter are few and weak (issue #16).

The run must have been made on the training dataset itself: every record's scene index, target
index and object id are checked against the dataset's scene, so labels from another dataset are
refused with one line.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.errors import DataError

log = logging.getLogger(__name__)

__all__ = ["GraspLabels", "run_labels", "check_labels", "labels_digest"]


@dataclass(frozen=True)
class GraspLabels:
    """The usable grasps of one target (object ``object_id``): poses ``(G, 4, 4)`` world_T_hand
    (the method's hand as returned, before the harness closed it), dofs ``(G, 4)`` the final
    DOFs, epsilon ``(G,)``."""

    object_id: str
    poses: np.ndarray
    dofs: np.ndarray
    epsilon: np.ndarray

    def __len__(self) -> int:
        return len(self.epsilon)


def run_labels(run: str | os.PathLike, min_score: float = 0.0) -> dict[tuple[int, int], GraspLabels]:
    """``{(scene, target): GraspLabels}`` of the run folder ``run``: each scored target's stored
    top grasps whose score exceeds ``min_score`` (targets with none are left out).

    DataError when the folder is no finished run or stores no grasps."""
    from ddgc_bench.runner.run import load_records

    run = Path(run)
    try:
        records = load_records(run)
    except DataError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"--labels {run}: not a readable `ddgc-bench run` folder ({exc}); "
                        "pass the --out folder of a finished run") from exc
    out: dict[tuple[int, int], GraspLabels] = {}
    stored = 0
    for rec in records:
        top = rec.get("top_grasps") or []
        stored += len(top)
        keep = [g for g in top if g.get("score") is not None and g["score"] > min_score]
        if not rec.get("ok") or not keep:
            continue
        out[(int(rec["scene"]), int(rec["target"]))] = GraspLabels(
            object_id=str(rec["object_id"]),
            poses=np.asarray([g["world_T_hand"] for g in keep], dtype=np.float64),
            dofs=np.asarray([g["dofs"] for g in keep], dtype=np.float64),
            epsilon=np.asarray([g["epsilon"] for g in keep], dtype=np.float64))
    if not stored:
        raise DataError(f"--labels {run}: the run stores no grasps (no finished target with top "
                        "grasps); run `ddgc-bench run` on the training dataset first")
    if not out:
        raise DataError(f"--labels {run}: none of the run's {stored} stored grasps is usable "
                        f"(score > {min_score}); nothing to learn from")
    log.info("%s: %d usable label grasps on %d targets", run, sum(map(len, out.values())), len(out))
    return out


def check_labels(labels: dict[tuple[int, int], GraspLabels], scene_objects: dict[int, list[str]],
                 run: str | os.PathLike, data: str | os.PathLike) -> None:
    """DataError naming the first labelled (scene, target) that the dataset ``data`` (its
    ``scene_objects``: object ids per scene index) does not hold or holds another object at."""
    for (scene, target), lab in sorted(labels.items()):
        here = scene_objects.get(scene)
        if here is None or target >= len(here):
            raise DataError(f"--labels {run}: its scene {scene} target {target} is not in {data}; "
                            "make the labels run on the training dataset itself")
        if here[target] != lab.object_id:
            raise DataError(f"--labels {run}: scene {scene} target {target} is {lab.object_id} there "
                            f"and {here[target]} in {data}; the labels run was made on another dataset")


def labels_digest(run: str | os.PathLike) -> str:
    """sha256 of the run's ``run.json`` (which holds the sha256 of every finished shard), the
    provenance a checkpoint trained on these labels records."""
    from ddgc_bench.io import sha256_file
    from ddgc_bench.runner.run import RUN_FILE

    return sha256_file(Path(run) / RUN_FILE)
