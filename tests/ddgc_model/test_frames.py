"""The network's frame and seeds (ddgc_model.frames) and their use at inference: a scene whose
world is rotated about z together with its camera gives the same network input and the rotated
output."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from ddgc_bench.methods.conformance import tiny_scene_input
from ddgc_bench.methods.registry import model_config
from ddgc_bench.rendering import orbit_camera
from ddgc_model.checkpoint import save_checkpoint
from ddgc_model.frames import camera_yaw, downward_seeds, to_net, world_T_net, yaw_matrix
from ddgc_model.method import DDGCMethod
from ddgc_model.networks import GraspModel
from tests.ddgc_model.conftest import SMALL


def _rot4(theta: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = yaw_matrix(theta)
    return T


def test_downward_seeds_lie_on_the_cap_and_are_rotations():
    R = downward_seeds(500, 20.0, np.random.default_rng(0))
    assert R.shape == (500, 3, 3)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    down = -R[:, 2, 2]  # the approach (palm +z) against world -z
    assert (down >= math.cos(math.radians(20.0)) - 1e-12).all() and down.min() < math.cos(math.radians(15.0))
    np.testing.assert_array_equal(R, downward_seeds(500, 20.0, np.random.default_rng(0)))


@pytest.mark.parametrize("azimuth", [0.0, 37.0, 200.0, 300.0])
def test_camera_yaw_follows_the_orbit_azimuth_and_rotations_about_z(azimuth):
    T = orbit_camera([0.0, 0.0, 0.8], 0.9, 45.0, azimuth).world_T_camera
    # the camera looks back at the centre: its viewing direction is the azimuth + 180°
    d = (camera_yaw(T) - math.radians(azimuth + 180.0) + math.pi) % (2 * math.pi) - math.pi
    assert abs(d) < 1e-9
    theta = 0.7
    d = (camera_yaw(_rot4(theta) @ T) - camera_yaw(T) - theta + math.pi) % (2 * math.pi) - math.pi
    assert abs(d) < 1e-9
    np.testing.assert_array_equal(world_T_net(T, False), np.eye(4))


def test_to_net_expresses_points_rotations_and_normals():
    W = _rot4(0.4)
    W[:3, 3] = [0.1, 0.0, 0.0]
    p, r, d = to_net(np.linalg.inv(W), np.array([[0.1, 0.0, 1.0]]), np.eye(3)[None], np.array([[1.0, 0, 0]]))
    np.testing.assert_allclose(p, [[0.0, 0.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(r[0], yaw_matrix(-0.4), atol=1e-12)
    np.testing.assert_allclose(d, [[math.cos(0.4), -math.sin(0.4), 0.0]], atol=1e-12)
    assert to_net(W)[0] is None


def _rotated(scene, theta: float):
    """The scene with its world (objects and camera) rotated about z by ``theta``."""
    T = _rot4(theta)
    return replace(scene, world_T_camera=T @ scene.world_T_camera, world_T_object=T[None] @ scene.world_T_object)


@pytest.fixture(scope="module")
def yaw_checkpoint(tmp_path_factory):
    """A DDGC checkpoint in the camera-yaw frame whose generator heads are not zero (so its
    output depends on the seeds and the centre it is given)."""
    cfg = model_config("ddgc", "cpu-small", **SMALL)
    assert cfg.yaw_aligned
    torch.manual_seed(0)
    model = GraspModel(cfg)
    with torch.no_grad():
        for head in (model.generator.rot_head, model.generator.trans_head):
            head[-1].weight.normal_(0.0, 0.05)
    path = tmp_path_factory.mktemp("yaw") / "yaw.pt"
    save_checkpoint(path, cfg, model.state_dict())
    return path


def test_rotating_the_world_with_its_camera_gives_the_same_input_and_the_rotated_grasps(yaw_checkpoint):
    scene = tiny_scene_input()
    theta = 1.1
    turned = _rotated(scene, theta)
    m = DDGCMethod(checkpoint=str(yaw_checkpoint), table_aware=False)
    model, cfg, _ = m._model()
    seen = []
    generate = model.generate

    def spy(feat, R0, centre, types=None):
        seen.append((R0.clone(), centre.clone()))
        return generate(feat, R0, centre, types)

    model.generate = spy
    try:
        a = m.sample(scene, 6, np.random.default_rng(4))
        b = m.sample(turned, 6, np.random.default_rng(4))
    finally:
        del model.generate
    # the network input (seeds and centre) is the same for both scenes
    torch.testing.assert_close(seen[0][0], seen[1][0])
    torch.testing.assert_close(seen[0][1], seen[1][1], atol=1e-6, rtol=0)
    # and the grasps are the first scene's, rotated with the world
    np.testing.assert_allclose(b.world_T_hand, _rot4(theta)[None] @ a.world_T_hand, atol=2e-5)
    np.testing.assert_allclose(b.dofs, a.dofs, atol=1e-3)


def test_a_world_frame_checkpoint_ignores_the_camera(yaw_checkpoint, tmp_path):
    from ddgc_model.checkpoint import load_checkpoint

    p = load_checkpoint(yaw_checkpoint)
    path = save_checkpoint(tmp_path / "world.pt", p["config"].replace(yaw_aligned=False), p["model"])
    scene = tiny_scene_input()
    m = DDGCMethod(checkpoint=str(path), table_aware=False)
    a = m.sample(scene, 4, np.random.default_rng(1))
    b = m.sample(replace(scene, world_T_camera=_rot4(0.9) @ scene.world_T_camera), 4, np.random.default_rng(1))
    np.testing.assert_allclose(a.world_T_hand, b.world_T_hand, atol=1e-9)
