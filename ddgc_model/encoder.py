"""ResNet image encoder for DDGC (RGB + target mask) and Multi-FinGAN (RGB, grasp-type logits).

A plain-torch ResNet whose module and parameter names follow torchvision's ResNet state dict
(``conv1``, ``bn1``, ``layer1.0.conv1``, ..., ``layer1.0.downsample.0``/``.1``, ``fc``), so a
torchvision-format ImageNet checkpoint loads with :func:`load_torchvision_weights`. The forward pass
returns the global-average-pooled feature ``(B, feature_dim)``; the optional ``fc`` head (Multi-FinGAN's
7 grasp-type logits) is applied by :meth:`ResNetEncoder.classify`, never by ``forward``.

Presets (:data:`ENCODER_PRESETS`): ``resnet50`` (the paper's, 2048-d), ``resnet18`` (512-d) and
``cpu-small`` (128-d, a few hundred k parameters, meant for 128x128 input on a 2-core CPU).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ddgc_bench.errors import InputError, unknown_name_error

__all__ = [
    "ENCODER_PRESETS",
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "EncoderPreset",
    "ResNetEncoder",
    "build_encoder",
    "image_tensor",
    "load_torchvision_weights",
    "normalise_rgb",
]

log = logging.getLogger(__name__)

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)

BlockKind = Literal["basic", "bottleneck"]


def _conv3x3(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, kernel_size=3, stride=stride, padding=1, bias=False)


def _conv1x1(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, kernel_size=1, stride=stride, bias=False)


class _ResidualBlock(nn.Module):
    """``relu(residual(x) + shortcut(x))``, the shortcut being the identity or ``downsample``; a
    block defines :meth:`residual` and :meth:`last_bn` (the BN that ends the residual branch)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.residual(x)
        shortcut = x if self.downsample is None else self.downsample(x)
        return self.relu(out + shortcut)


