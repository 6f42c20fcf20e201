"""The finger refinement layer and the differentiable posed hand."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from ddgc_model.geometry import PosedHand, axis_angle_to_matrix, matrix_to_rot6d, rot6d_to_matrix
from ddgc_model.refinement import FingerRefinement


@pytest.fixture(scope="module")
def posed():
    return PosedHand(dtype=torch.float32)


def _box_points(extent=(0.05, 0.05, 0.12), centre=(0.0, 0.0, 0.1), n=3000):
    box = trimesh.creation.box(extents=extent)
    pts, _ = trimesh.sample.sample_surface(box, n, seed=1)
    return torch.tensor(np.asarray(pts) + centre, dtype=torch.float32)


def test_rotation_helpers_round_trip():
    torch.manual_seed(0)
    v = torch.randn(16, 3)
    R = axis_angle_to_matrix(v)
    assert torch.allclose(R @ R.transpose(-1, -2), torch.eye(3).expand(16, 3, 3), atol=1e-5)
    assert torch.allclose(torch.det(R), torch.ones(16), atol=1e-5)
    assert torch.allclose(rot6d_to_matrix(matrix_to_rot6d(R)), R, atol=1e-5)
    assert torch.allclose(axis_angle_to_matrix(torch.zeros(1, 3)), torch.eye(3)[None])


def test_refinement_closes_fingers_beside_a_box_to_within_1cm(posed):
    box = _box_points()
    # Hand at x = -0.09 looking along +x at a 5 cm box centred at (0, 0, 0.1); spread 90° puts
    # two fingers opposite the thumb across the box.
    R = torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # palm z -> world +x
    T = torch.eye(4)[None].clone()
    T[0, :3, :3] = R
    T[0, :3, 3] = torch.tensor([-0.045, 0.0, 0.1])
    refine = FingerRefinement(posed, touch_distance=0.01, n_steps=48)
    spread = torch.tensor([0.0])
    dofs, touched = refine(T, spread, box[None])
    assert touched.all()
    assert (dofs[0, 1:] > 0.1).all()                       # every finger closed some way
    # each finger is now within 1 cm (plus one sweep step of slack) of the box, not far from it
    sweep = posed.points(T, dofs, "sweep")[0]
    d = torch.cdist(sweep, box).amin(-1)
    sets = posed.sets
    offsets = np.cumsum([0] + [len(p) for p in sets.sweep])
    for links in sets.finger_links:  # the finger's nearest point is within reach
        dmin = min(d[offsets[li]:offsets[li + 1]].min().item() for li in links)
        assert dmin < 0.012
    # open fingers at this pose were farther than 1 cm
    open_d = torch.cdist(posed.points(T, torch.zeros(1, 4), "sweep")[0], box).amin(-1)
    assert open_d.min() > 0.01


def test_refinement_far_from_objects_leaves_fingers_open(posed):
    box = _box_points()
    T = torch.eye(4)[None].clone()
    T[0, :3, 3] = torch.tensor([1.0, 1.0, 1.0])
    dofs, touched = FingerRefinement(posed)(T, torch.tensor([0.5]), box[None])
    assert not touched.any() and torch.equal(dofs[0, 1:], torch.zeros(3))
    assert dofs[0, 0].item() == pytest.approx(0.5)


def test_gradients_reach_pose_and_spread_through_the_refined_hand(posed):
    box = _box_points()
    rot = torch.tensor([[0.0, 1.5708, 0.0]], requires_grad=True)
    trans = torch.tensor([[-0.045, 0.0, 0.1]], requires_grad=True)
    spread = torch.tensor([0.3], requires_grad=True)
    T = torch.cat([torch.cat([axis_angle_to_matrix(rot), trans[:, :, None]], 2),
                   torch.tensor([[[0.0, 0.0, 0.0, 1.0]]])], 1)
    dofs, _ = FingerRefinement(posed)(T, spread, box[None])
    pts = posed.points(T, dofs, "contact")
    loss = torch.cdist(pts, box[None]).amin(-1).mean()
    loss.backward()
    for g in (rot.grad, trans.grad, spread.grad):
        assert g is not None and torch.isfinite(g).all() and g.abs().sum() > 0
