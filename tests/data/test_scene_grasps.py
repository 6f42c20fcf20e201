"""Grasps in generated scenes: canonical grasps transferred by the object's pose and labelled
against the table and the other objects (real generator, real grasps, tiny sampling)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ddgc_bench.grasps.canonical")

from ddgc_bench.data import GenConfig, generate_dataset, open_dataset  # noqa: E402
from ddgc_bench.data.grasping import canonical_for  # noqa: E402
from ddgc_bench.grasps import GraspSet  # noqa: E402
from ddgc_bench.objects import get_object_set  # noqa: E402

TINY = {"n_directions": 6, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0]}


@pytest.fixture(scope="module")
def two_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("set")
    (d / "two.toml").write_text('name = "two"\n'
                                'objects = ["pyb-household:cube", "pyb-household:toy_cylinder"]\n')
    return d / "two.toml"


def test_scene_grasps_are_transferred_and_labelled(two_set, tmp_path):
    cfg = GenConfig(object_set=str(two_set), levels=(1, 2), scenes_per_level=1, image_size=32,
                    scenes_per_shard=1, grasps=True, grasp_params=TINY)
    summary = generate_dataset(tmp_path / "ds", cfg)
    assert sorted(summary.made) == [0, 1]
    objset = get_object_set(str(two_set))
    with open_dataset(tmp_path / "ds") as ds:
        assert ds.config.grasp_params["n_directions"] == 6  # every sampling parameter recorded
        assert ds.config.grasp_params["batch"] > 0
        s = ds.summary()
        assert s["grasps"]["total"] == 3 * 12 and s["grasps"]["per_object"] == 12
        scene = ds.scene(1)
    assert scene.level == 2 and set(scene.grasps) == {0, 1}
    for k, g in scene.grasps.items():
        assert isinstance(g, GraspSet) and g.frame == "world" and len(g) == 12
        canon = canonical_for(objset.get(scene.object_ids[k]), TINY)
        np.testing.assert_allclose(g.extra["object_T_hand"], canon.poses, atol=1e-12)
        np.testing.assert_allclose(g.poses, scene.world_T_object[k] @ canon.poses, atol=1e-9)
        np.testing.assert_array_equal(g.epsilon, canon.epsilon)  # invariant to the transform
        table = g.extra["table_collision"].astype(bool)
        assert not np.any(g.collision_free & table)
        assert not np.any(g.collision_free & ~canon.collision_free)
        below = g.poses[:, 2, 3] < scene.table.height - 0.01  # palm under the table top
        assert np.all(table[below])
