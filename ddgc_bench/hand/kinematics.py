"""Batched forward kinematics of the BH8-280 in numpy.

Link order (L = 9): palm, c0 knuckle, c0 proximal, c0 distal, c1 knuckle, c1 proximal,
c1 distal, c2 proximal, c2 distal (see :mod:`ddgc_bench.hand.model`). Link poses are
``palm_T_link`` (the palm is the hand frame, so index 0 is the identity).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.hand.model import BARRETT, HandModel, check_joints, dofs_to_joints

__all__ = [
    "dh_transforms",
    "forward_kinematics",
    "forward_kinematics_joints",
    "world_link_poses",
    "pose_link_points",
    "posed_points",
    "stack_link_points",
]


def dh_transforms(theta: np.ndarray, d: np.ndarray, a: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """DH transforms ``Rz(theta)·Tz(d)·Tx(a)·Rx(alpha)``.

    theta: ``(B, J)``; d, a, alpha: ``(J,)``. Returns ``(B, J, 4, 4) float64``.
    """
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def forward_kinematics_joints(joints, hand: HandModel = BARRETT, validate: bool = True) -> np.ndarray:
    """Link poses from the 8 joint values (offsets excluded, as in :func:`dofs_to_joints`).

    joints: ``(B, 8)`` rad. Returns ``palm_T_link (B, L, 4, 4) float64``. ``validate`` checks
    shape, NaN and the joint-value limits (raises :class:`~ddgc_bench.errors.InputError`).
    """
    q = check_joints(joints, "joints", hand) if validate else np.asarray(joints, dtype=np.float64)
    dh = hand.dh
    A = dh_transforms(q + dh[:, 0], dh[:, 1], dh[:, 2], dh[:, 3])  # (B, 8, 4, 4)
    B = q.shape[0]
    out = np.empty((B, len(hand.links), 4, 4))
    out[:, hand.palm_link] = np.eye(4)
    bases = hand.chain_bases
    frame = {}  # joint index -> palm_T_(frame after joint), (B, 4, 4)
    for j, (joint, parent) in enumerate(zip(hand.joints, hand.joint_parent)):
        prev = bases[joint.chain] if parent < 0 else frame[parent]
        frame[j] = prev @ A[:, j]
        out[:, hand.joint_link[j]] = frame[j]
    return out


def forward_kinematics(dofs, hand: HandModel = BARRETT, validate: bool = True) -> np.ndarray:
    """Link poses from DOFs (spread, f1, f2, f3).

    dofs: ``(B, 4)`` rad. Returns ``palm_T_link (B, L, 4, 4) float64`` (L = 9).
    """
    q = dofs_to_joints(dofs, hand, validate=validate)
    return forward_kinematics_joints(q, hand, validate=False)


def world_link_poses(world_T_hand, dofs, hand: HandModel = BARRETT, validate: bool = True) -> np.ndarray:
    """World link poses: ``world_T_hand (B, 4, 4)`` (or ``(4, 4)``), ``dofs (B, 4)`` ->
    ``world_T_link (B, L, 4, 4) float64``."""
    links = forward_kinematics(dofs, hand, validate=validate)
    W = check_rigid(world_T_hand, "world_T_hand") if validate else np.asarray(world_T_hand, dtype=np.float64)
    if W.ndim == 2:
        W = np.broadcast_to(W, (links.shape[0], 4, 4))
    if W.shape[0] != links.shape[0]:
        raise InputError(f"world_T_hand: batch {W.shape[0]} does not match dofs batch {links.shape[0]}")
    return W[:, None] @ links


def stack_link_points(link_points: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate per-link point sets.

    link_points: L arrays ``(P_l, 3)`` in their link frames (empty arrays allowed).
    Returns ``points (sum P, 3) float64`` and ``link_index (sum P,) int64``.
    """
    pts = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in link_points]
    idx = np.concatenate([np.full(len(p), i, dtype=np.int64) for i, p in enumerate(pts)])
    return np.concatenate(pts, axis=0), idx


def pose_link_points(link_poses: np.ndarray, link_points: Sequence[np.ndarray]) -> np.ndarray:
    """Transform per-link points by batched link poses.

    link_poses: ``(B, L, 4, 4)``; link_points: L arrays ``(P_l, 3)``. Returns ``(B, sum P, 3)``
    (links concatenated in order).
    """
    if len(link_points) != link_poses.shape[1]:
        raise InputError(f"link_points: expected {link_poses.shape[1]} arrays (one per link), got {len(link_points)}")
    parts = []
    for i, p in enumerate(link_points):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        T = link_poses[:, i]
        parts.append(p @ np.swapaxes(T[:, :3, :3], -1, -2) + T[:, None, :3, 3])
    return np.concatenate(parts, axis=1)


def posed_points(
    world_T_hand, dofs, link_points: Sequence[np.ndarray], hand: HandModel = BARRETT, validate: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Hand points in the world.

    world_T_hand: ``(B, 4, 4)`` or ``(4, 4)``; dofs: ``(B, 4)``; link_points: L arrays ``(P_l, 3)``
    in the link frames. Returns ``points (B, sum P, 3) float64`` and ``link_index (sum P,) int64``.
    """
    poses = world_link_poses(world_T_hand, dofs, hand, validate=validate)
    _, idx = stack_link_points(link_points)
    return pose_link_points(poses, link_points), idx
