"""The networks: grasp generator MLP, WGAN critic, and the model that holds them with the image
encoder (``docs/reference/ddgc-and-multifingan.md`` §1.2, §1.4, §5).

Deviations from the original code, each for a stated reason:
* rotations enter the generator and the critic as the continuous 6-D code (two matrix columns)
  instead of an axis-angle vector, whose wrap-around at π makes nearby rotations look far apart;
* the residual rotation is composed, ``R = R0 · exp(Δ)``, instead of adding axis-angle vectors;
* the translation residual is expressed in the seed's frame, ``T = centre + R0 · Δt``: "stand off
  along the approach" is then one constant, where in the world frame it is a non-linear function
  of the seed (the approach axis is not among the 6-D code's two columns);
* the critic sees the constrained spread (radians) for real and fake alike (§7 item 8);
* the heads start at zero, so an untrained generator returns its seeds unchanged (spread: 90°
  for DDGC, the grasp type's spread for Multi-FinGAN), except that the palm starts
  ``init_standoff`` (10 cm) back from the object centre along the seed's approach: started at the
  centre, inside the object, the collision loss pushes the hand out sideways, a poor local
  minimum that short CPU trainings did not leave. Untrained baselines get the same start.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ddgc_model.config import ModelConfig
from ddgc_model.geometry import axis_angle_to_matrix, matrix_to_rot6d

__all__ = ["GraspGenerator", "Critic", "GraspModel", "critic_input"]

SPREAD_MAX = math.pi  # the BH8-280 spread range is 0..180°


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class GraspGenerator(nn.Module):
    """``(features (B, F), R0 (B, 3, 3), centre (B, 3)[, type_dofs (B, 4)])`` ->
    ``R (B, 3, 3)``, ``spread (B,)`` rad, ``T (B, 3)`` palm position (world)."""

    def __init__(self, feature_dim: int, cfg: ModelConfig) -> None:
        super().__init__()
        self.n_types = cfg.n_types
        self.proj = nn.Linear(feature_dim, cfg.feature_proj)
        extra = 4 if cfg.n_types else 0
        h = list(cfg.hidden)
        self.trunk = _mlp([cfg.feature_proj + 6 + 3 + extra] + h)
        self.spread_head = nn.Sequential(nn.Linear(h[-1], 128), nn.ReLU(), nn.Linear(128, 1))
        self.rot_head = nn.Sequential(nn.Linear(h[-1], 64), nn.Linear(64, 3))
        self.trans_head = nn.Sequential(nn.Linear(h[-1], 64), nn.ReLU(), nn.Linear(64, 3))
        for head in (self.spread_head, self.rot_head, self.trans_head):
            nn.init.zeros_(head[-1].weight)
            nn.init.zeros_(head[-1].bias)
        with torch.no_grad():  # start with the palm backed off along the seed's approach (-z)
            self.trans_head[-1].bias[2] = -cfg.init_standoff

    def forward(self, features: torch.Tensor, R0: torch.Tensor, centre: torch.Tensor,
                type_dofs: torch.Tensor | None = None):
        parts = [self.proj(features), matrix_to_rot6d(R0), centre]
        if self.n_types:
            parts.append(type_dofs)
        h = self.trunk(torch.cat(parts, dim=-1))
        s = self.spread_head(h)[:, 0]
        if self.n_types:  # residual on the type's spread, in logit space so it stays in range
            base = (type_dofs[:, 0] / SPREAD_MAX).clamp(1e-3, 1 - 1e-3)
            s = s + torch.log(base / (1 - base))
        spread = torch.sigmoid(s) * SPREAD_MAX
        R = R0 @ axis_angle_to_matrix(self.rot_head(h))
        T = centre + (R0 @ self.trans_head(h)[:, :, None])[:, :, 0]
        return R, spread, T


class Critic(nn.Module):
    """WGAN critic on a grasp ``(B, 10)`` = [rot6d(R), spread, T − centre] (no image)."""

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for a, b in ((10, 48), (48, 32), (32, 16)):
            layers += [nn.Linear(a, b), nn.ReLU(), nn.LayerNorm(b)]
        self.net = nn.Sequential(*layers, nn.Linear(16, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)[:, 0]


def critic_input(R: torch.Tensor, spread: torch.Tensor, T: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
    """The critic's view of a grasp ``(B, 10)``; translation in decimetres to match the other
    inputs' scale."""
    return torch.cat([matrix_to_rot6d(R), spread[:, None], (T - centre) * 10.0], dim=-1)


class GraspModel(nn.Module):
    """Encoder + generator + critic (+ grasp-type head for Multi-FinGAN) of one config."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        from ddgc_model.encoder import build_encoder

        self.cfg = cfg
        self.encoder = build_encoder(cfg.encoder, cfg.in_channels)
        feat = self.encoder.feature_dim
        self.type_head = nn.Linear(feat, cfg.n_types) if cfg.n_types else None
        self.generator = GraspGenerator(feat, cfg)
        self.critic = Critic()
        if cfg.n_types:
            self.register_buffer("type_dofs", torch.tensor(cfg.type_dofs, dtype=torch.float32))

    def encode(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``images (B, C, S, S)`` -> features ``(B, F)`` and type logits ``(B, n_types)`` or None."""
        f = self.encoder(images)
        return f, (self.type_head(f) if self.type_head is not None else None)

    def generate(self, features, R0, centre, types: torch.Tensor | None = None):
        """Grasps for seeds ``R0 (B, 3, 3)`` around ``centre (B, 3)``; ``types (B,) long`` picks
        each grasp's type (Multi-FinGAN)."""
        td = self.type_dofs[types] if self.cfg.n_types else None
        return self.generator(features, R0, centre, td)

    def generator_parameters(self):
        """Parameters the generator step updates (encoder, type head, generator)."""
        mods = [self.encoder, self.generator] + ([self.type_head] if self.type_head is not None else [])
        return [p for m in mods for p in m.parameters()]
