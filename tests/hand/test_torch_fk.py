"""The torch twin (pytorch-kinematics) agrees with the numpy FK and is differentiable."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import make_pose
from ddgc_bench.hand.kinematics import forward_kinematics, posed_points, world_link_poses
from ddgc_bench.hand.model import BARRETT, dofs_to_joints
from ddgc_bench.hand.torch_fk import TorchHand
from scipy.spatial.transform import Rotation


@pytest.fixture(scope="module")
def th():
    return TorchHand("cpu", torch.float64)


def _random(rng, B):
    dofs = rng.uniform(BARRETT.dof_lower, BARRETT.dof_upper, (B, 4))
    W = make_pose(Rotation.random(B, random_state=7).as_matrix(), rng.normal(size=(B, 3)) * 0.3)
    return dofs, W


def test_agrees_with_numpy(th, rng):
    dofs, W = _random(rng, 256)
    T = th.forward_kinematics(torch.tensor(dofs)).numpy()
    assert T.shape == (256, 9, 4, 4)
    np.testing.assert_allclose(T, forward_kinematics(dofs), atol=1e-6, rtol=0)
    Tw = th.world_link_poses(torch.tensor(W), torch.tensor(dofs)).numpy()
    np.testing.assert_allclose(Tw, world_link_poses(W, dofs), atol=1e-6, rtol=0)
    pts = [rng.normal(size=(n, 3)) * 0.05 for n in (5, 3, 4, 2, 3, 4, 2, 1, 6)]
    P = th.posed_points(torch.tensor(W), torch.tensor(dofs), pts).numpy()
    np.testing.assert_allclose(P, posed_points(W, dofs, pts)[0], atol=1e-6, rtol=0)
    np.testing.assert_allclose(th.dofs_to_joints(torch.tensor(dofs)).numpy(), dofs_to_joints(dofs), atol=1e-15)
    q = torch.tensor(dofs_to_joints(dofs))
    q[:, 5] += 0.2  # a broken-away distal joint, driven individually
    from ddgc_bench.hand.kinematics import forward_kinematics_joints

    np.testing.assert_allclose(th.forward_kinematics_joints(q).numpy(), forward_kinematics_joints(q.numpy()), atol=1e-6)


def test_gradients_flow_to_dofs_and_pose(th, rng):
    dofs, W = _random(rng, 3)
    d = torch.tensor(dofs, requires_grad=True)
    w = torch.tensor(W, requires_grad=True)
    pts = [torch.tensor(rng.normal(size=(2, 3)) * 0.02) for _ in range(9)]
    P = th.posed_points(w, d, pts)
    (P**2).sum().backward()
    assert torch.isfinite(d.grad).all() and torch.isfinite(w.grad).all()
    assert (d.grad.abs() > 0).all()  # every DOF moves some point
    # analytic gradient equals a central finite difference
    def f(x):
        return th.posed_points(torch.tensor(W), x, pts)[:, :, 2].sum()

    x0 = torch.tensor(dofs, requires_grad=True)
    f(x0).backward()
    eps = 1e-6
    for k in range(4):
        e = torch.zeros_like(x0)
        e[:, k] = eps
        fd = (f(x0.detach() + e) - f(x0.detach() - e)) / (2 * eps)
        assert abs(fd.item() - x0.grad[:, k].sum().item()) < 1e-5


def test_float32_and_shapes(rng):
    th32 = TorchHand("cpu", torch.float32)
    dofs, W = _random(rng, 4)
    T = th32.forward_kinematics(dofs)
    assert T.dtype == torch.float32 and T.shape == (4, 9, 4, 4)
    np.testing.assert_allclose(T.numpy(), forward_kinematics(dofs), atol=2e-5)
    assert th32.world_link_poses(torch.eye(4), dofs).shape == (4, 9, 4, 4)
    with pytest.raises(InputError, match=r"dofs: expected shape \(B, 4\)"):
        th32.forward_kinematics(torch.zeros(4))
    with pytest.raises(InputError, match="world_T_hand: batch 2"):
        th32.world_link_poses(torch.eye(4).expand(2, 4, 4), dofs)
    c = th32.clamp_dofs(torch.tensor([[-1.0, 5.0, 1.0, 0.0]]))
    np.testing.assert_allclose(c.numpy(), [[0, BARRETT.dof_upper[1], 1, 0]], atol=1e-6)


def test_import_hand_does_not_import_torch():
    code = "import sys, ddgc_bench.hand; assert 'torch' not in sys.modules; ddgc_bench.hand.TorchHand; assert 'torch' in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
