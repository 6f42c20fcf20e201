"""Collision-free placement of objects on the table, one at a time (the paper's procedure).

For each of the K slots: draw an object from the set (uniformly among those not yet in the scene
and not found unplaceable in it; repeats only when the set has fewer than K objects), draw one of
its stable resting poses by probability, then try random yaws and x-y positions inside the
placement region until its convex hull keeps ``clearance`` from every hull already placed
(python-fcl GJK). An object that finds no position within ``max_position_tries`` is counted
unplaceable and another is drawn.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import fcl
import numpy as np

from ddgc_bench.geometry.se3 import make_pose, rot_z
from ddgc_bench.objects import ObjectRecord, ObjectSet

from .assets import ObjectAssets, object_assets
from .config import SceneConfig

log = logging.getLogger(__name__)


@dataclass
class Placement:
    """Result of one placement attempt.

    records: the K placed objects, in placement order; world_T_object ``(K, 4, 4) float64``;
    pose_index ``(K,) int64``: the stable pose used; complete: all ``level`` slots filled.
    position_tries: (yaw, x, y) candidates tried; unplaceable_ids: objects given up on.
    """

    records: list[ObjectRecord] = field(default_factory=list)
    world_T_object: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    pose_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    complete: bool = False
    position_tries: int = 0
    unplaceable_ids: list[str] = field(default_factory=list)


def _resting_pose(record: ObjectRecord, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """``table_T_object (4, 4)`` drawn from the stable poses by probability, and its index."""
    poses, probs = record.stable_poses()
    if len(poses) == 0:  # no stable pose found: rest the mesh as it is
        T = np.eye(4)
        T[2, 3] = -float(object_assets(record).hull_vertices[:, 2].min())
        return T, -1
    probs = np.clip(np.asarray(probs, np.float64), 0.0, None)
    probs = probs / probs.sum() if probs.sum() > 0 else np.full(len(poses), 1.0 / len(poses))
    i = int(rng.choice(len(poses), p=probs))
    return np.asarray(poses[i], np.float64), i


def _collision_object(assets: ObjectAssets, T: np.ndarray) -> fcl.CollisionObject:
    return fcl.CollisionObject(assets.hull_geom, fcl.Transform(T[:3, :3], T[:3, 3]))


def _clear(candidate: fcl.CollisionObject, box: np.ndarray, placed: list, clearance: float) -> bool:
    """True when ``candidate`` keeps ``clearance`` from every placed (object, aabb (2, 3))."""
    req = fcl.DistanceRequest()
    for other, other_box in placed:
        if (np.any(box[0] > other_box[1] + clearance) or np.any(other_box[0] > box[1] + clearance)):
            continue  # bounding boxes apart by more than the clearance
        d = fcl.distance(candidate, other, req, fcl.DistanceResult())
        if d < clearance:
            return False
    return True


def place_objects(object_set: ObjectSet, level: int, rng: np.random.Generator,
                  config: SceneConfig, table_height: float = 0.0) -> Placement:
    """Place ``level`` objects of ``object_set`` (see the module docstring).

    Returns a :class:`Placement`; ``complete`` is False when ``max_object_draws`` objects were
    drawn without filling every slot.
    """
    out = Placement()
    half = 0.5 * np.asarray(config.placement_size, np.float64)
    placed: list[tuple[fcl.CollisionObject, np.ndarray]] = []
    poses: list[np.ndarray] = []
    pose_idx: list[int] = []
    used: set[int] = set()
    bad: set[int] = set()
    draws = 0
    while len(out.records) < level and draws < config.max_object_draws:
        free = [i for i in range(len(object_set)) if i not in used and i not in bad]
        if not free:
            free = [i for i in range(len(object_set)) if i not in bad]
        if not free:
            break
        i = free[int(rng.integers(len(free)))]
        draws += 1
        rec = object_set[i]
        assets = object_assets(rec)
        rest, k = _resting_pose(rec, rng)
        ok = False
        for _ in range(config.max_position_tries):
            out.position_tries += 1
            T = make_pose(rot_z(rng.uniform(0.0, 2.0 * np.pi))[0]) @ rest
            pts = assets.hull_vertices @ T[:3, :3].T
            lo_xy, hi_xy = pts[:, :2].min(0), pts[:, :2].max(0)
            lo, hi = -half - lo_xy, half - hi_xy  # range of the COM keeping the footprint inside
            if np.any(lo > hi):
                continue
            T[:2, 3] = rng.uniform(lo, hi)
            T[2, 3] = table_height - pts[:, 2].min()
            box = np.stack([pts.min(0), pts.max(0)]) + T[:3, 3]
            cand = _collision_object(assets, T)
            if _clear(cand, box, placed, config.clearance):
                placed.append((cand, box))
                ok = True
                break
        if ok:
            used.add(i)
            out.records.append(rec)
            poses.append(T)
            pose_idx.append(k)
        else:
            bad.add(i)
            out.unplaceable_ids.append(rec.id)
            log.debug("object %s: no free position in %d tries; drawing another", rec.id,
                      config.max_position_tries)
    out.world_T_object = np.stack(poses) if poses else np.zeros((0, 4, 4))
    out.pose_index = np.asarray(pose_idx, np.int64)
    out.complete = len(out.records) == level
    return out
