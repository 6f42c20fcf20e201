"""Multi-FinGAN, the paper's learned baseline: the DDGC machinery of :mod:`ddgc_model` without
scene context, one configuration of the same parts.

Differences from DDGC: the image shows only the target (every other pixel white, no mask
channel); a grasp-type stage predicts which grasp types suit the target and the generator refines
the chosen type's mean hand configuration; no plane loss; contact dead zone 1 cm; trained on
single-object scenes. Inference is :class:`~ddgc_model.method.DDGCMethod`'s, with that image and
each grasp starting from a sampled grasp type. Trained with ``ddgc-bench train --method
multifingan``; the shipped checkpoint is ``ddgc_model/checkpoints/multifingan-cpu-small.pt``.
"""

from __future__ import annotations

from typing import ClassVar

from ddgc_model.config import ModelConfig, preset_fields, with_overrides
from ddgc_model.losses import LossWeights
from ddgc_model.method import DDGCMethod

__all__ = ["MultiFinGANMethod", "N_TYPES_FROM_DATA", "multifingan_config"]

#: placeholder type count: the real count and table come from the training data
N_TYPES_FROM_DATA = -1


def multifingan_config(preset: str = "cpu-small", **overrides) -> ModelConfig:
    """Multi-FinGAN's configuration for ``preset``: target-only RGB, grasp types, no plane loss,
    1 cm contact dead zone, and, as the paper trained it, only single-object scenes
    (``train_levels=(1,)``: clutter level 1; ``train_levels=()`` trains on every level, the
    clutter-trained variant). The grasp types are filled in from the training data."""
    fields = preset_fields(preset, LossWeights(plane=0.0, contact_dead_zone=0.01))
    fields.setdefault("train_levels", (1,))
    return with_overrides(ModelConfig(method="multifingan", preset=preset, image_mode="target-rgb",
                                      n_types=N_TYPES_FROM_DATA, **fields), overrides)


class MultiFinGANMethod(DDGCMethod):
    """Multi-FinGAN as a method plug-in; options as :class:`~ddgc_model.method.DDGCMethod`."""

    name: ClassVar[str] = "multifingan"
    train_config: ClassVar[str] = "ddgc_model.multifingan:multifingan_config"
