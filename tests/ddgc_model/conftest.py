"""Fixtures of the learned-model tests: a tiny generated dataset with grasps (made once)."""

from __future__ import annotations

import math

import pytest

TINY_GRASPS = {"n_directions": 32, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0, math.pi / 2]}
SMALL = dict(image_size=32, batch_size=2, sweep_steps=8, object_points=64, n_critic=1)


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """Two scenes (clutter levels 1 and 2) of a cube and a cylinder, with grasps."""
    from ddgc_bench.data import GenConfig, generate_dataset

    d = tmp_path_factory.mktemp("train")
    (d / "two.toml").write_text('name = "two"\n'
                                'objects = ["pyb-household:cube", "pyb-household:toy_cylinder"]\n')
    cfg = GenConfig(object_set=str(d / "two.toml"), levels=(1, 2), scenes_per_level=1, image_size=48,
                    scenes_per_shard=1, grasps=True, grasp_params=TINY_GRASPS)
    generate_dataset(d / "ds", cfg)
    return d / "ds"
