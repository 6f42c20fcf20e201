"""Multi-FinGAN's configuration: DDGC's presets with the Multi-FinGAN differences."""

from __future__ import annotations

from ddgc_bench.errors import InputError
from ddgc_model.config import ModelConfig, preset_fields
from ddgc_model.losses import LossWeights

__all__ = ["multifingan_config", "N_TYPES_FROM_DATA"]

#: placeholder type count: the real count and table come from the training data
N_TYPES_FROM_DATA = -1


def multifingan_config(preset: str = "cpu-small", **overrides) -> ModelConfig:
    """Multi-FinGAN's configuration for ``preset``: target-only RGB, grasp types, no plane loss,
    1 cm contact dead zone, and, as the paper trained it, only single-object scenes
    (``train_levels=(1,)``: clutter level 1; ``train_levels=()`` trains on every level, the
    clutter-trained variant). The grasp types are filled in from the training data."""
    fields = preset_fields(preset, LossWeights(plane=0.0, contact_dead_zone=0.01))
    fields.setdefault("train_levels", (1,))
    cfg = ModelConfig(method="multifingan", preset=preset, image_mode="target-rgb",
                      n_types=N_TYPES_FROM_DATA, **fields)
    try:
        return cfg.replace(**overrides)
    except TypeError as exc:
        raise InputError(f"model options: {exc}") from None
