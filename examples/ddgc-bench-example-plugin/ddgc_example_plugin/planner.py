"""A top-down grasp planner: the smallest complete ddgc-bench method plug-in.

The contract (``ddgc_bench.methods.contract``): a class with a ``name``, keyword options that
all have defaults, and ``sample(scene, n, rng) -> MethodOutput``. The method proposes grasps;
the harness times it, closes the fingers, removes colliding grasps and scores the rest.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ddgc_bench.methods import MethodOutput


@dataclass
class TopDownPlanner:
    """Palms above the target's highest point, pointing straight down (palm +z = world −z),
    at a random yaw, a little jitter around the target's centre and a random finger spread.

    Options: ``clearance`` (m) between the palm and the target's top; ``jitter`` (m), the
    standard deviation of the palm's offset from the centre in x and y.
    """

    name = "example-topdown"   # the name it is registered under (pyproject.toml)
    clearance: float = 0.02
    jitter: float = 0.005

    def sample(self, scene, n: int, rng: np.random.Generator) -> MethodOutput:
        # read-only inputs: the target's pose and mesh (object frame, metres)
        world_T_object = np.asarray(scene.world_T_object[scene.target], dtype=np.float64)
        vertices = np.asarray(scene.meshes[scene.target].vertices, dtype=np.float64)
        world_vertices = vertices @ world_T_object[:3, :3].T + world_T_object[:3, 3]
        top = world_vertices[:, 2].max()

        # every random number comes from rng: the same seed gives the same grasps
        yaw = rng.uniform(0.0, 2.0 * np.pi, n)
        offset = rng.normal(0.0, self.jitter, (n, 2))
        spread = rng.uniform(0.0, np.pi / 2, n)

        # palm frame: x = (cos yaw, sin yaw, 0), z = (0, 0, -1) (approach downwards), y = z × x
        c, s = np.cos(yaw), np.sin(yaw)
        world_T_hand = np.tile(np.eye(4), (n, 1, 1))
        world_T_hand[:, :3, 0] = np.stack([c, s, np.zeros(n)], axis=1)
        world_T_hand[:, :3, 1] = np.stack([s, -c, np.zeros(n)], axis=1)
        world_T_hand[:, :3, 2] = [0.0, 0.0, -1.0]
        world_T_hand[:, :2, 3] = world_T_object[:2, 3] + offset
        world_T_hand[:, 2, 3] = top + self.clearance

        # DOFs (spread, f1, f2, f3) in radians, within the hand's limits; fingers open: the
        # harness closes them (closing="open", the default)
        dofs = np.zeros((n, 4))
        dofs[:, 0] = spread
        return MethodOutput(world_T_hand, dofs, info={"top_z": float(top)})

    def config_dict(self) -> dict:
        """The options, recorded with the results."""
        return asdict(self)
