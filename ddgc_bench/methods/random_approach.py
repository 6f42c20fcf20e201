"""A reference method: palms placed at random around the target, pointing at its centre.

It needs nothing but the target's pose and size, so it is the floor every learned or planned
method should beat, and the smallest example of the method contract.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ddgc_bench.geometry.se3 import approach_frames
from ddgc_bench.methods.contract import GraspMethod, MethodOutput, SceneInput


@dataclass
class RandomApproach(GraspMethod):
    """Approach directions uniform on the upper hemisphere, random roll and spread, palm at
    ``standoff`` beyond the target's bounding sphere; fingers left open for the harness."""

    name = "random"
    standoff: float = 0.02
    min_elevation_deg: float = 15.0

    def sample(self, scene: SceneInput, n: int, rng: np.random.Generator) -> MethodOutput:
        mesh = scene.meshes[scene.target]
        T_obj = np.asarray(scene.world_T_object[scene.target], dtype=np.float64)
        centre = T_obj[:3, 3]
        radius = float(np.linalg.norm(mesh.vertices, axis=1).max())
        z_min = np.sin(np.deg2rad(self.min_elevation_deg))
        u_z = rng.uniform(z_min, 1.0, n)
        phi = rng.uniform(0.0, 2 * np.pi, n)
        r_xy = np.sqrt(1.0 - u_z**2)
        out_dir = np.stack([r_xy * np.cos(phi), r_xy * np.sin(phi), u_z], axis=1)
        roll = rng.uniform(0.0, 2 * np.pi, n)
        spread = rng.uniform(0.0, np.pi / 2, n)
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = approach_frames(-out_dir, roll)
        T[:, :3, 3] = centre + out_dir * (radius + self.standoff)
        dofs = np.zeros((n, 4))
        dofs[:, 0] = spread
        return MethodOutput(T, dofs, info={"radius": radius})

    def config_dict(self) -> dict:
        return asdict(self)
