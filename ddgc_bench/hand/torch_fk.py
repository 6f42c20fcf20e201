"""Differentiable BH8-280 forward kinematics in torch, built on pytorch-kinematics.

pytorch-kinematics ignores URDF ``<mimic>`` tags, so the coupling (proximal = dof, distal =
0.333333333·dof, shared spread) is applied here before FK, and all 8 URDF revolute joints are
driven explicitly. pk's joint order is mapped to ours by name. Gradients flow to the DOFs and to
``world_T_hand``. The ``[learned]`` extra installs torch and pytorch-kinematics; the core never
imports this module (``ddgc_bench.hand.TorchHand`` loads it on first use).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytorch_kinematics as pk
import torch

from ddgc_bench.errors import InputError
from ddgc_bench.hand.model import BARRETT, HandModel
from ddgc_bench.hand.urdf import revolute_joint_name, urdf_text

__all__ = ["TorchHand"]


class TorchHand:
    """Batched, differentiable FK of the hand on ``device`` in ``dtype``.

    Link order and frames are those of :func:`ddgc_bench.hand.kinematics.forward_kinematics`.
    """

    def __init__(self, device: str | torch.device = "cpu", dtype: torch.dtype = torch.float64, hand: HandModel = BARRETT):
        self.hand = hand
        self.device = torch.device(device)
        self.dtype = dtype
        # the model's URDF text (byte-identical to the packaged file, see tests); meshes not needed
        self.chain = pk.build_chain_from_urdf(urdf_text(hand)).to(dtype=dtype, device=self.device)
        pk_names = self.chain.get_joint_parameter_names()
        ours = [revolute_joint_name(j.name) for j in hand.joints]
        if sorted(pk_names) != sorted(ours):
            raise RuntimeError(f"URDF joints {pk_names} do not match the hand model joints {ours}")
        # column k of pk's joint vector takes our joint perm[k]
        self._perm = torch.tensor([ours.index(n) for n in pk_names], device=self.device)
        self._joint_dof = torch.tensor(hand.joint_dof, device=self.device)
        self._joint_ratio = torch.tensor(hand.joint_ratio, dtype=dtype, device=self.device)
        self._link_names = hand.link_names
        self._frame_idx = self.chain.get_frame_indices(*self._link_names)
        self.dof_lower = torch.tensor(hand.dof_lower, dtype=dtype, device=self.device)
        self.dof_upper = torch.tensor(hand.dof_upper, dtype=dtype, device=self.device)

    def _tensor(self, x) -> torch.Tensor:
        if isinstance(x, torch.Tensor):
            return x.to(device=self.device, dtype=self.dtype)
        return torch.as_tensor(np.asarray(x), dtype=self.dtype, device=self.device)

    def dofs_to_joints(self, dofs: torch.Tensor) -> torch.Tensor:
        """Coupling: ``dofs (B, 4)`` -> joint values ``(B, 8)`` (our joint order)."""
        dofs = self._tensor(dofs)
        if dofs.ndim != 2 or dofs.shape[1] != len(self.hand.dofs):
            raise InputError(f"dofs: expected shape (B, {len(self.hand.dofs)}), got {tuple(dofs.shape)}")
        return dofs[:, self._joint_dof] * self._joint_ratio

    def forward_kinematics_joints(self, joints: torch.Tensor) -> torch.Tensor:
        """``joints (B, 8)`` (our order) -> ``palm_T_link (B, L, 4, 4)``. No limit checks."""
        joints = self._tensor(joints)
        if joints.ndim != 2 or joints.shape[1] != len(self.hand.joints):
            raise InputError(f"joints: expected shape (B, {len(self.hand.joints)}), got {tuple(joints.shape)}")
        frames = self.chain.forward_kinematics(joints[:, self._perm], frame_indices=self._frame_idx)
        B = joints.shape[0]
        mats = []
        for name in self._link_names:
            m = frames[name].get_matrix()
            mats.append(m.expand(B, 4, 4) if m.shape[0] != B else m)
        return torch.stack(mats, dim=1)

    def forward_kinematics(self, dofs: torch.Tensor) -> torch.Tensor:
        """``dofs (B, 4)`` (spread, f1, f2, f3) -> ``palm_T_link (B, L, 4, 4)``. No limit checks
        (so optimisers may step outside; clamp with :meth:`clamp_dofs`)."""
        return self.forward_kinematics_joints(self.dofs_to_joints(dofs))

    def clamp_dofs(self, dofs: torch.Tensor) -> torch.Tensor:
        """Clip ``dofs (B, 4)`` to the DOF limits (differentiable inside the range)."""
        return torch.clamp(self._tensor(dofs), self.dof_lower, self.dof_upper)

    def world_link_poses(self, world_T_hand: torch.Tensor, dofs: torch.Tensor) -> torch.Tensor:
        """``world_T_hand (B, 4, 4)`` or ``(4, 4)``, ``dofs (B, 4)`` -> ``world_T_link (B, L, 4, 4)``."""
        W = self._tensor(world_T_hand)
        links = self.forward_kinematics(dofs)
        if W.ndim == 2:
            W = W.expand(links.shape[0], 4, 4)
        if W.shape[0] != links.shape[0]:
            raise InputError(f"world_T_hand: batch {W.shape[0]} does not match dofs batch {links.shape[0]}")
        return W[:, None] @ links

    def posed_points(self, world_T_hand: torch.Tensor, dofs: torch.Tensor, points: Sequence) -> torch.Tensor:
        """Hand points in the world.

        points: L arrays/tensors ``(P_l, 3)`` in the link frames. Returns ``(B, sum P, 3)``
        (links concatenated in order; the link index is as in
        :func:`ddgc_bench.hand.kinematics.stack_link_points`).
        """
        poses = self.world_link_poses(world_T_hand, dofs)
        if len(points) != poses.shape[1]:
            raise InputError(f"points: expected {poses.shape[1]} arrays (one per link), got {len(points)}")
        parts = []
        for i, p in enumerate(points):
            p = self._tensor(p).reshape(-1, 3)
            T = poses[:, i]
            parts.append(p @ T[:, :3, :3].transpose(-1, -2) + T[:, None, :3, 3])
        return torch.cat(parts, dim=1)
