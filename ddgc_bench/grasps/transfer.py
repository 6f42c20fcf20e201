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
from typing import Mapping, Sequence

import numpy as np
import trimesh

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.collision import CollisionScene, collision_flags
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.grasps.grasp_set import GraspSet
from ddgc_bench.hand.kinematics import forward_kinematics_joints
from ddgc_bench.hand.model import BARRETT, HandModel
from ddgc_bench.hand.surface import fcl_link_geometry

__all__ = ["transfer_grasps", "label_collisions", "scene_of"]


def scene_of(others: Mapping[str, tuple[trimesh.Trimesh, np.ndarray]] | Sequence[tuple[trimesh.Trimesh, np.ndarray]],
             table_height: float | None = 0.0) -> CollisionScene:
    """A :class:`CollisionScene` of the non-target objects ``{name: (mesh (object frame),
    world_T_object (4, 4))}`` (or a sequence of pairs) and the table top at ``table_height``."""
    if not isinstance(others, Mapping):
        others = {str(i): v for i, v in enumerate(others)}
    placed = {}
    for name, (mesh, T) in others.items():
        T = check_rigid(T, f"world_T_object of '{name}'")
        m = mesh.copy()
        m.apply_transform(T)
        placed[name] = m
    return CollisionScene(placed, table_height=table_height)


def label_collisions(world_T_hand: np.ndarray, joints: np.ndarray, scene: CollisionScene,
                     hand: HandModel = BARRETT) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp, collisions of the posed hand with the scene: ``world_T_hand (n, 4, 4)``,
    ``joints (n, 8)`` -> ``object flags (n, n_objects) bool`` (order ``scene.names``) and
    ``table flags (n,) bool``."""
    W = check_rigid(world_T_hand, "world_T_hand")
    if W.ndim == 2:
        W = W[None]
    links = W[:, None] @ forward_kinematics_joints(joints, hand)
    geoms = [fcl_link_geometry(link.mesh) for link in hand.links]
    return collision_flags(geoms, links, scene)


def transfer_grasps(grasps: GraspSet, world_T_object, scene: CollisionScene | None = None,
                    hand: HandModel = BARRETT) -> GraspSet:
    """Canonical grasps (frame ``"object"``) -> the same grasps in the world (frame ``"world"``),
    labelled.

    world_T_object: ``(4, 4)`` the object's scene pose; scene: the table and the *other* objects
    (see :func:`scene_of`); None labels nothing new (collision_free kept). Adds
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
