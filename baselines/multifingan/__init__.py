"""Multi-FinGAN, the paper's learned baseline: the DDGC machinery without scene context.

Differences from DDGC (fact sheet §5): the image shows only the target (every other pixel
white, no mask channel); a grasp-type stage predicts which grasp types suit the target and the
generator refines the chosen type's mean hand configuration; no plane loss; contact dead zone
1 cm. Trained with ``ddgc-bench train --method multifingan``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["default_checkpoint", "multifingan_config"]


def default_checkpoint() -> Path:
    """The small checkpoint shipped with the package."""
    return Path(__file__).resolve().parent / "checkpoints" / "multifingan-cpu-small.pt"


def __getattr__(name: str):
    if name == "multifingan_config":
        from baselines.multifingan.config import multifingan_config

        return multifingan_config
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
