"""The ``multifingan`` method plug-in (see :mod:`ddgc_model.method` for the inference steps;
here the image is the target alone and each grasp starts from a sampled grasp type)."""

from __future__ import annotations

from typing import ClassVar

from ddgc_model.method import DDGCMethod

__all__ = ["MultiFinGANMethod"]


class MultiFinGANMethod(DDGCMethod):
    """Multi-FinGAN as a method plug-in; options as :class:`~ddgc_model.method.DDGCMethod`."""

    name: ClassVar[str] = "multifingan"
