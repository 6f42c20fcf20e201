"""The trainable methods: ``name -> "module:config_function"`` (lazy), for ``ddgc-bench train``."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from ddgc_bench.errors import unknown_name_error

if TYPE_CHECKING:  # this module stays light: the CLI checks names with it before importing torch
    from ddgc_model.config import ModelConfig

__all__ = ["TRAINABLE", "check_trainable", "model_config"]

TRAINABLE: dict[str, str] = {
    "ddgc": "ddgc_model.config:ddgc_config",
    "multifingan": "ddgc_model.multifingan:multifingan_config",
}


def model_config(method: str, preset: str = "cpu-small", **overrides) -> ModelConfig:
    """The configuration of trainable ``method`` at ``preset`` (did-you-mean on unknown names)."""
    check_trainable(method)
    module, _, fn = TRAINABLE[method].partition(":")
    return getattr(importlib.import_module(module), fn)(preset, **overrides)


def check_trainable(method: str) -> None:
    """InputError with a did-you-mean when ``method`` is not a trainable method."""
    if method not in TRAINABLE:
        raise unknown_name_error("trainable method", method, TRAINABLE)
