"""The 8-D search state (``SPACE_AXIS_ANGLE`` position + 2 eigengrasp amplitudes),
``docs/reference/graspit-planner.md`` §2.

Variables, in order: Tx, Ty, Tz (metres here; the reference's mm figures ÷ 1000), theta (polar angle of
the rotation axis), phi (its azimuth, circular), alpha (rotation angle), EG0, EG1. The position is
relative to the target object's frame::

    world_T_hand = world_T_object · Trans(Tx, Ty, Tz) · Rot(alpha, (sinθ cosφ, sinθ sinφ, cosθ))

(approachTran is the identity for the Barrett). States are batched ``(..., 8) float64``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ddgc_bench.errors import InputError

from .eigengrasps import AMPLITUDE_JUMP, AMPLITUDE_RANGE, AMPLITUDE_RESET, amplitudes_to_dofs

__all__ = ["StateSpace", "AXIS_ANGLE", "NUM_VARS", "state_to_transform", "state_to_world",
           "state_to_dofs", "transform_to_state", "state_distance"]

_MM = 1.0e-3
NUM_VARS = 8


@dataclass(frozen=True)
class StateSpace:
    """Per-variable ``lower``, ``upper``, ``default``, ``jump`` ``(8,) float64`` and ``circular (8,) bool``."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    default: np.ndarray
    jump: np.ndarray
    circular: np.ndarray

    @property
    def reset_state(self) -> np.ndarray:
        """``(8,) float64`` the planner's start state (hand 0.35 m above the object, open)."""
        return self.default.copy()


def _axis_angle_space() -> StateSpace:
    pi = math.pi
    lo, hi = AMPLITUDE_RANGE
    rows = [  # name, min, max, default, max jump, circular
        ("tx", -250 * _MM, 250 * _MM, 0.0, 150 * _MM, False),
        ("ty", -250 * _MM, 250 * _MM, 0.0, 150 * _MM, False),
        ("tz", -250 * _MM, 350 * _MM, 350 * _MM, 150 * _MM, False),
        ("theta", 0.0, pi, 0.0, pi / 5, False),
        ("phi", -pi, pi, 0.0, pi / 2, True),
        ("alpha", 0.0, pi, pi / 2, pi / 2, False),
        ("eg0", lo, hi, AMPLITUDE_RESET, AMPLITUDE_JUMP, False),
        ("eg1", lo, hi, AMPLITUDE_RESET, AMPLITUDE_JUMP, False),
    ]
    col = lambda i, dt=np.float64: np.array([r[i] for r in rows], dtype=dt)  # noqa: E731
    return StateSpace(tuple(r[0] for r in rows), col(1), col(2), col(3), col(4), col(5, bool))


#: The SPACE_AXIS_ANGLE state space of the BH8-280.
AXIS_ANGLE: StateSpace = _axis_angle_space()


def _rotation(theta, phi, alpha) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` by ``alpha`` about the unit axis of polar ``theta``, azimuth ``phi``.

    Written out (Rodrigues) rather than scipy's ``Rotation.from_rotvec``: the compiled planner
    (:func:`~.kernel_eval.state_transform`) repeats it operation for operation, and the hands the
    planner returns are made by it; scipy rounds differently and would change them."""
    st = np.sin(theta)
    k = np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)
    c, s = np.cos(alpha)[..., None, None], np.sin(alpha)[..., None, None]
    K = np.zeros(k.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def state_to_transform(states) -> np.ndarray:
    """States ``(..., 8)`` -> object_T_hand ``(..., 4, 4) float64``."""
    x = np.asarray(states, dtype=np.float64)
    T = np.zeros(x.shape[:-1] + (4, 4))
    T[..., :3, :3] = _rotation(x[..., 3], x[..., 4], x[..., 5])
    T[..., :3, 3] = x[..., :3]
    T[..., 3, 3] = 1.0
    return T


def state_to_world(states, world_T_object) -> np.ndarray:
    """States ``(..., 8)`` and world_T_object ``(4, 4)`` -> world_T_hand ``(..., 4, 4) float64``."""
    return np.asarray(world_T_object, dtype=np.float64) @ state_to_transform(states)


def state_to_dofs(states) -> np.ndarray:
    """States ``(..., 8)`` -> DOFs ``(..., 4) float64`` through the eigengrasp map (clamped)."""
    return amplitudes_to_dofs(np.asarray(states, dtype=np.float64)[..., 6:8])


def transform_to_state(object_T_hand, amplitudes) -> np.ndarray:
    """Inverse of :func:`state_to_transform`: ``(n, 4, 4)`` poses and ``(n, 2)`` amplitudes ->
    ``(n, 8)`` states with alpha ∈ [0, π], theta ∈ [0, π], phi ∈ (−π, π]. Raises
    :class:`InputError` for a translation outside the search box."""
    from scipy.spatial.transform import Rotation

    T = np.asarray(object_T_hand, dtype=np.float64).reshape(-1, 4, 4)
    rotvec = Rotation.from_matrix(T[:, :3, :3]).as_rotvec()  # angle in [0, π]
    alpha = np.linalg.norm(rotvec, axis=1)
    turned = alpha > 1e-12
    axis = np.where(turned[:, None], rotvec / np.where(turned, alpha, 1.0)[:, None], [0.0, 0.0, 1.0])
    theta = np.arccos(np.clip(axis[:, 2], -1.0, 1.0))
    phi = np.arctan2(axis[:, 1], axis[:, 0])
    out = np.column_stack([T[:, :3, 3], theta, phi, alpha, np.asarray(amplitudes, dtype=np.float64).reshape(-1, 2)])
    sp = AXIS_ANGLE
    bad = (out[:, :3] < sp.lower[:3] - 1e-12) | (out[:, :3] > sp.upper[:3] + 1e-12)
    if bad.any():
        raise InputError("object_T_hand: translation outside the planner's search box "
                         "(x, y in [-0.25, 0.25] m, z in [-0.25, 0.35] m of the object)")
    return out


def state_distance(pos_a, rot_a, pos_b, rot_b, max_radius: float) -> np.ndarray:
    """GraspIt!'s ``HandObjectState::distance``, broadcast over leading axes.

    pos ``(..., 3)`` m and rot ``(..., 3, 3)`` of the approach frames; returns
    ``max(|Δt| / max_radius, 0.5 · angle(R_aᵀ R_b) / π)`` ``(...) float64``.
    """
    dt = np.linalg.norm(np.asarray(pos_a) - np.asarray(pos_b), axis=-1) / float(max_radius)
    tr = np.einsum("...ij,...ij->...", rot_a, rot_b)
    ang = np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
    return np.maximum(dt, 0.5 * ang / math.pi)
