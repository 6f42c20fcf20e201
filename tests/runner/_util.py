"""What the runner tests share besides fixtures."""

from __future__ import annotations

from ddgc_bench.data import GenConfig

#: the tiny dataset of the ``made`` fixture: one 1-object and one 2-object household scene
GEN = GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, seed=2, image_size=48,
                scenes_per_shard=1, grasps=False)
