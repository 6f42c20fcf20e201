"""A tiny stand-in scene generator with the real one's signature (for writer/reader tests that
should not pay for placement, settling and rendering). Content is a pure function of the seed."""

from __future__ import annotations

import numpy as np

from ddgc_bench.scenes.scene import Scene, Table

SIZE = 32


def fake_scene(object_set, level, seed, index=0, config=None) -> Scene:
    rng = np.random.default_rng(seed)
    picks = rng.choice(len(object_set), size=level, replace=False)
    recs = [object_set[int(i)] for i in picks]
    world_T_object = np.tile(np.eye(4), (level, 1, 1))
    world_T_object[:, :2, 3] = rng.uniform(-0.2, 0.2, (level, 2))
    world_T_object[:, 2, 3] = 0.05
    masks = np.full((SIZE, SIZE), -2, np.int16)
    masks[:4] = -1
    for k in range(level):
        r, c = rng.integers(4, SIZE - 6, 2)
        masks[r:r + 5, c:c + 5] = k
    world_T_camera = np.eye(4)
    world_T_camera[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # looking down
    world_T_camera[2, 3] = 1.0
    grasps = {}
    for k in range(level):
        n = int(rng.integers(0, 6))
        wTh = np.tile(np.eye(4), (n, 1, 1))
        wTh[:, :3, 3] = world_T_object[k, :3, 3] + rng.normal(0, 0.05, (n, 3))
        grasps[k] = {"world_T_hand": wTh, "dofs": rng.uniform(0, 1, (n, 4)),
                     "joints": rng.uniform(0, 1, (n, 8)), "epsilon": rng.uniform(0, 0.3, n),
                     "volume": rng.uniform(0, 0.1, n), "collision_free": rng.random(n) < 0.5,
                     "approach": rng.normal(size=(n, 3)), "roll": rng.uniform(0, 6, n),
                     "standoff": rng.uniform(0, 0.05, n), "spread": rng.uniform(0, 3, n)}
    return Scene(index=index, seed=seed, level=level, object_set=object_set.name,
                 object_ids=[r.id for r in recs], object_real=np.array([r.real for r in recs]),
                 world_T_object=world_T_object, table=Table(),
                 intrinsics=np.array([[40.0, 0, SIZE / 2], [0, 40.0, SIZE / 2], [0, 0, 1]]),
                 world_T_camera=world_T_camera,
                 rgb=rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8),
                 depth=rng.uniform(0.5, 1.0, (SIZE, SIZE)).astype(np.float32), masks=masks,
                 stats={"placement_retries": int(rng.integers(0, 3)), "settle_redraws": 0,
                        "max_settle_motion": float(rng.uniform(0, 0.002))},
                 grasps=grasps)
