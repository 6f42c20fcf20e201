"""The PyBullet settle: fixed-step, deterministic, early exit at rest; and how far objects moved.

Physics model (chosen for robustness and speed; VHACD is not used): every object is one convex
hull of its mesh (``GEOM_MESH`` from vertices → ``btConvexHullShape``), which is also the shape
trimesh's stable poses are computed on, so a stable pose stays put; concave objects (mugs, tori)
rest on their hulls exactly as trimesh predicts. The table is a static box. Bullet pads convex
hulls by a collision margin (:data:`HULL_MARGIN`); the table's collision box is lowered by it so
settled objects rest at z ≈ 0, where the render shows the table top.
"""

from __future__ import annotations

import numpy as np

from ddgc_bench.geometry.se3 import make_pose, quat_xyzw_to_matrix
from ddgc_bench.pybullet_client import p

from .config import SceneConfig

#: Bullet's collision margin of convex-hull mesh shapes (PyBullet's default, checked in tests).
HULL_MARGIN = 1e-3


def configure_physics(cid: int, config: SceneConfig) -> None:
    """Gravity, the fixed time step and deterministic pair ordering on client ``cid``."""
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=config.time_step, numSubSteps=0,
                                deterministicOverlappingPairs=1, physicsClientId=cid)


def body_poses(cid: int, bodies: list[int]) -> np.ndarray:
    """``world_T_body (n, 4, 4) float64`` of base frames (= object frames: inertial frame at COM)."""
    if not bodies:
        return np.zeros((0, 4, 4))
    pos, quat = zip(*(p.getBasePositionAndOrientation(b, physicsClientId=cid) for b in bodies))
    return make_pose(quat_xyzw_to_matrix(np.asarray(quat)), np.asarray(pos, np.float64))


def settle(cid: int, bodies: list[int], config: SceneConfig) -> tuple[np.ndarray, int]:
    """Step until all ``bodies`` rest (after ``settle_min_time``) or ``settle_time`` is spent.

    Returns the settled ``world_T_object (n, 4, 4) float64`` and the number of steps taken.
    """
    max_steps = max(1, int(round(config.settle_time / config.time_step)))
    min_steps = min(max_steps, int(round(config.settle_min_time / config.time_step)))
    steps = 0
    while steps < max_steps:
        p.stepSimulation(physicsClientId=cid)
        steps += 1
        if steps >= min_steps and steps % config.rest_check_every == 0 and _at_rest(cid, bodies, config):
            break
    return body_poses(cid, bodies), steps


def _at_rest(cid: int, bodies: list[int], config: SceneConfig) -> bool:
    for b in bodies:
        lin, ang = p.getBaseVelocity(b, physicsClientId=cid)
        if (np.linalg.norm(lin) > config.rest_linear_velocity
                or np.linalg.norm(ang) > config.rest_angular_velocity):
            return False
    return True


def pose_motion(before: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far poses moved: ``slide (n,)`` x-y distance (m) and ``rotation (n,)`` angle (degrees).

    before, after: ``(n, 4, 4)``.
    """
    before, after = np.asarray(before, np.float64), np.asarray(after, np.float64)
    slide = np.linalg.norm(after[:, :2, 3] - before[:, :2, 3], axis=1)
    rel = np.einsum("nji,njk->nik", before[:, :3, :3], after[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return slide, np.degrees(np.arccos(cos))
