"""Grasps in generated scenes: canonical grasps transferred by the object's pose and labelled in
the scene exactly as the harness scores them (real generator, real grasps, tiny sampling)."""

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
        np.testing.assert_array_equal(g.extra["object_epsilon"], canon.epsilon)  # object-alone kept
        np.testing.assert_array_equal(g.extra["object_dofs"], canon.dofs)
        evaluated = g.extra["scene_evaluated"].astype(bool)
        assert np.isnan(g.epsilon[~evaluated]).all() and not np.isnan(g.epsilon[evaluated]).any()
        assert not g.collision_free[~evaluated].any()
        assert not np.any(evaluated & canon.extra["start_collision"])
        table = g.extra["table_collision"].astype(bool)
        assert not np.any(g.collision_free & table)
        below = g.poses[:, 2, 3] < scene.table.height - 0.01  # palm under the table top
        assert np.all(table[below]) and not evaluated[below].any()


SCORED = {"n_directions": 16, "n_rolls": 2, "standoffs": [0.02, 0.08], "spreads": [0.0, 1.2]}


def test_stored_labels_are_the_harness_scores(two_set, tmp_path):
    """The proof of "exactly as the harness scores": every target's stored grasps, returned by a
    method as open hands at their spread, get from ``score_grasps`` the stored ε (where the
    grasp was evaluated in the scene) and the stored collision-free label (everywhere); a
    grasp the labels skipped is not collision-free there either, so it scores 0."""
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.methods.contract import MethodOutput
    from ddgc_bench.metrics.scene import object_geometry
    from ddgc_bench.runner.evaluate import score_grasps

    cfg = GenConfig(object_set=str(two_set), levels=(2,), scenes_per_level=2, image_size=16,
                    scenes_per_shard=2, grasps=True, grasp_params=SCORED, seed=3)
    generate_dataset(tmp_path / "ds", cfg)
    objset = get_object_set(str(two_set))
    n_free = n_skipped = 0
    with open_dataset(tmp_path / "ds") as ds:
        for i in ds.indices:
            scene = ds.scene(i)
            meshes = [objset.get(o).mesh() for o in scene.object_ids]
            geometry = [object_geometry(m, objset.get(o).content_key)
                        for m, o in zip(meshes, scene.object_ids)]
            for k, g in scene.grasps.items():
                out = MethodOutput(g.poses, np.column_stack([g.spread, np.zeros((len(g), 3))]))
                s = score_grasps(scene_input_from(scene, meshes, k), out, geometry)
                evaluated = g.extra["scene_evaluated"].astype(bool)
                np.testing.assert_array_equal(s.collision_free, g.collision_free)
                np.testing.assert_allclose(s.epsilon[evaluated], g.epsilon[evaluated], rtol=0, atol=1e-9)
                np.testing.assert_allclose(s.dofs[evaluated], g.dofs[evaluated], rtol=0, atol=1e-9)
                assert (s.score[~evaluated] == 0).all()
                n_free += int(g.collision_free.sum())
                n_skipped += int((~evaluated).sum())
    assert n_free > 0 and n_skipped > 0  # both branches are exercised
