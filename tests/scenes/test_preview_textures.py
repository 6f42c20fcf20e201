"""Textures (seeded, cached), the settle helpers, and the scene PNG montage."""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import make_pose, rot_x, rot_z
from ddgc_bench.pybullet_client import bullet_client, p
from ddgc_bench.scenes import SceneConfig, colorize_masks, generate_scene, scene_png
from ddgc_bench.scenes.settle import HULL_MARGIN, pose_motion
from ddgc_bench.scenes.textures import (N_BANK, procedural_texture, projected_uvs, texture_file,
                                        wood_texture)


def test_textures_are_pure_functions_of_their_index():
    a, b = procedural_texture(5), procedural_texture(5)
    assert a.shape == (128, 128, 3) and a.dtype == np.uint8 and np.array_equal(a, b)
    assert not np.array_equal(procedural_texture(5), procedural_texture(6))
    assert len({procedural_texture(i).tobytes() for i in range(10)}) == 10
    w = wood_texture(0)
    assert w.shape == (256, 256, 3) and w[..., 0].mean() > w[..., 2].mean()  # brownish
    path = texture_file("bank", N_BANK + 3)  # indices wrap around the bank
    assert path.name == "bank_0003.png" and path.is_file()
    mtime = path.stat().st_mtime_ns
    assert texture_file("bank", 3) == path and path.stat().st_mtime_ns == mtime  # written once


def test_projected_uvs_stay_in_unit_square(rng):
    uv = projected_uvs(rng.normal(size=(500, 3)), np.random.default_rng(1))
    assert uv.shape == (500, 2) and uv.min() >= 0.0 and uv.max() <= 1.0
    assert np.ptp(uv, axis=0).max() > 0.4


def test_hull_margin_is_pybullets():
    with bullet_client() as cid:
        col = p.createCollisionShape(p.GEOM_MESH, vertices=np.eye(3).tolist() + [[0, 0, 0]],
                                     physicsClientId=cid)
        body = p.createMultiBody(1.0, col, physicsClientId=cid)
        assert p.getDynamicsInfo(body, -1, physicsClientId=cid)[-1] == pytest.approx(HULL_MARGIN)


def test_pose_motion():
    a = make_pose(np.eye(3), [0.1, 0.2, 0.0])[None]
    b = make_pose(rot_z(np.deg2rad(10.0))[0], [0.1, 0.23, 0.5])[None]
    slide, rot = pose_motion(a, b)
    assert slide[0] == pytest.approx(0.03) and rot[0] == pytest.approx(10.0)


def test_scene_png_montage_and_grasps(small_set):
    s = generate_scene(small_set, 2, seed=21, config=SceneConfig(image_size=96))
    img = scene_png(s)
    assert img.shape == (96, 3 * 96 + 4, 3) and img.dtype == np.uint8
    assert np.array_equal(img[:, :96], s.rgb)
    assert np.array_equal(img[:, 98:194], colorize_masks(s.masks))
    # a hand above object 0, palm facing down: drawn over the RGB panel only
    T = make_pose(rot_x(np.pi)[0], s.world_T_object[0, :3, 3] + [0.0, 0.0, 0.12])
    with_grasp = scene_png(s, grasps=(T[None], np.array([[0.0, 0.5, 0.5, 0.5]])))
    changed = np.any(with_grasp[:, :96] != s.rgb, axis=-1)
    assert changed.sum() > 50
    assert np.array_equal(with_grasp[:, 96:], img[:, 96:])
    # a hand under the table is hidden by it (depth test)
    T_below = make_pose(rot_x(np.pi)[0], [0.0, 0.0, -0.2])
    hidden = scene_png(s, grasps={0: (T_below[None], np.zeros((1, 4)))})
    assert np.array_equal(hidden, img)
    # GraspSet-like dicts per object: collision-free grasps are drawn first
    per_object = {0: {"poses": np.stack([T_below, T]), "dofs": np.zeros((2, 4)),
                      "collision_free": np.array([False, True]), "frame": "world"}}
    first = scene_png(s, grasps=per_object, max_grasps=1)
    assert np.any(first[:, :96] != s.rgb)
    with pytest.raises(InputError, match="world-frame"):
        scene_png(s, grasps={0: {**per_object[0], "frame": "object"}})
