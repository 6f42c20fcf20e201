"""The scene record: what one generated cluttered scene holds (the contract between the scene
generator and the dataset writer/reader)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Table:
    """The table: a horizontal box whose top face is the plane z = ``height`` in the world frame.

    size: ``(2,)`` top-face extent in x and y (metres), centred at the world origin.
    """

    height: float = 0.0
    size: tuple[float, float] = (0.8, 0.8)
    thickness: float = 0.05

    @property
    def plane(self) -> np.ndarray:
        """``(4,) float64`` plane ``(a, b, c, d)`` with ``a x + b y + c z + d = 0``, normal up."""
        return np.array([0.0, 0.0, 1.0, -self.height])


@dataclass
class Scene:
    """One cluttered scene.

    index: position of the scene in its dataset; seed: the scene's own seed (recorded, so the scene
    can be regenerated alone); level: number of objects K.
    object_ids: ``(K,)`` stable object ids; object_real: ``(K,) bool`` real vs stand-in mesh.
    world_T_object: ``(K, 4, 4) float64`` settled object poses (canonical frame = centre of mass).
    table: the table plane; camera intrinsics ``(3, 3)`` and ``world_T_camera (4, 4)`` (OpenCV
    optical frame: x right, y down, z forward).
    rgb: ``(H, W, 3) uint8``; depth: ``(H, W) float32`` metres along the optical axis;
    masks: ``(H, W) int16`` instance labels: k ∈ [0, K) for object k, -1 background, -2 table.
    stats: counters from generation (JSON-able numbers; see
    :func:`ddgc_bench.scenes.generate.generate_scene`): ``attempts``, ``placement_failures``,
    ``settle_redraws``, ``position_tries``, ``unplaceable_draws``, ``settle_steps``,
    ``max_slide`` (m), ``max_rotation_deg``, ``over_tolerance`` (0/1).
    grasps: per object index, the grasps transferred into this scene (a ``GraspSet``), if made.
    info: JSON-able details of how the scene was drawn (optional): ``stable_pose_index`` (K,),
    ``object_textures`` (K,) e.g. ``"bank:17"`` / ``"own:texture_map.png"``, ``table_texture``,
    ``renderer``, ``camera_azimuth_deg``.
    """

    index: int
    seed: int
    level: int
    object_set: str
    object_ids: list[str]
    object_real: np.ndarray
    world_T_object: np.ndarray
    table: Table
    intrinsics: np.ndarray
    world_T_camera: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray
    masks: np.ndarray
    stats: dict = field(default_factory=dict)
    grasps: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
