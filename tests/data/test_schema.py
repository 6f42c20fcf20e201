"""The HDF5 schema: a scene survives a write/read round trip exactly; foreign files are refused."""

from __future__ import annotations

import io

import h5py
import numpy as np
import pytest

from ddgc_bench.data import open_dataset, scene_seed, shard_ranges
from ddgc_bench.data import schema
from ddgc_bench.data.manifest import GenConfig, scene_level
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.objects import get_object_set
from tests.data._fake import fake_scene


@pytest.fixture(scope="module")
def household():
    return get_object_set("household")


def _roundtrip(scene, grasp_factory=None):
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        schema.write_file_attrs(f, {"config": {"a": 1}, "object_set": "x"})
        schema.write_scene(f, scene)
    with h5py.File(io.BytesIO(buf.getvalue()), "r") as f:
        attrs = schema.check_file_attrs(f, "mem.h5")
        back = schema.read_scene(f["scenes"][schema.scene_key(scene.index)], "mem.h5",
                                 grasp_factory=grasp_factory)
    return attrs, back


def test_scene_roundtrip_is_exact(household):
    seed = scene_seed(7, 3)
    scene = fake_scene(household, 3, seed, index=3)
    scene.info = {"renderer": "tiny", "stable_pose_index": [0, 2, 1]}
    attrs, back = _roundtrip(scene)
    assert attrs["schema"] == schema.SCHEMA_NAME and attrs["schema_version"] == schema.SCHEMA_VERSION
    assert attrs["config"] == {"a": 1}
    assert (back.index, back.seed, back.level, back.object_set) == (3, seed, 3, "household")
    assert seed > 2**32  # 64-bit seeds survive (stored as uint64)
    assert back.object_ids == scene.object_ids
    for name in ("rgb", "depth", "masks", "object_real", "world_T_object", "intrinsics",
                 "world_T_camera"):
        a, b = getattr(scene, name), getattr(back, name)
        assert b.dtype == np.asarray(a).dtype or name == "object_real"
        np.testing.assert_array_equal(a, b)
    assert back.rgb.dtype == np.uint8 and back.depth.dtype == np.float32 and back.masks.dtype == np.int16
    assert back.table == scene.table
    assert back.stats == scene.stats and back.info == scene.info
    assert set(back.grasps) == set(scene.grasps)
    for k, g in scene.grasps.items():
        got = back.grasps[k]
        got = got if isinstance(got, dict) else {"world_T_hand": got.poses, "dofs": got.dofs,
                                                 "collision_free": got.collision_free,
                                                 "object_T_hand": got.extra["object_T_hand"]}
        np.testing.assert_array_equal(got["world_T_hand"], g["world_T_hand"])
        np.testing.assert_array_equal(got["dofs"], g["dofs"])
        np.testing.assert_array_equal(got["collision_free"], g["collision_free"])
        # object-frame poses derived from the world-frame ones and the object's pose
        np.testing.assert_allclose(scene.world_T_object[k] @ got["object_T_hand"],
                                   g["world_T_hand"], atol=1e-12)


def test_grasp_set_roundtrip_keeps_both_frames(household):
    gs_mod = pytest.importorskip("ddgc_bench.grasps")
    scene = fake_scene(household, 2, 11, index=0)
    n = 5
    rng = np.random.default_rng(0)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = rng.normal(size=(n, 3)) * 0.05
    canon = gs_mod.GraspSet.create(T, np.zeros((n, 4)), epsilon=rng.uniform(0, 0.2, n),
                                   collision_free=rng.random(n) < 0.5, frame="object",
                                   extra={"n_contacts": np.arange(n)})
    from ddgc_bench.grasps.transfer import transfer_grasps

    world = transfer_grasps(canon, scene.world_T_object[1])
    scene.grasps = {1: world}
    from ddgc_bench.data.grasping import grasp_set_from_fields

    _, back = _roundtrip(scene, grasp_set_from_fields)
    got = back.grasps[1]
    assert isinstance(got, gs_mod.GraspSet) and got.frame == "world"
    np.testing.assert_allclose(got.poses, scene.world_T_object[1] @ T, atol=1e-12)
    np.testing.assert_allclose(got.extra["object_T_hand"], T, atol=1e-12)
    np.testing.assert_array_equal(got.epsilon, canon.epsilon)
    np.testing.assert_array_equal(got.collision_free, canon.collision_free)
    np.testing.assert_array_equal(got.extra["n_contacts"], np.arange(n))
    assert got.meta["object_id"] == scene.object_ids[1]


def test_seeds_and_layout_are_pure_functions_of_the_config():
    cfg = GenConfig(object_set="household", levels=(1, 2, 4), scenes_per_level=5, scenes_per_shard=4)
    seeds = [scene_seed(0, i) for i in range(cfg.n_scenes)]
    assert len(set(seeds)) == cfg.n_scenes
    assert seeds == [scene_seed(0, i) for i in range(cfg.n_scenes)]  # no hidden state
    assert scene_seed(1, 0) != scene_seed(0, 0)
    ranges = shard_ranges(cfg)
    assert ranges[0] == (0, 4) and ranges[-1] == (12, 15) and len(ranges) == 4
    assert [scene_level(cfg, i) for i in (0, 4, 5, 9, 10, 14)] == [1, 1, 2, 2, 4, 4]
    with pytest.raises(InputError, match="--levels"):
        GenConfig(levels=(0, 1))


def test_foreign_and_garbage_files_are_data_errors(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(DataError, match="foreign.h5.*not a ddgc-bench dataset shard"):
        open_dataset(foreign)
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(b"not hdf5 at all" * 10)
    with pytest.raises(DataError, match="garbage.h5.*not a readable HDF5 file"):
        open_dataset(garbage)
    with pytest.raises(DataError, match="no manifest.json"):
        open_dataset(tmp_path)
    (tmp_path / "manifest.json").write_text("{}")
    with pytest.raises(DataError, match="manifest.json.*not a ddgc-bench dataset manifest"):
        open_dataset(tmp_path)


def test_newer_schema_version_is_refused(tmp_path):
    path = tmp_path / "future.h5"
    with h5py.File(path, "w") as f:
        f.attrs["schema"] = schema.SCHEMA_NAME
        f.attrs["schema_version"] = schema.SCHEMA_VERSION + 1
    with pytest.raises(DataError, match="future.h5: schema version"):
        open_dataset(path)
