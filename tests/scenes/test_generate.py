"""generate_scene: determinism, placement without interpenetration, resting after the settle,
masks and depth consistent with the objects and the camera, redraw and unplaceable counting."""

from __future__ import annotations

import json
import subprocess
import sys

import fcl
import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import DataError, InputError
from ddgc_bench.geometry.se3 import invert_pose
from ddgc_bench.objects import ObjectRecord, ObjectSet
from ddgc_bench.scenes import SceneConfig, generate_scene
from ddgc_bench.scenes.config import DEFAULT_SCENE_CONFIG
from ddgc_bench.scenes.placement import place_objects

ARRAYS = ("rgb", "depth", "masks", "world_T_object", "intrinsics", "world_T_camera")


def _posed_mesh(small_set, oid, T):
    m = small_set.get(oid).mesh()
    m.apply_transform(T)
    return m


def _collide(a: trimesh.Trimesh, b: trimesh.Trimesh) -> bool:
    def obj(m):
        bvh = fcl.BVHModel()
        bvh.beginModel(len(m.vertices), len(m.faces))
        bvh.addSubModel(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))
        bvh.endModel()
        return fcl.CollisionObject(bvh, fcl.Transform())
    return fcl.collide(obj(a), obj(b), fcl.CollisionRequest(), fcl.CollisionResult()) > 0


@pytest.fixture(scope="module")
def scenes(small_set):
    """One scene per level 1..4."""
    return {lv: generate_scene(small_set, lv, seed=100 + lv, index=lv) for lv in (1, 2, 3, 4)}


def test_levels_shapes_and_types(scenes, small_set):
    for lv, s in scenes.items():
        assert s.level == lv and s.index == lv and s.seed == 100 + lv
        assert len(s.object_ids) == lv == len(set(s.object_ids))
        assert all(oid in small_set.ids for oid in s.object_ids)
        assert s.object_real.shape == (lv,) and s.object_real.dtype == bool
        assert s.world_T_object.shape == (lv, 4, 4)
        n = DEFAULT_SCENE_CONFIG.image_size
        assert s.rgb.shape == (n, n, 3) and s.rgb.dtype == np.uint8
        assert s.depth.shape == (n, n) and s.depth.dtype == np.float32
        assert s.masks.shape == (n, n) and s.masks.dtype == np.int16
        assert set(np.unique(s.masks)) <= {-2, -1, *range(lv)}
        assert s.object_set == "household-small"
        assert len(s.info["object_textures"]) == lv
        json.dumps(s.info), json.dumps(s.stats)  # JSON-able for the dataset writer


def test_same_seed_identical_in_process(small_set, scenes):
    generate_scene(small_set, 2, seed=7)  # something else in between must not matter
    again = generate_scene(small_set, 3, seed=103, index=3)
    for name in ARRAYS:
        assert np.array_equal(getattr(again, name), getattr(scenes[3], name)), name
    assert again.object_ids == scenes[3].object_ids and again.stats == scenes[3].stats
    other = generate_scene(small_set, 3, seed=104)
    assert not np.array_equal(other.rgb, scenes[3].rgb)


def test_same_seed_identical_in_subprocess(small_set, scenes, tmp_path):
    from tests.scenes.conftest import SMALL

    out = tmp_path / "scene.npz"
    code = f"""
import numpy as np
from ddgc_bench.objects import ObjectSet, get_object_set
from ddgc_bench.scenes import generate_scene
full = get_object_set("household")
s = ObjectSet("household-small", tuple(full.get("pyb-household:" + n) for n in {SMALL!r}))
sc = generate_scene(s, 4, seed=104, index=4)
np.savez({str(out)!r}, ids=np.array(sc.object_ids), **{{k: getattr(sc, k) for k in {ARRAYS!r}}})
"""
    subprocess.run([sys.executable, "-c", code], check=True, timeout=600)
    with np.load(out) as d:
        assert list(d["ids"]) == scenes[4].object_ids
        for name in ARRAYS:
            assert np.array_equal(d[name], getattr(scenes[4], name)), name


