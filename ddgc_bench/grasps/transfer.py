"""Canonical grasps in a scene: transferred by the object's pose and labelled as the harness scores.

A canonical grasp ``object_T_hand`` becomes ``world_T_hand = world_T_object · object_T_hand`` (the
same rigid transform the object went through when it was placed).

:func:`label_in_scene` (what ``gen`` stores) then labels each grasp **exactly as the benchmark
harness** (:func:`ddgc_bench.runner.evaluate.score_grasps`) scores it when a method returns it as
an open hand at its canonical spread: the one evaluator
(:func:`~ddgc_bench.metrics.evaluator.evaluate_grasps`) closes the fingers from open with the
table and the other objects stopping them (:func:`~ddgc_bench.metrics.scene.target_frame`); ε is
that of the target contacts; **collision-free** means the final hand touches neither the table
nor another object and did not start in collision (:func:`~ddgc_bench.metrics.scene.collision_free`).
Two exact, cheap necessary conditions skip the closing of grasps that cannot be collision-free:

* the canonical grasp starts inside its own object (``extra["start_collision"]`` of the
  canonical set; the harness's field is the same one, so it starts in collision there too);
* the palm or a knuckle, which closing does not move, already touches the table or another
  object (:func:`~ddgc_bench.metrics.scene.static_collisions`).

Such a grasp is stored with ``extra["scene_evaluated"] = False``, ``collision_free = False``,
ε = **NaN** (not computed; its harness score is 0 whatever its ε) and the open hand as its DOFs
and joints. The object-alone labels are kept in ``extra``: ``object_epsilon``, ``object_dofs``,
``object_start_collision``. ``volume`` stays the object-alone GWS volume (the harness computes
no volume).

:func:`transfer_grasps` is the bare transfer with an fcl check of the given (object-alone) final
hands, for callers that have no evaluator geometry. A dataset records the meaning of its labels
as ``config.grasp_labels`` (:data:`ddgc_bench.data.manifest.GRASP_LABELS`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY, DEFAULT_TOLERANCES, QualityConfig, Tolerances
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.collision import CollisionScene
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.grasps.grasp_set import GraspSet
from ddgc_bench.hand.model import BARRETT, HandModel, dofs_to_joints
from ddgc_bench.metrics.evaluator import Closing, ObjectGeometry, evaluate_grasps
from ddgc_bench.metrics.scene import (collision_free, label_collisions, scene_of,
                                      static_collisions, target_frame)

__all__ = ["transfer_grasps", "label_in_scene"]


def _check_canonical(grasps: GraspSet) -> None:
    if grasps.frame != "object":
        raise InputError(f"grasps: expected canonical grasps in the object frame, got frame '{grasps.frame}'")


def transfer_grasps(grasps: GraspSet, world_T_object, scene: CollisionScene | None = None,
                    hand: HandModel = BARRETT) -> GraspSet:
    """Canonical grasps (frame ``"object"``) -> the same grasps in the world (frame ``"world"``).

    world_T_object: ``(4, 4)`` the object's scene pose; scene: the table and the *other* objects
    (see :func:`~ddgc_bench.metrics.scene.scene_of`); None labels nothing new (collision_free
    kept). With a scene, the given final hands are checked against it: adds
    ``extra["table_collision"] (n,) bool`` and ``extra["object_collision"] (n, n_objects) bool``
    and records ``meta["scene_objects"]``. Raises :class:`InputError` for NaN / non-rigid poses.
    """
    _check_canonical(grasps)
    T = check_rigid(world_T_object, "world_T_object")
    if T.ndim != 2:
        raise InputError(f"world_T_object: expected one (4, 4) pose, got shape {T.shape}")
    W = T[None] @ grasps.poses
    approach = grasps.approach @ T[:3, :3].T
    free = grasps.collision_free.copy()
    extra = dict(grasps.extra)
    meta = {**grasps.meta, "world_T_object": T.tolist()}
    if scene is not None and len(grasps):
        obj_flags, table = label_collisions(W, grasps.joints, scene, hand)
        free &= ~table & ~obj_flags.any(axis=1)
        extra["table_collision"] = table
        extra["object_collision"] = obj_flags
        meta["scene_objects"] = list(scene.names)
        meta["table_height"] = scene.table_height
    return replace(grasps, poses=W, approach=approach, collision_free=free, frame="world",
                   extra=extra, meta=meta)


def label_in_scene(grasps: GraspSet, world_T_object, target: int, table_height: float,
                   geometry: Sequence[ObjectGeometry], *,
                   tolerances: Tolerances = DEFAULT_TOLERANCES,
                   quality: QualityConfig = DEFAULT_QUALITY,
                   start_prune: bool = True) -> GraspSet:
    """Object ``target``'s canonical grasps, in the world and labelled as the harness scores them.

    grasps: canonical (frame ``"object"``) grasps of object ``target``; world_T_object
    ``(K, 4, 4) float`` the scene's object poses; table_height: the table top z; geometry: the K
    objects' :class:`~ddgc_bench.metrics.evaluator.ObjectGeometry` as the harness builds them
    (:func:`~ddgc_bench.metrics.scene.object_geometry`; meshes needed); start_prune: skip the
    grasps the canonical set flags as starting inside the object (only valid where the canonical
    grasps were made with the harness's field, i.e. the default SDF resolution).

    Returns a world-frame :class:`GraspSet` (see the module notes) with, besides the object-alone
    extras, ``scene_evaluated``, ``static_collision`` (palm or knuckle touches the scene),
    ``table_collision`` and ``other_collision`` ``(n,) bool`` (for a grasp not evaluated the last
    two are those of the palm and knuckles alone) and
    ``n_contacts (n,)`` target contacts after the in-scene closing (0 where not evaluated).
    """
    _check_canonical(grasps)
    wTo = check_rigid(world_T_object, "world_T_object").reshape(-1, 4, 4)
    k, n = int(target), len(grasps)
    if not 0 <= k < len(wTo) or len(geometry) != len(wTo):
        raise InputError(f"target {k}: expected an index of the {len(wTo)} objects, with one "
                         f"geometry each (got {len(geometry)})")
    W = wTo[k][None] @ grasps.poses
    others = {f"object{j}": (geometry[j].mesh, wTo[j]) for j in range(len(wTo)) if j != k}
    cscene = scene_of(others, table_height)
    fixed_obj, fixed_table = static_collisions(W, grasps.spread, cscene)
    fixed = fixed_obj.any(axis=1) | fixed_table
    start = grasps.extra.get("start_collision", np.zeros(n, bool)).astype(bool)
    evaluated = ~fixed & (~start if start_prune else True)
    idx = np.flatnonzero(evaluated)

    open_dofs = np.column_stack([grasps.spread, np.zeros((n, 3))])
    dofs, joints = open_dofs.copy(), dofs_to_joints(open_dofs, validate=False)
    eps, free = np.full(n, np.nan), np.zeros(n, bool)
    table, other = fixed_table.copy(), fixed_obj.any(axis=1)
    n_contacts = np.zeros(n, np.int64)
    if len(idx):
        obj_T_world, tgt, obstacles = target_frame(wTo, k, table_height, geometry)
        ev = evaluate_grasps(obj_T_world[None] @ W[idx], open_dofs[idx], tgt, obstacles,
                             closing=Closing.OPEN, tolerances=tolerances, quality=quality)
        obj_flags, table_flags = label_collisions(W[idx], ev.joints, cscene)
        dofs[idx], joints[idx], eps[idx] = ev.dofs, ev.joints, ev.epsilon
        free[idx] = collision_free(obj_flags, table_flags, ev.start_collision)
        table[idx], other[idx] = table_flags, obj_flags.any(axis=1)
        n_contacts[idx] = ev.contacts.counts(len(idx))
    extra = {"object_epsilon": grasps.epsilon.copy(), "object_dofs": grasps.dofs.copy(),
             "object_start_collision": start, "scene_evaluated": evaluated,
             "static_collision": fixed, "table_collision": table, "other_collision": other,
             "n_contacts": n_contacts}
    meta = {**grasps.meta, "world_T_object": wTo[k].tolist(), "table_height": float(table_height)}
    return replace(grasps, poses=W, dofs=dofs, joints=joints, epsilon=eps, collision_free=free,
                   approach=grasps.approach @ wTo[k][:3, :3].T, frame="world", extra=extra,
                   meta=meta)
