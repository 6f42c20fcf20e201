"""The generator's losses on hand-made cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh

from ddgc_model import losses as L
from ddgc_model.networks import Critic


def _box_samples(extent=0.1, n=2000, centre=(0.0, 0.0, 0.05)):
    box = trimesh.creation.box(extents=(extent,) * 3)
    pts, face = trimesh.sample.sample_surface(box, n, seed=0)
    p = torch.tensor(np.asarray(pts) + centre, dtype=torch.float32)
    nrm = torch.tensor(box.face_normals[face], dtype=torch.float32)
    return p[None, None], nrm[None, None]  # (1, 1, P, 3)


def test_plane_loss_zero_above_positive_below():
    above = torch.tensor([[[0.0, 0.0, 0.01], [0.1, 0.0, 0.3]]])
    assert L.plane_loss(above, torch.tensor([0.0])).item() == 0.0
    below = torch.tensor([[[0.0, 0.0, -0.02], [0.1, 0.0, -0.04], [0.1, 0.0, 0.3]]])
    assert L.plane_loss(below, torch.tensor([0.0])).item() == pytest.approx(0.03)  # mean depth below
    # the plane follows the table height
    assert L.plane_loss(above, torch.tensor([0.02])).item() == pytest.approx(0.01)


def test_collision_loss_zero_outside_positive_inside_and_differentiable():
    pts, nrm = _box_samples()
    valid = torch.tensor([[True]])
    area = torch.tensor([10.0, 10.0])  # mm² per hand point
    outside = torch.tensor([[[0.2, 0.0, 0.05], [0.0, 0.0, 0.2]]], requires_grad=True)
    assert L.collision_loss(outside, area, pts, nrm, valid).item() == 0.0
    inside = torch.tensor([[[0.0, 0.0, 0.05], [0.0, 0.0, 0.2]]], requires_grad=True)  # one at the centre
    loss = L.collision_loss(inside, area, pts, nrm, valid)
    # the box centre is about half the extent (5 cm) deep: 10 mm² × 0.05² m², averaged over the
    # one penetrating point
    assert loss.item() == pytest.approx(0.025, rel=0.05)
    loss.backward()
    assert inside.grad[0, 0].abs().sum() > 0 and inside.grad[0, 1].abs().sum() == 0
    # an invalid (padding) object never counts
    assert L.collision_loss(inside, area, pts, nrm, torch.tensor([[False]])).item() == 0.0


def test_contact_loss_dead_zone():
    target = torch.tensor([[[0.0, 0.0, 0.0]]])
    near = torch.tensor([[[0.03, 0.0, 0.0]]])
    far = torch.tensor([[[0.0, 0.08, 0.0]]])
    assert L.contact_loss(near, target, 0.05).item() == 0.0
    assert L.contact_loss(far, target, 0.05).item() == pytest.approx(0.08)
    assert L.contact_loss(near, target, 0.01).item() == pytest.approx(0.03)


def test_orientation_loss_zero_facing_two_opposite():
    pose = torch.eye(4)[None]  # approach +z from the origin
    approach = torch.tensor([0.0, 0.0, 1.0])
    assert L.orientation_loss(pose, torch.tensor([[0.0, 0.0, 0.3]]), approach).item() == pytest.approx(0.0)
    assert L.orientation_loss(pose, torch.tensor([[0.0, 0.0, -0.3]]), approach).item() == pytest.approx(2.0)
    assert L.orientation_loss(pose, torch.tensor([[0.3, 0.0, 0.0]]), approach).item() == pytest.approx(1.0)


def test_gradient_penalty_is_per_sample_and_critic_loss_parts():
    torch.manual_seed(0)
    critic = Critic()
    real, fake = torch.randn(8, 10), torch.randn(8, 10)
    gp = L.gradient_penalty(critic, real, fake)
    assert gp.ndim == 0 and math.isfinite(gp.item()) and gp.item() >= 0
    loss, parts = L.critic_loss(critic, real, fake, 10.0)
    assert loss.item() == pytest.approx(parts["D_fake"] - parts["D_real"] + 10.0 * parts["D_gp"], rel=0.2)
    assert parts["wasserstein"] == pytest.approx(parts["D_real"] - parts["D_fake"])
