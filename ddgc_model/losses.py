"""The generator's geometric losses and the WGAN-GP critic loss, batched
(``docs/reference/ddgc-and-multifingan.md`` §3).

Scene objects are given as surface samples with outward normals in the world frame,
``obj_points (B, K, P, 3)``, ``obj_normals (B, K, P, 3)``, ``obj_valid (B, K) bool``; the target is
object ``target (B,)``. Every loss returns a scalar (batch mean) before its weight.

The collision loss has two forms (``ModelConfig.collision_mode``): ``"samples"`` decides inside /
outside with the tangent plane of the nearest surface sample (:func:`collision_loss`, the
first checkpoints'), ``"sdf"`` reads each object's signed-distance grid
(:func:`sdf_collision_loss`): ``obj_sdf (B, K, R, R, R) float`` node values (object frame, axes
x, y, z, negative inside), ``obj_sdf_lo`` / ``obj_sdf_hi (B, K, 3) float`` the first and last
node, ``obj_pose (B, K, 4, 4) float`` each object in the frame of the hand points.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = [
    "LossWeights",
    "contact_loss",
    "collision_loss",
    "sdf_collision_loss",
    "sdf_query",
    "scene_collision_loss",
    "COLLISION_MODES",
    "orientation_loss",
    "plane_loss",
    "critic_loss",
    "gradient_penalty",
    "target_points",
]


@dataclass(frozen=True)
class LossWeights:
    """Loss weights and thresholds (DDGC defaults, ``docs/reference/ddgc-and-multifingan.md`` §3)."""

    disc: float = 1.0
    gp: float = 10.0
    contact: float = 100.0
    collision: float = 100.0
    orientation: float = 1.0
    plane: float = 20.0           # 0 turns the plane loss off (Multi-FinGAN)
    classification: float = 1.0  # Multi-FinGAN's grasp-type BCE
    contact_dead_zone: float = 0.05  # m; DDGC 0.05, Multi-FinGAN 0.01


def target_points(obj_points: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The target's samples ``(B, P, 3)`` out of ``obj_points (B, K, P, 3)``."""
    return obj_points[torch.arange(len(target), device=obj_points.device), target]


def contact_loss(contact_pts: torch.Tensor, target_pts: torch.Tensor, dead_zone: float,
                 per_sample: bool = False) -> torch.Tensor:
    """Mean over the hand's contact points ``(B, C, 3)`` of their distance to the target's
    samples ``(B, P, 3)``, counting only distances beyond ``dead_zone`` (m). per_sample: ``(B,)``
    instead of the batch mean (also for the other geometric losses)."""
    d = torch.cdist(contact_pts, target_pts).amin(-1)
    per = torch.where(d > dead_zone, d, torch.zeros_like(d)).mean(-1)
    return per if per_sample else per.mean()


def collision_loss(hand_pts: torch.Tensor, area_mm2: torch.Tensor, obj_points: torch.Tensor,
                   obj_normals: torch.Tensor, obj_valid: torch.Tensor, per_sample: bool = False) -> torch.Tensor:
    """Interpenetration of the hand's surface samples with the scene objects, as DDGC scores it:
    per sample, the mean over the hand points inside any object of ``area (mm²) × depth² (m²)``;
    batch mean (0 for a sample with no point inside).

    hand_pts ``(B, H, 3)``; area_mm2 ``(H,)`` each point's share of the hand surface. A point is
    inside an object when it lies behind the tangent plane of that object's nearest surface
    sample; its depth is the distance to that sample (differentiable in pose and DOFs).
    """
    B, K, P, _ = obj_points.shape
    total = hand_pts.new_zeros(B, hand_pts.shape[1])
    hit = torch.zeros(B, hand_pts.shape[1], dtype=torch.bool, device=hand_pts.device)
    for k in range(K):
        pts, nrm = obj_points[:, k], obj_normals[:, k]
        dmin, idx = torch.cdist(hand_pts, pts).min(-1)                   # (B, H)
        near = torch.gather(pts, 1, idx[..., None].expand(-1, -1, 3))
        n = torch.gather(nrm, 1, idx[..., None].expand(-1, -1, 3))
        inside = (((hand_pts - near) * n).sum(-1) < 0) & obj_valid[:, k, None]
        total = total + torch.where(inside, area_mm2 * dmin**2, torch.zeros_like(dmin))
        hit = hit | inside
    per = total.sum(-1) / hit.sum(-1).clamp_min(1)
    return per if per_sample else per.mean()


