"""python-fcl wrappers: true/false cases, table, per-object flags, batch == loop."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.collision import (
    CollisionScene,
    any_collision,
    bvh_from_trimesh,
    collision_flags,
    min_distance,
)


def pose(x=0.0, y=0.0, z=0.0, yaw=0.0):
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


@pytest.fixture
def scene():
    a = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    a.apply_translation((0, 0, 0.05))
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    b.apply_translation((0.3, 0, 0.04))
    return CollisionScene({"box": a, "ball": b}, table_height=0.0)


LINK = trimesh.creation.box(extents=(0.02, 0.02, 0.02))


def test_true_false_cases(scene):
    assert not scene.collides([(LINK, pose(0.15, 0, 0.05))])
    assert scene.collides([(LINK, pose(0.055, 0, 0.05))])  # 5 mm into the box
    assert scene.collides([(LINK, pose(0.3, 0, 0.09))])  # into the ball's top
    assert scene.collides([(LINK, pose(0.6, 0, 0.005))])  # below the table top only
    assert not scene.collides([(LINK, pose(0.6, 0, 0.0115))])  # 1.5 mm above the table
    assert not CollisionScene({}).collides([(LINK, pose())])


def test_flags_and_distance(scene):
    g = [bvh_from_trimesh(LINK)]
    P = np.stack([pose(0.055, 0, 0.05), pose(0.3, 0, 0.09), pose(0.6, 0, 0.005),
                  pose(0.15, 0, 0.05)])[:, None]
    flags, table = collision_flags(g, P, scene)
    assert flags.tolist() == [[True, False], [False, True], [False, False], [False, False]]
    assert table.tolist() == [False, False, True, False]
    d = min_distance(g, P, scene)
    assert d[:3].tolist() == [0.0, 0.0, 0.0]
    # link spans z [0.04, 0.06]: 4 cm above the table (box 9 cm away, ball about 10 cm)
    assert d[3] == pytest.approx(0.04, abs=1e-9)
    assert min_distance(g, P[3:], scene, include_table=False)[0] == pytest.approx(0.09, abs=1e-9)


def test_batch_matches_per_item_loop(scene, rng):
    links = [trimesh.creation.box(extents=(0.02, 0.03, 0.05)),
             trimesh.creation.capsule(height=0.04, radius=0.01),
             trimesh.creation.icosphere(subdivisions=1, radius=0.015)]
    g = [bvh_from_trimesh(m) for m in links]
    B = 60
    P = np.zeros((B, 3, 4, 4))
    for b in range(B):
        for k in range(3):
            P[b, k] = pose(*rng.uniform([-0.1, -0.1, -0.02], [0.4, 0.1, 0.15]),
                           yaw=rng.uniform(0, 6.3))
    batch = any_collision(g, P, scene)
    loop = [scene.collides([(m, P[b, k]) for k, m in enumerate(links)]) for b in range(B)]
    assert batch.tolist() == loop
    assert 0 < batch.sum() < B
    flags, table = collision_flags(g, P, scene)
    assert ((flags.any(axis=1) | table) == batch).all()


def test_bvh_cache_and_bad_poses(scene):
    assert bvh_from_trimesh(LINK) is bvh_from_trimesh(LINK.copy())
    g = [bvh_from_trimesh(LINK)]
    bad = pose()[None, None].copy()
    bad[0, 0, 0, 0] = 2.0
    with pytest.raises(InputError, match="link_poses"):
        any_collision(g, bad, scene)
    nan = pose()[None, None].copy()
    nan[0, 0, 0, 3] = np.nan
    with pytest.raises(InputError, match="link_poses"):
        any_collision(g, nan, scene)
    with pytest.raises(InputError, match="link_poses"):
        any_collision(g, np.stack([pose(), pose()])[None], scene)
