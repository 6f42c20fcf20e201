"""Sharded generation, resume, verify, reader and summaries, on a fast stand-in scene generator.

The stand-in (tests/data/_fake.py) has the real generator's signature and is a pure function of
its seed, so these tests check the writer's own guarantees quickly; tests/cli/test_gen_cli.py
runs the same paths with the real generator.
"""

from __future__ import annotations

import errno
import json
import logging

import h5py
import numpy as np
import pytest

from ddgc_bench.data import (GenConfig, generate_dataset, open_dataset, scene_seed,
                             verify_dataset)
from ddgc_bench.data import shards as shards_mod
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.io import sha256_file
from ddgc_bench.jobs.executors import ProcessExecutor, SerialExecutor, make_executor
from ddgc_bench.objects import get_object_set
from tests.data._fake import fake_scene
from tests.data._util import dataset_content, manifest_shards, write_manifest

CFG = GenConfig(object_set="household", levels=(1, 2, 3), scenes_per_level=3, seed=5,
                image_size=32, scenes_per_shard=2, grasps=False)  # 9 scenes, 5 shards


def make(path, cfg=CFG, executor=None, **kw):
    return generate_dataset(path, cfg, executor, scene_fn=fake_scene, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ds"
    make(path)
    return path


def test_layout_manifest_and_checksums(reference):
    m = json.loads((reference / "manifest.json").read_text())
    assert m["schema"] == "ddgc-bench/dataset" and m["n_scenes"] == 9
    assert m["config"]["seed"] == 5 and m["object_set"]["name"] == "household"
    assert len(m["object_set"]["objects"]) == 16
    assert all({"id", "real", "source"} <= set(o) for o in m["object_set"]["objects"])
    assert [s["scenes"] for s in m["shards"]] == [[0, 2], [2, 4], [4, 6], [6, 8], [8, 9]]
    for s in m["shards"]:
        assert len(s["sha256"]) == 64 and (reference / s["file"]).is_file()
        with h5py.File(reference / s["file"], "r") as f:
            assert sorted(f["scenes"]) == [f"{i:06d}" for i in range(*s["scenes"])]
    assert not list(reference.glob(".*.tmp"))


def test_content_independent_of_workers(reference, tmp_path):
    two = tmp_path / "two"
    summary = make(two, executor=ProcessExecutor(2))
    assert sorted(summary.made) == [0, 1, 2, 3, 4]
    assert dataset_content(two) == dataset_content(reference)


def test_reader_gives_typed_scenes_equal_to_the_generator(reference):
    objset = get_object_set("household")
    with open_dataset(reference) as ds:
        assert len(ds) == 9 and ds.complete and ds.levels() == {1: 3, 2: 3, 3: 3}
        for i in (0, 4, 8):
            s = ds.scene(i)
            want = fake_scene(objset, s.level, scene_seed(5, i), index=i)
            assert s.seed == scene_seed(5, i) and s.index == i
            assert s.object_ids == want.object_ids == ds.object_ids(i)
            np.testing.assert_array_equal(s.rgb, want.rgb)
            np.testing.assert_array_equal(s.depth, want.depth)
            np.testing.assert_array_equal(s.world_T_object, want.world_T_object)
        two = list(ds.iter_scenes(levels=[2], images=False))
        assert [s.index for s in two] == [3, 4, 5] and all(s.level == 2 for s in two)
        assert two[0].rgb.size == 0
        assert ds[0].index == 0


def test_summary_numbers(reference):
    objset = get_object_set("household")
    scenes = [fake_scene(objset, [1, 1, 1, 2, 2, 2, 3, 3, 3][i], scene_seed(5, i), index=i)
              for i in range(9)]
    ids = {oid for s in scenes for oid in s.object_ids}
    n = sum(len(g["collision_free"]) for s in scenes for g in s.grasps.values())
    free = sum(int(g["collision_free"].sum()) for s in scenes for g in s.grasps.values())
    with open_dataset(reference) as ds:
        s = ds.summary()
    assert s["scenes"] == 9 and s["levels"] == {1: 3, 2: 3, 3: 3}
    assert s["objects"]["used"] == len(ids) and s["objects"]["instances"] == 18
    assert s["objects"]["used_real"] == 0 and s["objects"]["used_stand_in"] == len(ids)
    assert s["objects"]["in_set"] == 16
    g = s["grasps"]
    assert g["total"] == n and g["collision_free"] == free
    assert g["collision_free_fraction"] == pytest.approx(free / n)
    assert g["per_scene"] == pytest.approx(n / 9) and g["per_object"] == pytest.approx(n / 18)
    assert s["stats"]["scenes"] == 9
    assert s["stats"]["placement_retries"] == sum(x.stats["placement_retries"] for x in scenes)


def test_resume_remakes_only_missing_corrupt_and_foreign_shards(reference, tmp_path, caplog):
    path = tmp_path / "ds"
    make(path)
    before = {p.name: p.stat().st_mtime_ns for p in path.glob("shard-*.h5")}
    (path / "shard-00001.h5").unlink()                         # missing
    data = bytearray((path / "shard-00002.h5").read_bytes())   # corrupt: one byte flipped
    data[len(data) // 2] ^= 0xFF
    (path / "shard-00002.h5").write_bytes(bytes(data))
    m = json.loads((path / "manifest.json").read_text())       # unrecorded (killed after rename)
    m["shards"][3]["sha256"] = None
    write_manifest(path, m)
    (path / ".shard-00004.h5.abc.tmp").write_bytes(b"half")    # temp file of a killed run
    with caplog.at_level(logging.WARNING):
        summary = make(path)
    assert sorted(summary.made) == [1, 2, 3] and sorted(summary.skipped) == [0, 4]
    text = caplog.text
    assert "shard-00001.h5: missing" in text
    assert "shard-00002.h5: corrupt" in text
    assert "shard-00003.h5: not recorded in the manifest" in text
    after = {p.name: p.stat().st_mtime_ns for p in path.glob("shard-*.h5")}
    assert after["shard-00000.h5"] == before["shard-00000.h5"]  # kept shards are not rewritten
    assert after["shard-00004.h5"] == before["shard-00004.h5"]
    assert not list(path.glob(".*.tmp"))
    assert dataset_content(path) == dataset_content(reference)
    sittings = json.loads((path / "manifest.json").read_text())["sittings"]
    assert [s["units"] for s in sittings] == [5, 3]  # the first gen, then the repair
    assert all(s["on"] == "1 process (this one)" and s["seconds"] >= 0 for s in sittings)
    assert make(path).made == []  # complete: a rerun does nothing, and records no sitting
    assert len(json.loads((path / "manifest.json").read_text())["sittings"]) == 2
    assert verify_dataset(path).ok  # the sittings are part of the manifest's digest


def test_config_mismatch_is_one_line_error_and_overwrite_replaces(tmp_path):
    path = tmp_path / "ds"
    small = GenConfig(object_set="household", levels=(1,), scenes_per_level=2, image_size=32,
                      scenes_per_shard=2, grasps=False)
    make(path, small)
    other = GenConfig(**{**small.__dict__, "seed": 1, "image_size": 48})
    with pytest.raises(InputError) as exc:
        make(path, other)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg
    assert "seed 0 ≠ 1" in msg and "image_size 32 ≠ 48" in msg
    assert "--out" in msg and "--overwrite" in msg
    make(path, other, overwrite=True)
    with open_dataset(path) as ds:
        assert ds.config.seed == 1 and ds.scene(0).seed == scene_seed(1, 0)


def test_unwritable_output_is_one_line_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(InputError, match=r"output folder .*a-file/ds is not writable.*--out"):
        make(blocker / "ds")


def test_disk_full_leaves_no_valid_looking_shard(tmp_path, monkeypatch):
    path = tmp_path / "ds"
    calls = {"n": 0}
    real_write = shards_mod._os_write

    def write_until_full(fd, data):
        calls["n"] += bytes(data[:4]) == b"\x89HDF"  # a shard (the mesh files before it fit)
        if calls["n"] >= 2:  # the first shard fits; the second fills the disk half way
            n = real_write(fd, data[:len(data) // 2])
            assert n > 0
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr(shards_mod, "_os_write", write_until_full)
    with pytest.raises(OSError) as exc:
        make(path)
    assert exc.value.errno == errno.ENOSPC and "shard-0000" in exc.value.filename
    files = sorted(p.relative_to(path).parts[0] for p in path.rglob("*") if p.name.startswith("."))
    assert sorted(p.name for p in path.iterdir()) == ["manifest.json", "meshes", "shard-00000.h5"]
    assert files == []  # no partial shard, no temp file
    finished = [s["index"] for s in manifest_shards(path) if s["sha256"]]
    assert finished == [0]
    assert verify_dataset(path).shards_ok == 1
    monkeypatch.setattr(shards_mod, "_os_write", real_write)
    assert sorted(make(path).made) == [1, 2, 3, 4]  # space freed: the rerun completes


def test_verify_names_corrupt_and_missing_shards(reference, tmp_path):
    import shutil

    path = tmp_path / "ds"
    shutil.copytree(reference, path)
    report = verify_dataset(path)
    assert report.ok and report.shards_ok == 5 and report.scenes_ok == 9
    data = bytearray((path / "shard-00003.h5").read_bytes())
    data[-100] ^= 0x01
    (path / "shard-00003.h5").write_bytes(bytes(data))
    (path / "shard-00000.h5").unlink()
    report = verify_dataset(path)
    assert not report.ok and report.shards_ok == 3
    assert len(report.problems) == 2
    assert any("shard-00003.h5: corrupt" in p for p in report.problems)
    assert any("shard-00000.h5: missing" in p for p in report.problems)


def test_incomplete_dataset_reads_what_is_finished(reference, tmp_path):
    import shutil

    path = tmp_path / "ds"
    shutil.copytree(reference, path)
    m = json.loads((path / "manifest.json").read_text())
    m["shards"][1]["sha256"] = None
    write_manifest(path, m)
    with open_dataset(path) as ds:
        assert not ds.complete and len(ds) == 7 and 2 not in ds.indices
        with pytest.raises(DataError, match="shard-00001.h5: scene 2 is in a shard that is not made"):
            ds.scene(2)
    (path / "shard-00004.h5").write_bytes((path / "shard-00000.h5").read_bytes())  # wrong shard
    m["shards"][4]["sha256"] = sha256_file(path / "shard-00004.h5")
    write_manifest(path, m)
    with open_dataset(path) as ds, pytest.raises(DataError, match="shard-00004.h5: holds scenes 0..2"):
        ds.scene(8)


def test_make_executor_choices():
    assert isinstance(make_executor(1), SerialExecutor)
    assert isinstance(make_executor(3), ProcessExecutor)
    with pytest.raises(InputError, match="--workers 0"):
        make_executor(0)


def test_gen_holds_the_folder_lock_and_releases_it_on_every_exit(tmp_path):
    from ddgc_bench.errors import LockError
    from ddgc_bench.lock import FOLDER_LOCK, folder_lock

    path = tmp_path / "ds"
    seen = []
    make(path, on_advance=lambda n: seen.append((path / FOLDER_LOCK).exists()))
    assert seen and all(seen) and not (path / FOLDER_LOCK).exists()
    with folder_lock(path, "gen"):  # another writer holds it: refused before anything is touched
        before = {p.name: p.stat().st_mtime_ns for p in path.iterdir()}
        with pytest.raises(LockError, match=r"is in use by `ddgc-bench gen` \(pid"):
            make(path, overwrite=True)
        assert {p.name: p.stat().st_mtime_ns for p in path.iterdir()} == before
    with pytest.raises(InputError):  # an error inside the locked section releases it too
        make(path, GenConfig(**{**CFG.__dict__, "seed": 6}))
    assert not (path / FOLDER_LOCK).exists()

    def interrupt(n):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        make(path, overwrite=True, on_advance=interrupt)
    assert not (path / FOLDER_LOCK).exists()
    assert sorted(make(path).made) == [1, 2, 3, 4]


def _edit_manifest(path, edit):
    """Edit manifest.json by hand (its digest stays as it was)."""
    m = json.loads((path / "manifest.json").read_text())
    edit(m)
    (path / "manifest.json").write_text(json.dumps(m, indent=1))


def test_hand_edited_seed_is_named_by_verify_refused_by_the_reader_and_rebuilt_by_gen(
        reference, tmp_path, caplog):
    import shutil

    path = tmp_path / "ds"
    shutil.copytree(reference, path)
    stats = [s["stats"] for s in manifest_shards(path)]
    _edit_manifest(path, lambda m: m["config"].update(seed=0))
    problems = verify_dataset(path).problems
    assert len([p for p in problems if "(shard ≠ manifest: seed 5 ≠ 0)" in p]) == 5
    assert any("manifest.json: edited or damaged" in p for p in problems)
    assert any("manifest.json: records another configuration than all 5 of its shards" in p
               and "--seed 5" in p for p in problems)
    with pytest.raises(DataError, match="manifest.json: edited or damaged.*ddgc-bench verify"):
        open_dataset(path)
    with pytest.raises(InputError, match=r"as its shards record it \(seed 5 ≠ 0\)"):
        make(path, GenConfig(**{**CFG.__dict__, "seed": 0}))  # the edited seed: not silently kept
    with caplog.at_level(logging.WARNING):
        summary = make(path)  # the command that made it
    assert "rebuilding the manifest from the shard files" in caplog.text
    assert summary.made == [] and sorted(summary.skipped) == [0, 1, 2, 3, 4]
    assert verify_dataset(path).ok
    assert [s["stats"] for s in manifest_shards(path)] == stats  # read back from the shards
    assert dataset_content(path) == dataset_content(reference)


def test_hand_edited_scene_range_is_named_and_gen_repairs_it(reference, tmp_path):
    import shutil

    path = tmp_path / "ds"
    shutil.copytree(reference, path)
    _edit_manifest(path, lambda m: m["shards"][1].update(scenes=[0, 2]))
    problems = verify_dataset(path).problems
    assert any("shard 1 has scenes [0, 2], its configuration gives [2, 4]" in p for p in problems)
    assert any("shard-00001.h5: holds scenes 2..4, the manifest says 0..2" in p for p in problems)
    with pytest.raises(DataError, match="shard 1 has scenes"):
        open_dataset(path)  # would read scenes 0, 1 twice and never 2, 3
    assert make(path).made == []  # rebuilt: every file is what the layout says
    assert verify_dataset(path).ok


def test_shard_recording_another_config_is_named_and_remade_even_in_a_legacy_manifest(
        reference, tmp_path):
    """A manifest without a digest (written before manifests carried one) is read; its shards
    are still cross-checked against it."""
    import shutil

    path = tmp_path / "ds"
    shutil.copytree(reference, path)
    other = tmp_path / "other"
    make(other, GenConfig(**{**CFG.__dict__, "seed": 6}))
    shutil.copy(other / "shard-00002.h5", path / "shard-00002.h5")
    _edit_manifest(path, lambda m: (m.pop("digest"), m["shards"][2].update(
        sha256=sha256_file(path / "shard-00002.h5"))))
    report = verify_dataset(path)
    assert report.problems == [
        f"{path / 'shard-00002.h5'}: made with another configuration than the manifest records "
        "(shard ≠ manifest: seed 6 ≠ 5); run the same `ddgc-bench gen` command again to remake "
        "it, or the one that made it to rebuild the manifest"]
    assert report.failed == [path / "shard-00002.h5"]
    assert make(path).made == [2]
    assert verify_dataset(path).ok and dataset_content(path) == dataset_content(reference)
    assert "digest" in json.loads((path / "manifest.json").read_text())  # written anew


def test_dataset_with_object_alone_labels_is_not_resumed_nor_learned_from(tmp_path):
    """A dataset made before grasp labels were in-scene (config.grasp_labels empty) must not be
    mixed with new labels: resuming it is a one-line error naming the folder and what to do, and
    training refuses it naming the folder."""
    import dataclasses

    from ddgc_bench.data.build import _fill_settings
    from ddgc_bench.data.manifest import GRASP_LABELS, Manifest, check_grasp_labels

    cfg = GenConfig(object_set="household", levels=(1,), scenes_per_level=2, image_size=32,
                    scenes_per_shard=2, grasps=True)
    new = _fill_settings(cfg, fake_scene)
    assert new.grasp_labels == GRASP_LABELS
    old = dataclasses.replace(new, grasp_labels="")
    objset = get_object_set("household")
    path = tmp_path / "old"
    path.mkdir()
    Manifest.new(old, objset.name, objset.manifest()).save(path)
    with pytest.raises(InputError) as exc:
        make(path, cfg)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and "grasp labels" in msg
    assert "regenerate" in msg and "--overwrite" in msg
    with pytest.raises(DataError) as exc:
        check_grasp_labels(old, path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value) and "--overwrite" in str(exc.value)
    check_grasp_labels(new, path)  # the current meaning passes
    check_grasp_labels(dataclasses.replace(old, grasps=False), path)  # no grasps, no labels