def sdf_query(points: torch.Tensor, obj_sdf: torch.Tensor, obj_sdf_lo: torch.Tensor,
              obj_sdf_hi: torch.Tensor, obj_pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Signed distance of ``points (B, H, 3)`` to each of K objects, trilinear in their grids
    (module notes): ``(B, K, H) float`` (on the box border's value outside the box) and
    ``(B, K, H) bool`` whether the point lies in the object's grid box. ``grid_sample`` with
    ``align_corners=True``: normalised −1 / +1 are the first / last node, as the grid was built."""
    B, K = obj_sdf.shape[:2]
    H = points.shape[1]
    R, t = obj_pose[..., :3, :3], obj_pose[..., :3, 3]
    local = torch.einsum("bhi,bkij->bkhj", points, R) - torch.einsum("bki,bkij->bkj", t, R)[:, :, None]
    lo, hi = obj_sdf_lo[:, :, None], obj_sdf_hi[:, :, None]
    u = 2.0 * (local - lo) / (hi - lo) - 1.0                                 # (B, K, H, 3) in [-1, 1]
    # grid_sample's last coordinate indexes the first volume axis (D = x here): pass (z, y, x)
    grid = u.flip(-1).reshape(B * K, 1, 1, H, 3)
    vol = obj_sdf.reshape(B * K, 1, *obj_sdf.shape[2:]).to(points.dtype)
    sdf = torch.nn.functional.grid_sample(vol, grid, mode="bilinear", padding_mode="border",
                                          align_corners=True).reshape(B, K, H)
    return sdf, (u.abs() <= 1.0).all(-1)


def sdf_collision_loss(hand_pts: torch.Tensor, area_mm2: torch.Tensor, obj_sdf: torch.Tensor,
                       obj_sdf_lo: torch.Tensor, obj_sdf_hi: torch.Tensor, obj_pose: torch.Tensor,
                       obj_valid: torch.Tensor, per_sample: bool = False) -> torch.Tensor:
    """Interpenetration as :func:`collision_loss` scores it (per sample, the mean over the
    penetrating hand points of ``area (mm²) × depth² (m²)``, summed over objects; batch mean),
    with depth = ``relu(−sdf)`` read from each object's signed-distance grid, so a point deep
    inside or through an object counts however far its nearest surface sample is.

    hand_pts ``(B, H, 3)``; area_mm2 ``(H,)``; obj_sdf ``(B, K, R, R, R)`` node values over the
    object-frame box from obj_sdf_lo to obj_sdf_hi ``(B, K, 3)`` (nodes on the box corners, the
    :class:`~ddgc_bench.geometry.sdf.SdfGrid` layout); obj_pose ``(B, K, 4, 4)`` object in the hand
    points' frame; obj_valid ``(B, K) bool`` (padding objects count nothing). Trilinear between
    nodes (``grid_sample``, ``align_corners=True``: −1 / +1 are the first / last node); outside
    the box no penalty. Differentiable in the hand points.
    """
    sdf, inbox = sdf_query(hand_pts, obj_sdf, obj_sdf_lo, obj_sdf_hi, obj_pose)
    inbox = inbox & obj_valid[:, :, None]
    depth = torch.where(inbox, torch.relu(-sdf), torch.zeros_like(sdf))
    total = (area_mm2 * depth**2).sum(1)                                     # (B, H)
    hit = (depth > 0).any(1)
    per = total.sum(-1) / hit.sum(-1).clamp_min(1)
    return per if per_sample else per.mean()


#: the forms of the collision loss (``ModelConfig.collision_mode``)
COLLISION_MODES = ("samples", "sdf")


def scene_collision_loss(mode: str, hand_pts: torch.Tensor, area_mm2: torch.Tensor, scene: dict,
                         per_sample: bool = False) -> torch.Tensor:
    """The collision loss of ``mode`` (:data:`COLLISION_MODES`) of hand points ``(B, H, 3)`` with
    the objects of ``scene``, a dict with obj_valid and, for ``"samples"``, obj_points /
    obj_normals, for ``"sdf"``, obj_sdf / obj_sdf_lo / obj_sdf_hi / obj_pose (module notes)."""
    if mode == "sdf":
        return sdf_collision_loss(hand_pts, area_mm2, scene["obj_sdf"], scene["obj_sdf_lo"],
                                  scene["obj_sdf_hi"], scene["obj_pose"], scene["obj_valid"], per_sample)
    return collision_loss(hand_pts, area_mm2, scene["obj_points"], scene["obj_normals"],
                          scene["obj_valid"], per_sample)


def orientation_loss(world_T_hand: torch.Tensor, centre: torch.Tensor, approach: torch.Tensor) -> torch.Tensor:
    """``1 − cos`` of the angle between the palm's approach axis and the direction from the palm
    to the object centre ``(B, 3)``; batch mean."""
    a = world_T_hand[:, :3, :3] @ approach
    to_c = torch.nn.functional.normalize(centre - world_T_hand[:, :3, 3], dim=-1)
    return (1.0 - (a * to_c).sum(-1)).mean()


def plane_loss(hand_pts: torch.Tensor, table_height: torch.Tensor, per_sample: bool = False) -> torch.Tensor:
    """Per sample, the mean depth (m) below the table top ``(B,)`` of those of the hand's points
    ``(B, H, 3)`` that are below it (0 when the whole hand is above); batch mean."""
    depth = torch.relu(table_height[:, None] - hand_pts[..., 2])
    below = (depth > 0).sum(-1).clamp_min(1)
    per = depth.sum(-1) / below
    return per if per_sample else per.mean()


def gradient_penalty(critic, real: torch.Tensor, fake: torch.Tensor,
                     generator: torch.Generator | None = None) -> torch.Tensor:
    """WGAN-GP penalty on points between real and fake ``(B, D)``, one mixing weight per sample
    (not per feature: ``docs/reference/ddgc-and-multifingan.md`` §7 item 7), drawn from ``generator``."""
    alpha = torch.rand(real.shape[0], 1, dtype=real.dtype, generator=generator).to(real.device)
    x = (alpha * real + (1 - alpha) * fake).requires_grad_(True)
    (g,) = torch.autograd.grad(critic(x).sum(), x, create_graph=True)
    return ((g.norm(dim=-1) - 1.0) ** 2).mean()


def critic_loss(critic, real: torch.Tensor, fake: torch.Tensor, gp_weight: float,
                generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
    """``mean D(fake) − mean D(real) + gp_weight · GP``, and its parts."""
    d_real, d_fake = critic(real).mean(), critic(fake).mean()
    gp = gradient_penalty(critic, real, fake, generator)
    loss = d_fake - d_real + gp_weight * gp
    return loss, {"D_real": d_real.item(), "D_fake": d_fake.item(), "D_gp": gp.item(),
                  "wasserstein": (d_real - d_fake).item()}