def test_placement_clear_and_inside_region(small_set):
    cfg = DEFAULT_SCENE_CONFIG
    half = np.array(cfg.placement_size) / 2
    for seed in range(4):
        pl = place_objects(small_set, 4, np.random.default_rng(seed), cfg)
        assert pl.complete and len(pl.records) == 4
        meshes = [_posed_mesh(small_set, r.id, T) for r, T in zip(pl.records, pl.world_T_object)]
        for i, m in enumerate(meshes):
            assert abs(m.vertices[:, 2].min()) < 1e-6  # resting on the table top
            assert np.all(np.abs(m.vertices[:, :2]) <= half + 1e-9)
            for m2 in meshes[i + 1:]:
                assert not _collide(m, m2)


def test_settled_objects_rest_on_table_without_interpenetration(scenes, small_set):
    for s in scenes.values():
        meshes = [_posed_mesh(small_set, oid, T) for oid, T in zip(s.object_ids, s.world_T_object)]
        for i, m in enumerate(meshes):
            assert abs(m.vertices[:, 2].min()) < 2e-3, (s.level, s.object_ids[i])
            for m2 in meshes[i + 1:]:
                assert not _collide(m, m2)
        assert s.stats["max_slide"] <= DEFAULT_SCENE_CONFIG.max_slide
        assert s.stats["max_rotation_deg"] <= DEFAULT_SCENE_CONFIG.max_rotation_deg
        assert s.stats["over_tolerance"] == 0


def test_intrinsics_match_fov(scenes):
    cfg = DEFAULT_SCENE_CONFIG
    n = cfg.image_size
    f = 0.5 * n / np.tan(np.deg2rad(cfg.camera_fov_deg) / 2)
    for s in scenes.values():
        # TinyRenderer's principal point is one row above the image centre (measured, see
        # ddgc_bench.rendering.image_intrinsics; the back-projection test checks it)
        np.testing.assert_allclose(s.intrinsics, [[f, 0, n / 2], [0, f, n / 2 - 1], [0, 0, 1]])
        T = s.world_T_camera
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        # 45° elevation: the optical axis points 45° down, the eye is camera_distance away
        assert np.isclose(np.degrees(np.arcsin(-T[2, 2])), cfg.camera_elevation_deg)
        assert np.isclose(np.linalg.norm(T[:3, 3]), cfg.camera_distance)


def _backproject(s, mask):
    v, u = np.nonzero(mask)
    z = s.depth[v, u].astype(np.float64)
    K = s.intrinsics
    x = (u - K[0, 2]) / K[0, 0] * z  # OpenCV: pixel centres at integer coordinates
    y = (v - K[1, 2]) / K[1, 1] * z
    cam = np.stack([x, y, z, np.ones_like(z)], 1)
    return (cam @ s.world_T_camera.T)[:, :3]


def test_masks_and_depth_consistent_with_objects(scenes, small_set):
    for s in scenes.values():
        cam_T_world = invert_pose(s.world_T_camera)
        for k, (oid, T) in enumerate(zip(s.object_ids, s.world_T_object)):
            m = _posed_mesh(small_set, oid, T)
            mask = s.masks == k
            assert mask.sum() > 20, (s.level, oid)  # each object is visible
            zc = (m.vertices @ cam_T_world[:3, :3].T + cam_T_world[:3, 3])[:, 2]
            d = s.depth[mask]
            assert d.min() >= zc.min() - 2e-3 and d.max() <= zc.max() + 2e-3
            # back-projected pixels lie on the object (near its surface)
            pts = _backproject(s, mask)
            dist = np.abs(trimesh.proximity.signed_distance(m, pts[::7]))
            assert np.median(dist) < 2e-3 and dist.max() < 1.5e-2
        table_pts = _backproject(s, s.masks == -2)
        assert np.abs(table_pts[:, 2]).max() < 5e-4  # the table top is the plane z = 0
        assert (s.depth[s.masks == -1] > 1.0).all()


