"""The trainable methods: ``name -> "module:config_function"`` (lazy), for ``ddgc-bench train``."""

from __future__ import annotations

import importlib

from ddgc_bench.errors import unknown_name_error
from ddgc_model.config import ModelConfig

__all__ = ["TRAINABLE", "model_config"]

TRAINABLE: dict[str, str] = {
    "ddgc": "ddgc_model.config:ddgc_config",
    "multifingan": "baselines.multifingan.config:multifingan_config",
}


def model_config(method: str, preset: str = "cpu-small", **overrides) -> ModelConfig:
    """The configuration of trainable ``method`` at ``preset`` (did-you-mean on unknown names)."""
    if method not in TRAINABLE:
        raise unknown_name_error("trainable method", method, TRAINABLE)
    module, _, fn = TRAINABLE[method].partition(":")
    return getattr(importlib.import_module(module), fn)(preset, **overrides)