class BasicBlock(_ResidualBlock):
    """Two 3x3 convs with an identity (or 1x1 projection) shortcut; output ``planes`` channels."""

    expansion = 1

    def __init__(self, cin: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = _conv3x3(cin, planes, stride)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = _conv3x3(planes, planes)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample

    def residual(self, x: torch.Tensor) -> torch.Tensor:
        return self.bn2(self.conv2(self.relu(self.bn1(self.conv1(x)))))

    def last_bn(self) -> nn.BatchNorm2d:
        return self.bn2


class Bottleneck(_ResidualBlock):
    """1x1 reduce, 3x3 (carrying the stride, "ResNet v1.5" as torchvision), 1x1 expand by 4."""

    expansion = 4

    def __init__(self, cin: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = _conv1x1(cin, planes)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = _conv3x3(planes, planes, stride)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = _conv1x1(planes, planes * self.expansion)
        self.bn3 = nn.BatchNorm2d(planes * self.expansion)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def residual(self, x: torch.Tensor) -> torch.Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        return self.bn3(self.conv3(out))

    def last_bn(self) -> nn.BatchNorm2d:
        return self.bn3


_BLOCKS: dict[str, type[BasicBlock] | type[Bottleneck]] = {"basic": BasicBlock, "bottleneck": Bottleneck}


class ResNetEncoder(nn.Module):
    """ResNet backbone returning the global-average-pooled feature.

    Args:
        block: ``"basic"`` (ResNet-18/34 style) or ``"bottleneck"`` (ResNet-50 style).
        layers: number of blocks in each of the 4 stages, e.g. ``(3, 4, 6, 3)``.
        width: channels of the stem and of stage 1 (64 in torchvision); stages double it.
        in_channels: 3 (RGB, Multi-FinGAN) or 4 (RGB + target mask, DDGC).
        num_classes: size of the ``fc`` head (7 grasp types for Multi-FinGAN); ``None``: no head.
        zero_init_residual: start each block's last BN gamma at 0 so every block begins as identity.
        name: preset name, used in messages.

    ``forward(x)``: ``x (B, in_channels, H, W) float32`` -> ``(B, feature_dim) float32``.
    ``classify(x)``: -> ``(features (B, feature_dim), logits (B, num_classes))``.
    """

    def __init__(
        self,
        block: BlockKind = "bottleneck",
        layers: tuple[int, int, int, int] = (3, 4, 6, 3),
        width: int = 64,
        in_channels: int = 3,
        num_classes: int | None = None,
        zero_init_residual: bool = False,
        name: str | None = None,
    ):
        super().__init__()
        if block not in _BLOCKS:
            raise unknown_name_error("ResNet block", str(block), _BLOCKS)
        if len(layers) != 4 or min(layers) < 1:
            raise InputError(f"ResNet layers {tuple(layers)} must be 4 positive block counts, e.g. (3, 4, 6, 3)")
        if in_channels < 1 or width < 1:
            raise InputError(f"ResNet in_channels={in_channels} and width={width} must be positive")
        if num_classes is not None and num_classes < 1:
            raise InputError(f"ResNet num_classes={num_classes} must be positive or None")
        block_cls = _BLOCKS[block]
        self.block = block
        self.layer_counts = tuple(int(n) for n in layers)
        self.width = int(width)
        self.in_channels = int(in_channels)
        self.num_classes = num_classes
        self.name = name or f"resnet-{block}-{'-'.join(map(str, self.layer_counts))}-w{width}"

        self.conv1 = nn.Conv2d(in_channels, width, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        cin = width
        for i, n_blocks in enumerate(self.layer_counts):
            planes = width * 2**i
            stride = 1 if i == 0 else 2
            stage, cin = self._make_stage(block_cls, cin, planes, n_blocks, stride)
            setattr(self, f"layer{i + 1}", stage)
        self.feature_dim = cin
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        if num_classes is not None:
            self.fc = nn.Linear(cin, num_classes)
        else:
            self.fc = None
        self._init_weights(zero_init_residual)

    @staticmethod
    def _make_stage(block_cls, cin: int, planes: int, n_blocks: int, stride: int) -> tuple[nn.Sequential, int]:
        cout = planes * block_cls.expansion
        downsample = None
        if stride != 1 or cin != cout:
            downsample = nn.Sequential(_conv1x1(cin, cout, stride), nn.BatchNorm2d(cout))
        blocks = [block_cls(cin, planes, stride, downsample)]
        blocks += [block_cls(cout, planes) for _ in range(n_blocks - 1)]
        return nn.Sequential(*blocks), cout

    def _init_weights(self, zero_init_residual: bool) -> None:
        # Fresh-network init only; load_torchvision_weights never calls this (reference §7.1).
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        if zero_init_residual:
            for m in self.modules():
                if isinstance(m, (BasicBlock, Bottleneck)):
                    nn.init.zeros_(m.last_bn().weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x (B, in_channels, H, W) float32`` -> pooled feature ``(B, feature_dim) float32``."""
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise InputError(
                f"{self.name} encoder expects input (B, {self.in_channels}, H, W), got {tuple(x.shape)}"
            )
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return torch.flatten(self.avgpool(x), 1)

    def classify(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Features ``(B, feature_dim)`` and ``fc`` logits ``(B, num_classes)`` (no sigmoid/softmax)."""
        if self.fc is None:
            raise InputError(f"{self.name} encoder was built without a head; pass num_classes to build_encoder")
        feats = self.forward(x)
        return feats, self.fc(feats)

    def extra_repr(self) -> str:
        return f"name={self.name!r}, in_channels={self.in_channels}, feature_dim={self.feature_dim}"


@dataclass(frozen=True)
class EncoderPreset:
    """Architecture of a named encoder; ``feature_dim`` is the pooled feature size."""

    block: BlockKind
    layers: tuple[int, int, int, int]
    width: int

    @property
    def feature_dim(self) -> int:
        return self.width * 8 * _BLOCKS[self.block].expansion


ENCODER_PRESETS: dict[str, EncoderPreset] = {
    "resnet50": EncoderPreset("bottleneck", (3, 4, 6, 3), 64),
    "resnet18": EncoderPreset("basic", (2, 2, 2, 2), 64),
    "cpu-small": EncoderPreset("basic", (1, 1, 1, 1), 16),
}


def build_encoder(
    preset: str, in_channels: int, num_classes: int | None = None, zero_init_residual: bool = False
) -> ResNetEncoder:
    """A freshly initialised encoder of a named preset (see :data:`ENCODER_PRESETS`)."""
    if preset not in ENCODER_PRESETS:
        raise unknown_name_error("encoder preset", preset, ENCODER_PRESETS)
    p = ENCODER_PRESETS[preset]
    return ResNetEncoder(p.block, p.layers, p.width, in_channels, num_classes, zero_init_residual, name=preset)


# ---------------------------------------------------------------------------------------------
# Pretrained weights
# ---------------------------------------------------------------------------------------------


def _shape(t: torch.Tensor) -> tuple[int, ...]:
    return tuple(t.shape)


def load_torchvision_weights(encoder: ResNetEncoder, path: str | Path) -> list[str]:
    """Load a local torchvision-format ResNet state dict into ``encoder``; return the keys skipped.

    ``conv1.weight`` of shape ``(width, 3, 7, 7)`` also loads into an encoder with more input
    channels: RGB filters go to channels 0..2, every extra channel gets their mean. ``fc.*`` is
    skipped when the encoder has no head or its shape differs. ``num_batches_tracked`` buffers may
    be absent (older torchvision checkpoints). Any other missing, extra or mis-shaped tensor raises
    :class:`InputError` and leaves ``encoder`` unchanged. Nothing is re-initialised afterwards.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"weights file '{path}' does not exist; pass a torchvision ResNet state dict (.pth)")
    try:
        loaded = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle, zip and runtime errors; torch's own text spans many lines
        raise InputError(
            f"weights file '{path}' is not a readable torch state dict ({type(exc).__name__}; pickled modules "
            "are refused too); save one with torch.save(model.state_dict(), path)"
        ) from None
    if not isinstance(loaded, Mapping) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in loaded.items()
    ):
        raise InputError(
            f"weights file '{path}' holds a {type(loaded).__name__}, not a state dict of tensors; "
            "save one with torch.save(model.state_dict(), path)"
        )

    def mismatch(detail: str) -> InputError:
        return InputError(
            f"weights file '{path}' does not fit the {encoder.name} encoder "
            f"({encoder.in_channels} channels): {detail}; pass weights of the same ResNet preset"
        )

    own = encoder.state_dict()
    skipped: list[str] = []
    plan: list[tuple[str, torch.Tensor]] = []
    for key, value in loaded.items():
        if key.startswith("fc."):
            if key not in own or _shape(own[key]) != _shape(value):
                skipped.append(key)
                continue
        elif key not in own:
            raise mismatch(f"unexpected tensor '{key}' {_shape(value)}")
        target = own[key]
        if key == "conv1.weight" and _shape(target) != _shape(value):
            out_c, in_c = target.shape[:2]
            if value.ndim != 4 or value.shape[0] != out_c or value.shape[1] != 3 or in_c < 3 \
                    or value.shape[2:] != target.shape[2:]:
                raise mismatch(f"'conv1.weight' is {_shape(value)} in the file, {_shape(target)} expected")
            # The mean RGB filter responds to the mask as it would to a grey silhouette of the
            # object, so the pretrained layers downstream get an input of familiar kind and scale;
            # a random draw (the original code) would inject noise through the pretrained stem.
            extra = value.mean(dim=1, keepdim=True).expand(-1, in_c - 3, -1, -1)
            value = torch.cat([value, extra], dim=1)
        elif _shape(target) != _shape(value):
            raise mismatch(f"'{key}' is {_shape(value)} in the file, {_shape(target)} expected")
        plan.append((key, value))
    given = set(loaded)
    # a head absent from the file keeps its fresh init: it is a new layer
    missing = [k for k in own if k not in given and not k.endswith("num_batches_tracked") and not k.startswith("fc.")]
    if missing:
        raise mismatch(f"{len(missing)} tensors missing, e.g. '{missing[0]}'")
    with torch.no_grad():
        for key, value in plan:
            own[key].copy_(value)
    if skipped:
        log.info("loaded %s into %s; skipped %s", path, encoder.name, ", ".join(skipped))
    return skipped


# ---------------------------------------------------------------------------------------------
# Input preparation
# ---------------------------------------------------------------------------------------------


def _as_tensor(a: np.ndarray | torch.Tensor) -> torch.Tensor:
    if isinstance(a, torch.Tensor):
        return a
    a = np.ascontiguousarray(a)
    return torch.from_numpy(a if a.flags.writeable else a.copy())  # scenes hand out read-only arrays


def normalise_rgb(rgb: np.ndarray | torch.Tensor) -> torch.Tensor:
    """ImageNet-normalise channel-last RGB.

    ``rgb (B, H, W, 3)`` or ``(H, W, 3)``: uint8 in [0, 255] or float in [0, 1]. Returns
    channel-first float32 ``(B, 3, H, W)`` (or ``(3, H, W)``) ``(rgb - mean) / std``.
    """
    t = _as_tensor(rgb)
    if t.ndim not in (3, 4) or t.shape[-1] != 3:
        raise InputError(f"RGB image must be (B, H, W, 3) or (H, W, 3), got {tuple(t.shape)}")
    if t.dtype == torch.uint8:
        t = t.to(torch.float32) / 255.0
    elif t.is_floating_point():
        t = t.to(torch.float32)
    else:
        raise InputError(f"RGB image must be uint8 (0..255) or float (0..1), got {t.dtype}")
    mean = torch.tensor(IMAGENET_MEAN, dtype=torch.float32, device=t.device)
    std = torch.tensor(IMAGENET_STD, dtype=torch.float32, device=t.device)
    return ((t - mean) / std).movedim(-1, -3).contiguous()


def image_tensor(
    rgb: np.ndarray | torch.Tensor, mask: np.ndarray | torch.Tensor | None, size: int
) -> torch.Tensor:
    """Encoder input from rendered images.

    ``rgb (B, H, W, 3) uint8`` (or float in [0, 1]), ``mask (B, H, W) bool`` or ``None``. Both are
    resized to ``size x size`` (aspect ratio not kept): RGB bilinearly (antialiased when shrinking),
    the mask by nearest neighbour. Returns ``(B, 3, size, size) float32`` ImageNet-normalised RGB,
    or ``(B, 4, size, size)`` with the mask as channel 3 in {0, 1}.
    """
    if size < 1:
        raise InputError(f"image size {size} must be positive")
    x = normalise_rgb(rgb)
    if x.ndim != 4:
        raise InputError(f"RGB images must be batched (B, H, W, 3), got {tuple(_as_tensor(rgb).shape)}")
    b, _, h, w = x.shape
    if (h, w) != (size, size):
        x = F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False,
                          antialias=size < max(h, w))
    if mask is None:
        return x
    m = _as_tensor(mask)
    if tuple(m.shape) != (b, h, w):
        raise InputError(f"mask must be (B, H, W) = {(b, h, w)} to match the RGB images, got {tuple(m.shape)}")
    m = (m != 0).to(torch.float32, copy=False).to(x.device).unsqueeze(1)
    if (h, w) != (size, size):
        # 'nearest-exact' samples pixel centres like bilinear with align_corners=False; plain
        # 'nearest' would shift the mask by up to half a source pixel against the RGB.
        m = F.interpolate(m, size=(size, size), mode="nearest-exact")
    return torch.cat([x, m], dim=1)
