"""Transfer canonical grasps into a scene and label them collision-free (the paper's success label).

A canonical grasp ``object_T_hand`` becomes ``world_T_hand = world_T_object · object_T_hand`` (the
same rigid transform the object went through when it was placed). It is **collision-free** when
the hand, in its final autograsp configuration (``joints``), touches neither the table nor any
other object, tested with python-fcl on the link meshes (:mod:`ddgc_bench.geometry.collision`),
and it did not start in collision with its own object. The target object itself is not tested:
an autograsped hand touches it by construction. Epsilon and volume are kept unchanged (they are
invariant to the rigid transform).
"""

from __future__ import annotations

from dataclasses import replace
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.collision import CollisionScene
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.grasps.grasp_set import GraspSet
from ddgc_bench.hand.model import BARRETT, HandModel
from ddgc_bench.metrics.scene import label_collisions

__all__ = ["transfer_grasps"]


def transfer_grasps(grasps: GraspSet, world_T_object, scene: CollisionScene | None = None,
                    hand: HandModel = BARRETT) -> GraspSet:
    """Canonical grasps (frame ``"object"``) -> the same grasps in the world (frame ``"world"``),
    labelled.

    world_T_object: ``(4, 4)`` the object's scene pose; scene: the table and the *other* objects
    (see :func:`~ddgc_bench.metrics.scene.scene_of`); None labels nothing new (collision_free kept). Adds
    ``extra["table_collision"] (n,) bool`` and ``extra["object_collision"] (n, n_objects) bool``
    and records ``meta["scene_objects"]``. Raises :class:`InputError` for NaN / non-rigid poses.
    """
    if grasps.frame != "object":
        raise InputError(f"grasps: expected canonical grasps in the object frame, got frame '{grasps.frame}'")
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
