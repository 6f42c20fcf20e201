"""The frame the learned generators see a scene in, and the input rotations they start from.

Both training (:mod:`ddgc_model.train`) and inference (:mod:`ddgc_model.method`) draw their seeds
and express the scene through this module, so the network meets the same inputs in both.

* **Seeds**: :func:`downward_seeds` draws input rotations whose approach (palm +z) is uniform
  on a cap around −z with a uniform roll; the translation seed is the target's centre.
* **Camera-yaw-aligned frame** (``ModelConfig.yaw_aligned``): the world rotated about its z axis
  (through the origin, the point the scene camera orbits) by the camera's yaw, so "left in the
  image" is the same direction in every scene whatever the camera azimuth. The table top is
  still the plane z = table height there. ``world_T_net`` maps network-frame poses to the world.

Numpy, float64; batch dimension first.
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.geometry.se3 import approach_frames

__all__ = ["TABLE_AWARE_CONE_DEG", "downward_seeds", "camera_yaw", "yaw_matrix", "world_T_net",
           "to_net"]

#: seed cap (deg) of table-aware inference, set from measurement (issue #16: 20/30/45/60 on
#: held-out egad-val scenes (gen --seed 1), best top-10 ε with at most 5 % of grasps below the
#: table: 20° for both models, ε falling with the cap: DDGC 0.152 / 0.144 / 0.135 at 20 / 30 / 45°,
#: Multi-FinGAN 0.149 / 0.149 / 0.144); training with ``seed_mode="test"`` draws from it too
TABLE_AWARE_CONE_DEG = 20.0


def downward_seeds(n: int, cone_deg: float, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3, 3)`` rotations whose z axis (the approach) is uniform on the cap of half-angle
    ``cone_deg`` around −z, with a uniform roll about it."""
    cos_max = math.cos(math.radians(cone_deg))
    cz = rng.uniform(cos_max, 1.0, n)
    phi = rng.uniform(0.0, 2 * math.pi, n)
    sz = np.sqrt(1.0 - cz**2)
    z = np.stack([sz * np.cos(phi), sz * np.sin(phi), -cz], axis=1)
    return approach_frames(z, rng.uniform(0.0, 2 * math.pi, n), ref_switch=0.99)


def camera_yaw(world_T_camera: np.ndarray) -> float:
    """The camera's yaw (rad): azimuth about world z of its viewing direction (the OpenCV
    optical +z, column 2 of ``world_T_camera (4, 4)``) projected onto the table plane."""
    f = np.asarray(world_T_camera, dtype=np.float64)[:3, 2]
    return math.atan2(f[1], f[0])


def yaw_matrix(yaw: float) -> np.ndarray:
    """``(3, 3)`` rotation about world z by ``yaw`` rad."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def world_T_net(world_T_camera: np.ndarray, aligned: bool) -> np.ndarray:
    """``(4, 4)``: the network frame in the world: the camera-yaw rotation about world z when
    ``aligned``, else the identity (the network sees the world frame)."""
    T = np.eye(4)
    if aligned:
        T[:3, :3] = yaw_matrix(camera_yaw(world_T_camera))
    return T


def to_net(net_T_world: np.ndarray, points: np.ndarray | None = None,
           rotations: np.ndarray | None = None, directions: np.ndarray | None = None) -> tuple:
    """Express world ``points (..., 3)``, ``rotations (..., 3, 3)`` and ``directions (..., 3)``
    (normals) in a frame given by ``net_T_world (4, 4)``; ``None`` stays ``None``."""
    R, t = net_T_world[:3, :3], net_T_world[:3, 3]
    p = None if points is None else np.asarray(points) @ R.T + t
    r = None if rotations is None else R @ np.asarray(rotations)
    d = None if directions is None else np.asarray(directions) @ R.T
    return p, r, d
