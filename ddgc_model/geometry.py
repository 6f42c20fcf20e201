"""Torch geometry for the learned grasp generators: rotations, the hand's point sets, and the
posed hand.

Conventions (as everywhere in ddgc-bench): metres, radians, ``world_T_hand`` is the palm frame
(approach = palm +z); DOFs ``(spread, f1, f2, f3)``; batch dimension first.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch

from ddgc_bench.hand.model import BARRETT, HandModel

__all__ = [
    "axis_angle_to_matrix",
    "pose_matrix",
    "matrix_to_rot6d",
    "rot6d_to_matrix",
    "HandPointSets",
    "hand_point_sets",
    "PosedHand",
]


def axis_angle_to_matrix(rotvec: torch.Tensor) -> torch.Tensor:
    """Rodrigues: ``rotvec (..., 3)`` -> ``(..., 3, 3)``; smooth at zero (series for small angles)."""
    theta2 = (rotvec * rotvec).sum(-1, keepdim=True)
    theta = torch.sqrt(theta2.clamp_min(1e-12))
    small = theta2 < 1e-8
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / theta2.clamp_min(1e-12))
    x, y, z = rotvec.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*rotvec.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device).expand_as(K)
    return eye + a[..., None] * K + b[..., None] * (K @ K)


def pose_matrix(R: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
    """``R (B, 3, 3)``, ``T (B, 3)`` -> homogeneous ``(B, 4, 4)`` (differentiable in both)."""
    bottom = torch.zeros(R.shape[0], 1, 4, dtype=R.dtype, device=R.device)
    bottom[:, 0, 3] = 1.0
    return torch.cat([torch.cat([R, T[:, :, None]], 2), bottom], 1)


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """``(..., 3, 3)`` -> ``(..., 6)``: the first two columns (a continuous rotation code)."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """``(..., 6)`` -> ``(..., 3, 3)`` by Gram–Schmidt (inverse of :func:`matrix_to_rot6d` on rotations)."""
    a, b = x[..., :3], x[..., 3:]
    c0 = torch.nn.functional.normalize(a, dim=-1)
    c1 = torch.nn.functional.normalize(b - (c0 * b).sum(-1, keepdim=True) * c0, dim=-1)
    c2 = torch.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)


@dataclass(frozen=True)
class HandPointSets:
    """Points on the hand, in link frames, for the losses and the refinement (numpy, float64).

    surface: per link ``(P_l, 3)`` area-weighted samples of the whole surface, with
    ``surface_weight`` per link ``(P_l,)`` (m²); contact: per link ``(C_l, 3)`` the points that
    should touch the object (the 16 GraspIt! virtual contacts: 4 on the palm, 2 per finger link);
    sweep: per link ``(S_l, 3)`` grasping-side points of the finger links (empty for palm and
    knuckles) used to detect touch while closing a finger; finger_links: per finger the link
    indices it moves; finger_dof: the DOF index of each finger.
    """

    surface: tuple[np.ndarray, ...]
    surface_weight: tuple[np.ndarray, ...]
    contact: tuple[np.ndarray, ...]
    sweep: tuple[np.ndarray, ...]
    finger_links: tuple[tuple[int, ...], ...]
    finger_dof: tuple[int, ...]


def _subsample(points: np.ndarray, k: int, seed: int) -> np.ndarray:
    """Farthest-point subsample of ``points (P, 3)`` to at most ``k`` (deterministic)."""
    if len(points) <= k:
        return points
    rng = np.random.default_rng(seed)
    chosen = [int(rng.integers(len(points)))]
    d = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(k - 1):
        i = int(d.argmax())
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(points - points[i], axis=1))
    return points[np.sort(chosen)]


@lru_cache(maxsize=8)
def hand_point_sets(surface_per_link: int = 96, sweep_per_link: int = 12,
                    hand: HandModel = BARRETT) -> HandPointSets:
    """The point sets of :class:`HandPointSets` (cached; deterministic)."""
    from ddgc_bench.hand.surface import contact_candidates, link_surface_samples
    from ddgc_bench.hand.virtual_contacts import virtual_contacts

    samples = link_surface_samples(n_per_link=surface_per_link, seed=11)
    cands = contact_candidates(n_per_link=2000, seed=12)
    vc = virtual_contacts(hand)
    surface, weight, contact, sweep = [], [], [], []
    for li, link in enumerate(hand.links):
        pts, _, w = samples[link.mesh]
        surface.append(pts)
        weight.append(w)
        contact.append(vc.location[vc.link == li])
        if link.mesh in ("proximal", "distal"):
            sweep.append(_subsample(cands[link.mesh][0], sweep_per_link, seed=li))
        else:
            sweep.append(np.zeros((0, 3)))
    finger_links = tuple(tuple(li for li, link in enumerate(hand.links)
                               if link.chain == c and link.mesh in ("proximal", "distal"))
                         for c in range(len(hand.chains)))
    finger_dof = tuple(int(hand.joints[hand.chains[c].joints[-1]].dof) for c in range(len(hand.chains)))
    return HandPointSets(tuple(surface), tuple(weight), tuple(contact), tuple(sweep),
                         finger_links, finger_dof)


class PosedHand:
    """The hand's point sets posed by torch FK (differentiable in pose and DOFs).

    Built once per device/dtype; :meth:`points` returns ``(B, P, 3)`` world points of a point
    set for ``world_T_hand (B, 4, 4)`` and ``dofs (B, 4)``.
    """

    def __init__(self, device="cpu", dtype=torch.float32, surface_per_link: int = 96,
                 sweep_per_link: int = 12, hand: HandModel = BARRETT) -> None:
        from ddgc_bench.hand.torch_fk import TorchHand

        self.hand = hand
        self.fk = TorchHand(device=device, dtype=dtype, hand=hand)
        self.sets = hand_point_sets(surface_per_link, sweep_per_link, hand)
        t = lambda arrs: [torch.as_tensor(a, dtype=dtype, device=device) for a in arrs]  # noqa: E731
        self.surface = t(self.sets.surface)
        self.contact = t(self.sets.contact)
        self.sweep = t(self.sets.sweep)
        w = np.concatenate(self.sets.surface_weight)
        #: each surface sample's share of the hand's area, mm² (the collision loss's weights)
        self.surface_area_mm2 = torch.as_tensor(w * 1e6, dtype=dtype, device=device)
        self.approach = torch.as_tensor(hand.approach, dtype=dtype, device=device)
        self.dof_lower = self.fk.dof_lower
        self.dof_upper = self.fk.dof_upper

    @staticmethod
    def _apply(link_T: torch.Tensor, world_T_hand: torch.Tensor, sets) -> torch.Tensor:
        """``link_T (B, L, 4, 4)`` palm-frame link poses -> world points of ``sets`` ``(B, P, 3)``."""
        T = world_T_hand[:, None] @ link_T
        parts = [p @ T[:, i, :3, :3].transpose(-1, -2) + T[:, i, None, :3, 3]
                 for i, p in enumerate(sets) if len(p)]
        return torch.cat(parts, dim=1)

    def points(self, world_T_hand: torch.Tensor, dofs: torch.Tensor, which: str = "surface") -> torch.Tensor:
        """World points ``(B, P, 3)`` of point set ``which`` (surface | contact | sweep)."""
        return self._apply(self.fk.forward_kinematics(dofs), world_T_hand, getattr(self, which))

    def all_points(self, world_T_hand: torch.Tensor, dofs: torch.Tensor) -> dict[str, torch.Tensor]:
        """``{"surface", "contact", "finger_contact"}`` world points from one FK evaluation
        (finger_contact: the contact points without the palm's)."""
        links = self.fk.forward_kinematics(dofs)
        return {"surface": self._apply(links, world_T_hand, self.surface),
                "contact": self._apply(links, world_T_hand, self.contact),
                "finger_contact": self._apply(links, world_T_hand,
                                              [c if i != self.hand.palm_link else c[:0]
                                               for i, c in enumerate(self.contact)])}