def test_tiny_tolerance_counts_redraws(small_set):
    cfg = SceneConfig(max_rotation_deg=1e-9, max_slide=1e-12, max_redraws=2)
    s = generate_scene(small_set, 2, seed=3, config=cfg)
    assert s.stats["attempts"] == 3 and s.stats["settle_redraws"] == 3
    assert s.stats["over_tolerance"] == 1
    assert len(s.object_ids) == 2  # the attempt that moved least is kept
    again = generate_scene(small_set, 2, seed=3, config=cfg)
    assert np.array_equal(again.rgb, s.rgb)


def _huge() -> ObjectRecord:
    return ObjectRecord(id="test:huge", source="file", real=False, provenance={},
                        loader=lambda: trimesh.creation.box((0.6, 0.6, 0.05)))


def test_unplaceable_object_counted_and_replaced(small_set):
    objs = ObjectSet("with-huge", (_huge(), small_set.get("pyb-household:cube"),
                                   small_set.get("pyb-household:stone")))
    counted = 0
    for seed in range(6):
        s = generate_scene(objs, 2, seed=seed)
        assert "test:huge" not in s.object_ids and len(s.object_ids) == 2
        counted += s.stats["unplaceable_draws"]
        assert s.info["unplaceable_ids"] in ([], ["test:huge"])
    assert counted >= 1
    with pytest.raises(DataError, match="could not place"):
        generate_scene(ObjectSet("only-huge", (_huge(),)), 1, seed=0,
                       config=SceneConfig(max_redraws=1))


def test_bad_arguments(small_set):
    with pytest.raises(InputError, match="level"):
        generate_scene(small_set, 0, seed=0)
    with pytest.raises(InputError, match="seed"):
        generate_scene(small_set, 1, seed=-1)
    with pytest.raises(InputError, match="placement_size"):
        SceneConfig(placement_size=(1.0, 1.0), table_size=(0.5, 0.5))
    with pytest.raises(InputError, match="renderer"):
        SceneConfig(renderer="opengl")
    cfg = SceneConfig(table_size=[0.6, 0.6], placement_size=[0.2, 0.2])  # as read from JSON
    assert cfg.table_size == (0.6, 0.6) and hash(cfg) == hash(SceneConfig(table_size=(0.6, 0.6),
                                                                          placement_size=(0.2, 0.2)))


def test_textures_off_and_fixed_azimuth(small_set):
    cfg = SceneConfig(textures=False, camera_azimuth_deg=90.0, image_size=64)
    a = generate_scene(small_set, 2, seed=11, config=cfg)
    b = generate_scene(small_set, 2, seed=11, config=SceneConfig(image_size=64))
    assert a.rgb.shape == (64, 64, 3)
    assert a.info["table_texture"] == "flat" and a.info["camera_azimuth_deg"] == 90.0
    # textures and camera draw from their own streams: the objects and their poses are the same
    assert a.object_ids == b.object_ids
    np.testing.assert_array_equal(a.world_T_object, b.world_T_object)
    eye = a.world_T_camera[:3, 3]
    assert abs(eye[0]) < 1e-9 and eye[1] > 0  # azimuth 90° puts the eye on +y


_FORK_SET: list = []  # object records hold loader closures (not picklable): inherited by fork


def _in_fork(seed):
    s = generate_scene(_FORK_SET[0], 4, seed=seed, index=4)
    return {k: getattr(s, k) for k in ARRAYS}


def test_same_seed_identical_in_forked_worker(small_set, scenes):
    import multiprocessing as mp

    _FORK_SET[:] = [small_set]
    with mp.get_context("fork").Pool(1) as pool:
        got = pool.map(_in_fork, [104])[0]
    for name in ARRAYS:
        assert np.array_equal(got[name], getattr(scenes[4], name)), name
